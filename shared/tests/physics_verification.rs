//! docs/physics.md §7: each public verification case against its independent reference.

use serde_json::{json, Value};
use std::f64::consts::PI;
use vbi_shared::physics::{RoadInput, RunSummary, SimulationError, Simulator};
use vbi_shared::scenario::{ScenarioDocument, Speed};

fn simulator(doc: Value, design_speed: f64) -> Simulator {
    let s = ScenarioDocument::from_value(&doc, "").expect("valid scenario");
    let speed = Speed::new(design_speed, "speed").expect("valid speed");
    Simulator::with_design_speed(&s.scenario, speed).expect("prepares")
}

fn run(doc: Value, speed: f64) -> RunSummary {
    simulator(doc, speed)
        .simulate(speed, RoadInput::Scenario)
        .expect("runs")
}

/// Frýba's closed-form modal response to a constant moving force (docs/physics.md §7), deflection at
/// mid-span positive downward, summed over `modes`.
/// A simply supported beam: span (m), mass per length (kg/m), EI (N m²), damping ratio.
#[derive(Clone, Copy)]
struct Beam {
    l: f64,
    mu: f64,
    ei: f64,
    zeta: f64,
}

fn fryba_midspan(t: f64, p: f64, v: f64, beam: &Beam, modes: usize) -> f64 {
    fryba_modes(t, p, v, beam, modes)
        .map(|(j, q)| q * (j as f64 * PI / 2.0).sin())
        .sum()
}

/// The bottom-fibre strain at mid-span (c = 1 m, tension positive) of Frýba's solution:
/// `sum_j c (j pi / L)^2 sin(j pi / 2) q_j`.
fn fryba_midspan_strain(t: f64, p: f64, v: f64, beam: &Beam, modes: usize) -> f64 {
    fryba_modes(t, p, v, beam, modes)
        .map(|(j, q)| (j as f64 * PI / beam.l).powi(2) * (j as f64 * PI / 2.0).sin() * q)
        .sum()
}

/// Frýba's modal amplitudes `(j, q_j(t))` (m at an antinode, downward) for modes 1..=`modes`.
fn fryba_modes(
    t: f64,
    p: f64,
    v: f64,
    beam: &Beam,
    modes: usize,
) -> impl Iterator<Item = (usize, f64)> {
    let Beam { l, mu, ei, zeta } = *beam;
    (1..=modes).map(move |j| {
        let w = (j as f64 * PI / l).powi(2) * (ei / mu).sqrt();
        let om = j as f64 * PI * v / l;
        let f = 2.0 * p / (mu * l);
        let c = zeta * w;
        let wd = (w * w - c * c).sqrt();
        let d = (w * w - om * om).powi(2) + 4.0 * c * c * om * om;
        let q = f / d
            * ((w * w - om * om) * (om * t).sin() - 2.0 * c * om * (om * t).cos()
                + (-c * t).exp()
                    * (2.0 * c * om * (wd * t).cos()
                        + (om / wd) * (2.0 * c * c - (w * w - om * om)) * (wd * t).sin()));
        (j, q)
    })
}

#[test]
fn moving_force_matches_frybas_closed_form_to_a_tenth_of_a_percent() {
    let p = 100e3;
    let beam = Beam {
        l: 40.0,
        mu: 12_000.0,
        ei: 1.26e11,
        zeta: 0.02,
    };
    for v in [15.0, 35.0] {
        let r = run(
            json!({
                "bridge": {"modes": 5, "static_correction": false},
                "vehicle": {"kind": "moving_forces", "axles": [{"load": p, "offset": 0.0}]},
                "approach": 0.0,
                "speed": v
            }),
            v,
        );
        let t_end = beam.l / v;
        let exact = (0..=200_000)
            .map(|i| fryba_midspan(t_end * i as f64 / 200_000.0, p, v, &beam, 5))
            .fold(f64::NEG_INFINITY, f64::max);
        let err = (r.max_deflection - exact).abs() / exact;
        assert!(
            err < 1e-3,
            "v = {v}: {} vs {exact} ({err:e})",
            r.max_deflection
        );
    }
}

