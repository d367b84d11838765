//! A finite-element beam bridge as the scenario states it (docs/physics.md §1.1): spans and their
//! supports, the section along the beam (segments of their own EI and mass), damaged intervals
//! (a loss of EI) and the mesh. The document's `bridge` with `"kind": "beam"`; without `kind` the
//! bridge is the closed-form simply supported span of §1.

use super::bounds::{
    Count, BEAM_SPAN, BEAM_SPANS, ELEMENTS_PER_SPAN, FLEXURAL_RIGIDITY, MASS_PER_LENGTH,
    MAX_BEAM_ELEMENTS, MAX_SECTIONS, MAX_SECTION_NAME, STIFFNESS_LOSS,
};
use crate::validation::{join_path, ValidationErrors};
use serde::Deserialize;

/// Which bridge model `bridge` describes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub(super) enum BridgeKind {
    /// One simply supported span with sine modes in closed form (docs/physics.md §1).
    #[default]
    SimplySupported,
    /// Euler–Bernoulli beam elements over one or more spans (docs/physics.md §1.1).
    Beam,
}

/// The support at one end of a span.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Support {
    /// Deflection held, rotation free.
    Pinned,
    /// Deflection held, rotation free, free to slide along the beam: the same as pinned for the
    /// vertical motion this model has.
    Roller,
    /// Deflection and rotation held (abutments only).
    Clamped,
}

/// A segment of the beam with its own section, as written.
#[derive(Debug, Clone, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct SegmentDoc {
    /// Start (m from the left abutment).
    from: f64,
    /// End (m from the left abutment).
    to: f64,
    /// EI on the segment (N m²); the bridge's `flexural_rigidity` when absent.
    flexural_rigidity: Option<f64>,
    /// Mass per length on the segment (kg/m); the bridge's `mass_per_length` when absent.
    mass_per_length: Option<f64>,
}

/// A damaged interval, as written.
#[derive(Debug, Clone, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct DamageDoc {
    /// Start (m from the left abutment).
    from: f64,
    /// End (m from the left abutment).
    to: f64,
    /// Fraction of EI lost on the interval (-).
    stiffness_loss: f64,
}

/// An output section, as written (docs/physics.md §5.2).
#[derive(Debug, Clone, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct SectionDoc {
    /// The section's name in output names (`dif_strain@<name>`): 1-32 of `a-z`, `0-9`, `_`.
    name: String,
    /// Position (m from the left abutment): a node of the mesh.
    x: f64,
}

/// The beam members of `bridge` as written.
#[derive(Debug, Clone, Default)]
pub(super) struct BeamDoc {
    pub(super) spans: Option<Vec<f64>>,
    pub(super) supports: Option<Vec<Support>>,
    pub(super) segments: Option<Vec<SegmentDoc>>,
    pub(super) damage: Option<Vec<DamageDoc>>,
    pub(super) elements_per_span: Option<usize>,
    pub(super) sections: Option<Vec<SectionDoc>>,
}

impl BeamDoc {
    /// The names of the members that are present, for refusing them on a simple span.
    pub(super) fn present(&self) -> Vec<&'static str> {
        [
            ("spans", self.spans.is_some()),
            ("supports", self.supports.is_some()),
            ("segments", self.segments.is_some()),
            ("damage", self.damage.is_some()),
            ("elements_per_span", self.elements_per_span.is_some()),
            ("sections", self.sections.is_some()),
        ]
        .into_iter()
        .filter_map(|(name, on)| on.then_some(name))
        .collect()
    }
}

/// An interval of the beam with its own section (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start and end (m from the left abutment).
    pub from: f64,
    /// End (m).
    pub to: f64,
    /// EI on it (N m²).
    pub flexural_rigidity: f64,
    /// Mass per length on it (kg/m).
    pub mass_per_length: f64,
}

