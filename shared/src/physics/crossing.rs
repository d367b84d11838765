//! The crossing driver and its one time loop (docs/physics.md §4): moves the axles over the bridge
//! at constant speed, looks up deck modes and road under them, advances the [`Scheme`] and feeds
//! a [`Recorder`], for `L` runs at one speed stepped together (§4.1); a lone run is one lane.
//!
//! The front axle starts `approach` before the left support; the run ends when the last axle has
//! left the deck (plus any free-vibration time). Mode shapes under each axle come from a phasor
//! `e^{i pi x / L}` rotated by `e^{i pi v dt / L}` per step (re-synchronised every 1024 steps),
//! and its powers give every mode: no trigonometric call per mode or per step. At one speed every
//! run has the same axle positions, phasors and mode shapes under the tyres: those are computed
//! once per step for the lanes, and the road lookups, the states and the recorders are per run.
//! Each run's results are bit for bit those of the run alone, on every instruction set (tested).
//!
//! The time loop is compiled for each instruction set ([`Isa`]); a caller's flag can stop a run
//! every 1024 steps ([`SimulationError::Cancelled`]).

// Lane loops index several arrays by the same lane: written as plain index loops they read like
// the arithmetic of one run, and vectorise over the lanes.
#![allow(clippy::needless_range_loop)]

use super::beam::ModeTable;
use super::bridge::{Bridge, Shapes, StaticResidual};
use super::coupling::{
    Geometry, Loads, Scheme, Scratch, Sizes, State, Step, System, TyreRoad, MAX_TYRES,
};
use super::isa::Isa;
use super::recorder::{Recorder, Sample, SectionSample};
use super::road::profile::LaneProfiles;
use super::road::SampledProfile;
use super::SimulationError;
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, Ordering};

/// Steps between two checks of the cancellation flag and of a finite state, and between two
/// re-synchronisations of the mode-shape phasors.
const CHECK_EVERY: usize = 1024;

/// One crossing's setting.
#[derive(Debug, Clone, Copy)]
pub struct Crossing<'a> {
    /// The prepared system.
    pub system: &'a System,
    /// Static loads to apply (the vehicle's, or zeros).
    pub loads: Loads<'a>,
    /// Speed (m/s).
    pub speed: f64,
    /// Front axle's distance before the bridge at t = 0 (m).
    pub approach: f64,
    /// Number of steps.
    pub steps: usize,
    /// When set (by another thread, or by the recorder), the run stops with
    /// [`SimulationError::Cancelled`] within [`CHECK_EVERY`] steps.
    pub cancel: Option<&'a AtomicBool>,
}

/// The axles' motion along a crossing: their start, and the phasors `e^{i pi x / L}` under
/// them, rotated by `e^{i pi v dt / L}` per step and re-synchronised every [`CHECK_EVERY`] steps.
#[derive(Debug)]
pub(crate) struct Motion {
    /// Each axle's position at t = 0 (m).
    start: Vec<f64>,
    /// The phasor under each axle.
    pub(crate) z: Vec<Complex64>,
    /// The rotation of one step.
    rot: Complex64,
    /// `(j + 1) pi / L` per mode j (1/m): the slope factor of each mode shape.
    pub(crate) wave: Vec<f64>,
    span: f64,
    speed: f64,
    dt: f64,
}

impl Motion {
    /// Moves the `axles` axles of `geo` and their phasors to step `n`; true when the phasors
    /// were re-synchronised (every [`CHECK_EVERY`] steps, when the loops also check their state).
    #[inline(always)]
    pub(crate) fn advance(&mut self, axles: usize, n: usize, geo: &mut Geometry) -> bool {
        let t = n as f64 * self.dt;
        let resync = n.is_multiple_of(CHECK_EVERY);
        let (start, z, x) = (
            &self.start[..axles],
            &mut self.z[..axles],
            &mut geo.x[..axles],
        );
        for i in 0..axles {
            x[i] = start[i] + self.speed * t;
            z[i] = if resync {
                phasor(self.span, x[i])
            } else {
                z[i] * self.rot
            };
        }
        resync
    }
}

/// `e^{i pi x / L}` at `x` (m) on a span `L` (m).
#[inline(always)]
fn phasor(span: f64, x: f64) -> Complex64 {
    let (s, c) = (PI * x / span).sin_cos();
    Complex64::new(c, s)
}

/// Number of steps (and the end time) of a crossing of a vehicle of `length` (m).
pub fn step_count(span: f64, length: f64, approach: f64, speed: f64, tail: f64, dt: f64) -> usize {
    let t_end = (approach + span + length) / speed + tail;
    (t_end / dt - 1e-9).ceil().max(1.0) as usize
}

