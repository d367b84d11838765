//! Several vehicles on one deck (docs/physics.md §9): each with its own model, approach,
//! direction and speed, all riding the one road profile at their own axle positions and loading
//! the same modes.
//!
//! The vehicles' DOFs are stacked (their `M, C, K` block-diagonal) beside the bridge's modal
//! coordinates, `z = [u; q]`, and stepped by the average-acceleration Newmark method with the
//! contact terms of every tyre on the deck at t + dt (docs/physics.md §4): the coupled scheme
//! solves the whole `(n_v + n) x (n_v + n)` effective system each step; the staggered scheme
//! steps the vehicles on the deck motion of the last pass (their effective matrix constant,
//! factored once) and then the decoupled modes under the new tyre forces, iterated as the
//! scenario says. Sizes are dynamic, so any number of vehicles of any model fits; a traffic is
//! stepped one run at a time.

use super::bridge::{Bridge, SectionExtremes, Shapes};
use super::newmark::Newmark;
use super::recorder::{Recorder, Sample, SectionSample};
use super::road::SampledProfile;
use super::SimulationError;
use crate::scenario::{Direction, Scenario, SpeedRule};
use crate::vehicle::VehicleModel;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, Ordering};

/// Steps between two checks of the cancellation flag and of a finite state.
const CHECK_EVERY: usize = 1024;

/// One vehicle of a prepared traffic.
#[derive(Debug, Clone)]
struct Member {
    /// Its speed rule.
    rule: SpeedRule,
    /// +1 forward, -1 backward.
    sign: f64,
    /// Front axle's distance before its entry abutment at t = 0 (m).
    approach: f64,
    /// Its last axle's distance behind its front one (m).
    length: f64,
}

/// One axle of a prepared traffic.
#[derive(Debug, Clone, Copy)]
struct Axle {
    /// Its vehicle.
    member: usize,
    /// Distance behind its vehicle's front axle (m).
    offset: f64,
    /// Its tyre: the stacked DOF it carries, its stiffness (N/m) and damping (N s/m).
    tyre: Option<(usize, f64, f64)>,
}

/// A scenario's traffic prepared for runs: the stacked vehicle matrices and every axle.
#[derive(Debug, Clone)]
pub(crate) struct Traffic {
    members: Vec<Member>,
    axles: Vec<Axle>,
    /// Static load of every axle, vehicle after vehicle, each front first (N).
    pub(crate) weights: Vec<f64>,
    mass: DMatrix<f64>,
    damping: DMatrix<f64>,
    stiffness: DMatrix<f64>,
}

/// The static references of one traffic run (docs/physics.md §9): the quasi-static response
/// along the run's own axle trajectories.
#[derive(Debug, Clone)]
pub(crate) struct TrafficStatics {
    /// Largest quasi-static mid-span deflection (m, downward).
    pub(crate) deflection: f64,
    /// Largest quasi-static mid-span strain (-).
    pub(crate) strain: f64,
    /// Each output section's governing static extremes.
    pub(crate) sections: Vec<SectionExtremes>,
}

/// The axles' places along a run: each axle's position at t = 0 (m) and velocity (m/s).
#[derive(Debug, Clone)]
pub(crate) struct Paths {
    start: Vec<f64>,
    velocity: Vec<f64>,
}

impl Paths {
    fn at(&self, t: f64, x: &mut [f64]) {
        for ((x, s), c) in x.iter_mut().zip(&self.start).zip(&self.velocity) {
            *x = s + c * t;
        }
    }
}

