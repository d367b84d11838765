//! The crossing driver: moves the axles over the bridge at constant speed, looks up deck modes
//! and road under them, advances a [`Scheme`] and feeds a [`Recorder`] (docs/physics.md §4).
//! This one-run loop is the staggered scheme's; the coupled scheme's loop, over one or more runs
//! at one speed, is in `lanes.rs` and shares the motion and the mode shapes defined here.
//!
//! The front axle starts `approach` before the left support; the run ends when the last axle has
//! left the deck (plus any free-vibration time). Mode shapes under each axle come from a phasor
//! `e^{i pi x / L}` rotated by `e^{i pi v dt / L}` per step (re-synchronised every 1024 steps),
//! and its powers give every mode: no trigonometric call per mode or per step.
//!
//! The time loop is compiled twice: for the baseline x86-64 instruction set and with AVX2, the
//! copy chosen at run time ([`Isa`]). Neither uses fused multiply-add, so both give the same
//! bits (tested); a caller's flag can stop a run every 1024 steps ([`SimulationError::Cancelled`]).

use super::bridge::Bridge;
use super::bridge::StaticResidual;
use super::coupling::{Coupled, Geometry, Loads, Scheme, Scratch, Sizes, System, MAX_TYRES};
use super::recorder::{LaneRecorder, Recorder, Sample};
use super::road::SampledProfile;
use super::SimulationError;
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, Ordering};

/// Steps between two checks of the cancellation flag and of a finite state, and between two
/// re-synchronisations of the mode-shape phasors.
const CHECK_EVERY: usize = 1024;

/// The instruction set a crossing's time loop runs on, chosen at run time (a worker runs on
/// machines the build did not know). A set beyond the baseline comes only from [`Isa::detect`],
/// which offers AVX2 only when the CPU reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Isa(IsaKind);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum IsaKind {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Isa {
    /// The build's baseline instruction set (SSE2 on x86-64): always available.
    pub const BASELINE: Isa = Isa(IsaKind::Baseline);

    /// The widest instruction set this CPU offers of those the time loop is compiled for.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            return Isa(IsaKind::Avx2);
        }
        Isa::BASELINE
    }

    /// Whether this is the AVX2 set (which code compiled for it may then use).
    pub(crate) fn is_avx2(self) -> bool {
        self != Isa::BASELINE
    }

    /// Every instruction set this CPU can run the time loop on, baseline first.
    pub fn available() -> Vec<Isa> {
        let mut all = vec![Isa::BASELINE];
        if Isa::detect() != Isa::BASELINE {
            all.push(Isa::detect());
        }
        all
    }
}

