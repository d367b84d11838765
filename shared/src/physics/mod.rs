//! Vehicle–bridge interaction over a random road (docs/physics.md): a simply supported modal bridge,
//! vehicle models, roads, Newmark time integration with coupled or staggered coupling, a crossing
//! driver and its recorders.
//!
//! [`Simulator`] is the entry point: it prepares a scenario once (modes, vehicle matrices and
//! their factorisations, the time step for the design speed, the road grid and FFT plan, the
//! quasi-static reference) and then runs crossings at any speed up to the design speed, each
//! allocating only its road profile and a few vectors.

pub mod bridge;
pub mod coupling;
pub mod crossing;
pub mod eigen;
mod error;
mod lanes;
pub mod newmark;
pub mod recorder;
pub mod road;
pub mod time_step;
pub mod vehicle;

use crate::scenario::{
    Formulation, Scenario, Scheme as SchemeKind, SimulationScenario, Speed, StudyScenario,
};
use bridge::{Bridge, StaticResidual};
use coupling::{Coupled, Loads, Staggered, System};
use crossing::{step_count, Crossing, Isa};
pub use error::SimulationError;
use recorder::{Corrected, HistoryRecorder, OneLane, Recorder, SummaryRecorder, TimeHistory};
use road::harmonic::SpeedTerms;
use road::{HarmonicRoad, Road, SampledProfile};
use serde::Serialize;
use std::sync::atomic::AtomicBool;
use vehicle::{MovingForces, VehicleModel, GRAVITY};

/// The temporal frequency grid of a harmonic road (paper eq. 15–16):
/// `omega_k = omega_min + k (omega_max - omega_min) / count`, k = 0..count.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct HarmonicGrid {
    /// Lower cut-off `omega_l` (rad/s).
    pub omega_min: f64,
    /// Upper cut-off `omega_u` (rad/s).
    pub omega_max: f64,
    /// Number of harmonics `N_d`.
    pub count: usize,
}

impl HarmonicGrid {
    /// Angular frequency of harmonic `k` (rad/s).
    pub fn omega(&self, k: usize) -> f64 {
        self.omega_min + k as f64 * (self.omega_max - self.omega_min) / self.count as f64
    }
    /// Frequency of harmonic `k` (Hz).
    pub fn frequency_hz(&self, k: usize) -> f64 {
        self.omega(k) / (2.0 * std::f64::consts::PI)
    }
}

/// Where a run's road comes from.
#[derive(Debug, Clone, Copy)]
pub enum RoadInput<'a> {
    /// The scenario's own road: smooth, a seeded random realisation, or a measured profile.
    Scenario,
    /// A harmonic road on the scenario's grid from standard Rayleigh variates `U_k` and phases
    /// `Phi_k` (rad); the simulator scales `C_k = beta_k(v) U_k` itself (docs/statistics.md §1).
    Variates {
        /// One standard Rayleigh variate per harmonic.
        rayleigh: &'a [f64],
        /// One phase per harmonic (rad).
        phases: &'a [f64],
    },
}

/// Scalar results of one crossing (docs/physics.md §5).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RunSummary {
    /// Dynamic increment factor of mid-span deflection: max deflection / max quasi-static
    /// deflection under the static axle loads with the same modes (-).
    pub dif_displacement: f64,
    /// Dynamic increment factor of mid-span bottom-fibre strain (-).
    pub dif_strain: f64,
    /// Max |mid-span acceleration| / g (-), g = 9.81 m/s².
    pub normalized_acceleration: f64,
    /// Largest mid-span deflection (m, positive downward).
    pub max_deflection: f64,
    /// When it occurred (s after the start).
    pub max_deflection_time: f64,
    /// Largest quasi-static mid-span deflection, the DIF reference (m, positive downward).
    pub static_deflection: f64,
    /// Largest mid-span bottom-fibre strain (-, tension positive).
    pub max_strain: f64,
    /// Largest quasi-static mid-span strain (-).
    pub static_strain: f64,
    /// Largest |mid-span acceleration| (m/s²).
    pub max_acceleration: f64,
    /// Time step (s).
    pub time_step: f64,
    /// Number of time steps.
    pub steps: usize,
    /// True when some axle force fell below zero at any time: the wheel would lift off and the
    /// perfect-contact results are not valid there.
    pub lift_off: bool,
    /// Least axle force over the run, approach included (N, downward positive).
    pub min_tyre_force: f64,
    /// Per axle, front first: peak downward force while on the deck (N).
    pub peak_tyre_force: Vec<f64>,
    /// Per axle: least downward force while on the deck (N).
    pub min_axle_force: Vec<f64>,
    /// Per axle: standard deviation of its force on the deck over its static load (-).
    pub dynamic_load_coefficient: Vec<f64>,
    /// Per axle: static load (N).
    pub static_axle_load: Vec<f64>,
}

