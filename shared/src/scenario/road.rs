//! The road of a scenario (docs/physics.md §3): smooth, a random road from an ISO 8608 PSD
//! (its class or `G_d(n_0)` resolved here), or a measured profile, each with the steps, ramps
//! and bumps (road events) placed on it.

use super::bounds::{
    ENVELOPE_LENGTH, EVENT_HEIGHT, EVENT_LENGTH, EVENT_X, FREQUENCIES, GD_N0, OMEGA_MAX, OMEGA_MIN,
    PROFILE_ENVELOPE_LENGTH, PROFILE_R, PROFILE_X, ROAD_EVENTS, SPATIAL_FREQUENCY_MAX,
    SPATIAL_FREQUENCY_MIN, WAVINESS,
};
use crate::validation::{from_value, join_path, ValidationErrors};
use serde::Deserialize;

/// ISO 8608 road classes by their geometric-mean `G_d(n_0)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum RoadClass {
    /// 16e-6 m³.
    A,
    /// 64e-6 m³.
    B,
    /// 256e-6 m³.
    C,
    /// 1024e-6 m³.
    D,
    /// 4096e-6 m³.
    E,
    /// 16384e-6 m³.
    F,
    /// 65536e-6 m³.
    G,
    /// 262144e-6 m³.
    H,
}

impl RoadClass {
    /// The class's `G_d(n_0)` at `n_0` = 0.1 cycles/m (m³).
    pub fn gd_n0(self) -> f64 {
        let k = self as i32;
        16e-6 * 4f64.powi(k)
    }
}

/// How the harmonics are laid out (docs/physics.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Formulation {
    /// The paper's: a temporal grid `omega_k` (rad/s), whose wavelengths move with speed.
    #[default]
    Temporal,
    /// A spatial grid of spatial frequencies `n_k` (cycles/m) that does not move with speed.
    Spatial,
}

/// How the amplitudes of a scenario's own random road are drawn (a study supplies its own).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Amplitudes {
    /// `C_k = beta_k U_k` with `U_k` standard Rayleigh (paper eq. 15).
    #[default]
    Rayleigh,
    /// `C_k = sqrt(2) beta_k`, the mean-square amplitude: random phases only.
    MeanSquare,
}

#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct RandomDoc {
    class: Option<RoadClass>,
    gd_n0: Option<f64>,
    waviness: Option<f64>,
    #[serde(default)]
    formulation: Formulation,
    omega_min: Option<f64>,
    omega_max: Option<f64>,
    spatial_frequency_min: Option<f64>,
    spatial_frequency_max: Option<f64>,
    frequencies: Option<usize>,
    envelope_length: Option<f64>,
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    amplitudes: Amplitudes,
    #[serde(default)]
    events: Vec<EventDoc>,
}

#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct ProfileDoc {
    profile: SamplesDoc,
    envelope_length: Option<f64>,
    #[serde(default)]
    events: Vec<EventDoc>,
}

/// A level road with events only, as written.
#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct EventsDoc {
    events: Vec<EventDoc>,
    envelope_length: Option<f64>,
}

/// The shape of a road event (docs/physics.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A change of level at `x` (an expansion joint): the road lies `height` higher from `x` on.
    Step,
    /// A change of level at a constant slope over `[x, x + length]` (a settled approach slab):
    /// `height` higher from its end on.
    Ramp,
    /// A cosine bump over `[x, x + length]`, crest `height` (a dip when negative), level again
    /// after it.
    Bump,
}

/// A road event as written.
#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
struct EventDoc {
    kind: EventKind,
    /// Start (m, from the bridge's left support).
    x: f64,
    /// Length along the road of a ramp or bump (m); a step has none.
    length: Option<f64>,
    /// Change of level or crest (m, positive upward).
    height: f64,
}

/// A step, ramp or bump added to a road's surface (docs/physics.md §3), parsed: its fields
/// within their bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadEvent {
    kind: EventKind,
    x: f64,
    length: f64,
    height: f64,
}

