//! The road of a scenario (docs/physics.md §3): smooth, a random road from an ISO 8608 PSD
//! (its class or `G_d(n_0)` resolved here), or a measured profile.

use super::bounds::{
    ENVELOPE_LENGTH, FREQUENCIES, GD_N0, OMEGA_MAX, OMEGA_MIN, PROFILE_ENVELOPE_LENGTH, PROFILE_R,
    PROFILE_X, SPATIAL_FREQUENCY_MAX, SPATIAL_FREQUENCY_MIN, WAVINESS,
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
}

#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub(super) struct ProfileDoc {
    profile: SamplesDoc,
    envelope_length: Option<f64>,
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
                 ...} or {\"profile\": {\"x\": [...], \"r\": [...]}}",
            );
            return None;
        };
        if obj.contains_key("profile") {
            let doc: ProfileDoc = from_value(v, &path)
                .map_err(|e| errors.extend_prefixed("", e))
                .ok()?;
            return Some(RoadSpec::Measured(measured(doc, prefix, errors)));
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
        }))
    }

    /// Harmonics of the road's realisation (0 for a smooth or measured road).
    pub fn harmonics(&self) -> usize {
        match self {
            RoadSpec::Random(r) => r.frequencies,
            RoadSpec::Smooth | RoadSpec::Measured(_) => 0,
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
    MeasuredRoad {
        x,
        r: h,
        envelope_length: PROFILE_ENVELOPE_LENGTH.parse(e, prefix, doc.envelope_length),
    }
}