impl Traffic {
    /// The traffic of `scenario`, `None` when it has a single plain vehicle.
    pub(crate) fn new(scenario: &Scenario) -> Option<Self> {
        let traffic = scenario.traffic();
        if traffic.is_empty() {
            return None;
        }
        let models: Vec<&VehicleModel> = traffic.iter().map(|t| t.vehicle.model()).collect();
        let n: usize = models.iter().map(|m| m.dofs()).sum();
        let (mut mass, mut damping, mut stiffness) = (
            DMatrix::zeros(n, n),
            DMatrix::zeros(n, n),
            DMatrix::zeros(n, n),
        );
        let (mut members, mut axles, mut weights) = (Vec::new(), Vec::new(), Vec::new());
        let mut at = 0;
        for (k, (t, m)) in traffic.iter().zip(&models).enumerate() {
            let d = m.dofs();
            mass.view_mut((at, at), (d, d)).copy_from(&m.mass);
            damping.view_mut((at, at), (d, d)).copy_from(&m.damping);
            stiffness.view_mut((at, at), (d, d)).copy_from(&m.stiffness);
            for a in &m.axles {
                axles.push(Axle {
                    member: k,
                    offset: a.offset,
                    tyre: a.tyre.map(|t| (at + t.dof, t.stiffness, t.damping)),
                });
                weights.push(a.static_load);
            }
            members.push(Member {
                rule: t.speed,
                sign: match t.direction {
                    Direction::Forward => 1.0,
                    Direction::Backward => -1.0,
                },
                approach: t.approach,
                length: m.axles.iter().map(|a| a.offset).fold(0.0, f64::max),
            });
            at += d;
        }
        Some(Self {
            members,
            axles,
            weights,
            mass,
            damping,
            stiffness,
        })
    }

    /// Every axle's start and velocity in a run at speed `v` (m/s) over a deck of `length` (m).
    pub(crate) fn paths(&self, length: f64, v: f64) -> Paths {
        let (start, velocity) = self
            .axles
            .iter()
            .map(|a| {
                let m = &self.members[a.member];
                let speed = m.sign * m.rule.at(v);
                let entry = if m.sign > 0.0 { 0.0 } else { length };
                (entry - m.sign * (m.approach + a.offset), speed)
            })
            .unzip();
        Paths { start, velocity }
    }

    /// Time until the last vehicle's last axle has left a deck of `length` (m) in a run at
    /// speed `v` (m/s).
    pub(crate) fn crossing_time(&self, length: f64, v: f64) -> f64 {
        self.members
            .iter()
            .map(|m| (m.approach + length + m.length) / m.rule.at(v))
            .fold(0.0, f64::max)
    }

    /// The fastest vehicle's speed (m/s) in a run at speed `v` (m/s).
    pub(crate) fn top_speed(&self, v: f64) -> f64 {
        self.members
            .iter()
            .map(|m| m.rule.at(v))
            .fold(0.0, f64::max)
    }

