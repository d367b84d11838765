//! [`Simulator`]: a scenario prepared once for many runs (docs/physics.md §4), its runs alone and
//! at one speed together (§4.1), the Fig. 2 decomposition, and the time step and step count of a
//! scenario's runs.

use super::bridge::{Bridge, SectionExtremes};
use super::coupling::{Loads, Scheme, System, MAX_LANES};
use super::crossing::{step_count, Crossing};
use super::isa::Isa;
use super::recorder::SectionRecord;
use super::recorder::{HistoryRecorder, Recorder, SummaryRecorder, TimeHistory};
use super::road::harmonic::SpeedTerms;
use super::road::{HarmonicRoad, Road, SampledProfile};
use super::traffic::{Traffic, TrafficStatics};
use super::SectionSummary;
use super::{eigen, time_step, Decomposition, HarmonicGrid, RoadInput, RunSummary};
use super::{SimulationError, MAX_STEPS};
use crate::scenario::{Formulation, Scenario, SimulationScenario, Speed};
use crate::vehicle::{MovingForces, VehicleModel, GRAVITY};
use std::sync::atomic::AtomicBool;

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

/// A scenario prepared for many runs: bridge modes, vehicle matrices, time step, road grid.
#[derive(Debug)]
pub struct Simulator {
    bridge: Bridge,
    vehicle: VehicleModel,
    system: System,
    road: Road,
    /// The scenario's scheme, as written: the Fig. 2 decomposition prepares it for another
    /// system.
    scenario_scheme: crate::scenario::Scheme,
    scheme: Scheme,
    approach: f64,
    tail: f64,
    design_speed: f64,
    static_deflection: f64,
    static_strain: f64,
    /// The DIF references of a beam bridge's output sections (docs/physics.md §5.2).
    section_statics: Vec<SectionExtremes>,
    /// The scenario's traffic of several vehicles, which replaces the one vehicle in every run
    /// (docs/physics.md §9).
    traffic: Option<Traffic>,
}

/// The DIF references and static axle loads a run's summary divides by.
struct References<'a> {
    deflection: f64,
    strain: f64,
    sections: &'a [SectionExtremes],
    weights: &'a [f64],
}

impl Simulator {
    /// Prepares a simulation's scenario for runs at its speed.
    pub fn new(scenario: &SimulationScenario) -> Result<Self, SimulationError> {
        Self::with_design_speed(scenario.scenario(), scenario.speed())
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
        let dt = time_step(scenario, &bridge, &road, design_speed);
        let system = System::new(&bridge, &vehicle, dt)?;
        let scenario_scheme = scenario.solver().scheme();
        let scheme = Scheme::prepare(scenario_scheme, &system)?;
        let (static_deflection, static_strain) =
            bridge.static_maxima(&system.offsets, &system.weights);
        let section_statics = bridge
            .sections
            .iter()
            .map(|s| bridge.section_extremes(s, &system.offsets, &system.weights))
            .collect();
        Ok(Self {
            bridge,
            vehicle,
            system,
            road,
            scenario_scheme,
            scheme,
            approach: scenario.approach(),
            tail: scenario.solver().free_vibration(),
            design_speed,
            static_deflection,
            static_strain,
            section_statics,
            traffic: Traffic::new(scenario),
        })
    }

    /// A beam bridge's output sections (docs/physics.md §5.2), each its name and whether a
    /// support holds its deflection; none for the simple span.
    pub fn sections(&self) -> Vec<(&str, bool)> {
        self.bridge
            .sections
            .iter()
            .map(|s| (s.name.as_str(), s.held))
            .collect()
    }

    /// A summary recorder of `L` runs of this simulator's vehicle (or traffic) and bridge.
    fn recorder<const L: usize>(&self) -> SummaryRecorder<L> {
        let axles = self
            .traffic
            .as_ref()
            .map_or(self.system.axles(), Traffic::axles);
        SummaryRecorder::with_sections(axles, self.bridge.sections.len())
    }

