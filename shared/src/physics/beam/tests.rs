//! The beam's modes against closed forms and a second method (docs/physics.md §7).

use super::BeamModel;
use crate::scenario::BridgeSpec;
use std::f64::consts::PI;

const EI: f64 = 1.26e11;
const MU: f64 = 12_000.0;

fn beam(doc: serde_json::Value) -> (BridgeSpec, BeamModel) {
    let spec = BridgeSpec::from_value(&doc, "").unwrap();
    let model = BeamModel::new(spec.beam().unwrap(), spec.modes()).unwrap();
    (spec, model)
}

fn omegas(doc: serde_json::Value) -> Vec<f64> {
    beam(doc).1.modes.iter().map(|m| m.omega).collect()
}

/// `(lambda / L)^2 sqrt(EI / mu)` for a span `l` (m) and frequency parameter `lambda = beta L`.
fn omega_of(lambda: f64, l: f64) -> f64 {
    (lambda / l).powi(2) * (EI / MU).sqrt()
}

#[test]
fn simply_supported_frequencies_converge_from_above_at_fourth_order() {
    // omega_j = (j pi / L)^2 sqrt(EI / mu) (docs/physics.md §1). Consistent-mass Hermite
    // elements are a Rayleigh–Ritz model: every frequency lies above the exact one, and the
    // error falls as h^4 (16 times per halving of h).
    let l = 40.0;
    let mut last = [0.0; 4];
    for (round, elements) in [10, 20, 40].into_iter().enumerate() {
        let w = omegas(serde_json::json!({"kind": "beam", "spans": [l], "modes": 4,
            "elements_per_span": elements}));
        for j in 0..4 {
            let exact = omega_of((j as f64 + 1.0) * PI, l);
            let err = (w[j] - exact) / exact;
            assert!(
                err > 0.0,
                "mode {j} with {elements} elements below the exact one"
            );
            if round > 0 {
                assert!(last[j] / err > 14.0, "mode {j}: {} then {err}", last[j]);
            }
            last[j] = err;
        }
    }
    // (k h)^4 / 1440 = 2.6e-8 for the first mode on 40 elements.
    assert!(last[0] < 3e-8 && last[3] < 2e-5, "{last:?}");
}

#[test]
fn clamped_clamped_frequencies_match_the_closed_form() {
    // cos(beta L) cosh(beta L) = 1: beta L = 4.730041, 7.853205, 10.995608, 14.137165.
    let l = 30.0;
    let w = omegas(serde_json::json!({"kind": "beam", "spans": [l], "modes": 4,
        "supports": ["clamped", "clamped"], "elements_per_span": 40}));
    for (w, lambda) in w
        .iter()
        .zip([4.730_040_745, 7.853_204_624, 10.995_607_838, 14.137_165_491])
    {
        let exact = omega_of(lambda, l);
        assert!((w - exact).abs() / exact < 2e-5, "{w} vs {exact}");
    }
}

/// Roots `lambda = beta L` in `(lo, hi)` of the exact frequency equation of `spans` equal
/// continuous spans on pinned supports, by the dynamic stiffness method (a second method: no
/// elements). The rotations at the supports are the unknowns; a span with both ends held in
/// deflection relates its end moments to its end rotations by `(EI / L) [[F1, F2], [F2, F1]]`
/// with `F1 = lambda (sin cosh - cos sinh) / d`, `F2 = lambda (sinh - sin) / d`,
/// `d = 1 - cos cosh`. Multiplied through by `d` the determinant has no poles, at the price of
/// spurious roots where `d = 0` (the clamped–clamped span's frequencies), which are dropped.
fn continuous_roots(spans: usize, lo: f64, hi: f64) -> Vec<f64> {
    let det = |l: f64| {
        let g1 = l * (l.sin() * l.cosh() - l.cos() * l.sinh());
        let g2 = l * (l.sinh() - l.sin());
        let n = spans + 1;
        let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
        for s in 0..spans {
            a[(s, s)] += g1;
            a[(s + 1, s + 1)] += g1;
            a[(s, s + 1)] += g2;
            a[(s + 1, s)] += g2;
        }
        a.determinant() / l.cosh().powi(n as i32)
    };
    let steps = 20_000;
    let h = (hi - lo) / steps as f64;
    let mut roots = Vec::new();
    for i in 0..steps {
        let (mut a, mut b) = (lo + i as f64 * h, lo + (i + 1) as f64 * h);
        if det(a) * det(b) >= 0.0 {
            continue;
        }
        for _ in 0..80 {
            let m = 0.5 * (a + b);
            if det(a) * det(m) <= 0.0 {
                b = m;
            } else {
                a = m;
            }
        }
        let r = 0.5 * (a + b);
        if (1.0 - r.cos() * r.cosh()).abs() / r.cosh() > 1e-6 {
            roots.push(r);
        }
    }
    roots
}