    /// Road range (m) the axles visit over `duration` (s) of a run with `paths`.
    pub(crate) fn road_range(paths: &Paths, duration: f64) -> (f64, f64) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (s, c) in paths.start.iter().zip(&paths.velocity) {
            let end = s + c * duration;
            lo = lo.min(s.min(end));
            hi = hi.max(s.max(end));
        }
        (lo - 1.0, hi + 1.0)
    }

    /// Number of axles.
    pub(crate) fn axles(&self) -> usize {
        self.axles.len()
    }

    /// Number of tyres (axles with a tyre).
    pub(crate) fn tyres(&self) -> usize {
        self.axles.iter().filter(|a| a.tyre.is_some()).count()
    }

    /// Runs `steps` steps of `dt` with `scheme` (`None`: coupled; `Some((iterations,
    /// tolerance))`: staggered) over `road` (`None`: smooth), feeding `rec`; its static
    /// references along the same trajectories.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run<R: Recorder<1>>(
        &self,
        bridge: &Bridge,
        newmark: Newmark,
        staggered: Option<(usize, f64)>,
        paths: &Paths,
        steps: usize,
        road: Option<&SampledProfile>,
        rec: &mut R,
        cancel: Option<&AtomicBool>,
    ) -> Result<TrafficStatics, SimulationError> {
        let cancelled = || cancel.is_some_and(|c| c.load(Ordering::Relaxed));
        if cancelled() {
            return Err(SimulationError::Cancelled);
        }
        let mut step = Stepper::new(self, bridge, newmark, paths, road);
        let mut statics = Statics::new(bridge);
        step.record(bridge, 0.0, rec, &mut statics);
        let staggered = staggered.map(|(iterations, tol)| {
            let tol = tol * self.weights.iter().cloned().fold(0.0, f64::max);
            let nm = newmark;
            let a = &self.stiffness + nm.a1 * &self.damping + nm.a0 * &self.mass;
            (iterations, tol, a.lu())
        });
        for n in 1..=steps {
            let t = n as f64 * newmark.dt;
            step.place(bridge, t, road);
            match &staggered {
                None => step.coupled(bridge),
                Some((iterations, tol, lu)) => step.staggered(bridge, lu, *iterations, *tol),
            }
            step.record(bridge, t, rec, &mut statics);
            if n.is_multiple_of(CHECK_EVERY) || n == steps {
                if !step.z.iter().all(|v| v.is_finite()) {
                    return Err(SimulationError::Diverged { step: n, time: t });
                }
                if cancelled() {
                    return Err(SimulationError::Cancelled);
                }
            }
        }
        Ok(statics.finish(bridge, paths, &self.weights, newmark.dt))
    }
}

/// The running static extremes of a traffic run (docs/physics.md §9): each static quantity's
/// largest value over the run's steps and when it occurred, refined between the steps by
/// golden-section search, as the one vehicle's references are (docs/physics.md §5).
struct Statics {
    /// Per quantity ([`Statics::values`]): its largest value and its time (s).
    best: Vec<(f64, f64)>,
}

impl Statics {
    fn new(bridge: &Bridge) -> Self {
        Self {
            best: vec![(f64::NEG_INFINITY, 0.0); 2 + 4 * bridge.sections.len()],
        }
    }

    /// The static quantities with the axles at `x` (m) under `weights` (N), each signed so that
    /// its largest value is sought: mid-span deflection (down) and strain, then per section
    /// deflection (down), its opposite, strain and its opposite.
    fn values(bridge: &Bridge, x: &[f64], weights: &[f64]) -> Vec<f64> {
        let (u, e) = bridge.static_midspan(x, weights);
        let mut out = vec![-u, e];
        for section in &bridge.sections {
            let (u, e) = bridge.static_section(section, x, weights);
            out.extend([u, -u, e, -e]);
        }
        out
    }

    fn record(&mut self, bridge: &Bridge, t: f64, x: &[f64], weights: &[f64]) {
        for (best, v) in self.best.iter_mut().zip(Self::values(bridge, x, weights)) {
            if v > best.0 {
                *best = (v, t);
            }
        }
    }

    /// The references, each maximum refined on one step `dt` (s) either side of its step.
    fn finish(self, bridge: &Bridge, paths: &Paths, weights: &[f64], dt: f64) -> TrafficStatics {
        let mut x = vec![0.0; weights.len()];
        let mut eval = |k: usize, t: f64| {
            paths.at(t.max(0.0), &mut x);
            Self::values(bridge, &x, weights)[k]
        };
        let g = (5f64.sqrt() - 1.0) / 2.0;
        let best: Vec<f64> = (self.best.iter().enumerate())
            .map(|(k, &(max, t))| {
                let (mut a, mut b) = (t - dt, t + dt);
                for _ in 0..60 {
                    let c = b - g * (b - a);
                    let d = a + g * (b - a);
                    if eval(k, c) > eval(k, d) {
                        b = d;
                    } else {
                        a = c;
                    }
                }
                max.max(eval(k, 0.5 * (a + b)))
            })
            .collect();
        let governing = |max: f64, min: f64| if max >= min { max } else { -min };
        TrafficStatics {
            deflection: best[0],
            strain: best[1],
            sections: (bridge.sections.iter().enumerate())
                .map(|(i, s)| {
                    let b = &best[2 + 4 * i..6 + 4 * i];
                    SectionExtremes {
                        deflection: (!s.held).then(|| governing(b[0], b[1])),
                        strain: governing(b[2], b[3]),
                    }
                })
                .collect(),
        }
    }
}