/// Most time steps one crossing may take. A slow vehicle on a long approach with a tiny time step
/// could otherwise ask for billions of steps: this bounds the work (and a time history's memory)
/// that one scenario or study can demand of a worker.
pub const MAX_STEPS: usize = 2_000_000;

/// The paper's Fig. 2 decomposition of the mid-span deflection (m, positive downward), by
/// linearity: total = moving weight + deck-motion source (I) + road source (II).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decomposition {
    /// Time (s).
    pub time: Vec<f64>,
    /// The coupled response to weight and road.
    pub total: Vec<f64>,
    /// Constant moving axle loads, no vehicle dynamics.
    pub moving_weight: Vec<f64>,
    /// Source I: interaction driven by the deck's own deflection (weight on a smooth road, minus
    /// the moving weight).
    pub deck_source: Vec<f64>,
    /// Source II: the coupled response to the road alone (no weight).
    pub road_source: Vec<f64>,
}

/// How one run is carried out: the instruction set of its time loop and its cancellation flag.
#[derive(Debug, Clone, Copy)]
struct Run<'a> {
    isa: Isa,
    cancel: Option<&'a AtomicBool>,
}

impl Default for Run<'_> {
    fn default() -> Self {
        Run {
            isa: Isa::detect(),
            cancel: None,
        }
    }
}

impl<'a> Run<'a> {
    fn cancellable(cancel: &'a AtomicBool) -> Self {
        Run {
            cancel: Some(cancel),
            ..Run::default()
        }
    }
}

/// The scheme a simulator runs, prepared for one system.
#[derive(Debug, Clone)]
enum SchemeChoice {
    /// Boxed, as the other: the matrices are kilobytes, and live once per simulator.
    Coupled(Box<Coupled>),
    Staggered(Box<Staggered>),
}

/// Runs `crossing` with `scheme` on the instruction set `isa`, feeding `rec` the samples
/// corrected by `residual` when there is one. A coupled crossing is a lane loop of one lane
/// (docs/physics.md §4.1); the staggered scheme has the one-run loop.
fn drive<R: Recorder>(
    scheme: &SchemeChoice,
    crossing: &Crossing<'_>,
    isa: Isa,
    residual: Option<&StaticResidual>,
    rec: &mut R,
) -> Result<(), SimulationError> {
    match (scheme, residual) {
        (SchemeChoice::Coupled(s), _) => {
            let road = [crossing.road];
            match crossing.run_lanes_on(isa, s, &road, residual, &mut OneLane(rec))? {
                [Some(diverged)] => Err(diverged),
                [None] => Ok(()),
            }
        }
        (SchemeChoice::Staggered(s), Some(r)) => {
            crossing.run_on(isa, &**s, &mut Corrected::new(r, rec))
        }
        (SchemeChoice::Staggered(s), None) => crossing.run_on(isa, &**s, rec),
    }
}

impl SchemeChoice {
    /// Prepares the scheme `kind` for `system`.
    fn prepare(kind: SchemeKind, system: &System) -> Result<SchemeChoice, SimulationError> {
        Ok(match kind {
            SchemeKind::Coupled => SchemeChoice::Coupled(Box::new(Coupled::new(system)?)),
            SchemeKind::Staggered {
                iterations,
                tolerance,
            } => SchemeChoice::Staggered(Box::new(Staggered::new(
                system,
                iterations,
                tolerance * system.weights.iter().cloned().fold(0.0, f64::max),
            )?)),
        })
    }
}

