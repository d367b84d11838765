//! docs/physics.md §3, road events: steps, ramps and bumps against independent references (the
//! closed-form and the exact response of a 1-DOF and a 2-DOF vehicle on the rigid approach, the
//! bump's and the ramp's formulas, quadrature of the tyre's window), added to a measured profile
//! exactly, run in lanes as alone, and bit for bit nothing when a road has none.

use nalgebra::{DMatrix, DVector};
use serde_json::{json, Value};
use std::f64::consts::PI;
use vbi_shared::physics::recorder::TimeHistory;
use vbi_shared::physics::road::Road;
use vbi_shared::physics::{RoadInput, RunSummary, Simulator};
use vbi_shared::scenario::{ScenarioDocument, SimulationScenario};

fn simulate(doc: &Value) -> (RunSummary, TimeHistory) {
    let s = SimulationScenario::from_value(doc, "").expect("valid scenario");
    let sim = Simulator::new(&s).expect("prepares");
    sim.simulate_with_history(s.speed().get(), RoadInput::Scenario)
        .expect("runs")
}

/// The front axle's position (m) at each sample of a crossing at `v` (m/s) from `approach` (m).
fn positions(h: &TimeHistory, approach: f64, v: f64) -> Vec<f64> {
    h.time.iter().map(|t| -approach + v * t).collect()
}

/// The errors a scenario's road gets, as `field: message` lines.
fn road_errors(road: Value) -> String {
    let doc = json!({"road": road, "speed": 20.0});
    match ScenarioDocument::from_value(&doc, "") {
        Ok(_) => String::new(),
        Err(e) => e.to_string(),
    }
}

/// The events of a scenario's road, as the simulator prepares them.
fn events_of(road: Value) -> vbi_shared::physics::road::RoadEvents {
    let doc = json!({"road": road, "speed": 20.0});
    let s = ScenarioDocument::from_value(&doc, "").expect("valid road");
    match Road::new(s.scenario.road()) {
        Road::WithEvents { events, .. } => events,
        other => panic!("a road with events, got {other:?}"),
    }
}

/// Composite two-point Gauss–Legendre rule of `f` over `[a, b]` split at `breaks` (where `f`
/// or its slope jumps), `n` intervals a piece: exact for cubics between the breaks, and never
/// evaluating `f` on one.
fn gauss_split(f: impl Fn(f64) -> f64, a: f64, b: f64, breaks: &[f64], n: usize) -> f64 {
    let mut cuts: Vec<f64> = breaks
        .iter()
        .copied()
        .filter(|c| *c > a && *c < b)
        .collect();
    cuts.insert(0, a);
    cuts.push(b);
    let offset = 0.5 / 3f64.sqrt();
    cuts.windows(2)
        .map(|w| {
            let h = (w[1] - w[0]) / n as f64;
            (0..n)
                .map(|i| {
                    let mid = w[0] + (i as f64 + 0.5) * h;
                    0.5 * h * (f(mid - offset * h) + f(mid + offset * h))
                })
                .sum::<f64>()
        })
        .sum()
}

/// Composite Simpson's rule of `f` over `[a, b]` with `n` (even) intervals.
fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    let inner: f64 = (1..n)
        .map(|i| f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 })
        .sum();
    (f(a) + f(b) + inner) * h / 3.0
}

// A step of H seen through the tyre's window a is a ramp of length a centred on the step
// (the window's average of a step), so the base under the tyre rises linearly over T = a / v.
// Positions put the ramp's corners on the events' grid nodes (spacing a / 32 = 1/128 m, from
// -approach - 1) and on time steps (2 s and 2.05 s at 5 m/s), so what is compared is the
// integrator.
const APPROACH: f64 = 100.0;
const SPEED: f64 = 5.0;
const STEP_AT: f64 = -89.875;
const STEP: f64 = 0.02;
const WINDOW: f64 = 0.25;

fn step_scenario(vehicle: Value, dt: f64) -> Value {
    json!({"vehicle": vehicle, "speed": SPEED, "approach": APPROACH,
           "road": {"events": [{"kind": "step", "x": STEP_AT, "height": STEP}],
                    "envelope_length": WINDOW},
           "solver": {"time_step": dt, "scheme": "coupled"}})
}