/// The state of one traffic run and the contact geometry of its current step.
struct Stepper<'a> {
    traffic: &'a Traffic,
    nm: Newmark,
    paths: &'a Paths,
    /// Vehicle DOFs.
    nv: usize,
    /// `[u; q]`, its rate and its acceleration.
    z: DVector<f64>,
    zd: DVector<f64>,
    zdd: DVector<f64>,
    /// Axle positions (m).
    x: Vec<f64>,
    /// Whether each axle is on the deck.
    on: Vec<bool>,
    /// Per axle, per mode: shape and slope under it (zero off the deck).
    phi: Vec<Vec<f64>>,
    dphi: Vec<Vec<f64>>,
    /// Per axle: road height (m) and its rate `c dr/dx` (m/s) under it.
    height: Vec<f64>,
    rate: Vec<f64>,
    /// Per axle: downward force (N).
    force: Vec<[f64; 1]>,
    /// Per tyre (one per tyred axle, in axle order): road height (m).
    tyre_road: Vec<[f64; 1]>,
}

impl<'a> Stepper<'a> {
    /// The run's state at t = 0: every vehicle at rest in static equilibrium on its road, the
    /// deck at rest.
    fn new(
        traffic: &'a Traffic,
        bridge: &Bridge,
        nm: Newmark,
        paths: &'a Paths,
        road: Option<&SampledProfile>,
    ) -> Self {
        let (nv, nb, na) = (traffic.mass.nrows(), bridge.modes(), traffic.axles());
        let mut s = Self {
            traffic,
            nm,
            paths,
            nv,
            z: DVector::zeros(nv + nb),
            zd: DVector::zeros(nv + nb),
            zdd: DVector::zeros(nv + nb),
            x: vec![0.0; na],
            on: vec![false; na],
            phi: vec![vec![0.0; nb]; na],
            dphi: vec![vec![0.0; nb]; na],
            height: vec![0.0; na],
            rate: vec![0.0; na],
            force: vec![[0.0]; na],
            tyre_road: Vec::new(),
        };
        s.place(bridge, 0.0, road);
        // K u = E k_t r: each vehicle's static position on its road.
        let mut load = DVector::zeros(nv);
        for (i, a) in traffic.axles.iter().enumerate() {
            if let Some((d, kt, _)) = a.tyre {
                load[d] += kt * s.height[i];
            }
        }
        let u = solve(traffic.stiffness.clone(), &load);
        s.z.rows_mut(0, nv).copy_from(&u);
        // At rest: M z'' = f - K z (the modes' mass is 1).
        let (k, _, f) = s.matrices(bridge);
        let rhs = f - &k * &s.z;
        let vehicle = solve(traffic.mass.clone(), &rhs.rows(0, nv).into_owned());
        s.zdd.rows_mut(0, nv).copy_from(&vehicle);
        s.zdd.rows_mut(nv, nb).copy_from(&rhs.rows(nv, nb));
        s.forces();
        s
    }

    /// Moves the axles to time `t` (s) and looks up the modes and the road under them.
    fn place(&mut self, bridge: &Bridge, t: f64, road: Option<&SampledProfile>) {
        self.paths.at(t, &mut self.x);
        let nb = bridge.modes();
        for i in 0..self.x.len() {
            let x = self.x[i];
            self.on[i] = (0.0..=bridge.span).contains(&x);
            shapes(bridge, x, nb, &mut self.phi[i], &mut self.dphi[i]);
            let (r, dr) = road.map_or((0.0, 0.0), |p| p.eval(x));
            (self.height[i], self.rate[i]) = (r, self.paths.velocity[i] * dr);
        }
    }

