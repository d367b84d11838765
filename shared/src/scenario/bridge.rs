//! The bridge of a scenario: a simply supported Euler–Bernoulli beam (docs/physics.md §1), or
//! with `"kind": "beam"` a finite-element beam over one or more spans (§1.1, [`super::beam`]),
//! parsed from the document's `bridge` member; every field defaults to the Pirton Lane bridge.

use super::beam::{BeamDoc, BeamSpec, BridgeKind, DamageDoc, SectionDoc, SegmentDoc, Support};
use super::bounds::{
    DAMPING_RATIO, EXTREME_FIBRE_DISTANCE, FLEXURAL_RIGIDITY, MASS_PER_LENGTH, MODES, SPAN,
};
use crate::validation::{join_path, ValidationErrors};
use serde::Deserialize;

/// `bridge` as written (bounds and defaults in [`super::bounds`]).
#[derive(Debug, Clone, Default, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct BridgeDoc {
    span: Option<f64>,
    mass_per_length: Option<f64>,
    flexural_rigidity: Option<f64>,
    damping_ratio: Option<DampingDoc>,
    modes: Option<usize>,
    extreme_fibre_distance: Option<f64>,
    static_correction: Option<bool>,
    /// `simply_supported` (the default, docs/physics.md §1) or `beam` (§1.1).
    kind: Option<BridgeKind>,
    /// Beam: the spans, left to right (m).
    spans: Option<Vec<f64>>,
    /// Beam: the support at each span end (`pinned`, `roller`; `clamped` at the abutments).
    supports: Option<Vec<Support>>,
    /// Beam: intervals with their own EI and mass per length.
    segments: Option<Vec<SegmentDoc>>,
    /// Beam: intervals that lost a fraction of their EI.
    damage: Option<Vec<DamageDoc>>,
    /// Beam: finite elements per span (even).
    elements_per_span: Option<usize>,
    /// Beam: the output sections, each `{name, x}` on a node (docs/physics.md §5.2); every
    /// mid-span and every interior support when absent.
    sections: Option<Vec<SectionDoc>>,
}

/// Modal damping ratios as written: one for all modes, or one per mode.
#[derive(Debug, Clone, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(untagged)]
enum DampingDoc {
    Uniform(f64),
    PerMode(Vec<f64>),
}

/// A parsed bridge (SI units): every value within [`super::bounds`].
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeSpec {
    span: f64,
    mass_per_length: f64,
    flexural_rigidity: f64,
    damping: Vec<f64>,
    extreme_fibre_distance: f64,
    static_correction: bool,
    beam: Option<BeamSpec>,
}

impl BridgeSpec {
    /// Parses `bridge` (already structurally read) under `prefix`, recording every range error.
    pub(super) fn parse(doc: BridgeDoc, prefix: &str, e: &mut ValidationErrors) -> Self {
        // An out-of-range count is reported; the cap keeps the per-mode list small regardless.
        let modes = MODES.parse(e, prefix, doc.modes).min(MODES.max);
        let damping = match doc.damping_ratio {
            None => vec![DAMPING_RATIO.parse(e, prefix, None); modes],
            Some(DampingDoc::Uniform(z)) => vec![DAMPING_RATIO.parse(e, prefix, Some(z)); modes],
            Some(DampingDoc::PerMode(z)) => {
                e.check(
                    z.len() == modes,
                    join_path(prefix, DAMPING_RATIO.field),
                    format!(
                        "must list one ratio per mode ({modes} modes), got {}",
                        z.len()
                    ),
                );
                for (i, z) in z.iter().enumerate() {
                    DAMPING_RATIO.check_element(e, prefix, i, *z);
                }
                z
            }
        };
        let mass_per_length = MASS_PER_LENGTH.parse(e, prefix, doc.mass_per_length);
        let flexural_rigidity = FLEXURAL_RIGIDITY.parse(e, prefix, doc.flexural_rigidity);
        let beam_doc = BeamDoc {
            spans: doc.spans,
            supports: doc.supports,
            segments: doc.segments,
            damage: doc.damage,
            elements_per_span: doc.elements_per_span,
            sections: doc.sections,
        };
        let (span, beam) = match doc.kind.unwrap_or_default() {
            BridgeKind::SimplySupported => {
                for field in beam_doc.present() {
                    e.push(
                        join_path(prefix, &format!("bridge.{field}")),
                        "belongs to a beam bridge: give \"kind\": \"beam\" with it, or leave it \
                         out for the simply supported span",
                    );
                }
                (SPAN.parse(e, prefix, doc.span), None)
            }
            BridgeKind::Beam => {
                e.check(
                    doc.span.is_none(),
                    join_path(prefix, SPAN.field),
                    "must be absent for a beam bridge: give bridge.spans",
                );
                let beam = BeamSpec::parse(
                    beam_doc,
                    (flexural_rigidity, mass_per_length, modes),
                    prefix,
                    e,
                );
                (beam.length(), Some(beam))
            }
        };
        Self {
            span,
            mass_per_length,
            flexural_rigidity,
            damping,
            extreme_fibre_distance: EXTREME_FIBRE_DISTANCE.parse(
                e,
                prefix,
                doc.extreme_fibre_distance,
            ),
            static_correction: doc.static_correction.unwrap_or(true),
            beam,
        }
    }

    /// Parses a `bridge` member on its own (fields named under `prefix`).
    pub fn from_value(value: &serde_json::Value, prefix: &str) -> Result<Self, ValidationErrors> {
        let doc: BridgeDoc = crate::validation::from_value(value, &join_path(prefix, "bridge"))?;
        let mut errors = ValidationErrors::new();
        let bridge = Self::parse(doc, prefix, &mut errors);
        errors.into_result(bridge)
    }

    /// The finite-element beam (docs/physics.md §1.1), when `bridge.kind` is `beam`; `None` for
    /// the closed-form simply supported span.
    pub fn beam(&self) -> Option<&BeamSpec> {
        self.beam.as_ref()
    }
    /// Span `L` (m); a beam bridge's length, abutment to abutment.
    pub fn span(&self) -> f64 {
        self.span
    }
    /// Mass per unit length `mu` (kg/m); a beam's outside its segments.
    pub fn mass_per_length(&self) -> f64 {
        self.mass_per_length
    }
    /// Bending stiffness `EI` (N m²); a beam's outside its segments, before damage.
    pub fn flexural_rigidity(&self) -> f64 {
        self.flexural_rigidity
    }
    /// Number of modes `n`.
    pub fn modes(&self) -> usize {
        self.damping.len()
    }
    /// Damping ratio of each mode, first mode first (-).
    pub fn damping_ratios(&self) -> &[f64] {
        &self.damping
    }
    /// Distance from the neutral axis to the extreme (bottom) fibre `c` (m): scales the absolute
    /// strain only, not its DIF.
    pub fn extreme_fibre_distance(&self) -> f64 {
        self.extreme_fibre_distance
    }
    /// Whether mid-span deflection and strain get the static correction (mode-acceleration
    /// method, docs/physics.md §5): the quasi-static response of the modes above `modes`, added
    /// in closed form, so that strain converges with few modes. On unless the document says
    /// `"static_correction": false` (the plain truncated modal sum).
    pub fn static_correction(&self) -> bool {
        self.static_correction
    }
}

impl Default for BridgeSpec {
    /// The Pirton Lane bridge: every default of [`super::bounds`].
    fn default() -> Self {
        let mut errors = ValidationErrors::new();
        let bridge = Self::parse(BridgeDoc::default(), "", &mut errors);
        debug_assert!(errors.is_empty(), "{errors}");
        bridge
    }
}
