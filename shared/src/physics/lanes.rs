//! Runs that share a speed, stepped together (docs/physics.md §4.1): the coupled time loop over
//! `L` lanes, and [`Simulator::simulate_lanes`]. A lone coupled run is a loop of one lane.
//!
//! At one speed every run has the same axle positions, phasors, mode shapes under the tyres and
//! contact matrix; those are computed once per step for the group, and the road lookups, the
//! state and the recorders are per run. Each run's results are bit for bit those of
//! [`Simulator::simulate`] of that run alone, on every instruction set (tested).

// Lane loops index several arrays by the same lane: written as plain index loops they read like
// the arithmetic of one run, and vectorise over the lanes.
#![allow(clippy::needless_range_loop)]

use super::bridge::{Bridge, StaticResidual};
use super::coupling::{
    Coupled, Geometry, LaneRoad, LaneScratch, LaneState, Sizes, State, MAX_LANES, MAX_TYRES,
};
use super::crossing::{road_under_tyres, Crossing, Isa};
use super::recorder::{LaneRecorder, LaneSample, SummaryRecorder};
use super::road::profile::LaneProfiles;
use super::road::SampledProfile;
use super::{Run, RunSummary, SchemeChoice, SimulationError, Simulator};
use std::sync::atomic::Ordering;