#[test]
fn static_correction_converges_the_strain_to_frybas_series_with_five_modes() {
    // A moving force on Pirton Lane at 25 m/s. Frýba's series with 200 terms is the converged
    // strain (its tail beyond 200 modes is below 1e-5 of the total); the simulator with 5 modes
    // and the static correction must match it, the plain 5-mode sum must not.
    let (p, v) = (100e3, 25.0);
    let beam = Beam {
        l: 40.0,
        mu: 12_000.0,
        ei: 1.26e11,
        zeta: 0.02,
    };
    let doc = |correction: bool| {
        json!({
            "bridge": {"modes": 5, "static_correction": correction},
            "vehicle": {"kind": "moving_forces", "axles": [{"load": p, "offset": 0.0}]},
            "approach": 0.0,
            "speed": v
        })
    };
    let (corrected, plain) = (run(doc(true), v), run(doc(false), v));
    let t_end = beam.l / v;
    let points = 40_000;
    let exact = (0..=points)
        .map(|i| fryba_midspan_strain(t_end * i as f64 / points as f64, p, v, &beam, 200))
        .fold(f64::NEG_INFINITY, f64::max);
    let err = |s: f64| (s - exact).abs() / exact;
    assert!(
        err(corrected.max_strain) < 2e-3,
        "corrected {:e} vs {exact:e} ({:e})",
        corrected.max_strain,
        err(corrected.max_strain)
    );
    assert!(
        err(plain.max_strain) > 3e-2,
        "the plain 5-mode strain {:e} should be visibly off {exact:e}",
        plain.max_strain
    );
    // The corrected DIF's reference is the beam formula P L c / (4 EI).
    let static_strain = p * beam.l / (4.0 * beam.ei);
    assert!((corrected.static_strain - static_strain).abs() / static_strain < 1e-6);
    assert!((corrected.dif_strain - exact / static_strain).abs() < 2e-3);
}

#[test]
fn sprung_mass_benchmark() {
    // 25 m beam, 5 750 kg on 1 595 kN/m at 25 m/s, no damping, dt = 1 ms, many modes: minimum
    // mid-span displacement between -4.1855e-4 and -4.1853e-4 m at t = 0.436 s.
    let doc: Value = serde_json::from_str(include_str!("../../examples/scenario-sprung-mass.json"))
        .expect("example parses");
    let r = run(doc, 25.0);
    assert!(
        (4.1853e-4..=4.1855e-4).contains(&r.max_deflection),
        "{:e}",
        r.max_deflection
    );
    assert!(
        (r.max_deflection_time - 0.436).abs() < 0.5e-3,
        "{}",
        r.max_deflection_time
    );
}

#[test]
fn dif_tends_to_one_as_speed_tends_to_zero_for_every_vehicle() {
    let vehicles = [
        json!({"preset": "paper_table2"}),
        json!({"kind": "moving_forces", "axles": [{"load": 1e5, "offset": 0.0}, {"load": 2e5, "offset": 4.0}]}),
        json!({"kind": "sprung_mass", "mass": 20e3, "stiffness": 4e6, "damping": 2e4}),
        json!({"kind": "quarter_car", "sprung_mass": 18e3, "unsprung_mass": 2e3,
               "suspension_stiffness": 2e6, "suspension_damping": 2e4,
               "tyre_stiffness": 8e6, "tyre_damping": 1e4}),
    ];
    for vehicle in vehicles {
        let r = run(
            json!({"vehicle": vehicle, "speed": 0.5, "solver": {"time_step": 0.004}}),
            0.5,
        );
        assert!(
            (r.dif_displacement - 1.0).abs() < 2e-3,
            "{vehicle}: {}",
            r.dif_displacement
        );
        assert!(
            (r.dif_strain - 1.0).abs() < 2e-3,
            "{vehicle}: {}",
            r.dif_strain
        );
        assert!(r.normalized_acceleration < 1e-3);
    }
}

fn benchmark_doc(scheme: &str, dt: f64) -> Value {
    json!({"road": {"class": "A", "seed": 3}, "speed": 25.0,
           "solver": {"scheme": scheme, "time_step": dt}})
}

#[test]
fn coupled_and_staggered_agree_as_the_time_step_shrinks() {
    let mut previous = f64::INFINITY;
    for dt in [2e-3, 5e-4, 1.25e-4] {
        let c = run(benchmark_doc("coupled", dt), 25.0);
        let s = run(benchmark_doc("staggered", dt), 25.0);
        let diff = (c.max_deflection - s.max_deflection).abs() / c.max_deflection
            + (c.normalized_acceleration - s.normalized_acceleration).abs()
                / c.normalized_acceleration;
        // The staggered lag is first order in dt: quartering dt must cut the gap at least 2.5x.
        assert!(diff < previous / 2.5, "dt = {dt}: {diff} after {previous}");
        previous = diff;
    }
    assert!(previous < 2e-4, "{previous}");
}

