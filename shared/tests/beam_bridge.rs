//! docs/physics.md §7: the finite-element beam bridge (§1.1) against the closed-form span and an
//! independent modal solution of a two-span beam.

use serde_json::{json, Value};
use std::f64::consts::PI;
use vbi_shared::physics::recorder::TimeHistory;
use vbi_shared::physics::{RoadInput, RunSummary, Simulator};
use vbi_shared::scenario::SimulationScenario;

const EI: f64 = 1.26e11;
const MU: f64 = 12_000.0;

fn simulate(doc: Value) -> (RunSummary, TimeHistory) {
    let s = SimulationScenario::from_value(&doc, "").expect("valid scenario");
    let sim = Simulator::new(&s).expect("prepares");
    sim.simulate_with_history(s.speed().get(), RoadInput::Scenario)
        .expect("runs")
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs())
}

#[test]
fn one_span_beam_equals_the_closed_form_bridge() {
    // The paper's truck at 25 m/s over a class A road on Pirton Lane, 5 modes, both schemes:
    // 200 Hermite elements reproduce the sine modes, and every output agrees to 1e-6.
    for scheme in ["coupled", "staggered"] {
        for correction in [true, false] {
            let doc = |bridge: Value| {
                json!({"bridge": bridge, "speed": 25.0, "road": {"class": "A", "seed": 3},
                       "solver": {"time_step": 1e-3, "scheme": scheme}})
            };
            let (closed, _) = simulate(doc(json!({"modes": 5, "static_correction": correction})));
            let (beam, _) = simulate(doc(json!({"kind": "beam", "spans": [40.0], "modes": 5,
                "elements_per_span": 200, "static_correction": correction})));
            assert_eq!(closed.steps, beam.steps);
            for (name, a, b) in [
                (
                    "dif_displacement",
                    closed.dif_displacement,
                    beam.dif_displacement,
                ),
                ("dif_strain", closed.dif_strain, beam.dif_strain),
                (
                    "acceleration",
                    closed.normalized_acceleration,
                    beam.normalized_acceleration,
                ),
                ("max_deflection", closed.max_deflection, beam.max_deflection),
                (
                    "static_deflection",
                    closed.static_deflection,
                    beam.static_deflection,
                ),
                ("max_strain", closed.max_strain, beam.max_strain),
                ("static_strain", closed.static_strain, beam.static_strain),
                ("min_tyre_force", closed.min_tyre_force, beam.min_tyre_force),
            ] {
                assert!(
                    close(a, b, 1e-6),
                    "{scheme}, correction {correction}: {name} {a} vs {b}"
                );
            }
        }
    }
}

