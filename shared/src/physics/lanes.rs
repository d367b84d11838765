//! Runs that share a speed, stepped together (docs/physics.md §4.1): the time loop over `L` lanes
//! and [`Simulator::simulate_lanes`].
//!
//! At one speed every run has the same axle positions, phasors, mode shapes under the tyres and
//! contact matrix; those are computed once per step for the group, and the road lookups, the
//! state and the recorders are per run. Each run's results are bit for bit those of
//! [`Simulator::simulate`] of that run alone, on every instruction set (tested).

use super::bridge::{Bridge, StaticResidual};
use super::coupling::{
    Coupled, Geometry, LaneRoad, LaneScratch, LaneState, State, MAX_LANES, MAX_TYRES,
};
use super::crossing::{road_under_tyres, Crossing, Isa};
use super::recorder::{Recorder, Sample, SummaryRecorder};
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
        let one = |road| self.summary_run(speed, road, Run { isa, cancel: None });
        let SchemeChoice::Coupled(scheme) = &self.scheme else {
            return roads.iter().map(|&r| one(r)).collect();
        };
        let mut out = Vec::with_capacity(roads.len());
        for group in roads.chunks(MAX_LANES) {
            match group.len() {
                2 => self.group::<2>(scheme, speed, group, isa, &mut out),
                3 => self.group::<3>(scheme, speed, group, isa, &mut out),
                4 => self.group::<4>(scheme, speed, group, isa, &mut out),
                _ => out.extend(group.iter().map(|&r| one(r))),
            }
        }
        out
    }

    /// `L` runs at `speed` through one lane loop, their results appended to `out`.
    fn group<const L: usize>(
        &self,
        scheme: &Coupled,
        speed: f64,
        roads: &[super::RoadInput<'_>],
        isa: Isa,
        out: &mut Vec<Result<RunSummary, SimulationError>>,
    ) {
        let crossing = match self.crossing(&self.system, self.weights(), speed) {
            Ok(c) => c,
            Err(e) => return out.extend(roads.iter().map(|_| Err(e.clone()))),
        };
        let (lo, hi) = crossing.road_range();
        let profiles = roads
            .iter()
            .map(|&r| self.profile(speed, r, &self.road, lo, hi))
            .collect::<Result<Vec<_>, _>>();
        let Ok(profiles) = profiles else {
            // A road that does not fit the scenario is that run's error: one by one, each run
            // gets its own result.
            let how = Run { isa, cancel: None };
            return out.extend(roads.iter().map(|&r| self.summary_run(speed, r, how)));
        };
        let roads: [Option<&SampledProfile>; L] = std::array::from_fn(|l| profiles[l].as_ref());
        let mut recs: [SummaryRecorder; L] =
            std::array::from_fn(|_| SummaryRecorder::new(self.system.axles()));
        let residual = self.bridge.residual.as_ref();
        match crossing.run_lanes_on(isa, scheme, &roads, residual, &mut recs) {
            Err(e) => out.extend(recs.iter().map(|_| Err(e.clone()))),
            Ok(failed) => {
                for (rec, failed) in recs.iter().zip(failed) {
                    out.push(match failed {
                        Some(e) => Err(e),
                        None => self.summary(rec, crossing.steps),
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
    bridge: &Bridge,
    st: &LaneState<L>,
) -> ([f64; L], [f64; L], [f64; L]) {
    let (mut u, mut e, mut a) = ([0.0; L], [0.0; L], [0.0; L]);
    for (((phi, strain), q), qdd) in bridge
        .phi_mid
        .iter()
        .zip(&bridge.strain_mid)
        .zip(&st.q)
        .zip(&st.qdd)
    {
        for l in 0..L {
            u[l] += phi * q[l];
            e[l] += strain * q[l];
            a[l] += phi * qdd[l];
        }
    }
    (u.map(|u| -u), e, a)
}

/// Feeds each lane's sample at `time` (s) to its recorder, with the static residual of its axle
/// forces added as [`super::recorder::Corrected`] adds it (the residual under each axle looked up
/// once for all lanes, into `under`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn record_lanes<const L: usize>(
    bridge: &Bridge,
    residual: Option<&StaticResidual>,
    under: &mut [(f64, f64)],
    time: f64,
    geo: &Geometry,
    road: &LaneRoad<L>,
    st: &LaneState<L>,
    recs: &mut [SummaryRecorder; L],
) {
    let (u, e, a) = midspan_lanes(bridge, st);
    if let Some(residual) = residual {
        for ((r, &x), &on) in under.iter_mut().zip(&geo.x).zip(&geo.on) {
            if on {
                *r = residual.at(x);
            }
        }
    }
    for (l, rec) in recs.iter_mut().enumerate() {
        let force = &st.force[l];
        let (mut deflection, mut strain) = (u[l], e[l]);
        if residual.is_some() {
            let (mut du, mut de) = (0.0, 0.0);
            for ((&(ru, re), &on), p) in under.iter().zip(&geo.on).zip(force) {
                if on {
                    du += p * ru;
                    de += p * re;
                }
            }
            (deflection, strain) = (deflection + du, strain + de);
        }
        let lane_road: [f64; MAX_TYRES] = std::array::from_fn(|t| road.height[t][l]);
        rec.record(&Sample {
            time,
            deflection,
            strain,
            acceleration: a[l],
            x: &geo.x,
            on: &geo.on,
            force,
            road: &lane_road,
        });
    }
}

impl Crossing<'_> {
    /// The road under every lane's tyres, each lane over its own `roads[l]`. When the lanes'
    /// roads share one grid (as the roads of runs at one speed do), each tyre's place on it is
    /// located once for all lanes; the lookups are those of [`SampledProfile::eval`].
    #[inline(always)]
    fn lane_roads<const L: usize>(
        &self,
        roads: &[Option<&SampledProfile>; L],
        grid: Option<&SampledProfile>,
        x: &[f64],
        out: &mut LaneRoad<L>,
    ) {
        let sys = self.system;
        let Some(grid) = grid else {
            for (l, road) in roads.iter().enumerate() {
                let (mut height, mut rate) = ([0.0; MAX_TYRES], [0.0; MAX_TYRES]);
                road_under_tyres(sys, *road, self.speed, x, &mut height, &mut rate);
                for t in 0..MAX_TYRES {
                    (out.height[t][l], out.rate[t][l]) = (height[t], rate[t]);
                }
            }
            return;
        };
        for t in 0..sys.tyres {
            let spot = grid.locate(x[sys.tyre_axle[t]]);
            for (l, road) in roads.iter().enumerate() {
                let (r, dr) = match road {
                    Some(p) => p.eval_at(&spot),
                    None => (0.0, 0.0),
                };
                out.height[t][l] = r;
                out.rate[t][l] = self.speed * dr;
            }
        }
    }

    /// The time loop of [`Crossing::time_loop`](super::crossing) for `L` runs at this crossing's
    /// speed with the coupled `scheme`, run `l` over `roads[l]` feeding `recs[l]` (corrected by
    /// `residual` when there is one). Returns per lane its divergence, if it diverged; a
    /// cancelled crossing cancels every lane.
    #[inline(always)]
    pub(super) fn lane_loop<const L: usize>(
        &self,
        scheme: &Coupled,
        roads: &[Option<&SampledProfile>; L],
        residual: Option<&StaticResidual>,
        recs: &mut [SummaryRecorder; L],
    ) -> Result<[Option<SimulationError>; L], SimulationError> {
        let cancelled = || self.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
        if cancelled() {
            return Err(SimulationError::Cancelled);
        }
        let sys = self.system;
        let nb = sys.modes();
        let na = sys.axles();
        let dt = sys.newmark.dt;
        let (mut motion, mut geo) = self.start();
        self.update_modes(&mut geo, &motion.z, &motion.wave);
        // The grid the lanes' roads share, when they do.
        let mut profiles = roads.iter().flatten();
        let grid = profiles
            .next()
            .filter(|first| profiles.all(|p| first.same_grid(p)))
            .copied();
        let mut road = LaneRoad::<L>::default();
        self.lane_roads(roads, grid, &geo.x, &mut road);
        let initial: [State; L] = std::array::from_fn(|lane| {
            let mut own = geo.clone();
            for t in 0..MAX_TYRES {
                (own.road[t], own.road_rate[t]) = (road.height[t][lane], road.rate[t][lane]);
            }
            sys.initial_state(self.loads, &own)
        });
        let mut state = LaneState::new(&initial);
        let mut scratch = LaneScratch::<L>::new(nb);
        let mut under = vec![(0.0, 0.0); na];
        let bridge = &sys.bridge;
        record_lanes(bridge, residual, &mut under, 0.0, &geo, &road, &state, recs);
        let mut failed: [Option<SimulationError>; L] = std::array::from_fn(|_| None);
        for n in 1..=self.steps {
            let t = n as f64 * dt;
            let resync = motion.advance(n, &mut geo);
            self.update_modes(&mut geo, &motion.z, &motion.wave);
            self.lane_roads(roads, grid, &geo.x, &mut road);
            scheme.step_lanes(sys, self.loads, &geo, &road, &mut state, &mut scratch);
            record_lanes(bridge, residual, &mut under, t, &geo, &road, &state, recs);
            // A diverging run is stopped where the one-run loop would stop it.
            if resync || n == self.steps {
                for (lane, failed) in failed.iter_mut().enumerate() {
                    if failed.is_none() && !state.is_finite(lane) {
                        *failed = Some(SimulationError::Diverged { step: n, time: t });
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