/// A scenario prepared for many runs: bridge modes, vehicle matrices, time step, road grid.
#[derive(Debug)]
pub struct Simulator {
    bridge: Bridge,
    vehicle: VehicleModel,
    system: System,
    road: Road,
    kind: SchemeKind,
    scheme: SchemeChoice,
    approach: f64,
    tail: f64,
    design_speed: f64,
    static_deflection: f64,
    static_strain: f64,
}

impl Simulator {
    /// Prepares a simulation's scenario for runs at its speed.
    pub fn new(scenario: &SimulationScenario) -> Result<Self, SimulationError> {
        Self::with_design_speed(scenario.scenario(), scenario.speed())
    }

    /// Prepares a study's scenario for runs at speeds up to `design_speed`.
    pub fn for_study(
        scenario: &StudyScenario,
        design_speed: Speed,
    ) -> Result<Self, SimulationError> {
        Self::with_design_speed(scenario.scenario(), design_speed)
    }

    /// Prepares `scenario` for runs at speeds up to `design_speed`, which fixes the time step
    /// shared by every run (docs/physics.md §4).
    pub fn with_design_speed(
        scenario: &Scenario,
        design_speed: Speed,
    ) -> Result<Self, SimulationError> {
        let design_speed = design_speed.get();
        let bridge = Bridge::new(scenario.bridge());
        let vehicle = scenario.vehicle().model().clone();
        let road = Road::new(scenario.road());
        let dt = time_step(scenario, &bridge, &vehicle, &road, design_speed);
        let system = System::new(&bridge, &vehicle, dt)?;
        let kind = scenario.solver().scheme();
        let scheme = SchemeChoice::prepare(kind, &system)?;
        let (static_deflection, static_strain) =
            bridge.static_maxima(&system.offsets, &system.weights);
        Ok(Self {
            bridge,
            vehicle,
            system,
            road,
            kind,
            scheme,
            approach: scenario.approach(),
            tail: scenario.solver().free_vibration(),
            design_speed,
            static_deflection,
            static_strain,
        })
    }

    /// The harmonic grid of the scenario's road, when it is a random temporal road.
    pub fn road_grid(&self) -> Option<HarmonicGrid> {
        match &self.road {
            Road::Harmonic { road, .. } if road.formulation() == Formulation::Temporal => {
                let (lo, step) = road.grid();
                Some(HarmonicGrid {
                    omega_min: lo,
                    omega_max: lo + step * road.count() as f64,
                    count: road.count(),
                })
            }
            _ => None,
        }
    }

    /// The time step every run uses (s).
    pub fn time_step(&self) -> f64 {
        self.system.newmark.dt
    }

    /// Time steps of a crossing at `speed` (m/s), at most [`MAX_STEPS`] for a run to be accepted.
    pub fn steps_at(&self, speed: f64) -> usize {
        Crossing::new(
            &self.system,
            self.weights(),
            speed,
            self.approach,
            self.tail,
        )
        .steps
    }

    /// One crossing at `speed` (m/s).
    pub fn simulate(&self, speed: f64, road: RoadInput<'_>) -> Result<RunSummary, SimulationError> {
        self.summary_run(speed, road, Run::default())
    }

    /// One crossing at `speed` (m/s) that stops with [`SimulationError::Cancelled`] within 1024
    /// steps of `cancel` being set (for example when the client that asked for it has gone).
    pub fn simulate_cancellable(
        &self,
        speed: f64,
        road: RoadInput<'_>,
        cancel: &AtomicBool,
    ) -> Result<RunSummary, SimulationError> {
        self.summary_run(speed, road, Run::cancellable(cancel))
    }

    /// One crossing at `speed` (m/s) with its full time history.
    pub fn simulate_with_history(
        &self,
        speed: f64,
        road: RoadInput<'_>,
    ) -> Result<(RunSummary, TimeHistory), SimulationError> {
        self.history_run(speed, road, Run::default())
    }