/// Mid-span deflection (m, downward), strain (-) and acceleration (m/s², upward) from the modal
/// displacements `q` and accelerations `qdd` (docs/physics.md §1).
#[inline(always)]
fn midspan(bridge: &Bridge, q: &[f64], qdd: &[f64]) -> (f64, f64, f64) {
    let mut u = 0.0;
    let mut e = 0.0;
    let mut a = 0.0;
    for (((phi, strain), q), qdd) in bridge
        .phi_mid
        .iter()
        .zip(&bridge.strain_mid)
        .zip(q)
        .zip(qdd)
    {
        u += phi * q;
        e += strain * q;
        a += phi * qdd;
    }
    (-u, e, a)
}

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
    /// The road, or `None` for a smooth one.
    pub road: Option<&'a SampledProfile>,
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
pub(crate) fn road_under_tyres(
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

impl<'a> Crossing<'a> {
    /// The crossing of `system`'s axles under `loads` at `speed` (m/s), starting `approach` (m)
    /// before the left support and ending `tail` (s) after the last axle has left the deck: it
    /// computes its own step count (docs/physics.md §4). The road is smooth and nothing can cancel
    /// it until `road` and `cancel` are set.
    pub fn new(system: &'a System, loads: Loads<'a>, speed: f64, approach: f64, tail: f64) -> Self {
        let length = system.offsets.iter().cloned().fold(0.0, f64::max);
        let dt = system.newmark.dt;
        Self {
            system,
            loads,
            speed,
            approach,
            steps: step_count(system.bridge.span, length, approach, speed, tail, dt),
            road: None,
            cancel: None,
        }
    }

    /// The axles' motion and their geometry at t = 0, before the mode shapes and the road
    /// under them are filled in (the one-run and the lane loops start alike).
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
            road: [0.0; MAX_TYRES],
            road_rate: [0.0; MAX_TYRES],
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

    /// Runs the crossing on instruction set `isa`; every set gives the same bits.
    pub fn run_on<S: Scheme, R: Recorder>(
        &self,
        isa: Isa,
        scheme: &S,
        recorder: &mut R,
    ) -> Result<(), SimulationError> {
        match isa.0 {
            IsaKind::Baseline => self.time_loop(scheme, recorder),
            // SAFETY: an `Isa` holds AVX2 only when `Isa::detect` found it on this CPU.
            #[cfg(target_arch = "x86_64")]
            IsaKind::Avx2 => unsafe { self.time_loop_avx2(scheme, recorder) },
        }
    }

    /// The time loop compiled with AVX2 (and without FMA: the same operations as the baseline).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn time_loop_avx2<S: Scheme, R: Recorder>(
        &self,
        scheme: &S,
        recorder: &mut R,
    ) -> Result<(), SimulationError> {
        self.time_loop(scheme, recorder)
    }

    /// Runs `L` crossings at this speed together with the coupled `scheme` on instruction set
    /// `isa`, lane `l` over `roads[l]` feeding lane `l` of `recs` (docs/physics.md §4.1); every set gives
    /// the same bits, and each lane those of its run alone.
    pub(crate) fn run_lanes_on<const L: usize, R: LaneRecorder<L>>(
        &self,
        isa: Isa,
        scheme: &Coupled,
        roads: &[Option<&SampledProfile>; L],
        residual: Option<&StaticResidual>,
        recs: &mut R,
    ) -> Result<[Option<SimulationError>; L], SimulationError> {
        match isa.0 {
            IsaKind::Baseline => self.lane_loop(scheme, roads, residual, recs),
            // SAFETY: an `Isa` holds AVX2 only when `Isa::detect` found it on this CPU.
            #[cfg(target_arch = "x86_64")]
            IsaKind::Avx2 => unsafe { self.lane_loop_avx2(scheme, roads, residual, recs) },
        }
    }

    /// The lane loop compiled with AVX2 (and without FMA).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn lane_loop_avx2<const L: usize, R: LaneRecorder<L>>(
        &self,
        scheme: &Coupled,
        roads: &[Option<&SampledProfile>; L],
        residual: Option<&StaticResidual>,
        recs: &mut R,
    ) -> Result<[Option<SimulationError>; L], SimulationError> {
        self.lane_loop(scheme, roads, residual, recs)
    }

    /// Axles on the deck, mode shapes and slopes under each tyre and axle from the phasors `z`,
    /// and the road under each tyre (docs/physics.md §4).
    #[inline(always)]
    fn update(&self, geo: &mut Geometry, z: &[Complex64], wave: &[f64]) {
        self.update_modes(self.system.sizes(), geo, z, wave);
        let (mut road, mut rate) = ([0.0; MAX_TYRES], [0.0; MAX_TYRES]);
        road_under_tyres(
            self.system,
            self.road,
            self.speed,
            &geo.x,
            &mut road,
            &mut rate,
        );
        (geo.road, geo.road_rate) = (road, rate);
    }

    /// The part of [`Crossing::update`] that does not depend on the road: axles on the deck, and
    /// mode shapes and slopes under each tyre and axle from the phasors `z`. Runs at one speed
    /// share it (docs/physics.md §4.1). `n` is the system's sizes, which a caller may give as
    /// constants ([`Sizes`]).
    #[inline(always)]
    pub(crate) fn update_modes(&self, n: Sizes, geo: &mut Geometry, z: &[Complex64], wave: &[f64]) {
        let sys = self.system;
        let (nb, l) = (n.modes, sys.bridge.span);
        for (on, x) in geo.on[..n.axles].iter_mut().zip(&geo.x[..n.axles]) {
            *on = (0.0..=l).contains(x);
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

    /// The time loop, inlined into each instruction set's copy.
    #[inline(always)]
    fn time_loop<S: Scheme, R: Recorder>(
        &self,
        scheme: &S,
        recorder: &mut R,
    ) -> Result<(), SimulationError> {
        let cancelled = || self.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
        if cancelled() {
            return Err(SimulationError::Cancelled);
        }
        let sys = self.system;
        let nb = sys.modes();
        let dt = sys.newmark.dt;
        let (mut motion, mut geo) = self.start();
        self.update(&mut geo, &motion.z, &motion.wave);
        let mut state = sys.initial_state(self.loads, &geo);
        let mut scratch = Scratch::new(nb);
        let bridge = &sys.bridge;
        let (u, e, a) = midspan(bridge, &state.q, &state.qdd);
        recorder.record(&Sample {
            time: 0.0,
            deflection: u,
            strain: e,
            acceleration: a,
            x: &geo.x,
            on: &geo.on,
            force: &state.force,
            road: &geo.road,
        });
        for n in 1..=self.steps {
            let t = n as f64 * dt;
            let resync = motion.advance(sys.axles(), n, &mut geo);
            self.update(&mut geo, &motion.z, &motion.wave);
            scheme.step(sys, self.loads, &geo, &mut state, &mut scratch);
            let (u, e, a) = midspan(bridge, &state.q, &state.qdd);
            recorder.record(&Sample {
                time: t,
                deflection: u,
                strain: e,
                acceleration: a,
                x: &geo.x,
                on: &geo.on,
                force: &state.force,
                road: &geo.road,
            });
            // A diverging run stops where it diverges rather than integrating on in NaNs.
            if (resync || n == self.steps) && !state.is_finite() {
                return Err(SimulationError::Diverged { step: n, time: t });
            }
            if resync && cancelled() {
                return Err(SimulationError::Cancelled);
            }
        }
        Ok(())
    }
}