impl RoadEvent {
    /// Step, ramp or bump.
    pub fn kind(&self) -> EventKind {
        self.kind
    }
    /// Where the event starts (m, from the bridge's left support).
    pub fn x(&self) -> f64 {
        self.x
    }
    /// Length along the road (m): a ramp's or bump's; 0 for a step.
    pub fn length(&self) -> f64 {
        self.length
    }
    /// Change of level (step, ramp) or crest (bump) (m, positive upward).
    pub fn height(&self) -> f64 {
        self.height
    }
}

/// A level road with steps, ramps and bumps on it.
#[derive(Debug, Clone, PartialEq)]
pub struct EventRoad {
    events: Vec<RoadEvent>,
    envelope_length: f64,
}

#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
struct SamplesDoc {
    x: Vec<f64>,
    r: Vec<f64>,
}

/// A parsed road surface.
#[derive(Debug, Clone, PartialEq)]
pub enum RoadSpec {
    /// A perfectly smooth road (`null` or absent).
    Smooth,
    /// A random road from an ISO 8608 PSD, as a sum of harmonics.
    Random(RandomRoad),
    /// A measured profile.
    Measured(MeasuredRoad),
    /// A level road with events (`{"events": [...]}`) and nothing else.
    Events(EventRoad),
}

/// A random road, PSD `G_d(n) = G_d(n_0) (n / n_0)^(-w)` with `n_0` = 0.1 cycles/m.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomRoad {
    gd_n0: f64,
    waviness: f64,
    formulation: Formulation,
    lower: f64,
    upper: f64,
    frequencies: usize,
    envelope_length: f64,
    seed: u64,
    amplitudes: Amplitudes,
    events: Vec<RoadEvent>,
}

impl RandomRoad {
    /// `G_d(n_0)` (m³), from the class or as given.
    pub fn gd_n0(&self) -> f64 {
        self.gd_n0
    }
    /// Waviness `w` (-).
    pub fn waviness(&self) -> f64 {
        self.waviness
    }
    /// Temporal or spatial grid.
    pub fn formulation(&self) -> Formulation {
        self.formulation
    }
    /// The grid's cut-offs: `omega_min, omega_max` (rad/s) for a temporal grid,
    /// `spatial_frequency_min, _max` (cycles/m) for a spatial one.
    pub fn grid(&self) -> (f64, f64) {
        (self.lower, self.upper)
    }
    /// Number of harmonics `N_d`.
    pub fn frequencies(&self) -> usize {
        self.frequencies
    }
    /// Length of the tyre's moving-average window `a` (m; 0 disables it).
    pub fn envelope_length(&self) -> f64 {
        self.envelope_length
    }
    /// Seed of a single simulation's phases and amplitudes (a study supplies its own).
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// Rayleigh or mean-square amplitudes for a single simulation.
    pub fn amplitudes(&self) -> Amplitudes {
        self.amplitudes
    }
}

/// Road heights `r` (m, positive upward) at strictly increasing positions `x` (m, from the
/// bridge's left support), interpolated linearly; level beyond the ends.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredRoad {
    x: Vec<f64>,
    r: Vec<f64>,
    envelope_length: f64,
    events: Vec<RoadEvent>,
}

impl MeasuredRoad {
    /// Positions (m), at least 2, strictly increasing.
    pub fn x(&self) -> &[f64] {
        &self.x
    }
    /// Heights (m), one per position.
    pub fn r(&self) -> &[f64] {
        &self.r
    }
    /// Length of the tyre's moving-average window (m).
    pub fn envelope_length(&self) -> f64 {
        self.envelope_length
    }
}

/// `hi` must exceed `lo`; NaN is reported by the range checks.
fn ordered(e: &mut ValidationErrors, path: String, lo_name: &str, lo: f64, hi: f64) {
    e.check(
        hi > lo || hi.is_nan() || lo.is_nan(),
        path,
        format!("must exceed {lo_name} ({lo}), got {hi}"),
    );
}