/// The exact modes of two equal simply supported continuous spans `l` (m), lowest first, as
/// `(omega, shape, curvature)` over x in [0, 2l], mass-normalised by quadrature. Antisymmetric
/// modes are `sin(k pi x / l)`; symmetric ones are a span pinned at the abutment and clamped over
/// the support, `sin(b x) - (sin(b l) / sinh(b l)) sinh(b x)` with `tan(b l) = tanh(b l)`,
/// mirrored.
type Shape = Box<dyn Fn(f64) -> f64>;
fn two_span_modes(l: f64, count: usize) -> Vec<(f64, Shape, Shape)> {
    let c = (EI / MU).sqrt();
    let mut modes: Vec<(f64, Shape, Shape)> = Vec::new();
    for k in 1..=count {
        let kw = k as f64 * PI / l;
        modes.push((
            kw * kw * c,
            Box::new(move |x: f64| (kw * x).sin()),
            Box::new(move |x: f64| -kw * kw * (kw * x).sin()),
        ));
        // tan(b l) = tanh(b l) has one root in (k pi, k pi + pi / 2).
        let g = |z: f64| (z.sin() * z.cosh() - z.cos() * z.sinh()) / z.cosh();
        let (mut a, mut b) = (k as f64 * PI + 1e-9, k as f64 * PI + PI / 2.0 - 1e-9);
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if g(a) * g(m) <= 0.0 {
                b = m;
            } else {
                a = m;
            }
        }
        let bw = 0.5 * (a + b) / l;
        let r = (bw * l).sin() / (bw * l).sinh();
        let half = move |x: f64| (bw * x).sin() - r * (bw * x).sinh();
        let half2 = move |x: f64| -bw * bw * (bw * x).sin() - r * bw * bw * (bw * x).sinh();
        let mirror =
            move |f: &dyn Fn(f64) -> f64, x: f64| if x <= l { f(x) } else { f(2.0 * l - x) };
        modes.push((
            bw * bw * c,
            Box::new(move |x| mirror(&half, x)),
            Box::new(move |x| mirror(&half2, x)),
        ));
    }
    modes.sort_by(|a, b| a.0.total_cmp(&b.0));
    modes.truncate(count);
    // Mass-normalise: mu ∫ phi² dx = 1 (Simpson, 4000 intervals).
    modes
        .into_iter()
        .map(|(w, f, f2)| {
            let n = 4000;
            let h = 2.0 * l / n as f64;
            let s: f64 = (0..=n)
                .map(|i| {
                    let weight = if i == 0 || i == n {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    weight * f(i as f64 * h).powi(2)
                })
                .sum::<f64>()
                * h
                / 3.0;
            let scale = 1.0 / (MU * s).sqrt();
            (
                w,
                Box::new(move |x| scale * f(x)) as Shape,
                Box::new(move |x| scale * f2(x)) as Shape,
            )
        })
        .collect()
}

/// The two-span beam's static mid-span-1 deflection (m, downward) and moment (N m, sagging
/// positive) under a downward force `p` at `x` (beam formulas and the three-moment equation).
fn two_span_static(l: f64, p: f64, x: f64) -> (f64, f64) {
    if !(0.0..=2.0 * l).contains(&x) {
        return (0.0, 0.0);
    }
    let a = if x <= l { x } else { 2.0 * l - x };
    let support = -p * a * (l * l - a * a) / (4.0 * l * l);
    let (mut u, mut m) = (support * l * l / (16.0 * EI), support / 2.0);
    if x <= l {
        let s = x.min(l - x);
        u += p * s * (3.0 * l * l - 4.0 * s * s) / (48.0 * EI);
        m += p * s / 2.0;
    }
    (u, m)
}

/// An independent modal solution of a force `p` (N) crossing two spans `l` at `v` (m/s), undamped,
/// from rest: each exact mode integrated by RK4 on a step of `dt / 20`, and the mode-acceleration
/// method's exact static part. Mid-span-1 deflection (m, downward) and strain (c = 1 m) at
/// every `dt` (s).
fn reference(l: f64, p: f64, v: f64, dt: f64, steps: usize) -> (Vec<f64>, Vec<f64>) {
    let modes = two_span_modes(l, 16);
    let (mut u, mut e) = (vec![0.0; steps + 1], vec![0.0; steps + 1]);
    let sub = 20;
    let h = dt / sub as f64;
    for (w, phi, curv) in &modes {
        let force = |t: f64| {
            let x = v * t;
            if (0.0..=2.0 * l).contains(&x) {
                -p * phi(x)
            } else {
                0.0
            }
        };
        let (mut q, mut qd) = (0.0, 0.0);
        let (mid, mid2) = (phi(l / 2.0), curv(l / 2.0));
        for n in 0..=steps {
            let t = n as f64 * dt;
            let quasi = force(t) / (w * w);
            // Dynamic minus quasi-static, the static part added exactly below.
            u[n] -= (q - quasi) * mid;
            e[n] += (q - quasi) * mid2;
            for s in 0..sub {
                let t0 = t + s as f64 * h;
                let acc = |t: f64, q: f64| force(t) - w * w * q;
                let (k1q, k1v) = (qd, acc(t0, q));
                let (k2q, k2v) = (qd + 0.5 * h * k1v, acc(t0 + 0.5 * h, q + 0.5 * h * k1q));
                let (k3q, k3v) = (qd + 0.5 * h * k2v, acc(t0 + 0.5 * h, q + 0.5 * h * k2q));
                let (k4q, k4v) = (qd + h * k3v, acc(t0 + h, q + h * k3q));
                q += h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
                qd += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            }
        }
    }
    for n in 0..=steps {
        let (su, sm) = two_span_static(l, p, v * n as f64 * dt);
        u[n] += su;
        e[n] += sm / EI;
    }
    (u, e)
}