/// When the enveloped step starts under the tyre (s) and how long it lasts (s).
fn ramp_times() -> (f64, f64) {
    ((STEP_AT - 0.5 * WINDOW + APPROACH) / SPEED, WINDOW / SPEED)
}

/// The largest difference (N) between the downward tyre force of a crossing and `reference`
/// every `stride`-th sample over the rigid approach (until 1 s before the bridge), away from
/// the ramp's two corners: the tyre damper's force jumps there, and the profile's cubic
/// lookup, which cannot turn a corner, departs from the ramp by up to 0.5 % of the step over
/// the grid cells beside it (2 cells of a / 32 and a time step either side are left out).
fn force_error(h: &TimeHistory, stride: usize, reference: impl Fn(f64) -> f64) -> f64 {
    let (t0, t_ramp) = ramp_times();
    let on_approach = (APPROACH - SPEED) / SPEED;
    let dt = h.time[1] - h.time[0];
    let beside = 2.0 * WINDOW / 32.0 / SPEED + dt;
    h.time
        .iter()
        .zip(&h.axle_force[0])
        .step_by(stride)
        .filter(|(t, _)| **t < on_approach)
        .filter(|(t, _)| (**t - t0).abs() > beside && (**t - t0 - t_ramp).abs() > beside)
        .map(|(t, f)| (f - reference(*t)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn a_step_under_a_sprung_mass_follows_the_closed_form_response() {
    // m u'' + c (u' - w') + k (u - w) = 0 with w a ramp of H over T from t0. The unit step
    // response is s(t) = 1 - e^(-σt) (cos ω_d t - σ/ω_d sin ω_d t); the ramp's acceleration is
    // (H / T) (s'(t - t0) - s'(t - t0 - T)), and the downward tyre force W + m u''.
    let (m, k, c): (f64, f64, f64) = (5000.0, 1.0e6, 2.0e4);
    let vehicle = json!({"kind": "sprung_mass", "mass": m, "stiffness": k, "damping": c});
    let omega = (k / m).sqrt();
    let sigma = c / (2.0 * m);
    let wd = (omega * omega - sigma * sigma).sqrt();
    let ds = |t: f64| {
        if t < 0.0 {
            return 0.0;
        }
        let (s, co) = (wd * t).sin_cos();
        (-sigma * t).exp() * (2.0 * sigma * co + (wd - sigma * sigma / wd) * s)
    };
    let (t0, t_ramp) = ramp_times();
    let mut errors = Vec::new();
    let mut peak = 0.0_f64;
    for dt in [1e-2, 5e-3, 2.5e-3] {
        let (summary, h) = simulate(&step_scenario(vehicle.clone(), dt));
        let w = summary.static_axle_load[0];
        let reference = |t: f64| w + m * STEP / t_ramp * (ds(t - t0) - ds(t - t0 - t_ramp));
        peak = h
            .time
            .iter()
            .map(|&t| (reference(t) - w).abs())
            .fold(peak, f64::max);
        errors.push(force_error(&h, 1, reference));
    }
    // The dynamic force is m H ω² ~ 4 kN here; the average-acceleration scheme converges in
    // dt², so each halving divides the error by about four.
    assert!(peak > 1000.0, "the step excites the vehicle: {peak} N");
    assert!(
        errors[2] < 1e-3 * peak,
        "{errors:?} against a peak of {peak} N"
    );
    for pair in errors.windows(2) {
        let rate = pair[0] / pair[1];
        assert!((3.0..5.0).contains(&rate), "{errors:?}: ratio {rate}");
    }
}

#[test]
fn a_step_under_a_quarter_car_follows_the_exact_two_dof_response() {
    // The quarter car's exact response to the ramp: the linear system in state space, with the
    // base height and rate as two more states, advanced by its matrix exponential (nalgebra's
    // Padé approximant, accurate to rounding), independent of the Newmark scheme.
    let (ms, mu, ks, cs, kt, ct) = (4000.0, 500.0, 4.0e5, 1.0e4, 2.0e6, 1.0e3);
    let vehicle = json!({"kind": "quarter_car", "sprung_mass": ms, "unsprung_mass": mu,
        "suspension_stiffness": ks, "suspension_damping": cs, "tyre_stiffness": kt,
        "tyre_damping": ct});
    // z = [u_s, u_u, v_s, v_u, w, w'], upward from static equilibrium.
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(6, 6, &[
        0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
        -ks / ms, ks / ms, -cs / ms, cs / ms, 0.0, 0.0,
        ks / mu, -(ks + kt) / mu, cs / mu, -(cs + ct) / mu, kt / mu, ct / mu,
        0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ]);
    let (t0, t_ramp) = ramp_times();
    let start = DVector::from_vec(vec![0.0, 0.0, 0.0, 0.0, 0.0, STEP / t_ramp]);
    let mut top = (a.clone() * t_ramp).exp() * &start;
    top[5] = 0.0;
    let state = |t: f64| -> DVector<f64> {
        if t <= t0 {
            DVector::zeros(6)
        } else if t <= t0 + t_ramp {
            (a.clone() * (t - t0)).exp() * &start
        } else {
            (a.clone() * (t - t0 - t_ramp)).exp() * &top
        }
    };
    let tyre = |z: &DVector<f64>| kt * (z[4] - z[1]) + ct * (z[5] - z[3]);
    let mut errors = Vec::new();
    let mut peak = 0.0_f64;
    for (dt, stride) in [(1e-2, 1), (5e-3, 2), (2.5e-3, 4)] {
        let (summary, h) = simulate(&step_scenario(vehicle.clone(), dt));
        let w = summary.static_axle_load[0];
        // Every 10 ms, the same instants in each run.
        let reference = |t: f64| w + tyre(&state(t));
        let every: Vec<f64> = h
            .time
            .iter()
            .step_by(stride)
            .map(|&t| reference(t))
            .collect();
        peak = every.iter().map(|f| (f - w).abs()).fold(peak, f64::max);
        errors.push(force_error(&h, stride, reference));
    }
    assert!(peak > 1000.0, "the step excites the vehicle: {peak} N");
    assert!(
        errors[2] < 1e-2 * peak,
        "{errors:?} against a peak of {peak} N"
    );
    for pair in errors.windows(2) {
        let rate = pair[0] / pair[1];
        assert!((3.0..5.0).contains(&rate), "{errors:?}: ratio {rate}");
    }
}

#[test]
fn a_cosine_bump_has_its_formula_height_and_slope() {
    // Without a window: r = H/2 (1 - cos 2π u / L), r' = π H / L sin 2π u / L on [x, x + L].
    let (x0, l, hb) = (2.0, 0.6, 0.05);
    let bump = json!({"kind": "bump", "x": x0, "length": l, "height": hb});
    let formula = |x: f64| {
        let u = x - x0;
        if (0.0..=l).contains(&u) {
            let arg = 2.0 * PI * u / l;
            (0.5 * hb * (1.0 - arg.cos()), PI * hb / l * arg.sin())
        } else {
            (0.0, 0.0)
        }
    };
    let events = events_of(json!({"events": [bump.clone()], "envelope_length": 0.0}));
    let profile = events.add_to(None, -5.0, 10.0);
    assert!(
        profile.h <= l / 32.0,
        "the grid resolves the bump: {}",
        profile.h
    );
    for i in 0..=600 {
        let x = x0 - 0.1 + i as f64 * (l + 0.2) / 600.0;
        let (r, dr) = formula(x);
        assert!((events.eval(x).0 - r).abs() < 1e-15 && (events.eval(x).1 - dr).abs() < 1e-13);
        // Between the grid's nodes, the cubic Hermite lookup.
        let (pr, pdr) = profile.eval(x);
        assert!((pr - r).abs() < 2e-3 * hb, "{x}: {pr} vs {r}");
        assert!((pdr - dr).abs() < 2e-2 * PI * hb / l, "{x}: {pdr} vs {dr}");
    }
    // Through the simulator: the road under the tyre of a crossing.
    let (_, h) = simulate(&json!({"vehicle": {"kind": "sprung_mass", "mass": 5000.0,
        "stiffness": 1e6, "damping": 1e4}, "speed": 10.0,
        "road": {"events": [bump.clone()], "envelope_length": 0.0},
        "solver": {"time_step": 1e-3}}));
    for (x, r) in positions(&h, 10.0, 10.0).into_iter().zip(&h.road[0]) {
        assert!((r - formula(x).0).abs() < 2e-3 * hb, "{x}: {r}");
    }
    // Through a window a: the average of the formula over [x - a/2, x + a/2], by quadrature.
    let a = 0.24;
    let events = events_of(json!({"events": [bump], "envelope_length": a}));
    for i in 0..=100 {
        let x = x0 - 0.2 + i as f64 * (l + 0.4) / 100.0;
        let mean = simpson(|s| formula(s).0, x - 0.5 * a, x + 0.5 * a, 2000) / a;
        let mean_slope = simpson(|s| formula(s).1, x - 0.5 * a, x + 0.5 * a, 2000) / a;
        let (r, dr) = events.eval(x);
        assert!((r - mean).abs() < 1e-9, "{x}: {r} vs {mean}");
        assert!((dr - mean_slope).abs() < 1e-8, "{x}: {dr} vs {mean_slope}");
    }
}

#[test]
fn a_ramp_is_the_integral_of_its_constant_slope() {
    let (x0, l, hr) = (-10.0, 5.0, -0.03);
    let ramp = json!({"kind": "ramp", "x": x0, "length": l, "height": hr});
    for a in [0.0, 0.24] {
        let events = events_of(json!({"events": [ramp.clone()], "envelope_length": a}));
        // The slope is H / L along the ramp, away from its corners and their window.
        for x in [x0 + 0.2, x0 + 2.5, x0 + l - 0.2] {
            assert!((events.eval(x).1 - hr / l).abs() < 1e-15, "{a}: {x}");
        }
        assert_eq!(events.eval(x0 - 0.2).1, 0.0);
        assert_eq!(events.eval(x0 + l + 0.2), (hr, 0.0));
        // The height is the integral of the slope from before the ramp (Simpson's rule on
        // the slope alone, in pieces between the corners and the window's edges about them).
        let corners = [
            x0 - 0.5 * a,
            x0,
            x0 + 0.5 * a,
            x0 + l - 0.5 * a,
            x0 + l,
            x0 + l + 0.5 * a,
        ];
        for i in 0..=50 {
            let x = x0 - 1.0 + i as f64 * (l + 2.0) / 50.0;
            let integral = gauss_split(|s| events.eval(s).1, x0 - 1.0, x, &corners, 200);
            assert!(
                (events.eval(x).0 - integral).abs() < 1e-9 * hr.abs(),
                "{a}: {x}"
            );
        }
        // Without a window the height is H clamp((x - x0) / L, 0, 1).
        if a == 0.0 {
            for x in [x0 - 1.0, x0, x0 + 1.7, x0 + l, x0 + l + 3.0] {
                let exact = hr * ((x - x0) / l).clamp(0.0, 1.0);
                assert!((events.eval(x).0 - exact).abs() < 1e-15, "{x}");
            }
        }
    }
}

#[test]
fn events_on_a_measured_profile_add_exactly() {
    // A measured profile alone and with a step, a ramp and a bump, all seen through the same
    // window: the road under the tyre of the second is the first's plus the events', at every
    // step; the events' part is the window's average of their formulas, by quadrature.
    let a = 0.24;
    let x: Vec<f64> = (0..=120).map(|i| -15.0 + i as f64 * 0.5).collect();
    let r: Vec<f64> = x
        .iter()
        .map(|x| 0.004 * (0.7 * x).sin() + 0.001 * x.cos())
        .collect();
    let (step, ramp, bump) = ((0.0, 0.02), (-8.0, 4.0, -0.01), (20.0, 0.4, 0.015));
    let raw = |s: f64| {
        let mut v = 0.0;
        if s > step.0 {
            v += step.1;
        }
        v += ramp.2 * ((s - ramp.0) / ramp.1).clamp(0.0, 1.0);
        let u = s - bump.0;
        if (0.0..=bump.1).contains(&u) {
            v += 0.5 * bump.2 * (1.0 - (2.0 * PI * u / bump.1).cos());
        }
        v
    };
    let doc = |events: Value| {
        json!({"vehicle": {"kind": "quarter_car", "sprung_mass": 4000.0, "unsprung_mass": 500.0,
            "suspension_stiffness": 4e5, "suspension_damping": 1e4, "tyre_stiffness": 2e6,
            "tyre_damping": 1e3}, "speed": 15.0, "approach": 12.0,
            "road": {"profile": {"x": x, "r": r}, "envelope_length": a, "events": events},
            "solver": {"time_step": 1e-3}})
    };
    let (_, alone) = simulate(&doc(json!([])));
    let (_, with) = simulate(&doc(json!([
        {"kind": "step", "x": step.0, "height": step.1},
        {"kind": "ramp", "x": ramp.0, "length": ramp.1, "height": ramp.2},
        {"kind": "bump", "x": bump.0, "length": bump.1, "height": bump.2},
    ])));
    assert_eq!(alone.time, with.time);
    let xs = positions(&with, 12.0, 15.0);
    let mut largest = 0.0_f64;
    let breaks = [step.0, ramp.0, ramp.0 + ramp.1, bump.0, bump.0 + bump.1];
    for ((x, r0), r1) in xs.iter().zip(&alone.road[0]).zip(&with.road[0]) {
        let events = gauss_split(raw, x - 0.5 * a, x + 0.5 * a, &breaks, 400) / a;
        // The cubic lookup between grid nodes: close to the formula, but for the two corners
        // of the averaged step, which it rounds over the cells beside them (0.0125 m here).
        // Elsewhere within 2.5e-4 of the step.
        let corner = (x - step.0).abs() - 0.5 * a;
        let tolerance = if corner.abs() < 0.04 {
            1e-2 * step.1
        } else {
            5e-6
        };
        assert!(
            (r1 - r0 - events).abs() < tolerance,
            "{x}: {} vs {events}",
            r1 - r0
        );
        largest = largest.max(events.abs());
    }
    assert!(largest > 0.015, "the crossing meets the events: {largest}");
}

#[test]
fn runs_over_a_random_road_with_events_in_lanes_equal_runs_alone() {
    let doc = json!({"bridge": {"modes": 5}, "speed": 25.0,
        "road": {"class": "B", "events": [{"kind": "step", "x": 0.0, "height": 0.02},
                                          {"kind": "bump", "x": 20.0, "length": 1.0,
                                           "height": -0.01}]},
        "solver": {"time_step": 1e-3}});
    let s = SimulationScenario::from_value(&doc, "").expect("valid scenario");
    let sim = Simulator::new(&s).expect("prepares");
    let n = 710;
    let variates: Vec<(Vec<f64>, Vec<f64>)> = (0..3)
        .map(|j| {
            let u = (0..n)
                .map(|k| 1.0 + (0.37 * k as f64 + j as f64).sin().abs())
                .collect();
            let p = (0..n).map(|k| (1.93 * k as f64) % (2.0 * PI)).collect();
            (u, p)
        })
        .collect();
    let roads: Vec<RoadInput<'_>> = variates
        .iter()
        .map(|(u, p)| RoadInput::Variates {
            rayleigh: u,
            phases: p,
        })
        .collect();
    let lanes = sim.simulate_lanes(25.0, &roads);
    for (lane, road) in lanes.into_iter().zip(&roads) {
        let alone = sim.simulate(25.0, *road).expect("runs");
        let lane = lane.expect("runs");
        assert_eq!(
            lane.dif_displacement.to_bits(),
            alone.dif_displacement.to_bits()
        );
        assert_eq!(lane.dif_strain.to_bits(), alone.dif_strain.to_bits());
        assert_eq!(
            lane.max_acceleration.to_bits(),
            alone.max_acceleration.to_bits()
        );
    }
}

#[test]
fn a_road_without_events_is_the_road_it_was() {
    for road in [
        json!({"class": "A", "seed": 4}),
        json!({"profile": {"x": [-20.0, 0.0, 30.0, 60.0], "r": [0.0, 0.01, -0.005, 0.0]}}),
    ] {
        let mut with = road.clone();
        with["events"] = json!([]);
        let doc = |road: &Value| json!({"bridge": {"modes": 5}, "speed": 20.0, "road": road});
        let (a, ha) = simulate(&doc(&road));
        let (b, hb) = simulate(&doc(&with));
        assert_eq!(a.dif_displacement.to_bits(), b.dif_displacement.to_bits());
        assert_eq!(a.dif_strain.to_bits(), b.dif_strain.to_bits());
        assert_eq!(a.time_step.to_bits(), b.time_step.to_bits());
        assert_eq!(ha.road, hb.road);
    }
    // And a level road whose list of events is empty is the smooth road.
    let level = json!({"road": {"events": []}, "speed": 20.0});
    let s = ScenarioDocument::from_value(&level, "").expect("valid");
    assert!(matches!(Road::new(s.scenario.road()), Road::Smooth));
}

#[test]
fn a_joint_step_raises_the_dynamic_amplification() {
    // The paper's truck onto Pirton Lane over a 20 mm step at the entry joint: the impact adds
    // to the smooth road's amplification (the step's rate, v H / a, drives the tyres).
    let doc = |road: Value| json!({"bridge": {"modes": 10}, "speed": 25.0, "road": road});
    let (smooth, _) = simulate(&doc(Value::Null));
    let (joint, _) = simulate(&doc(json!({"events": [{"kind": "step", "x": 0.0,
                                                        "height": 0.02}]})));
    assert!(
        joint.dif_displacement > smooth.dif_displacement,
        "{} vs {}",
        joint.dif_displacement,
        smooth.dif_displacement
    );
    assert!(joint.peak_tyre_force[0] > smooth.peak_tyre_force[0]);
}

#[test]
fn bad_events_are_named_with_their_allowed_range() {
    let cases = [
        (
            json!({"events": [{"kind": "step", "x": 0.0, "height": 0.7}]}),
            "road.events[0].height: must be a finite number in [-0.5, 0.5] m, got 0.7",
        ),
        (
            json!({"events": [{"kind": "ramp", "x": 0.0, "height": 0.01}]}),
            "road.events[0].length: is required for a ramp or a bump: a finite number in \
             [0.05, 1000] m",
        ),
        (
            json!({"class": "A", "events": [{"kind": "bump", "x": 0.0, "length": 0.01,
                                             "height": 0.01}]}),
            "road.events[0].length: must be a finite number in [0.05, 1000] m, got 0.01",
        ),
        (
            json!({"events": [{"kind": "step", "x": 0.0, "length": 1.0, "height": 0.01}]}),
            "road.events[0].length: a step has no length",
        ),
        (
            json!({"events": [{"kind": "bump", "x": 2e5, "length": 1.0, "height": 0.01}]}),
            "road.events[0].x: must be a finite number in [-100000, 100000] m, got 200000",
        ),
        (
            json!({"profile": {"x": [0.0, 1.0], "r": [0.0, 0.0]},
                   "events": [{"kind": "ramp", "x": 0.0, "length": 1.0, "height": 0.01},
                              {"kind": "step", "x": 0.0, "height": 0.01}]}),
            "road.envelope_length: must be positive on a road with a step (road.events[1])",
        ),
        (
            json!({"events": [{"kind": "jump", "x": 0.0, "height": 0.01}]}),
            "road.events[0].kind",
        ),
    ];
    for (road, expected) in cases {
        let errors = road_errors(road.clone());
        assert!(errors.contains(expected), "{road}: {errors}");
    }
    let many: Vec<Value> = (0..101)
        .map(|i| json!({"kind": "bump", "x": i as f64, "length": 0.5, "height": 0.01}))
        .collect();
    let errors = road_errors(json!({"events": many}));
    assert!(
        errors.contains("road.events: must hold at most 100 events, got 101"),
        "{errors}"
    );
    // Inside a study the paths carry the study's prefix.
    let doc = json!({"road": {"class": "A", "events": [{"kind": "step", "x": 0.0,
                                                         "height": -0.9}]}});
    let errors = ScenarioDocument::from_value(&doc, "model.scenario")
        .expect_err("a bad height")
        .to_string();
    assert!(
        errors.contains("model.scenario.road.events[0].height"),
        "{errors}"
    );
}