/// Road height (m) and rate `v dr/dx` (m/s) under each tyre of `sys`, with the axles at `x` (m)
/// moving at `speed` (m/s) over `road` (`None`: smooth); padding tyres get zero.
#[inline(always)]
fn road_under_tyres(
    sys: &System,
    road: Option<&SampledProfile>,
    speed: f64,
    x: &[f64],
    height: &mut [f64; MAX_TYRES],
    rate: &mut [f64; MAX_TYRES],
) {
    for t in 0..sys.tyres {
        let (r, dr) = match road {
            Some(p) => p.eval(x[sys.tyre_axle[t]]),
            None => (0.0, 0.0),
        };
        height[t] = r;
        rate[t] = speed * dr;
    }
}

/// Mid-span deflection (m, downward), strain (-) and acceleration (m/s², upward) of every lane
/// from its modal displacements and accelerations (docs/physics.md §1).
#[inline(always)]
fn midspan<const L: usize>(
    nb: usize,
    bridge: &Bridge,
    st: &State<L>,
) -> ([f64; L], [f64; L], [f64; L]) {
    modal_response(&bridge.phi_mid[..nb], &bridge.strain_mid[..nb], st)
}

/// Deflection (m, downward), strain (-) and acceleration (m/s², upward) of every lane at a
/// point whose mode shapes and modal strains are `phi` and `strain` (one per mode used), each
/// summed mode after mode.
#[inline(always)]
fn modal_response<const L: usize>(
    phi: &[f64],
    strain: &[f64],
    st: &State<L>,
) -> ([f64; L], [f64; L], [f64; L]) {
    let nb = phi.len();
    let (mut u, mut e, mut a) = ([0.0; L], [0.0; L], [0.0; L]);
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

/// Feeds every lane's sample at `time` (s) to the recorder, with the static residual of the axle
/// forces on the deck added to its deflection and strain (docs/physics.md §5): the static
/// correction, done here once for every scheme and recorder (the residual under each axle looked
/// up once for all lanes).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn record<const L: usize, R: Recorder<L>>(
    n: Sizes,
    bridge: &Bridge,
    residual: Option<&StaticResidual>,
    time: f64,
    geo: &Geometry,
    road: &TyreRoad<L>,
    st: &State<L>,
    (recs, sections): (&mut R, &mut [SectionSample<L>]),
) {
    let (mut u, mut e, a) = midspan(n.modes, bridge, st);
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
    at_sections(n, bridge, geo, st, sections);
    recs.record(&Sample {
        time,
        deflection: u,
        strain: e,
        acceleration: a,
        x,
        on,
        force,
        road: &road.height,
        sections,
    });
}

/// Every lane's deflection (m, downward), strain (-) and acceleration (m/s², upward) at each of
/// a beam bridge's output sections (docs/physics.md §5.2), into `out`: summed mode after mode as
/// at mid-span, each corrected by its own static residual under the axle forces on the deck.
#[inline(always)]
fn at_sections<const L: usize>(
    n: Sizes,
    bridge: &Bridge,
    geo: &Geometry,
    st: &State<L>,
    out: &mut [SectionSample<L>],
) {
    let (nb, axles) = (n.modes, n.axles);
    for (section, out) in bridge.sections.iter().zip(out.iter_mut()) {
        let (mut u, mut e, a) = modal_response(&section.phi[..nb], &section.strain[..nb], st);
        if let Some(residual) = &section.residual {
            for i in 0..axles {
                if geo.on[i] {
                    let (ru, re) = residual.at(geo.x[i]);
                    let p = &st.force[i];
                    for l in 0..L {
                        u[l] += p[l] * ru;
                        e[l] += p[l] * re;
                    }
                }
            }
        }
        *out = SectionSample {
            deflection: u,
            strain: e,
            acceleration: a,
        };
    }
}

impl<'a> Crossing<'a> {
    /// The crossing of `system`'s axles under `loads` at `speed` (m/s), starting `approach` (m)
    /// before the left support and ending `tail` (s) after the last axle has left the deck: it
    /// computes its own step count (docs/physics.md §4). Nothing can cancel it until `cancel` is
    /// set.
    pub fn new(system: &'a System, loads: Loads<'a>, speed: f64, approach: f64, tail: f64) -> Self {
        let length = system.offsets.iter().cloned().fold(0.0, f64::max);
        let dt = system.newmark.dt;
        Self {
            system,
            loads,
            speed,
            approach,
            steps: step_count(system.bridge.span, length, approach, speed, tail, dt),
            cancel: None,
        }
    }