/// A damaged interval: EI times `1 - stiffness_loss` on `[from, to]` (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Damage {
    /// Start (m from the left abutment).
    pub from: f64,
    /// End (m).
    pub to: f64,
    /// Fraction of EI lost (-).
    pub stiffness_loss: f64,
}

/// A section where a beam bridge reports its outputs (docs/physics.md §5.2): a node of the mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// Its name in output names (`dif_strain@<name>`).
    pub name: String,
    /// Position (m from the left abutment).
    pub x: f64,
    /// The mesh node it sits on.
    pub node: usize,
    /// Whether a support holds its deflection (then only its strain is an output).
    pub held: bool,
}

/// A parsed beam bridge: every value within [`super::bounds`].
#[derive(Debug, Clone, PartialEq)]
pub struct BeamSpec {
    spans: Vec<f64>,
    supports: Vec<Support>,
    segments: Vec<Segment>,
    damage: Vec<Damage>,
    elements_per_span: usize,
    flexural_rigidity: f64,
    mass_per_length: f64,
    sections: Vec<Section>,
}

impl BeamSpec {
    /// Parses the beam members under `prefix`, with the bridge's own `flexural_rigidity` and
    /// `mass_per_length` (already checked) as the section outside every segment and `modes`
    /// the number of modes asked for; records every error.
    pub(super) fn parse(
        doc: BeamDoc,
        (flexural_rigidity, mass_per_length, modes): (f64, f64, usize),
        prefix: &str,
        e: &mut ValidationErrors,
    ) -> Self {
        let path = |field: &str| join_path(prefix, &format!("bridge.{field}"));
        let before = e.errors.len();
        let spans = doc.spans.unwrap_or_default();
        let count_ok = check_count(e, prefix, &BEAM_SPANS, spans.len());
        for (i, s) in spans.iter().enumerate() {
            BEAM_SPAN.check_element(e, prefix, i, *s);
        }
        let length: f64 = spans.iter().sum();
        let supports = doc
            .supports
            .unwrap_or_else(|| vec![Support::Pinned; spans.len() + 1]);
        if count_ok && supports.len() != spans.len() + 1 {
            e.push(
                path("supports"),
                format!(
                    "must list one support per span end ({} for {} spans), got {}",
                    spans.len() + 1,
                    spans.len(),
                    supports.len()
                ),
            );
        }
        let last = supports.len().saturating_sub(1);
        for (i, s) in supports.iter().enumerate() {
            if *s == Support::Clamped && i != 0 && i != last {
                e.push(
                    format!("{}[{i}]", path("supports")),
                    "an interior support must be \"pinned\" or \"roller\" (\"clamped\" only at \
                     the abutments, the first and last)",
                );
            }
        }
        let elements_per_span = ELEMENTS_PER_SPAN.parse(e, prefix, doc.elements_per_span);
        if elements_per_span % 2 == 1 {
            e.push(
                path("elements_per_span"),
                format!(
                    "must be even (every mid-span a node), in [{}, {}], got {elements_per_span}",
                    ELEMENTS_PER_SPAN.min, ELEMENTS_PER_SPAN.max
                ),
            );
        }
        if count_ok && spans.len() * elements_per_span > MAX_BEAM_ELEMENTS {
            e.push(
                path("elements_per_span"),
                format!(
                    "gives {} elements over {} spans, more than {MAX_BEAM_ELEMENTS}: at most {} \
                     per span",
                    spans.len() * elements_per_span,
                    spans.len(),
                    MAX_BEAM_ELEMENTS / spans.len().max(1)
                ),
            );
        }
        // The mesh has spans (elements - 1) free deflections: no more modes than that.
        let free = spans.len() * elements_per_span.saturating_sub(1);
        if count_ok && modes > free {
            e.push(
                path("modes"),
                format!(
                    "must be at most {free} for {} spans of {elements_per_span} elements (the \
                     mesh's free deflections), got {modes}: raise bridge.elements_per_span or \
                     lower bridge.modes",
                    spans.len()
                ),
            );
        }
        let interval = |e: &mut ValidationErrors, at: String, from: f64, to: f64| {
            let ok = from.is_finite() && to.is_finite() && 0.0 <= from && from < to && to <= length;
            e.check(
                ok,
                at,
                format!(
                    "must have 0 <= from < to <= {length} m (the beam's length), got from {from}, \
                     to {to}"
                ),
            );
        };
        let mut segments = Vec::new();
        for (i, s) in doc.segments.unwrap_or_default().into_iter().enumerate() {
            let at = format!("{}[{i}]", path("segments"));
            interval(e, at.clone(), s.from, s.to);
            let ei = s.flexural_rigidity.unwrap_or(flexural_rigidity);
            let mu = s.mass_per_length.unwrap_or(mass_per_length);
            let named = |field: &str| format!("{at}.{field}");
            FLEXURAL_RIGIDITY.check_at(e, named("flexural_rigidity"), ei);
            MASS_PER_LENGTH.check_at(e, named("mass_per_length"), mu);
            segments.push(Segment {
                from: s.from,
                to: s.to,
                flexural_rigidity: ei,
                mass_per_length: mu,
            });
        }
        let mut damage = Vec::new();
        for (i, d) in doc.damage.unwrap_or_default().into_iter().enumerate() {
            let at = format!("{}[{i}]", path("damage"));
            interval(e, at.clone(), d.from, d.to);
            STIFFNESS_LOSS.check_at(e, format!("{at}.stiffness_loss"), d.stiffness_loss);
            damage.push(Damage {
                from: d.from,
                to: d.to,
                stiffness_loss: d.stiffness_loss,
            });
        }
        // Sections sit on the mesh, which means nothing while the spans are wrong.
        let sections = if count_ok && e.errors.len() == before {
            sections(
                doc.sections,
                (&spans, elements_per_span),
                &path("sections"),
                e,
            )
        } else {
            Vec::new()
        };
        Self {
            spans,
            supports,
            segments,
            damage,
            elements_per_span,
            flexural_rigidity,
            mass_per_length,
            sections,
        }
    }