#[test]
fn iterated_staggered_scheme_converges_to_the_coupled_solution() {
    let c = run(benchmark_doc("coupled", 2e-3), 25.0);
    let mut doc = benchmark_doc("staggered", 2e-3);
    doc["solver"]["iterations"] = json!(50);
    doc["solver"]["tolerance"] = json!(1e-13);
    let s = run(doc, 25.0);
    assert!((c.max_deflection - s.max_deflection).abs() < 1e-10 * c.max_deflection);
    assert!((c.max_acceleration - s.max_acceleration).abs() < 1e-8 * c.max_acceleration);
    for (a, b) in c.peak_tyre_force.iter().zip(&s.peak_tyre_force) {
        assert!((a - b).abs() < 1e-6 * a);
    }
}

#[test]
fn coupled_results_converge_at_second_order_in_the_time_step() {
    let at = |dt: f64| run(benchmark_doc("coupled", dt), 25.0).max_deflection;
    let (a, b, c) = (at(2e-3), at(1e-3), at(5e-4));
    // Average acceleration is second order: successive differences shrink about 4x (the max
    // over discrete samples adds a little noise; ask for 2.5x).
    assert!((b - c).abs() < (a - b).abs() / 2.5, "{a} {b} {c}");
    assert!((b - c).abs() / c < 1e-3);
}

#[test]
fn results_converge_in_the_number_of_modes() {
    let at = |modes: usize| {
        run(
            json!({"bridge": {"modes": modes}, "road": {"class": "A", "seed": 3}, "speed": 25.0,
                   "solver": {"time_step": 1e-3}}),
            25.0,
        )
    };
    let reference = at(11);
    let gap = |n: usize| {
        let r = at(n);
        (
            (r.max_deflection - reference.max_deflection).abs() / reference.max_deflection,
            (r.dif_strain - reference.dif_strain).abs(),
        )
    };
    let (g1, g3, g5) = (gap(1), gap(3), gap(5));
    // Each added symmetric mode brings the deflection closer to the 11-mode answer. The strain
    // series alternates (phi_j(L/2) = +1, -1, +1, ...) and converges slowly, but its DIF, whose
    // static reference is truncated alike, approaches the 11-mode value steadily.
    assert!(
        g1.0 > g3.0 && g3.0 > g5.0 && g5.0 < 1e-3,
        "{g1:?} {g3:?} {g5:?}"
    );
    assert!(g1.1 > g3.1 && g3.1 > g5.1, "{g1:?} {g3:?} {g5:?}");
}

#[test]
fn fig2_decomposition_adds_up_by_linearity() {
    let sim = simulator(
        json!({"road": {"class": "B", "seed": 5}, "speed": 25.0}),
        25.0,
    );
    let d = sim.decompose(25.0, RoadInput::Scenario).unwrap();
    let scale = d.total.iter().cloned().fold(0.0, f64::max);
    for i in 0..d.time.len() {
        let sum = d.moving_weight[i] + d.deck_source[i] + d.road_source[i];
        assert!((sum - d.total[i]).abs() < 1e-9 * scale);
    }
    // The moving weight is the biggest part; the road source is not negligible on class B.
    let mw = d.moving_weight.iter().cloned().fold(0.0, f64::max);
    let road = d
        .road_source
        .iter()
        .cloned()
        .map(f64::abs)
        .fold(0.0, f64::max);
    assert!(mw > 0.8 * scale && road > 1e-3 * scale);
}

#[test]
fn history_matches_the_summary() {
    let sim = simulator(json!({"road": {"class": "A"}, "speed": 20.0}), 20.0);
    let (s, h) = sim
        .simulate_with_history(20.0, RoadInput::Scenario)
        .unwrap();
    assert_eq!(h.time.len(), s.steps + 1);
    let max = h
        .deflection
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(max, s.max_deflection);
    let st = h
        .static_deflection
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(st <= s.static_deflection * (1.0 + 1e-12) && st > 0.99 * s.static_deflection);
    assert_eq!(sim.simulate(20.0, RoadInput::Scenario).unwrap(), s);
    let csv = h.to_csv();
    assert!(csv.starts_with("time_s,deflection_m,static_deflection_m"));
    assert_eq!(csv.lines().count(), h.time.len() + 1);
}