    /// The axles' motion and their geometry at t = 0, before the mode shapes under them are
    /// filled in.
    #[inline(always)]
    pub(crate) fn start(&self) -> (Motion, Geometry) {
        let sys = self.system;
        let (na, nb, l) = (sys.axles(), sys.modes(), sys.bridge.span);
        let (v, dt) = (self.speed, sys.newmark.dt);
        let start: Vec<f64> = sys.offsets.iter().map(|o| -self.approach - o).collect();
        let geo = Geometry {
            speed: v,
            x: start.clone(),
            on: vec![false; na],
            tyre_phi: vec![[0.0; MAX_TYRES]; nb],
            tyre_dphi: vec![[0.0; MAX_TYRES]; nb],
            loose_phi: vec![0.0; na * nb],
        };
        let (rs, rc) = (PI * v * dt / l).sin_cos();
        let mut motion = Motion {
            start,
            z: Vec::new(),
            rot: Complex64::new(rc, rs),
            wave: (0..nb).map(|j| (j as f64 + 1.0) * PI / l).collect(),
            span: l,
            speed: v,
            dt,
        };
        motion.z = motion.start.iter().map(|&x| phasor(l, x)).collect();
        (motion, geo)
    }

    /// Road range the axles visit (m): from behind the last axle at t = 0 to past the front one
    /// at the end.
    pub fn road_range(&self) -> (f64, f64) {
        let length = self.system.offsets.iter().cloned().fold(0.0, f64::max);
        let dt = self.system.newmark.dt;
        (
            -self.approach - length - 1.0,
            -self.approach + self.speed * dt * self.steps as f64 + 1.0,
        )
    }

    /// Runs `L` crossings at this speed with `scheme` on instruction set `isa`, lane `l` over
    /// `roads[l]` (`None`: smooth) feeding lane `l` of `recs`, its deflection and strain corrected
    /// by `residual` when there is one (docs/physics.md §4.1, §5). Returns per lane its
    /// divergence, if it diverged; a cancelled crossing cancels every lane. Every instruction set
    /// gives the same bits, and each lane those of its run alone.
    pub(crate) fn run<const L: usize, R: Recorder<L>>(
        &self,
        isa: Isa,
        scheme: &Scheme,
        roads: &[Option<&SampledProfile>; L],
        residual: Option<&StaticResidual>,
        recs: &mut R,
    ) -> Result<[Option<SimulationError>; L], SimulationError> {
        match scheme {
            Scheme::Coupled(scheme) => self.run_on(isa, &**scheme, roads, residual, recs),
            Scheme::Staggered(scheme) => self.run_on(isa, &**scheme, roads, residual, recs),
        }
    }

    /// [`Crossing::run`] with one scheme: the time loop's copy for `isa`.
    #[inline(always)]
    fn run_on<S: Step, const L: usize, R: Recorder<L>>(
        &self,
        isa: Isa,
        scheme: &S,
        roads: &[Option<&SampledProfile>; L],
        residual: Option<&StaticResidual>,
        recs: &mut R,
    ) -> Result<[Option<SimulationError>; L], SimulationError> {
        #[cfg(target_arch = "x86_64")]
        if isa.is_avx2() {
            // SAFETY: an `Isa` is AVX2 only when `Isa::detect` found it on this CPU.
            return unsafe { self.time_loop_avx2(scheme, roads, residual, recs) };
        }
        let _ = isa;
        self.time_loop(scheme, roads, residual, recs)
    }