    /// The output sections (docs/physics.md §5.2): as the document lists them, or every
    /// mid-span (`mid_span_1`, ...) and then every interior support (`support_1`, ...).
    pub fn sections(&self) -> &[Section] {
        &self.sections
    }

    /// The spans, left to right (m).
    pub fn spans(&self) -> &[f64] {
        &self.spans
    }
    /// The support at each span end, left abutment first (one more than the spans).
    pub fn supports(&self) -> &[Support] {
        &self.supports
    }
    /// Finite elements per span.
    pub fn elements_per_span(&self) -> usize {
        self.elements_per_span
    }
    /// The damaged intervals.
    pub fn damage(&self) -> &[Damage] {
        &self.damage
    }
    /// Length of the beam, abutment to abutment (m).
    pub fn length(&self) -> f64 {
        self.spans.iter().sum()
    }
    /// Positions where the section may change (m, sorted): segment and damage ends.
    pub fn section_breaks(&self) -> Vec<f64> {
        let mut out: Vec<f64> = (self.segments.iter().map(|s| [s.from, s.to]))
            .chain(self.damage.iter().map(|d| [d.from, d.to]))
            .flatten()
            .collect();
        out.sort_by(f64::total_cmp);
        out.dedup();
        out
    }
    /// EI and mass per length at `x` (N m², kg/m), damage included: the last segment that
    /// holds `x` gives the section (the bridge's own outside every segment), and each damaged
    /// interval that holds `x` multiplies EI by `1 - stiffness_loss`.
    pub fn section_at(&self, x: f64) -> (f64, f64) {
        let (mut ei, mut mu) = (self.flexural_rigidity, self.mass_per_length);
        for s in self.segments.iter().filter(|s| s.from <= x && x <= s.to) {
            (ei, mu) = (s.flexural_rigidity, s.mass_per_length);
        }
        for d in self.damage.iter().filter(|d| d.from <= x && x <= d.to) {
            ei *= 1.0 - d.stiffness_loss;
        }
        (ei, mu)
    }
}