impl RoadSpec {
    /// Parses the `road` member at `path` (`prefix` is the scenario's), recording every problem.
    pub(super) fn parse(
        v: &serde_json::Value,
        prefix: &str,
        errors: &mut ValidationErrors,
    ) -> Option<Self> {
        let path = join_path(prefix, "road");
        let Some(obj) = v.as_object() else {
            errors.push(
                path,
                "must be null (smooth), {\"class\": \"A\"..\"H\", ...}, {\"gd_n0\", \"waviness\", \
                 ...}, {\"profile\": {\"x\": [...], \"r\": [...]}} or {\"events\": [...]}, each \
                 road but the smooth one with optional \"events\"",
            );
            return None;
        };
        if obj.contains_key("profile") {
            let doc: ProfileDoc = from_value(v, &path)
                .map_err(|e| errors.extend_prefixed("", e))
                .ok()?;
            return Some(RoadSpec::Measured(measured(doc, prefix, errors)));
        }
        if obj.contains_key("events") && !obj.contains_key("class") && !obj.contains_key("gd_n0") {
            let doc: EventsDoc = from_value(v, &path)
                .map_err(|e| errors.extend_prefixed("", e))
                .ok()?;
            let envelope_length = ENVELOPE_LENGTH.parse(errors, prefix, doc.envelope_length);
            let events = events(doc.events, envelope_length, prefix, errors);
            // Without events the road is smooth, whatever its window.
            return Some(if events.is_empty() {
                RoadSpec::Smooth
            } else {
                RoadSpec::Events(EventRoad {
                    events,
                    envelope_length,
                })
            });
        }
        let doc: RandomDoc = from_value(v, &path)
            .map_err(|e| errors.extend_prefixed("", e))
            .ok()?;
        let p = |f: &str| join_path(&path, f);
        let gd_n0 = match (doc.class, doc.gd_n0) {
            (Some(_), Some(_)) => {
                errors.push(p("gd_n0"), "give either `class` or `gd_n0`, not both");
                None
            }
            (None, None) => {
                errors.push(
                    &path,
                    "a random road needs `class` (\"A\"..\"H\") or `gd_n0` (m³); use null for a \
                     smooth road",
                );
                None
            }
            (None, Some(g)) => Some(GD_N0.parse(errors, prefix, Some(g))),
            (Some(c), None) => Some(c.gd_n0()),
        };
        let waviness = WAVINESS.parse(errors, prefix, doc.waviness);
        let omega_min = OMEGA_MIN.parse(errors, prefix, doc.omega_min);
        let omega_max = OMEGA_MAX.parse(errors, prefix, doc.omega_max);
        ordered(errors, p("omega_max"), "omega_min", omega_min, omega_max);
        let n_min = SPATIAL_FREQUENCY_MIN.parse(errors, prefix, doc.spatial_frequency_min);
        let n_max = SPATIAL_FREQUENCY_MAX.parse(errors, prefix, doc.spatial_frequency_max);
        ordered(
            errors,
            p("spatial_frequency_max"),
            "spatial_frequency_min",
            n_min,
            n_max,
        );
        let frequencies = FREQUENCIES.parse(errors, prefix, doc.frequencies);
        let envelope_length = ENVELOPE_LENGTH.parse(errors, prefix, doc.envelope_length);
        let (lower, upper) = match doc.formulation {
            Formulation::Temporal => (omega_min, omega_max),
            Formulation::Spatial => (n_min, n_max),
        };
        let events = events(doc.events, envelope_length, prefix, errors);
        Some(RoadSpec::Random(RandomRoad {
            gd_n0: gd_n0?,
            waviness,
            formulation: doc.formulation,
            lower,
            upper,
            frequencies,
            envelope_length,
            seed: doc.seed,
            amplitudes: doc.amplitudes,
            events,
        }))
    }

    /// Harmonics of the road's realisation (0 for a smooth or measured road).
    pub fn harmonics(&self) -> usize {
        match self {
            RoadSpec::Random(r) => r.frequencies,
            RoadSpec::Smooth | RoadSpec::Measured(_) | RoadSpec::Events(_) => 0,
        }
    }

    /// The steps, ramps and bumps on the road, in document order (none on a smooth road).
    pub fn events(&self) -> &[RoadEvent] {
        match self {
            RoadSpec::Smooth => &[],
            RoadSpec::Random(r) => &r.events,
            RoadSpec::Measured(m) => &m.events,
            RoadSpec::Events(e) => &e.events,
        }
    }