#[test]
fn variates_drive_the_road_and_bad_inputs_are_errors() {
    let sim = simulator(json!({"road": {"class": "A"}}), 30.0);
    let grid = sim.road_grid().unwrap();
    assert_eq!(grid.count, 710);
    assert!((grid.omega(1) - grid.omega(0) - 0.10394).abs() < 1e-4);
    let u = vec![1.0; 710];
    let phi = vec![0.3; 710];
    let a = sim
        .simulate(
            25.0,
            RoadInput::Variates {
                rayleigh: &u,
                phases: &phi,
            },
        )
        .unwrap();
    let b = sim
        .simulate(
            25.0,
            RoadInput::Variates {
                rayleigh: &u,
                phases: &phi,
            },
        )
        .unwrap();
    assert_eq!(a, b);
    assert!(sim
        .simulate(
            25.0,
            RoadInput::Variates {
                rayleigh: &u[1..],
                phases: &phi
            }
        )
        .is_err());
    assert!(sim.simulate(31.0, RoadInput::Scenario).is_err());
    let smooth = simulator(json!({}), 30.0);
    assert!(smooth.road_grid().is_none());
    assert!(smooth
        .simulate(
            25.0,
            RoadInput::Variates {
                rayleigh: &u,
                phases: &phi
            }
        )
        .is_err());
    let e = Speed::new(-1.0, "speed").unwrap_err();
    assert_eq!(e.errors[0].field, "speed");
    assert!(e.errors[0].message.contains("(0, 150] m/s"), "{e}");
}

#[test]
fn measured_profile_bump_excites_the_vehicle() {
    // A 2 cm bump at mid-span raises the peak axle force of the quarter car over a smooth road.
    let vehicle = json!({"kind": "quarter_car", "sprung_mass": 18e3, "unsprung_mass": 2e3,
        "suspension_stiffness": 2e6, "suspension_damping": 2e4, "tyre_stiffness": 8e6, "tyre_damping": 1e4});
    let smooth = run(json!({"vehicle": vehicle, "speed": 20.0}), 20.0);
    let bump = run(
        json!({"vehicle": vehicle, "speed": 20.0,
        "road": {"profile": {"x": [19.5, 20.0, 20.5], "r": [0.0, 0.02, 0.0]}}}),
        20.0,
    );
    assert!(bump.peak_tyre_force[0] > smooth.peak_tyre_force[0] * 1.2);
    assert_eq!(smooth.static_axle_load[0], 20e3 * 9.81);
}

#[test]
fn simulator_is_shared_across_worker_threads() {
    fn shareable<T: Send + Sync>(_: &T) {}
    let sim = simulator(json!({"road": {"class": "A"}}), 25.0);
    shareable(&sim);
    let (u, phi) = (vec![1.0; 710], vec![0.0; 710]);
    let input = RoadInput::Variates {
        rayleigh: &u,
        phases: &phi,
    };
    let alone = sim.simulate(25.0, input).unwrap();
    let threaded = std::thread::scope(|s| {
        let h = s.spawn(|| sim.simulate(25.0, input).unwrap());
        h.join().unwrap()
    });
    assert_eq!(alone, threaded);
}

#[test]
fn a_crossing_over_the_step_limit_is_an_error_not_a_hang() {
    let doc = json!({"solver": {"time_step": 1e-5}, "speed": 0.1});
    let sim = simulator(doc, 0.1);
    let steps = sim.steps_at(0.1);
    // (10 m approach + 40 m span + 12.8 m truck) / 0.1 m/s / 1e-5 s.
    assert!((steps as f64 - 62.8e6).abs() < 1e3, "{steps}");
    assert!(steps > vbi_shared::physics::MAX_STEPS);
    let err = sim.simulate(0.1, RoadInput::Scenario).unwrap_err();
    assert!(
        matches!(err, SimulationError::TooManySteps { steps, max, .. } if steps == sim.steps_at(0.1) && max == vbi_shared::physics::MAX_STEPS),
        "{err}"
    );
    assert_eq!(err.field(), Some("speed"));
    assert!(err.to_string().contains("at most"), "{err}");
}