/// The output sections of a beam of `spans` (m) with `per_span` elements each: `given` checked
/// (names unique, of `a-z`, `0-9` and `_`, at most [`MAX_SECTION_NAME`] bytes; positions on a
/// node), or the defaults, every mid-span then every interior support.
fn sections(
    given: Option<Vec<SectionDoc>>,
    (spans, per_span): (&[f64], usize),
    path: &str,
    e: &mut ValidationErrors,
) -> Vec<Section> {
    let mut ends = vec![0.0];
    for s in spans {
        ends.push(ends.last().copied().unwrap_or(0.0) + s);
    }
    let length = ends.last().copied().unwrap_or(0.0);
    let node_x = |node: usize| {
        let s = (node / per_span).min(spans.len() - 1);
        let k = node - s * per_span;
        ends[s] + spans[s] * k as f64 / per_span as f64
    };
    let held = |node: usize| node.is_multiple_of(per_span);
    let Some(given) = given else {
        let mids =
            (0..spans.len()).map(|s| (format!("mid_span_{}", s + 1), s * per_span + per_span / 2));
        let supports = (1..spans.len()).map(|s| (format!("support_{s}"), s * per_span));
        return mids
            .chain(supports)
            .map(|(name, node)| Section {
                name,
                x: node_x(node),
                node,
                held: held(node),
            })
            .collect();
    };
    e.check(
        (1..=MAX_SECTIONS).contains(&given.len()),
        path,
        format!(
            "must list [1, {MAX_SECTIONS}] sections, got {}",
            given.len()
        ),
    );
    let mut out: Vec<Section> = Vec::new();
    let mut names: Vec<String> = Vec::new();
    for (i, s) in given.into_iter().enumerate() {
        let at = format!("{path}[{i}]");
        let name_ok = (1..=MAX_SECTION_NAME).contains(&s.name.len())
            && s.name
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_');
        e.check(
            name_ok,
            format!("{at}.name"),
            format!(
                "must be 1-{MAX_SECTION_NAME} characters of a-z, 0-9 and _, got {:?}",
                s.name
            ),
        );
        if names.contains(&s.name) {
            e.push(format!("{at}.name"), format!("`{}` is given twice", s.name));
        }
        names.push(s.name.clone());
        if !(s.x.is_finite() && (0.0..=length).contains(&s.x)) {
            e.push(
                format!("{at}.x"),
                format!("must lie on the beam, in [0, {length}] m, got {}", s.x),
            );
            continue;
        }
        // The span holding x, and the nearest node on it.
        let span = (0..spans.len())
            .find(|&k| s.x <= ends[k + 1])
            .unwrap_or(spans.len() - 1);
        let local = (s.x - ends[span]) / spans[span] * per_span as f64;
        let node = span * per_span + (local.round() as usize).min(per_span);
        let tolerance = 1e-9 * length;
        if (node_x(node) - s.x).abs() > tolerance {
            let below = span * per_span + (local.floor() as usize).min(per_span);
            let above = (below + 1).min(span * per_span + per_span);
            e.push(
                format!("{at}.x"),
                format!(
                    "must be a node of the mesh (every span / bridge.elements_per_span), got \
                     {} m; the nearest nodes are {} m and {} m",
                    s.x,
                    node_x(below),
                    node_x(above)
                ),
            );
            continue;
        }
        out.push(Section {
            name: s.name,
            x: node_x(node),
            node,
            held: held(node),
        });
    }
    out
}

/// Checks a list's length against `count`, recording an error; true when it is within.
fn check_count(e: &mut ValidationErrors, prefix: &str, count: &Count, len: usize) -> bool {
    let ok = (count.min..=count.max).contains(&len);
    e.check(
        ok,
        join_path(prefix, count.field),
        format!(
            "must list [{}, {}] entries, got {len}",
            count.min, count.max
        ),
    );
    ok
}
