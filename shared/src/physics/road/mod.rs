//! Road unevenness (docs/physics.md §3): ISO 8608 PSDs, harmonic realisations on a temporal or
//! spatial grid, the tyre envelope, measured profiles, and the steps, ramps and bumps added to
//! any of them. Every road is reduced once per run to a [`SampledProfile`] over the stretch the
//! axles travel.

pub mod envelope;
pub mod events;
pub mod harmonic;
pub mod profile;
mod pruned_fft;
pub mod psd;

pub use events::RoadEvents;
pub use harmonic::HarmonicRoad;
pub use profile::SampledProfile;
pub use psd::RoadPsd;

use crate::scenario::{Amplitudes, RoadSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// A road prepared for many runs.
#[derive(Debug, Clone)]
pub enum Road {
    /// No unevenness.
    Smooth,
    /// A harmonic road, with the scenario's own variates `(U_k, Phi_k)` drawn from its seed.
    Harmonic {
        /// The grid, PSD and envelope.
        road: HarmonicRoad,
        /// Standard Rayleigh variates (or `sqrt 2` for mean-square amplitudes).
        rayleigh: Vec<f64>,
        /// Phases (rad).
        phases: Vec<f64>,
    },
    /// A measured profile, linearly interpolated.
    Measured {
        /// Positions (m, bridge coordinates).
        x: Vec<f64>,
        /// Heights (m).
        r: Vec<f64>,
        /// Moving-average window (m).
        envelope: f64,
    },
    /// A surface (smooth, harmonic or measured) with steps, ramps and bumps added to it.
    WithEvents {
        /// The surface, never itself with events.
        surface: Box<Road>,
        /// The events and the tyre window they are seen through.
        events: RoadEvents,
    },
}

impl Road {
    /// The road of a parsed scenario: its surface, with its events when it has any.
    pub fn new(spec: &RoadSpec) -> Self {
        let surface = Self::surface_of(spec);
        match spec.events() {
            [] => surface,
            events => Road::WithEvents {
                surface: Box::new(surface),
                events: RoadEvents::new(events, spec.envelope_length()),
            },
        }
    }

    /// The surface of a parsed scenario's road, without its events.
    fn surface_of(spec: &RoadSpec) -> Self {
        match spec {
            RoadSpec::Smooth | RoadSpec::Events(_) => Road::Smooth,
            RoadSpec::Random(r) => {
                let psd = RoadPsd {
                    gd_n0: r.gd_n0(),
                    waviness: r.waviness(),
                };
                let (lo, hi) = r.grid();
                let road = HarmonicRoad::new(
                    r.formulation(),
                    lo,
                    hi,
                    r.frequencies(),
                    psd,
                    r.envelope_length(),
                );
                let (rayleigh, phases) = seeded_variates(r.seed(), r.frequencies(), r.amplitudes());
                Road::Harmonic {
                    road,
                    rayleigh,
                    phases,
                }
            }
            RoadSpec::Measured(p) => Road::Measured {
                x: p.x().to_vec(),
                r: p.r().to_vec(),
                envelope: p.envelope_length(),
            },
        }
    }

    /// The surface under the events: the road itself when it has none.
    pub fn surface(&self) -> &Road {
        match self {
            Road::WithEvents { surface, .. } => surface,
            road => road,
        }
    }

    /// The highest spatial frequency the road puts under a tyre (cycles/m) at `v` (m/s), for the
    /// time step; `None` for a smooth road.
    pub fn n_max(&self, v: f64) -> Option<f64> {
        match self {
            Road::Smooth => None,
            Road::Harmonic { road, .. } => Some(road.n_max(v)),
            Road::Measured { x, envelope, .. } => {
                let dx = x
                    .windows(2)
                    .map(|w| w[1] - w[0])
                    .fold(f64::INFINITY, f64::min);
                let mut n = 1.0 / (2.0 * dx);
                if *envelope > 0.0 {
                    n = n.min(1.0 / envelope);
                }
                Some(n)
            }
            Road::WithEvents { surface, events } => Some(
                surface
                    .n_max(v)
                    .map_or(events.n_max(), |n| n.max(events.n_max())),
            ),
        }
    }

    /// Samples a measured profile over `[lo, hi]` (m).
    pub fn measured_profile(
        x: &[f64],
        r: &[f64],
        envelope: f64,
        lo: f64,
        hi: f64,
    ) -> SampledProfile {
        let dx = x
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min);
        let h = (0.5 * dx).clamp(0.005, 0.05);
        SampledProfile::from_measured(x, r, lo, hi, h, envelope)
    }
}

/// `N` standard Rayleigh variates `U = sqrt(-2 ln(1 - u))` and phases `U[0, 2 pi)` from `seed`
/// (ChaCha8), or `U = sqrt 2` for mean-square amplitudes.
pub fn seeded_variates(seed: u64, count: usize, amplitudes: Amplitudes) -> (Vec<f64>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut rayleigh = Vec::with_capacity(count);
    let mut phases = Vec::with_capacity(count);
    for _ in 0..count {
        let u: f64 = rng.random();
        rayleigh.push(match amplitudes {
            Amplitudes::Rayleigh => (-2.0 * (1.0 - u).ln()).sqrt(),
            Amplitudes::MeanSquare => std::f64::consts::SQRT_2,
        });
        phases.push(2.0 * PI * rng.random::<f64>());
    }
    (rayleigh, phases)
}