    /// [`Simulator::simulate_with_history`] that stops with [`SimulationError::Cancelled`] within
    /// 1024 steps of `cancel` being set.
    pub fn simulate_with_history_cancellable(
        &self,
        speed: f64,
        road: RoadInput<'_>,
        cancel: &AtomicBool,
    ) -> Result<(RunSummary, TimeHistory), SimulationError> {
        self.history_run(speed, road, Run::cancellable(cancel))
    }

    fn summary_run(
        &self,
        speed: f64,
        road: RoadInput<'_>,
        how: Run<'_>,
    ) -> Result<RunSummary, SimulationError> {
        let mut rec = SummaryRecorder::new(self.system.axles());
        let steps = self.run_own(speed, road, &mut rec, how)?;
        self.summary(&rec, 0, steps)
    }

    fn history_run(
        &self,
        speed: f64,
        road: RoadInput<'_>,
        how: Run<'_>,
    ) -> Result<(RunSummary, TimeHistory), SimulationError> {
        let mut rec = (
            SummaryRecorder::new(self.system.axles()),
            HistoryRecorder::new(&self.bridge, &self.system.weights, self.system.tyres),
        );
        let steps = self.run_own(speed, road, &mut rec, how)?;
        Ok((self.summary(&rec.0, 0, steps)?, rec.1.history))
    }

    /// One crossing of the prepared vehicle with its own weights and road, feeding `rec`.
    fn run_own<R: Recorder>(
        &self,
        speed: f64,
        road: RoadInput<'_>,
        rec: &mut R,
        how: Run<'_>,
    ) -> Result<usize, SimulationError> {
        self.run(
            (&self.system, &self.scheme),
            self.weights(),
            speed,
            road,
            &self.road,
            rec,
            how,
        )
    }

    /// The paper's Fig. 2 decomposition of the mid-span deflection at `speed` (m/s): four
    /// crossings, whose sum rule holds by linearity.
    pub fn decompose(
        &self,
        speed: f64,
        road: RoadInput<'_>,
    ) -> Result<Decomposition, SimulationError> {
        let deflection = |model: (&System, &SchemeChoice),
                          weights: &[f64],
                          input: RoadInput<'_>,
                          road: &Road| {
            let mut rec = HistoryRecorder::new(&self.bridge, &model.0.weights, model.0.tyres);
            let how = Run::default();
            self.run(model, Loads { weights }, speed, input, road, &mut rec, how)
                .map(|_| rec.history)
        };
        let (all, own) = (&self.system.weights, &self.road);
        let own_model = (&self.system, &self.scheme);
        let total = deflection(own_model, all, road, own)?;
        let with_weight = deflection(own_model, all, RoadInput::Scenario, &Road::Smooth)?;
        let forces = MovingForces {
            axles: self
                .vehicle
                .axles
                .iter()
                .map(|a| (a.static_load, a.offset))
                .collect(),
        }
        .forces_model();
        let mw_system = System::new(&self.bridge, &forces, self.time_step())?;
        let mw_scheme = SchemeChoice::prepare(self.kind, &mw_system)?;
        let moving = deflection(
            (&mw_system, &mw_scheme),
            all,
            RoadInput::Scenario,
            &Road::Smooth,
        )?;
        let zeros = vec![0.0; self.system.axles()];
        let road_only = deflection(own_model, &zeros, road, own)?;
        Ok(Decomposition {
            deck_source: with_weight
                .deflection
                .iter()
                .zip(&moving.deflection)
                .map(|(a, b)| a - b)
                .collect(),
            moving_weight: moving.deflection,
            road_source: road_only.deflection,
            total: total.deflection,
            time: total.time,
        })
    }