    /// The time loop compiled with AVX2 (and without FMA: the same operations as the baseline).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn time_loop_avx2<S: Step, const L: usize, R: Recorder<L>>(
        &self,
        scheme: &S,
        roads: &[Option<&SampledProfile>; L],
        residual: Option<&StaticResidual>,
        recs: &mut R,
    ) -> Result<[Option<SimulationError>; L], SimulationError> {
        self.time_loop(scheme, roads, residual, recs)
    }

    /// Axles on the deck, and mode shapes and slopes under each tyre and axle from the phasors
    /// `z` (docs/physics.md §4). Runs at one speed share them (§4.1). `n` is the system's sizes,
    /// which a caller may give as constants ([`Sizes`]).
    #[inline(always)]
    pub(crate) fn update_modes(&self, n: Sizes, geo: &mut Geometry, z: &[Complex64], wave: &[f64]) {
        let sys = self.system;
        let (nb, l) = (n.modes, sys.bridge.span);
        for (on, x) in geo.on[..n.axles].iter_mut().zip(&geo.x[..n.axles]) {
            *on = (0.0..=l).contains(x);
        }
        if let Shapes::Beam(table) = &sys.bridge.shapes {
            return self.update_beam_modes(n, geo, table);
        }
        let (phi, dphi, wave) = (
            &mut geo.tyre_phi[..nb],
            &mut geo.tyre_dphi[..nb],
            &wave[..nb],
        );
        for t in 0..n.tyres {
            let i = sys.tyre_axle[t];
            if geo.on[i] {
                let mut p = z[i];
                for j in 0..nb {
                    phi[j][t] = p.im;
                    dphi[j][t] = wave[j] * p.re;
                    p *= z[i];
                }
            } else {
                for j in 0..nb {
                    phi[j][t] = 0.0;
                    dphi[j][t] = 0.0;
                }
            }
        }
        for &i in &sys.loose_axles {
            let row = &mut geo.loose_phi[i * nb..(i + 1) * nb];
            if geo.on[i] {
                let mut p = z[i];
                for phi in row.iter_mut() {
                    *phi = p.im;
                    p *= z[i];
                }
            } else {
                row.fill(0.0);
            }
        }
    }

    /// [`Crossing::update_modes`] of a finite-element beam: each tyre's and loose axle's
    /// element located once, every mode's shape and slope the element's Hermite interpolation
    /// of its tabulated DOFs (docs/physics.md §1.1).
    #[inline(always)]
    fn update_beam_modes(&self, n: Sizes, geo: &mut Geometry, table: &ModeTable) {
        let sys = self.system;
        let nb = n.modes;
        let (phi, dphi) = (&mut geo.tyre_phi[..nb], &mut geo.tyre_dphi[..nb]);
        for t in 0..n.tyres {
            let x = geo.x[sys.tyre_axle[t]];
            let on = table.at(x, nb, |j, p, dp| {
                phi[j][t] = p;
                dphi[j][t] = dp;
            });
            if !on {
                for j in 0..nb {
                    phi[j][t] = 0.0;
                    dphi[j][t] = 0.0;
                }
            }
        }
        for &i in &sys.loose_axles {
            let row = &mut geo.loose_phi[i * nb..(i + 1) * nb];
            if !table.at(geo.x[i], nb, |j, p, _| row[j] = p) {
                row.fill(0.0);
            }
        }
    }

    /// The road under every lane's tyres, each lane over its own `roads[l]`; when the lanes'
    /// roads share one grid (as the roads of runs at one speed do), `shared` holds them
    /// interleaved and each tyre's place on it is located once for all lanes. The lookups are
    /// those of [`SampledProfile::eval`].
    #[inline(always)]
    fn tyre_roads<const L: usize>(
        &self,
        n: Sizes,
        roads: &[Option<&SampledProfile>; L],
        shared: Option<&LaneProfiles<L>>,
        x: &[f64],
        out: &mut TyreRoad<L>,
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

    /// The time loop of [`Crossing::run`] with `scheme`, inlined into each instruction set's copy.
    #[inline(always)]
    fn time_loop<S: Step, const L: usize, R: Recorder<L>>(
        &self,
        scheme: &S,
        roads: &[Option<&SampledProfile>; L],
        residual: Option<&StaticResidual>,
        recs: &mut R,
    ) -> Result<[Option<SimulationError>; L], SimulationError> {
        // The paper's system gets a copy of the loop in which its sizes are constants.
        match self.system.sizes() {
            Sizes::PAPER => self.time_loop_sized(Sizes::PAPER, scheme, roads, residual, recs),
            n => self.time_loop_sized(n, scheme, roads, residual, recs),
        }
    }

    /// [`Crossing::time_loop`] of a system of sizes `n`.
    #[inline(always)]
    fn time_loop_sized<S: Step, const L: usize, R: Recorder<L>>(
        &self,
        n: Sizes,
        scheme: &S,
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
        let mut road = TyreRoad::<L>::default();
        self.tyre_roads(n, roads, shared.as_ref(), &geo.x, &mut road);
        let mut state = sys.initial_state(self.loads, &geo, &road);
        let mut scratch = Scratch::<L>::new(n.modes);
        let bridge = &sys.bridge;
        let mut sections = vec![SectionSample::<L>::default(); bridge.sections.len()];
        record(
            n,
            bridge,
            residual,
            0.0,
            &geo,
            &road,
            &state,
            (recs, &mut sections),
        );
        let mut failed: [Option<SimulationError>; L] = std::array::from_fn(|_| None);
        for step in 1..=self.steps {
            let t = step as f64 * dt;
            let resync = motion.advance(n.axles, step, &mut geo);
            self.update_modes(n, &mut geo, &motion.z, &motion.wave);
            self.tyre_roads(n, roads, shared.as_ref(), &geo.x, &mut road);
            scheme.step(n, sys, self.loads, &geo, &road, &mut state, &mut scratch);
            record(
                n,
                bridge,
                residual,
                t,
                &geo,
                &road,
                &state,
                (recs, &mut sections),
            );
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