    /// The references of a run of the one vehicle.
    fn own_references(&self) -> References<'_> {
        References {
            deflection: self.static_deflection,
            strain: self.static_strain,
            sections: &self.section_statics,
            weights: &self.system.weights,
        }
    }

    /// The harmonic grid of the scenario's road, when it is a random temporal road.
    pub fn road_grid(&self) -> Option<HarmonicGrid> {
        match self.road.surface() {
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
        if let Some(traffic) = &self.traffic {
            return self.traffic_steps(traffic, speed);
        }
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
        let mut rec = self.recorder::<1>();
        if let Some(traffic) = &self.traffic {
            let (steps, statics) = self.run_traffic(traffic, speed, road, &mut rec, how)?;
            return self.summary(&rec, 0, steps, traffic_references(&statics, traffic));
        }
        let steps = self.run_own(speed, road, &mut rec, how)?;
        self.summary(&rec, 0, steps, self.own_references())
    }

    fn history_run(
        &self,
        speed: f64,
        road: RoadInput<'_>,
        how: Run<'_>,
    ) -> Result<(RunSummary, TimeHistory), SimulationError> {
        if let Some(traffic) = &self.traffic {
            let tyres = traffic.tyres();
            let history = HistoryRecorder::new(&self.bridge, &traffic.weights, tyres);
            let mut rec = (self.recorder::<1>(), history);
            let (steps, statics) = self.run_traffic(traffic, speed, road, &mut rec, how)?;
            let refs = traffic_references(&statics, traffic);
            return Ok((self.summary(&rec.0, 0, steps, refs)?, rec.1.history));
        }
        let mut rec = (
            self.recorder::<1>(),
            HistoryRecorder::new(&self.bridge, &self.system.weights, self.system.tyres),
        );
        let steps = self.run_own(speed, road, &mut rec, how)?;
        let refs = self.own_references();
        Ok((self.summary(&rec.0, 0, steps, refs)?, rec.1.history))
    }

    /// Steps of a crossing of `traffic` at `speed` (m/s): until its last vehicle has left the
    /// deck, and the free-vibration tail (docs/physics.md §9).
    fn traffic_steps(&self, traffic: &Traffic, speed: f64) -> usize {
        let t_end = traffic.crossing_time(self.bridge.span, speed) + self.tail;
        (t_end / self.time_step() - 1e-9).ceil().max(1.0) as usize
    }

    /// One run of `traffic` at `speed` (m/s) over `input`, feeding `rec`: its step count and
    /// static references (docs/physics.md §9).
    fn run_traffic<R: Recorder<1>>(
        &self,
        traffic: &Traffic,
        speed: f64,
        input: RoadInput<'_>,
        rec: &mut R,
        how: Run<'_>,
    ) -> Result<(usize, TrafficStatics), SimulationError> {
        // The speed, step and step-cap checks of the one vehicle's crossing.
        self.crossing(&self.system, self.weights(), speed)?;
        let steps = self.traffic_steps(traffic, speed);
        if steps > MAX_STEPS {
            return Err(SimulationError::TooManySteps {
                speed,
                time_step: self.time_step(),
                steps,
                max: MAX_STEPS,
            });
        }
        let paths = traffic.paths(self.bridge.span, speed);
        let (lo, hi) = Traffic::road_range(&paths, self.time_step() * steps as f64);
        let profile = self.profile(speed, input, &self.road, lo, hi)?;
        let staggered = match self.scenario_scheme {
            crate::scenario::Scheme::Coupled => None,
            crate::scenario::Scheme::Staggered {
                iterations,
                tolerance,
            } => Some((iterations, tolerance)),
        };
        let newmark = self.system.newmark;
        let statics = traffic.run(
            &self.bridge,
            newmark,
            staggered,
            &paths,
            steps,
            profile.as_ref(),
            rec,
            how.cancel,
        )?;
        Ok((steps, statics))
    }

    /// One crossing of the prepared vehicle with its own weights and road, feeding `rec`.
    fn run_own<R: Recorder<1>>(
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

    /// Crossings at one `speed` (m/s), one over each of `roads`: one result per road, in order,
    /// each bit for bit that of [`Simulator::simulate`] at `speed` over that road.
    ///
    /// The runs go through the time loop together, up to `MAX_LANES` at a time, sharing each
    /// step's geometry (and, with the coupled scheme, its contact matrix).
    pub fn simulate_lanes(
        &self,
        speed: f64,
        roads: &[RoadInput<'_>],
    ) -> Vec<Result<RunSummary, SimulationError>> {
        self.lanes_run(speed, roads, Isa::detect())
    }

    /// [`Simulator::simulate_lanes`] on instruction set `isa`.
    fn lanes_run(
        &self,
        speed: f64,
        roads: &[RoadInput<'_>],
        isa: Isa,
    ) -> Vec<Result<RunSummary, SimulationError>> {
        let how = Run { isa, cancel: None };
        if self.traffic.is_some() {
            // A traffic's runs go through its loop one at a time (docs/physics.md §9).
            return roads
                .iter()
                .map(|&r| self.summary_run(speed, r, how))
                .collect();
        }
        let mut out = Vec::with_capacity(roads.len());
        for group in roads.chunks(MAX_LANES) {
            match group.len() {
                1 => out.push(self.summary_run(speed, group[0], how)),
                2 => self.group::<2>(speed, group, how, &mut out),
                3 => self.group::<3>(speed, group, how, &mut out),
                _ => self.group::<4>(speed, group, how, &mut out),
            }
        }
        out
    }

    /// `L` runs at `speed` through one lane loop run as `how` says, their results appended to
    /// `out`.
    fn group<const L: usize>(
        &self,
        speed: f64,
        roads: &[RoadInput<'_>],
        how: Run<'_>,
        out: &mut Vec<Result<RunSummary, SimulationError>>,
    ) {
        let mut crossing = match self.crossing(&self.system, self.weights(), speed) {
            Ok(c) => c,
            Err(e) => return out.extend(roads.iter().map(|_| Err(e.clone()))),
        };
        crossing.cancel = how.cancel;
        let (lo, hi) = crossing.road_range();
        let profiles = match self.profiles(speed, roads, lo, hi) {
            Ok(profiles) => profiles,
            // A road that does not fit the scenario is that run's error: one by one, each run
            // gets its own result.
            Err(_) => {
                return out.extend(roads.iter().map(|&r| self.summary_run(speed, r, how)));
            }
        };
        let roads: [Option<&SampledProfile>; L] = std::array::from_fn(|l| profiles[l].as_ref());
        let mut recs = self.recorder::<L>();
        let residual = self.bridge.residual.as_ref();
        match crossing.run(how.isa, &self.scheme, &roads, residual, &mut recs) {
            Err(e) => out.extend(roads.iter().map(|_| Err(e.clone()))),
            Ok(failed) => {
                for (l, failed) in failed.into_iter().enumerate() {
                    out.push(match failed {
                        Some(e) => Err(e),
                        None => self.summary(&recs, l, crossing.steps, self.own_references()),
                    });
                }
            }
        }
    }

    /// The paper's Fig. 2 decomposition of the mid-span deflection at `speed` (m/s): four
    /// crossings, whose sum rule holds by linearity.
    pub fn decompose(
        &self,
        speed: f64,
        road: RoadInput<'_>,
    ) -> Result<Decomposition, SimulationError> {
        if self.traffic.is_some() {
            return Err(SimulationError::Traffic);
        }
        let deflection =
            |model: (&System, &Scheme), weights: &[f64], input: RoadInput<'_>, road: &Road| {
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
        let mw_scheme = Scheme::prepare(self.scenario_scheme, &mw_system)?;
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

    /// One crossing of `system` with `scheme` under `loads` at `speed` (m/s) over `input` on
    /// `road`, run as `how` says and feeding `rec`: its step count.
    #[allow(clippy::too_many_arguments)]
    fn run<R: Recorder<1>>(
        &self,
        (system, scheme): (&System, &Scheme),
        loads: Loads<'_>,
        speed: f64,
        input: RoadInput<'_>,
        road: &Road,
        rec: &mut R,
        how: Run<'_>,
    ) -> Result<usize, SimulationError> {
        let mut crossing = self.crossing(system, loads, speed)?;
        let (lo, hi) = crossing.road_range();
        let profile = self.profile(speed, input, road, lo, hi)?;
        crossing.cancel = how.cancel;
        let residual = self.bridge.residual.as_ref();
        match crossing.run(how.isa, scheme, &[profile.as_ref()], residual, rec)? {
            [Some(diverged)] => Err(diverged),
            [None] => Ok(crossing.steps),
        }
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
            (input, Road::WithEvents { surface, events }) => {
                let surface = self.profile(speed, input, surface, lo, hi)?;
                Ok(Some(events.add_to(surface.as_ref(), lo, hi)))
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

    /// The summary of run `l` of `rec`, a crossing of `steps` steps, against `refs`.
    fn summary<const L: usize>(
        &self,
        rec: &SummaryRecorder<L>,
        l: usize,
        steps: usize,
        refs: References<'_>,
    ) -> Result<RunSummary, SimulationError> {
        let weights = refs.weights;
        let per_axle = |v: &[[f64; L]]| v.iter().map(|x| x[l]).collect();
        let s = RunSummary {
            dif_displacement: rec.max_deflection[l] / refs.deflection,
            dif_strain: rec.max_strain[l] / refs.strain,
            normalized_acceleration: rec.max_acceleration[l] / GRAVITY,
            max_deflection: rec.max_deflection[l],
            max_deflection_time: rec.max_deflection_time[l],
            static_deflection: refs.deflection,
            max_strain: rec.max_strain[l],
            static_strain: refs.strain,
            max_acceleration: rec.max_acceleration[l],
            time_step: self.time_step(),
            steps,
            lift_off: rec.min_force_overall[l] < 0.0,
            min_tyre_force: rec.min_force_overall[l],
            peak_tyre_force: per_axle(&rec.peak_force),
            min_axle_force: per_axle(&rec.min_force),
            dynamic_load_coefficient: rec.dynamic_load_coefficients(l, weights),
            static_axle_load: weights.to_vec(),
            sections: (self.bridge.sections.iter())
                .zip(refs.sections)
                .zip(&rec.sections)
                .map(|((section, statics), r)| section_summary(section, statics, r, l))
                .collect(),
        };
        let at_sections = s.sections.iter().flat_map(|s| {
            [
                s.dif_displacement.unwrap_or(0.0),
                s.dif_strain,
                s.normalized_acceleration.unwrap_or(0.0),
            ]
        });
        let scalars = [
            s.dif_displacement,
            s.dif_strain,
            s.normalized_acceleration,
            s.max_deflection,
            s.max_strain,
            s.min_tyre_force,
        ];
        if scalars
            .iter()
            .copied()
            .chain(at_sections)
            .all(f64::is_finite)
        {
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

/// Run `l`'s outputs at a beam bridge's `section` from its record `r` and its static
/// references (docs/physics.md §5.2): each extreme of the governing sign over the static one.
fn section_summary<const L: usize>(
    section: &super::bridge::Section,
    statics: &SectionExtremes,
    r: &SectionRecord<L>,
    l: usize,
) -> SectionSummary {
    let governing = |reference: f64, max: f64, min: f64| if reference >= 0.0 { max } else { min };
    let deflection = statics
        .deflection
        .map(|s| governing(s, r.max_deflection[l], r.min_deflection[l]));
    let strain = governing(statics.strain, r.max_strain[l], r.min_strain[l]);
    let acceleration = (!section.held).then_some(r.max_acceleration[l]);
    SectionSummary {
        name: section.name.clone(),
        x: section.x,
        dif_displacement: deflection.zip(statics.deflection).map(|(d, s)| d / s),
        dif_strain: strain / statics.strain,
        normalized_acceleration: acceleration.map(|a| a / GRAVITY),
        max_deflection: deflection,
        static_deflection: statics.deflection,
        max_strain: strain,
        static_strain: statics.strain,
        max_acceleration: acceleration,
    }
}

/// The references of a traffic run: its static response along its own trajectories.
fn traffic_references<'a>(statics: &'a TrafficStatics, traffic: &'a Traffic) -> References<'a> {
    References {
        deflection: statics.deflection,
        strain: statics.strain,
        sections: &statics.sections,
        weights: &traffic.weights,
    }
}

/// The time step of runs of `scenario` up to `design_speed` (m/s): the solver's, or the automatic
/// one (docs/physics.md §4) from the highest bridge or vehicle frequency and the road; with a
/// traffic, its every vehicle's frequencies and its fastest speed (docs/physics.md §9).
fn time_step(scenario: &Scenario, bridge: &Bridge, road: &Road, design_speed: f64) -> f64 {
    scenario.solver().time_step().unwrap_or_else(|| {
        let traffic = scenario.traffic();
        let (f_vehicle, speed) = match Traffic::new(scenario) {
            None => (
                eigen::highest_frequency_hz(scenario.vehicle().model()),
                design_speed,
            ),
            Some(t) => (
                traffic
                    .iter()
                    .map(|t| eigen::highest_frequency_hz(t.vehicle.model()))
                    .fold(0.0, f64::max),
                t.top_speed(design_speed),
            ),
        };
        // The bridge's frequencies increase with the mode number.
        let f_max = f_vehicle.max(bridge.frequencies_hz().into_iter().fold(0.0, f64::max));
        time_step::automatic(f_max, bridge.span, speed, road.n_max(speed))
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
    time_step(scenario, &bridge, &road, design_speed)
}

/// Time steps of a crossing of `scenario`'s vehicle (or traffic, docs/physics.md §9) at `speed`
/// (m/s) with time step `dt` (s).
pub fn steps_of(scenario: &Scenario, speed: f64, dt: f64) -> usize {
    if let Some(traffic) = Traffic::new(scenario) {
        let t_end = traffic.crossing_time(scenario.bridge().span(), speed)
            + scenario.solver().free_vibration();
        return (t_end / dt - 1e-9).ceil().max(1.0) as usize;
    }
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