#[test]
fn moving_force_on_two_spans_matches_an_independent_modal_solution() {
    let (l, p, v, dt) = (20.0, 1e5, 20.0, 2e-4);
    let run = |modes: usize, correction: bool| {
        simulate(json!({
            "bridge": {"kind": "beam", "spans": [l, l], "modes": modes, "damping_ratio": 0.0,
                       "elements_per_span": 20, "static_correction": correction},
            "vehicle": {"kind": "moving_forces", "axles": [{"load": p, "offset": 0.0}]},
            "speed": v, "approach": 0.0, "solver": {"time_step": dt}}))
        .1
    };
    let first = run(8, true);
    let steps = first.time.len() - 1;
    let (ref_u, ref_e) = reference(l, p, v, dt, steps);
    let peak = |s: &[f64]| s.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let worst = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
            / peak(b)
    };
    // Eight corrected modes: the histories within 0.5 % of the peaks.
    assert!(
        worst(&first.deflection, &ref_u) < 5e-3,
        "{}",
        worst(&first.deflection, &ref_u)
    );
    assert!(
        worst(&first.strain, &ref_e) < 5e-3,
        "{}",
        worst(&first.strain, &ref_e)
    );
    // Fewer modes: the correction always helps the strain, and the plain strain converges.
    let mut last_plain = f64::INFINITY;
    for modes in [2, 4, 8] {
        let (plain, corrected) = (run(modes, false), run(modes, true));
        let (ep, ec) = (
            worst(&plain.strain, &ref_e),
            worst(&corrected.strain, &ref_e),
        );
        assert!(ec < ep, "{modes} modes: corrected {ec} vs plain {ep}");
        assert!(
            ep < last_plain,
            "{modes} modes: plain {ep} after {last_plain}"
        );
        last_plain = ep;
        let peak_corrected = peak(&corrected.deflection);
        assert!(
            close(peak_corrected, peak(&ref_u), 1e-2),
            "{modes}: {peak_corrected}"
        );
    }
}

#[test]
fn two_moving_forces_are_the_sum_of_each_alone() {
    // Linearity of the beam bridge: the history under two forces is the sum of their histories.
    let run = |axles: Value| {
        simulate(json!({
            "bridge": {"kind": "beam", "spans": [18.0, 24.0, 18.0], "modes": 6,
                       "elements_per_span": 12, "damage": [{"from": 28.0, "to": 31.0,
                       "stiffness_loss": 0.3}]},
            "vehicle": {"kind": "moving_forces", "axles": axles},
            "speed": 22.0, "solver": {"time_step": 1e-3}}))
        .1
    };
    let both = run(json!([{"load": 1e5, "offset": 0.0}, {"load": 2.5e5, "offset": 7.0}]));
    // Each force alone, the other as a vanishing load at the same place (the same run length).
    let first = run(json!([{"load": 1e5, "offset": 0.0}, {"load": 1e-9, "offset": 7.0}]));
    let second = run(json!([{"load": 1e-9, "offset": 0.0}, {"load": 2.5e5, "offset": 7.0}]));
    let scale = both.deflection.iter().cloned().fold(0.0, f64::max);
    let strain_scale = both.strain.iter().map(|e| e.abs()).fold(0.0, f64::max);
    for i in 0..both.time.len() {
        let sum = first.deflection[i] + second.deflection[i];
        assert!((both.deflection[i] - sum).abs() < 1e-9 * scale, "step {i}");
        let sum_e = first.strain[i] + second.strain[i];
        assert!(
            (both.strain[i] - sum_e).abs() < 1e-9 * strain_scale,
            "strain {i}"
        );
    }
}