    fn weights(&self) -> Loads<'_> {
        Loads {
            weights: &self.system.weights,
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn run<R: Recorder>(
        &self,
        (system, scheme): (&System, &SchemeChoice),
        loads: Loads<'_>,
        speed: f64,
        input: RoadInput<'_>,
        road: &Road,
        rec: &mut R,
        how: Run<'_>,
    ) -> Result<usize, SimulationError> {
        let mut crossing = self.crossing(system, loads, speed)?;
        let steps = crossing.steps;
        let (lo, hi) = crossing.road_range();
        let profile = self.profile(speed, input, road, lo, hi)?;
        crossing.road = profile.as_ref();
        crossing.cancel = how.cancel;
        let residual = self.bridge.residual.as_ref();
        drive(scheme, &crossing, how.isa, residual, rec)?;
        Ok(steps)
    }

    /// The crossing of `system` under `loads` at `speed` (m/s), once the speed is within the
    /// design speed and the step count within [`MAX_STEPS`]; its road is still smooth.
    fn crossing<'s>(
        &self,
        system: &'s System,
        loads: Loads<'s>,
        speed: f64,
    ) -> Result<Crossing<'s>, SimulationError> {
        if !(speed.is_finite() && speed > 0.0 && speed <= self.design_speed * (1.0 + 1e-12)) {
            return Err(SimulationError::SpeedOutOfRange {
                speed,
                max: self.design_speed,
            });
        }
        let crossing = Crossing::new(system, loads, speed, self.approach, self.tail);
        if crossing.steps > MAX_STEPS {
            return Err(SimulationError::TooManySteps {
                speed,
                time_step: self.time_step(),
                steps: crossing.steps,
                max: MAX_STEPS,
            });
        }
        Ok(crossing)
    }

    /// The road of one run, sampled over `[lo, hi]` (m).
    fn profile(
        &self,
        speed: f64,
        input: RoadInput<'_>,
        road: &Road,
        lo: f64,
        hi: f64,
    ) -> Result<Option<SampledProfile>, SimulationError> {
        let x_ref = -self.approach;
        match (input, road) {
            (RoadInput::Scenario, Road::Smooth) => Ok(None),
            (
                RoadInput::Scenario,
                Road::Harmonic {
                    road,
                    rayleigh,
                    phases,
                },
            ) => Ok(Some(road.profile(speed, rayleigh, phases, x_ref, lo, hi))),
            (RoadInput::Scenario, Road::Measured { x, r, envelope }) => {
                Ok(Some(Road::measured_profile(x, r, *envelope, lo, hi)))
            }
            (RoadInput::Variates { rayleigh, phases }, Road::Harmonic { road, .. }) => {
                variates_fit(road, rayleigh, phases)?;
                Ok(Some(road.profile(speed, rayleigh, phases, x_ref, lo, hi)))
            }
            (RoadInput::Variates { .. }, _) => Err(SimulationError::NotHarmonicRoad),
        }
    }

    /// The roads of runs at one `speed` (m/s), each sampled over `[lo, hi]` (m) as
    /// [`Simulator::profile`] samples it; harmonic roads from variates over one phase set share
    /// the terms of their speed and phases (docs/physics.md §4.1).
    fn profiles(
        &self,
        speed: f64,
        inputs: &[RoadInput<'_>],
        lo: f64,
        hi: f64,
    ) -> Result<Vec<Option<SampledProfile>>, SimulationError> {
        let Road::Harmonic { road, .. } = &self.road else {
            return inputs
                .iter()
                .map(|&input| self.profile(speed, input, &self.road, lo, hi))
                .collect();
        };
        let x_ref = -self.approach;
        let mut shared: Option<(&[f64], SpeedTerms)> = None;
        let mut out = Vec::with_capacity(inputs.len());
        for &input in inputs {
            let RoadInput::Variates { rayleigh, phases } = input else {
                out.push(self.profile(speed, input, &self.road, lo, hi)?);
                continue;
            };
            // Checked as the one-run path checks them.
            variates_fit(road, rayleigh, phases)?;
            let same = |p: &[f64]| {
                p.len() == phases.len()
                    && p.iter()
                        .zip(phases)
                        .all(|(a, b)| a.to_bits() == b.to_bits())
            };
            if !shared.as_ref().is_some_and(|(p, _)| same(p)) {
                shared = Some((phases, road.speed_terms(speed, phases, x_ref, lo, hi)));
            }
            let (_, terms) = shared.as_ref().expect("set above");
            out.push(Some(road.profile_with(terms, rayleigh)));
        }
        Ok(out)
    }

    /// The summary of run `l` of `rec`, a crossing of `steps` steps.
    fn summary<const L: usize>(
        &self,
        rec: &SummaryRecorder<L>,
        l: usize,
        steps: usize,
    ) -> Result<RunSummary, SimulationError> {
        let weights = &self.system.weights;
        let per_axle = |v: &[[f64; L]]| v.iter().map(|x| x[l]).collect();
        let s = RunSummary {
            dif_displacement: rec.max_deflection[l] / self.static_deflection,
            dif_strain: rec.max_strain[l] / self.static_strain,
            normalized_acceleration: rec.max_acceleration[l] / GRAVITY,
            max_deflection: rec.max_deflection[l],
            max_deflection_time: rec.max_deflection_time[l],
            static_deflection: self.static_deflection,
            max_strain: rec.max_strain[l],
            static_strain: self.static_strain,
            max_acceleration: rec.max_acceleration[l],
            time_step: self.time_step(),
            steps,
            lift_off: rec.min_force_overall[l] < 0.0,
            min_tyre_force: rec.min_force_overall[l],
            peak_tyre_force: per_axle(&rec.peak_force),
            min_axle_force: per_axle(&rec.min_force),
            dynamic_load_coefficient: rec.dynamic_load_coefficients(l, weights),
            static_axle_load: weights.clone(),
        };
        let scalars = [
            s.dif_displacement,
            s.dif_strain,
            s.normalized_acceleration,
            s.max_deflection,
            s.max_strain,
            s.min_tyre_force,
        ];
        if scalars.iter().all(|v| v.is_finite()) {
            Ok(s)
        } else {
            Err(SimulationError::NonFiniteOutput {
                dif_displacement: s.dif_displacement,
                dif_strain: s.dif_strain,
                normalized_acceleration: s.normalized_acceleration,
            })
        }
    }
}