impl Simulator {
    /// Crossings at one `speed` (m/s), one over each of `roads`: one result per road, in order,
    /// each bit for bit that of [`Simulator::simulate`] at `speed` over that road.
    ///
    /// With the coupled scheme the runs go through the time loop together, up to
    /// [`MAX_LANES`] at a time, sharing each step's geometry and contact matrix; the staggered
    /// scheme, whose iteration count differs from run to run, runs them one by one.
    pub fn simulate_lanes(
        &self,
        speed: f64,
        roads: &[super::RoadInput<'_>],
    ) -> Vec<Result<RunSummary, SimulationError>> {
        self.lanes_run(speed, roads, Isa::detect())
    }

    /// [`Simulator::simulate_lanes`] on instruction set `isa`.
    pub(super) fn lanes_run(
        &self,
        speed: f64,
        roads: &[super::RoadInput<'_>],
        isa: Isa,
    ) -> Vec<Result<RunSummary, SimulationError>> {
        let how = Run { isa, cancel: None };
        let SchemeChoice::Coupled(scheme) = &self.scheme else {
            return roads
                .iter()
                .map(|&r| self.summary_run(speed, r, how))
                .collect();
        };
        let mut out = Vec::with_capacity(roads.len());
        for group in roads.chunks(MAX_LANES) {
            match group.len() {
                1 => out.push(self.summary_run(speed, group[0], how)),
                2 => self.group::<2>(scheme, speed, group, how, &mut out),
                3 => self.group::<3>(scheme, speed, group, how, &mut out),
                _ => self.group::<4>(scheme, speed, group, how, &mut out),
            }
        }
        out
    }

    /// `L` runs at `speed` through one lane loop run as `how` says, their results appended to
    /// `out`.
    fn group<const L: usize>(
        &self,
        scheme: &Coupled,
        speed: f64,
        roads: &[super::RoadInput<'_>],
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
        let mut recs = SummaryRecorder::<L>::new(self.system.axles());
        let residual = self.bridge.residual.as_ref();
        match crossing.run_lanes_on(how.isa, scheme, &roads, residual, &mut recs) {
            Err(e) => out.extend(roads.iter().map(|_| Err(e.clone()))),
            Ok(failed) => {
                for (l, failed) in failed.into_iter().enumerate() {
                    out.push(match failed {
                        Some(e) => Err(e),
                        None => self.summary(&recs, l, crossing.steps),
                    });
                }
            }
        }
    }
}

/// Mid-span deflection (m, downward), strain (-) and acceleration (m/s², upward) of every lane,
/// with the one-run sums' order of operations.
#[inline(always)]
fn midspan_lanes<const L: usize>(
    nb: usize,
    bridge: &Bridge,
    st: &LaneState<L>,
) -> ([f64; L], [f64; L], [f64; L]) {
    let (mut u, mut e, mut a) = ([0.0; L], [0.0; L], [0.0; L]);
    let (phi, strain) = (&bridge.phi_mid[..nb], &bridge.strain_mid[..nb]);
    let (q, qdd) = (&st.q[..nb], &st.qdd[..nb]);
    for j in 0..nb {
        for l in 0..L {
            u[l] += phi[j] * q[j][l];
            e[l] += strain[j] * q[j][l];
            a[l] += phi[j] * qdd[j][l];
        }
    }
    for u in &mut u {
        *u = -*u;
    }
    (u, e, a)
}

/// Feeds every lane's sample at `time` (s) to the recorder, with the static residual of its
/// axle forces added as [`super::recorder::Corrected`] adds it (the residual under each axle
/// looked up once for all lanes).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn record_lanes<const L: usize, R: LaneRecorder<L>>(
    n: Sizes,
    bridge: &Bridge,
    residual: Option<&StaticResidual>,
    time: f64,
    geo: &Geometry,
    road: &LaneRoad<L>,
    st: &LaneState<L>,
    recs: &mut R,
) {
    let (mut u, mut e, a) = midspan_lanes(n.modes, bridge, st);
    let (x, on, force) = (&geo.x[..n.axles], &geo.on[..n.axles], &st.force[..n.axles]);
    if let Some(residual) = residual {
        let (mut du, mut de) = ([0.0; L], [0.0; L]);
        for ((&x, &on), p) in x.iter().zip(on).zip(force) {
            if on {
                let (ru, re) = residual.at(x);
                for l in 0..L {
                    du[l] += p[l] * ru;
                    de[l] += p[l] * re;
                }
            }
        }
        for l in 0..L {
            (u[l], e[l]) = (u[l] + du[l], e[l] + de[l]);
        }
    }
    recs.record_lanes(&LaneSample {
        time,
        deflection: u,
        strain: e,
        acceleration: a,
        x,
        on,
        force,
        road: &road.height,
    });
}

impl Crossing<'_> {
    /// The road under every lane's tyres, each lane over its own `roads[l]`; when the lanes'
    /// roads share one grid (as the roads of runs at one speed do), `shared` holds them
    /// interleaved and each tyre's place on it is located once for all lanes. The lookups are
    /// those of [`SampledProfile::eval`].
    #[inline(always)]
    fn lane_roads<const L: usize>(
        &self,
        n: Sizes,
        roads: &[Option<&SampledProfile>; L],
        shared: Option<&LaneProfiles<L>>,
        x: &[f64],
        out: &mut LaneRoad<L>,
    ) {
        let sys = self.system;
        let Some(shared) = shared else {
            for (l, road) in roads.iter().enumerate() {
                let (mut height, mut rate) = ([0.0; MAX_TYRES], [0.0; MAX_TYRES]);
                road_under_tyres(sys, *road, self.speed, x, &mut height, &mut rate);
                for t in 0..MAX_TYRES {
                    (out.height[t][l], out.rate[t][l]) = (height[t], rate[t]);
                }
            }
            return;
        };
        for t in 0..n.tyres {
            let (r, dr) = shared.eval(x[sys.tyre_axle[t]]);
            out.height[t] = r;
            for l in 0..L {
                out.rate[t][l] = self.speed * dr[l];
            }
        }
    }

    /// The time loop of [`Crossing::time_loop`](super::crossing) for `L` runs at this crossing's
    /// speed with the coupled `scheme`, run `l` over `roads[l]` feeding lane `l` of `recs` (corrected by
    /// `residual` when there is one). Returns per lane its divergence, if it diverged; a
    /// cancelled crossing cancels every lane.
    #[inline(always)]
    pub(super) fn lane_loop<const L: usize, R: LaneRecorder<L>>(
        &self,
        scheme: &Coupled,
        roads: &[Option<&SampledProfile>; L],
        residual: Option<&StaticResidual>,
        recs: &mut R,
    ) -> Result<[Option<SimulationError>; L], SimulationError> {
        // The paper's system gets a copy of the loop in which its sizes are constants.
        match self.system.sizes() {
            Sizes::PAPER => self.lane_loop_sized(Sizes::PAPER, scheme, roads, residual, recs),
            n => self.lane_loop_sized(n, scheme, roads, residual, recs),
        }
    }

    /// [`Crossing::lane_loop`] of a system of sizes `n`.
    #[inline(always)]
    fn lane_loop_sized<const L: usize, R: LaneRecorder<L>>(
        &self,
        n: Sizes,
        scheme: &Coupled,
        roads: &[Option<&SampledProfile>; L],
        residual: Option<&StaticResidual>,
        recs: &mut R,
    ) -> Result<[Option<SimulationError>; L], SimulationError> {
        let cancelled = || self.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
        if cancelled() {
            return Err(SimulationError::Cancelled);
        }
        let sys = self.system;
        let dt = sys.newmark.dt;
        let (mut motion, mut geo) = self.start();
        self.update_modes(n, &mut geo, &motion.z, &motion.wave);
        // The lanes' roads interleaved, when every lane has one on a shared grid.
        let shared = LaneProfiles::new(roads);
        let mut road = LaneRoad::<L>::default();
        self.lane_roads(n, roads, shared.as_ref(), &geo.x, &mut road);
        let initial: [State; L] = std::array::from_fn(|lane| {
            let mut own = geo.clone();
            for t in 0..MAX_TYRES {
                (own.road[t], own.road_rate[t]) = (road.height[t][lane], road.rate[t][lane]);
            }
            sys.initial_state(self.loads, &own)
        });
        let mut state = LaneState::new(&initial);
        let mut scratch = LaneScratch::<L>::new(n.modes);
        let bridge = &sys.bridge;
        record_lanes(n, bridge, residual, 0.0, &geo, &road, &state, recs);
        let mut failed: [Option<SimulationError>; L] = std::array::from_fn(|_| None);
        for step in 1..=self.steps {
            let t = step as f64 * dt;
            let resync = motion.advance(n.axles, step, &mut geo);
            self.update_modes(n, &mut geo, &motion.z, &motion.wave);
            self.lane_roads(n, roads, shared.as_ref(), &geo.x, &mut road);
            scheme.step_lanes(n, sys, self.loads, &geo, &road, &mut state, &mut scratch);
            record_lanes(n, bridge, residual, t, &geo, &road, &state, recs);
            // A diverging run is stopped where it would be stopped alone.
            if resync || step == self.steps {
                for (lane, failed) in failed.iter_mut().enumerate() {
                    if failed.is_none() && !state.is_finite(lane) {
                        *failed = Some(SimulationError::Diverged { step, time: t });
                    }
                }
                if failed.iter().all(Option::is_some) {
                    return Ok(failed);
                }
            }
            if resync && cancelled() {
                return Err(SimulationError::Cancelled);
            }
        }
        Ok(failed)
    }
}