#[test]
fn continuous_beams_match_the_dynamic_stiffness_method() {
    // Two equal spans: pi, 3.9266, 2 pi, 7.0686; three: pi, 3.5564, 4.2975, 2 pi, 6.7076, 7.4295.
    let l = 25.0;
    for spans in [2, 3] {
        let exact = continuous_roots(spans, 0.5, 7.6);
        assert_eq!(exact.len(), 2 * spans, "{exact:?}");
        let w = omegas(serde_json::json!({"kind": "beam", "spans": vec![l; spans],
            "modes": exact.len(), "elements_per_span": 20}));
        for (w, lambda) in w.iter().zip(&exact) {
            let reference = omega_of(*lambda, l);
            assert!(
                (w - reference).abs() / reference < 1e-4,
                "{spans} spans: {w} vs {reference}"
            );
        }
    }
    let two = continuous_roots(2, 0.5, 7.6);
    assert!(
        (two[1] - 3.9266).abs() < 1e-4 && (continuous_roots(3, 0.5, 4.0)[1] - 3.5564).abs() < 1e-4
    );
}

#[test]
fn damage_lowers_the_frequency_as_the_rayleigh_quotient_says() {
    // A loss `d` of EI on [a, b] changes omega_1² by -d EI ∫_a^b (phi'')² dx to first order
    // (the Rayleigh quotient of the undamaged mode, phi = sqrt(2 / (mu L)) sin(pi x / L)). That
    // quotient bounds the damaged omega_1² from above, so the true drop is at least the
    // predicted one, and their gap is of second order in d.
    let l = 40.0;
    let (a, b) = (16.0, 22.0);
    let intact = omegas(serde_json::json!({"kind": "beam", "spans": [l], "modes": 1,
        "elements_per_span": 40}))[0];
    let k = PI / l;
    let integral =
        0.5 * (b - a) - (2.0 * k * b).sin() / (4.0 * k) + (2.0 * k * a).sin() / (4.0 * k);
    let gap = |d: f64| {
        let damaged = omegas(serde_json::json!({"kind": "beam", "spans": [l], "modes": 1,
            "elements_per_span": 40, "damage": [{"from": a, "to": b, "stiffness_loss": d}]}))[0];
        let drop = d * EI * k.powi(4) * 2.0 / (MU * l) * integral;
        (intact * intact - damaged * damaged - drop) / drop
    };
    let (big, small) = (gap(0.04), gap(0.01));
    assert!(big > 0.0 && small > 0.0, "{big}, {small}");
    assert!(small < 0.01, "{small}");
    assert!((3.0..5.0).contains(&(big / small)), "{big} / {small}");
}

#[test]
fn corrected_static_response_is_the_beams_at_every_load_position() {
    // One span: the static correction makes the 3-mode mid-span response the beam formulas
    // (docs/physics.md §5) under a load anywhere, as the closed-form bridge's does.
    let (spec, model) = beam(
        serde_json::json!({"kind": "beam", "spans": [40.0], "modes": 3,
        "elements_per_span": 20}),
    );
    let bridge = crate::physics::bridge::Bridge::new(&spec);
    let node = model.mesh.mid_node(0);
    assert!((model.mesh.node_x(node) - 20.0).abs() < 1e-12);
    for x in [0.0, 1.3, 9.99, 17.5, 20.0, 21.0, 33.3, 40.0] {
        let (u, e) = bridge.static_midspan(&[x], &[1.0]);
        let (exact_u, exact_e) = crate::physics::bridge::exact_midspan(40.0, EI, 1.0, x);
        assert!(
            (-u - exact_u).abs() < 1e-9 * 40f64.powi(3) / (48.0 * EI),
            "u at {x}"
        );
        assert!(
            (e - exact_e).abs() < 1e-9 * 10.0 / EI,
            "e at {x}: {e} vs {exact_e}"
        );
    }
}

#[test]
fn hogging_over_the_support_of_two_spans_is_the_three_moment_equation() {
    // Two equal spans L under a unit load at a from the left end: the support moment is
    // -a (L² - a²) / (4 L²) (the three-moment equation), the strain c M / EI; the corrected
    // modal response gives it at every position, the plain one does not.
    let l = 20.0;
    let (_, model) = beam(
        serde_json::json!({"kind": "beam", "spans": [l, l], "modes": 2,
        "elements_per_span": 20}),
    );
    let node = model.mesh.support_node(1);
    let (phi, strain) = model.section(node, 1.0);
    let residual = model.residual(node, 1.0, &phi, &strain);
    let mut plain_worst: f64 = 0.0;
    for a in [2.0, 7.5, 10.0, 13.0, 19.0, 19.9] {
        let exact = -a * (l * l - a * a) / (4.0 * l * l) / EI;
        let mut modal = 0.0;
        model.table.at(a, 2, |j, p, _| {
            modal -= strain[j] * p / model.modes[j].omega.powi(2);
        });
        let corrected = modal + residual.at(a).1;
        assert!(
            (corrected - exact).abs() < 1e-9 * l / EI,
            "a = {a}: {corrected} vs {exact}"
        );
        // Mirror image: the same load on the second span.
        let mut mirrored = 0.0;
        model.table.at(2.0 * l - a, 2, |j, p, _| {
            mirrored -= strain[j] * p / model.modes[j].omega.powi(2);
        });
        let mirrored = mirrored + residual.at(2.0 * l - a).1;
        assert!((mirrored - exact).abs() < 1e-9 * l / EI);
        plain_worst = plain_worst.max((modal - exact).abs() / exact.abs());
    }
    assert!(
        plain_worst > 0.05,
        "the plain 2-mode moment is {plain_worst} off"
    );
}