/// The time step of runs of `scenario` up to `design_speed` (m/s): the solver's, or the automatic
/// one (docs/physics.md §4) from the highest bridge or vehicle frequency and the road.
fn time_step(
    scenario: &Scenario,
    bridge: &Bridge,
    vehicle: &VehicleModel,
    road: &Road,
    design_speed: f64,
) -> f64 {
    scenario.solver().time_step().unwrap_or_else(|| {
        // The bridge's frequencies increase with the mode number.
        let f_max = eigen::highest_frequency_hz(vehicle)
            .max(bridge.frequencies_hz().into_iter().fold(0.0, f64::max));
        time_step::automatic(f_max, bridge.span, design_speed, road.n_max(design_speed))
    })
}

/// The time step (s) of runs of `scenario` up to `design_speed` (m/s), as a [`Simulator`]
/// prepared for it would use.
pub fn time_step_of(scenario: &Scenario, design_speed: f64) -> f64 {
    if let Some(dt) = scenario.solver().time_step() {
        return dt;
    }
    let bridge = Bridge::new(scenario.bridge());
    let road = Road::new(scenario.road());
    time_step(
        scenario,
        &bridge,
        scenario.vehicle().model(),
        &road,
        design_speed,
    )
}

/// Time steps of a crossing of `scenario`'s vehicle at `speed` (m/s) with time step `dt` (s).
pub fn steps_of(scenario: &Scenario, speed: f64, dt: f64) -> usize {
    let length = scenario
        .vehicle()
        .model()
        .axles
        .iter()
        .map(|a| a.offset)
        .fold(0.0, f64::max);
    step_count(
        scenario.bridge().span(),
        length,
        scenario.approach(),
        speed,
        scenario.solver().free_vibration(),
        dt,
    )
}

/// Checks that a run's variates fit the scenario's harmonic road: one of each per harmonic.
fn variates_fit(
    road: &HarmonicRoad,
    rayleigh: &[f64],
    phases: &[f64],
) -> Result<(), SimulationError> {
    let n = road.count();
    if rayleigh.len() != n || phases.len() != n {
        return Err(SimulationError::VariatesMismatch {
            harmonics: n,
            rayleigh: rayleigh.len(),
            phases: phases.len(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests;