/// The two-span beam's static deflection (m, downward) and moment (N m, sagging positive) at the
/// section `at` (m: the first mid-span `l / 2`, the support `l`, or the second mid-span
/// `3 l / 2`) under a downward force `p` at `x`: the beam formulas, the three-moment equation,
/// and the beam's symmetry.
fn two_span_static_at(l: f64, p: f64, x: f64, at: f64) -> (f64, f64) {
    if !(0.0..=2.0 * l).contains(&x) {
        return (0.0, 0.0);
    }
    if at == l {
        let a = if x <= l { x } else { 2.0 * l - x };
        return (0.0, -p * a * (l * l - a * a) / (4.0 * l * l));
    }
    if at > l {
        return two_span_static(l, p, 2.0 * l - x);
    }
    two_span_static(l, p, x)
}

/// [`reference`] at the section `at` (m): deflection (m, downward) and strain (c = 1 m).
fn reference_at(
    l: f64,
    (p, v): (f64, f64),
    dt: f64,
    steps: usize,
    at: f64,
) -> (Vec<f64>, Vec<f64>) {
    let modes = two_span_modes(l, 16);
    let (mut u, mut e) = (vec![0.0; steps + 1], vec![0.0; steps + 1]);
    let sub = 20;
    let h = dt / sub as f64;
    for (w, phi, curv) in &modes {
        let force = |t: f64| {
            let x = v * t;
            if (0.0..=2.0 * l).contains(&x) {
                -p * phi(x)
            } else {
                0.0
            }
        };
        let (mut q, mut qd) = (0.0, 0.0);
        let (shape, curvature) = (phi(at), curv(at));
        for n in 0..=steps {
            let t = n as f64 * dt;
            let quasi = force(t) / (w * w);
            u[n] -= (q - quasi) * shape;
            e[n] += (q - quasi) * curvature;
            for s in 0..sub {
                let t0 = t + s as f64 * h;
                let acc = |t: f64, q: f64| force(t) - w * w * q;
                let (k1q, k1v) = (qd, acc(t0, q));
                let (k2q, k2v) = (qd + 0.5 * h * k1v, acc(t0 + 0.5 * h, q + 0.5 * h * k1q));
                let (k3q, k3v) = (qd + 0.5 * h * k2v, acc(t0 + 0.5 * h, q + 0.5 * h * k2q));
                let (k4q, k4v) = (qd + h * k3v, acc(t0 + h, q + h * k3q));
                q += h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
                qd += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            }
        }
    }
    for n in 0..=steps {
        let (su, sm) = two_span_static_at(l, p, v * n as f64 * dt, at);
        u[n] += su;
        e[n] += sm / EI;
    }
    (u, e)
}

/// A force `p` (N) crossing two spans `l` (m) at `v` (m/s) with `modes` modes, undamped, from
/// the left abutment: its summary and histories at every default section.
fn two_spans(
    l: f64,
    (p, v): (f64, f64),
    modes: usize,
    correction: bool,
) -> (RunSummary, TimeHistory) {
    simulate(json!({
        "bridge": {"kind": "beam", "spans": [l, l], "modes": modes, "damping_ratio": 0.0,
                   "elements_per_span": 20, "static_correction": correction},
        "vehicle": {"kind": "moving_forces", "axles": [{"load": p, "offset": 0.0}]},
        "speed": v, "approach": 0.0, "solver": {"time_step": 1e-4}}))
}