    /// The full system's stiffness, damping and load at the current geometry (docs/physics.md
    /// §9): the vehicles' `K, C` and the modes' `omega^2, 2 zeta omega`, coupled through every
    /// tyre's contact terms; the load is the static axle loads on the modes and the road under
    /// the tyres.
    fn matrices(&self, bridge: &Bridge) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
        let (nv, nb) = (self.nv, bridge.modes());
        let tr = self.traffic;
        let n = nv + nb;
        let (mut k, mut c, mut f) = (
            DMatrix::zeros(n, n),
            DMatrix::zeros(n, n),
            DVector::zeros(n),
        );
        k.view_mut((0, 0), (nv, nv)).copy_from(&tr.stiffness);
        c.view_mut((0, 0), (nv, nv)).copy_from(&tr.damping);
        for j in 0..nb {
            k[(nv + j, nv + j)] = bridge.omega[j] * bridge.omega[j];
            c[(nv + j, nv + j)] = 2.0 * bridge.zeta[j] * bridge.omega[j];
        }
        let ff = bridge.force_factor;
        for (i, a) in tr.axles.iter().enumerate() {
            let (phi, dphi) = (&self.phi[i], &self.dphi[i]);
            let v = self.paths.velocity[i];
            for j in 0..nb {
                f[nv + j] -= ff * phi[j] * tr.weights[i];
            }
            let Some((d, kt, ct)) = a.tyre else {
                continue;
            };
            // Road under the tyre: k_t r + c_t v r'.
            let road = kt * self.height[i] + ct * self.rate[i];
            f[d] += road;
            for j in 0..nb {
                f[nv + j] -= ff * phi[j] * road;
                // The tyre's deck terms: k_t w + c_t w', w = phi.q, w' = phi.q' + v phi'.q.
                let (kq, cq) = (kt * phi[j] + ct * v * dphi[j], ct * phi[j]);
                k[(d, nv + j)] -= kq;
                c[(d, nv + j)] -= cq;
                k[(nv + j, d)] -= ff * kt * phi[j];
                c[(nv + j, d)] -= ff * ct * phi[j];
                for s in 0..nb {
                    k[(nv + s, nv + j)] += ff * phi[s] * kq;
                    c[(nv + s, nv + j)] += ff * phi[s] * cq;
                }
            }
        }
        (k, c, f)
    }

    /// One coupled step to the current geometry: the whole system's Newmark equation solved.
    fn coupled(&mut self, bridge: &Bridge) {
        let nm = self.nm;
        let (k, c, f) = self.matrices(bridge);
        let (nv, n) = (self.nv, self.z.len());
        let mut m = DMatrix::zeros(n, n);
        m.view_mut((0, 0), (nv, nv)).copy_from(&self.traffic.mass);
        for j in nv..n {
            m[(j, j)] = 1.0;
        }
        let rhs = f
            + &m * (nm.a0 * &self.z + nm.a2 * &self.zd + &self.zdd)
            + &c * (nm.a1 * &self.z + &self.zd);
        let a = k + nm.a1 * c + nm.a0 * m;
        self.advance(solve(a, &rhs));
    }

    /// One staggered step to the current geometry: the vehicles on the deck motion of the last
    /// pass (`lu` their effective matrix `K + a1 C + a0 M`), then the modes under the new tyre
    /// forces, for up to `iterations` passes until the tyre forces change by at most `tol` (N).
    fn staggered(
        &mut self,
        bridge: &Bridge,
        lu: &nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
        iterations: usize,
        tol: f64,
    ) {
        let nm = self.nm;
        let (nv, nb) = (self.nv, bridge.modes());
        let tr = self.traffic;
        let u = self.z.rows(0, nv).into_owned();
        let ud = self.zd.rows(0, nv).into_owned();
        let udd = self.zdd.rows(0, nv).into_owned();
        let base = &tr.mass * (nm.a0 * &u + nm.a2 * &ud + &udd) + &tr.damping * (nm.a1 * &u + &ud);
        let (q, qd, qdd) = (
            self.z.rows(nv, nb).into_owned(),
            self.zd.rows(nv, nb).into_owned(),
            self.zdd.rows(nv, nb).into_owned(),
        );
        let (mut qest, mut qdest) = (q.clone(), qd.clone());
        let mut z_new = self.z.clone();
        let mut previous = vec![f64::INFINITY; tr.axles()];
        for pass in 0..iterations {
            let mut rhs = base.clone();
            let mut tyre = vec![0.0; tr.axles()];
            let mut wv = vec![(0.0, 0.0); tr.axles()];
            for (i, a) in tr.axles.iter().enumerate() {
                if let Some((d, kt, ct)) = a.tyre {
                    let (phi, dphi) = (&self.phi[i], &self.dphi[i]);
                    let v = self.paths.velocity[i];
                    let (mut w, mut wd) = (self.height[i], self.rate[i]);
                    for j in 0..nb {
                        w += phi[j] * qest[j];
                        wd += phi[j] * qdest[j] + v * dphi[j] * qest[j];
                    }
                    rhs[d] += kt * w + ct * wd;
                    wv[i] = (w, wd);
                }
            }
            let u_new = if nv == 0 {
                rhs
            } else {
                lu.solve(&rhs)
                    .unwrap_or_else(|| DVector::from_element(nv, f64::NAN))
            };
            let mut change: f64 = 0.0;
            for (i, a) in tr.axles.iter().enumerate() {
                if let Some((d, kt, ct)) = a.tyre {
                    let yd = nm.a1 * (u_new[d] - u[d]) - ud[d];
                    let (w, wd) = wv[i];
                    tyre[i] = kt * (u_new[d] - w) + ct * (yd - wd);
                    change = change.max((tyre[i] - previous[i]).abs());
                    previous[i] = tyre[i];
                }
            }
            z_new.rows_mut(0, nv).copy_from(&u_new);
            for j in 0..nb {
                let (w, c) = (bridge.omega[j], 2.0 * bridge.zeta[j] * bridge.omega[j]);
                let load: f64 = (0..tr.axles())
                    .map(|i| self.phi[i][j] * (tr.weights[i] - tyre[i]))
                    .sum();
                let history = nm.a0 * q[j] + nm.a2 * qd[j] + qdd[j] + c * (nm.a1 * q[j] + qd[j]);
                z_new[nv + j] =
                    (history - bridge.force_factor * load) / (w * w + nm.a1 * c + nm.a0);
            }
            if pass + 1 == iterations || change <= tol {
                break;
            }
            for j in 0..nb {
                qest[j] = z_new[nv + j];
                qdest[j] = nm.a1 * (z_new[nv + j] - q[j]) - qd[j];
            }
        }
        self.advance(z_new);
    }

    /// The Newmark update to the new displacements `z_new`, and the axle forces.
    fn advance(&mut self, z_new: DVector<f64>) {
        let nm = self.nm;
        for d in 0..z_new.len() {
            let a = nm.acceleration(z_new[d], self.z[d], self.zd[d], self.zdd[d]);
            self.zd[d] = nm.velocity(self.zd[d], self.zdd[d], a);
            self.zdd[d] = a;
            self.z[d] = z_new[d];
        }
        self.forces();
    }

    /// Every axle's downward force `P = W - F` from the current state, and the road under each
    /// tyre.
    fn forces(&mut self) {
        let (nv, tr) = (self.nv, self.traffic);
        self.tyre_road.clear();
        for (i, a) in tr.axles.iter().enumerate() {
            let mut p = tr.weights[i];
            if let Some((d, kt, ct)) = a.tyre {
                let v = self.paths.velocity[i];
                let (mut w, mut wd) = (self.height[i], self.rate[i]);
                for (j, (phi, dphi)) in self.phi[i].iter().zip(&self.dphi[i]).enumerate() {
                    w += phi * self.z[nv + j];
                    wd += phi * self.zd[nv + j] + v * dphi * self.z[nv + j];
                }
                p -= kt * (self.z[d] - w) + ct * (self.zd[d] - wd);
                self.tyre_road.push([self.height[i]]);
            }
            self.force[i] = [p];
        }
    }

    /// Feeds the sample at `time` (s) to `rec` and the static response to `statics`: the
    /// outputs summed over the modes, statically corrected under the axle forces on the deck
    /// (docs/physics.md §5).
    fn record<R: Recorder<1>>(
        &self,
        bridge: &Bridge,
        time: f64,
        rec: &mut R,
        statics: &mut Statics,
    ) {
        let (nv, nb) = (self.nv, bridge.modes());
        let q = self.z.rows(nv, nb);
        let qdd = self.zdd.rows(nv, nb);
        let output = |phi: &[f64], strain: &[f64], residual: &dyn Fn(f64) -> (f64, f64)| {
            let (mut u, mut e, mut a) = (0.0, 0.0, 0.0);
            for j in 0..nb {
                u -= phi[j] * q[j];
                e += strain[j] * q[j];
                a += phi[j] * qdd[j];
            }
            for ((x, on), [p]) in self.x.iter().zip(&self.on).zip(&self.force) {
                if *on {
                    let (ru, re) = residual(*x);
                    (u, e) = (u + p * ru, e + p * re);
                }
            }
            (u, e, a)
        };
        let none = |_: f64| (0.0, 0.0);
        let (u, e, a) = match &bridge.residual {
            Some(r) => output(&bridge.phi_mid, &bridge.strain_mid, &|x| r.at(x)),
            None => output(&bridge.phi_mid, &bridge.strain_mid, &none),
        };
        let sections: Vec<SectionSample<1>> = bridge
            .sections
            .iter()
            .map(|s| {
                let (u, e, a) = match &s.residual {
                    Some(r) => output(&s.phi, &s.strain, &|x| r.at(x)),
                    None => output(&s.phi, &s.strain, &none),
                };
                SectionSample {
                    deflection: [u],
                    strain: [e],
                    acceleration: [a],
                }
            })
            .collect();
        rec.record(&Sample {
            time,
            deflection: [u],
            strain: [e],
            acceleration: [a],
            x: &self.x,
            on: &self.on,
            force: &self.force,
            road: &self.tyre_road,
            sections: &sections,
        });
        statics.record(bridge, time, &self.x, &self.traffic.weights);
    }
}

/// The solution of `a x = b`; empty for an empty system, NaN (a diverged run) for a singular
/// one.
fn solve(a: DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    if b.is_empty() {
        return b.clone();
    }
    a.lu()
        .solve(b)
        .unwrap_or_else(|| DVector::from_element(b.len(), f64::NAN))
}

/// Every mode's shape and slope (1/m) at `x` (m) into `phi` and `dphi`; zero off the deck.
fn shapes(bridge: &Bridge, x: f64, nb: usize, phi: &mut [f64], dphi: &mut [f64]) {
    let on = (0.0..=bridge.span).contains(&x);
    match &bridge.shapes {
        Shapes::Beam(table) if on => {
            if !table.at(x, nb, |j, p, dp| (phi[j], dphi[j]) = (p, dp)) {
                phi.fill(0.0);
                dphi.fill(0.0);
            }
        }
        Shapes::Sine if on => {
            for j in 0..nb {
                let k = (j as f64 + 1.0) * PI / bridge.span;
                let (s, c) = (k * x).sin_cos();
                (phi[j], dphi[j]) = (s, k * c);
            }
        }
        _ => {
            phi.fill(0.0);
            dphi.fill(0.0);
        }
    }
}