    /// The tyre's moving-average window over the road and its events (m; docs/physics.md §3).
    pub fn envelope_length(&self) -> f64 {
        match self {
            RoadSpec::Smooth => 0.0,
            RoadSpec::Random(r) => r.envelope_length,
            RoadSpec::Measured(m) => m.envelope_length,
            RoadSpec::Events(e) => e.envelope_length,
        }
    }
}

fn measured(doc: ProfileDoc, prefix: &str, e: &mut ValidationErrors) -> MeasuredRoad {
    let (x, h) = (doc.profile.x, doc.profile.r);
    let p = |f: &str| join_path(prefix, f);
    e.check(
        x.len() >= 2,
        p(PROFILE_X.field),
        format!("must hold at least 2 positions, got {}", x.len()),
    );
    e.check(
        x.len() == h.len(),
        p(PROFILE_R.field),
        format!(
            "must hold one height per position ({}), got {}",
            x.len(),
            h.len()
        ),
    );
    if let Some(i) = x.iter().position(|v| !PROFILE_X.contains(*v)) {
        PROFILE_X.check_element(e, prefix, i, x[i]);
    } else if let Some(i) = x.windows(2).position(|w| w[1] <= w[0]) {
        e.push(
            format!("{}[{}]", p(PROFILE_X.field), i + 1),
            format!(
                "positions must increase strictly; {} follows {}",
                x[i + 1],
                x[i]
            ),
        );
    }
    if let Some(i) = h.iter().position(|v| !PROFILE_R.contains(*v)) {
        PROFILE_R.check_element(e, prefix, i, h[i]);
    }
    let envelope_length = PROFILE_ENVELOPE_LENGTH.parse(e, prefix, doc.envelope_length);
    MeasuredRoad {
        x,
        r: h,
        envelope_length,
        events: events(doc.events, envelope_length, prefix, e),
    }
}

/// The road's events as written, each checked against its bounds; a step needs a tyre window
/// `envelope_length` (m) over which to rise (docs/physics.md §3).
fn events(
    docs: Vec<EventDoc>,
    envelope_length: f64,
    prefix: &str,
    e: &mut ValidationErrors,
) -> Vec<RoadEvent> {
    let path = join_path(prefix, ROAD_EVENTS.field);
    if docs.len() > ROAD_EVENTS.max {
        e.push(
            &path,
            format!(
                "must hold at most {} events, got {}",
                ROAD_EVENTS.max,
                docs.len()
            ),
        );
        return Vec::new();
    }
    if let Some(i) = docs.iter().position(|d| d.kind == EventKind::Step) {
        e.check(
            envelope_length > 0.0 || envelope_length.is_nan(),
            join_path(prefix, ENVELOPE_LENGTH.field),
            format!(
                "must be positive on a road with a step ({path}[{i}]): a tyre meets a step \
                 through its contact patch, over this window (0.24 m is a truck tyre's); got \
                 {envelope_length}"
            ),
        );
    }
    docs.into_iter()
        .enumerate()
        .map(|(i, d)| {
            let p = |f: &str| format!("{path}[{i}].{f}");
            let length = match (d.kind, d.length) {
                (EventKind::Step, None) => 0.0,
                (EventKind::Step, Some(_)) => {
                    e.push(
                        p("length"),
                        "a step has no length: it rises at `x` over the tyre's window \
                         (`envelope_length`); use a ramp for a slope",
                    );
                    0.0
                }
                (EventKind::Ramp | EventKind::Bump, None) => {
                    e.push(
                        p("length"),
                        format!(
                            "is required for a ramp or a bump: {}",
                            EVENT_LENGTH.describe()
                        ),
                    );
                    f64::NAN
                }
                (EventKind::Ramp | EventKind::Bump, Some(l)) => {
                    EVENT_LENGTH.check_at(e, p("length"), l)
                }
            };
            RoadEvent {
                kind: d.kind,
                x: EVENT_X.check_at(e, p("x"), d.x),
                length,
                height: EVENT_HEIGHT.check_at(e, p("height"), d.height),
            }
        })
        .collect()
}