#[test]
fn the_moment_over_the_support_matches_an_independent_modal_solution() {
    // docs/physics.md §5.2: the hogging strain over the interior support of two spans, and the
    // second mid-span, against exact continuous-beam modes plus the three-moment equation (a
    // finer step than at mid-span: Newmark's period error shows more over the support, 0.7 %
    // at 2e-4 s).
    let (l, p, v, dt) = (20.0, 1e5, 20.0, 1e-4);
    let (summary, history) = two_spans(l, (p, v), 8, true);
    let names: Vec<&str> = history.sections.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["mid_span_1", "mid_span_2", "support_1"]);
    let steps = history.time.len() - 1;
    let worst = |a: &[f64], b: &[f64]| {
        let peak = b.iter().map(|v| v.abs()).fold(0.0, f64::max);
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
            / peak
    };
    for (k, at) in [(2, l), (1, 1.5 * l)] {
        let (ref_u, ref_e) = reference_at(l, (p, v), dt, steps, at);
        let s = &history.sections[k];
        assert_eq!(s.x, at);
        let err = worst(&s.strain, &ref_e);
        assert!(err < 5e-3, "{}: strain off by {err} of its peak", s.name);
        if at != l {
            let err = worst(&s.deflection, &ref_u);
            assert!(err < 5e-3, "{}: deflection off by {err}", s.name);
        } else {
            assert!(s.deflection.iter().all(|u| u.abs() < 1e-15));
        }
    }
    // Fewer modes: at the support too the correction always helps, and the plain strain
    // converges.
    let (_, ref_e) = reference_at(l, (p, v), dt, steps, l);
    let mut last_plain = f64::INFINITY;
    for modes in [2, 4, 8] {
        let plain = worst(
            &two_spans(l, (p, v), modes, false).1.sections[2].strain,
            &ref_e,
        );
        let corrected = worst(
            &two_spans(l, (p, v), modes, true).1.sections[2].strain,
            &ref_e,
        );
        assert!(
            corrected < plain,
            "{modes} modes: corrected {corrected} vs plain {plain}"
        );
        assert!(
            plain < last_plain,
            "{modes} modes: plain {plain} after {last_plain}"
        );
        last_plain = plain;
    }
    // The DIF over the support is the hogging extreme over the hogging static extreme.
    let support = &summary.sections[2];
    let least = history.sections[2]
        .strain
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    assert_eq!(support.max_strain, least);
    assert_eq!(support.dif_strain, least / support.static_strain);
    assert!(support.dif_displacement.is_none() && support.normalized_acceleration.is_none());
}

#[test]
fn section_dif_denominators_are_the_beam_theory_static_extremes() {
    // Static extremes over every position of one force, against the beam formulas: over the
    // support the three-moment equation's largest hogging moment, p l / (6 sqrt 3) at
    // a = l / sqrt 3; at each mid-span the largest of the two-span influence line (scanned
    // finely, independently of the code).
    let (l, p) = (20.0, 1e5);
    for modes in [3, 8] {
        let (s, _) = two_spans(l, (p, 20.0), modes, true);
        let support = &s.sections[2];
        let hogging = -p * l / (6.0 * 3f64.sqrt()) / EI;
        assert!(
            close(support.static_strain, hogging, 1e-6),
            "{modes} modes: {} vs {hogging}",
            support.static_strain
        );
        assert!(support.static_deflection.is_none());
        let n = 200_000;
        let (mut u, mut m) = (0.0f64, 0.0f64);
        for i in 0..=n {
            let x = 2.0 * l * i as f64 / n as f64;
            let (du, dm) = two_span_static_at(l, p, x, 1.5 * l);
            (u, m) = (u.max(du), m.max(dm));
        }
        for k in [0, 1] {
            let mid = &s.sections[k];
            let su = mid.static_deflection.expect("a mid-span deflects");
            assert!(
                close(su, u, 1e-6),
                "{modes}: {} deflection {su} vs {u}",
                mid.name
            );
            assert!(close(mid.static_strain, m / EI, 1e-6), "{}", mid.name);
        }
        // The first mid-span section is the bridge's mid-span output.
        let mid = &s.sections[0];
        assert!(close(
            mid.dif_displacement.unwrap(),
            s.dif_displacement,
            1e-12
        ));
        assert!(close(mid.dif_strain, s.dif_strain, 1e-12));
        assert!(close(
            mid.normalized_acceleration.unwrap(),
            s.normalized_acceleration,
            1e-12
        ));
    }
}
