//! docs/physics.md §9: several vehicles on one deck, against the plain one-vehicle path
//! (bit for bit, and as a second method), linearity, mirror symmetry, closed-form influence
//! lines, and the errors of bad traffic documents.

use serde_json::{json, Value};
use vbi_shared::physics::recorder::TimeHistory;
use vbi_shared::physics::{RoadInput, RunSummary, Simulator};
use vbi_shared::scenario::SimulationScenario;

mod common;

const EI: f64 = 1.26e11;

fn simulate(doc: &Value) -> (RunSummary, TimeHistory) {
    let s = SimulationScenario::from_value(doc, "").expect("valid scenario");
    let sim = Simulator::new(&s).expect("prepares");
    sim.simulate_with_history(s.speed().get(), RoadInput::Scenario)
        .expect("runs")
}

fn errors(doc: &Value) -> Vec<(String, String)> {
    SimulationScenario::from_value(doc, "")
        .expect_err("refused")
        .errors
        .into_iter()
        .map(|e| (e.field, e.message))
        .collect()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs())
}

/// Largest |a - b| over the common samples, relative to the largest |a|.
fn history_gap(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let gap = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    gap / scale
}

fn beam() -> Value {
    json!({"kind": "beam", "spans": [30.0, 40.0, 30.0], "elements_per_span": 20, "modes": 8})
}

fn forces(load: f64) -> Value {
    json!({"kind": "moving_forces", "axles": [
        {"load": load, "offset": 0.0}, {"load": 0.6 * load, "offset": 4.0}]})
}

#[test]
fn a_traffic_of_one_is_the_plain_vehicle_scenario_bit_for_bit() {
    // A forward vehicle at the run's speed, written as `traffic` or as `vehicle` + `approach`,
    // gives the same results to the bit: on the simple span over a random road, and on a beam
    // with the staggered scheme.
    let cases = [
        (
            json!({"modes": 5}),
            json!({"class": "B", "seed": 4}),
            "coupled",
        ),
        (beam(), json!(null), "staggered"),
    ];
    for (bridge, road, scheme) in cases {
        let truck = json!({"preset": "tractor_semitrailer_5axle"});
        let plain = json!({"bridge": bridge, "road": road, "speed": 22.0, "approach": 12.0,
            "vehicle": truck, "solver": {"scheme": scheme}});
        let traffic = json!({"bridge": bridge, "road": road, "speed": 22.0,
            "traffic": [{"vehicle": truck, "approach": 12.0, "direction": "forward",
                         "speed": {"factor": 1.0}}],
            "solver": {"scheme": scheme}});
        let (a, ha) = simulate(&plain);
        let (b, hb) = simulate(&traffic);
        assert_eq!(a, b, "{scheme}");
        assert_eq!(ha, hb, "{scheme}");
    }
}

#[test]
fn the_traffic_loop_reproduces_the_one_vehicle_loop() {
    // A second method: a traffic of one at a fixed speed goes through the stacked Newmark
    // system of docs/physics.md §9, the plain vehicle through the condensed one of §4. Both
    // schemes, the simple span over a random road and a beam: every output to 1e-9.
    let cases = [
        (json!({"modes": 5}), json!({"class": "A", "seed": 2})),
        (beam(), json!({"class": "A", "seed": 2})),
    ];
    for (bridge, road) in cases {
        for solver in [
            json!({"scheme": "coupled", "time_step": 1e-3}),
            json!({"scheme": "staggered", "iterations": 3, "time_step": 1e-3}),
        ] {
            let plain = json!({"bridge": bridge, "road": road, "speed": 20.0,
                "solver": solver});
            let traffic = json!({"bridge": bridge, "road": road, "speed": 20.0,
                "solver": solver, "traffic": [{"approach": 10.0, "speed": {"m_s": 20.0}}]});
            let (a, ha) = simulate(&plain);
            let (b, hb) = simulate(&traffic);
            assert_eq!(a.steps, b.steps);
            for (name, x, y) in [
                ("dif_displacement", a.dif_displacement, b.dif_displacement),
                ("dif_strain", a.dif_strain, b.dif_strain),
                (
                    "acceleration",
                    a.normalized_acceleration,
                    b.normalized_acceleration,
                ),
                (
                    "static_deflection",
                    a.static_deflection,
                    b.static_deflection,
                ),
                ("static_strain", a.static_strain, b.static_strain),
                ("min_tyre_force", a.min_tyre_force, b.min_tyre_force),
            ] {
                assert!(close(x, y, 1e-9), "{solver} {name}: {x} vs {y}");
            }
            for (x, y) in a.peak_tyre_force.iter().zip(&b.peak_tyre_force) {
                assert!(close(*x, *y, 1e-9), "{solver} peak tyre force {x} vs {y}");
            }
            for (sa, sb) in a.sections.iter().zip(&b.sections) {
                assert!(close(sa.dif_strain, sb.dif_strain, 1e-9), "{}", sa.name);
            }
            assert!(history_gap(&ha.deflection, &hb.deflection) < 1e-9);
            assert!(history_gap(&ha.acceleration, &hb.acceleration) < 1e-9);
        }
    }
}

#[test]
fn two_moving_forces_are_the_sum_of_each_alone() {
    // Linearity: on the simple span and on a three-span beam, two groups of moving forces
    // (the second 40 m behind, of another weight) give the deflection, strain and acceleration
    // histories of each alone, added, to 1e-9 of their largest value.
    for bridge in [json!({"modes": 10}), beam()] {
        let solver = json!({"time_step": 2e-3, "free_vibration": 4.0});
        let alone = |vehicle: Value, approach: f64| {
            simulate(
                &json!({"bridge": bridge, "speed": 25.0, "approach": approach,
                "vehicle": vehicle, "solver": solver}),
            )
            .1
        };
        let first = alone(forces(2e5), 10.0);
        let second = alone(forces(1.2e5), 50.0);
        let (_, both) = simulate(&json!({"bridge": bridge, "speed": 25.0, "solver": solver,
            "traffic": [{"vehicle": forces(2e5), "approach": 10.0},
                        {"vehicle": forces(1.2e5), "approach": 50.0}]}));
        let n = first.time.len().min(second.time.len()).min(both.time.len());
        assert!(n > 1000);
        let sum =
            |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| x + y).collect() };
        for (name, a, b, c) in [
            (
                "deflection",
                &first.deflection,
                &second.deflection,
                &both.deflection,
            ),
            ("strain", &first.strain, &second.strain, &both.strain),
            (
                "acceleration",
                &first.acceleration,
                &second.acceleration,
                &both.acceleration,
            ),
        ] {
            let gap = history_gap(&sum(&a[..n], &b[..n]), &c[..n]);
            assert!(gap < 1e-9, "{bridge} {name}: {gap:e}");
        }
        for (s1, (s2, s)) in first
            .sections
            .iter()
            .zip(second.sections.iter().zip(&both.sections))
        {
            let gap = history_gap(&sum(&s1.strain[..n], &s2.strain[..n]), &s.strain[..n]);
            assert!(gap < 1e-9, "{}: {gap:e}", s.name);
        }
    }
}

#[test]
fn a_backward_vehicle_mirrors_a_forward_one_on_a_symmetric_bridge() {
    // The simple span and a symmetric three-span beam are their own mirror images: a truck
    // entering at the far abutment gives the forward truck's mid-span histories and tyre
    // forces, and on the beam the outputs of the mirrored section (span 3 for span 1).
    let truck = json!({"preset": "paper_table2"});
    for bridge in [json!({"modes": 6}), beam()] {
        let run = |direction: &str| {
            simulate(&json!({"bridge": bridge, "speed": 20.0,
                "solver": {"time_step": 1e-3},
                "traffic": [{"vehicle": truck, "approach": 8.0, "direction": direction,
                             "speed": {"m_s": 18.0}}]}))
        };
        let (f, hf) = run("forward");
        let (b, hb) = run("backward");
        assert_eq!(f.steps, b.steps);
        for (x, y) in f.peak_tyre_force.iter().zip(&b.peak_tyre_force) {
            assert!(close(*x, *y, 1e-9), "{x} vs {y}");
        }
        for (x, y) in hf.axle_force.iter().zip(&hb.axle_force) {
            assert!(history_gap(x, y) < 1e-9);
        }
        if bridge.get("kind").is_none() {
            assert!(close(f.dif_displacement, b.dif_displacement, 1e-9));
            assert!(close(f.dif_strain, b.dif_strain, 1e-9));
            assert!(history_gap(&hf.deflection, &hb.deflection) < 1e-9);
            assert!(history_gap(&hf.strain, &hb.strain) < 1e-9);
        } else {
            let named = |s: &RunSummary, name: &str| {
                s.sections.iter().find(|x| x.name == name).cloned().unwrap()
            };
            for (one, other) in [
                ("mid_span_1", "mid_span_3"),
                ("support_1", "support_2"),
                ("mid_span_2", "mid_span_2"),
            ] {
                let (a, c) = (named(&f, one), named(&b, other));
                assert!(
                    close(a.max_strain, c.max_strain, 1e-9),
                    "{one}/{other}: {} vs {}",
                    a.max_strain,
                    c.max_strain
                );
                assert!(
                    close(a.dif_strain, c.dif_strain, 1e-9),
                    "{one}/{other}: {} vs {}",
                    a.dif_strain,
                    c.dif_strain
                );
            }
        }
    }
}

/// Closed-form mid-span deflection (m, down) and strain (-) of the simple span `l` under a unit
/// load at `x` (fibre distance 1 m).
fn influence(l: f64, x: f64) -> (f64, f64) {
    if !(0.0..=l).contains(&x) {
        return (0.0, 0.0);
    }
    let a = x.min(l - x);
    (
        a * (3.0 * l * l - 4.0 * a * a) / (48.0 * EI),
        a / (2.0 * EI),
    )
}

#[test]
fn two_trucks_static_reference_is_the_superposed_influence_line() {
    // Two five-axle trucks (as moving forces) on the simple span with the static correction,
    // the second opposing at another speed: the DIF references are the largest of the sum of
    // each axle's load times the closed-form influence line along the axles' paths, found here
    // on a time grid 20 times finer than the run's.
    let axles = [
        (0.0, 5.2e4),
        (3.6, 1.1e5),
        (4.9, 1.1e5),
        (11.6, 6.7e4),
        (12.9, 6.7e4),
    ];
    let truck = json!({"kind": "moving_forces", "axles": axles.iter()
        .map(|(o, p)| json!({"offset": o, "load": p})).collect::<Vec<_>>()});
    let (l, v) = (40.0, 22.0);
    let doc = json!({"bridge": {"modes": 10}, "speed": v, "solver": {"time_step": 2e-3},
        "traffic": [{"vehicle": truck, "approach": 5.0},
                    {"vehicle": truck, "approach": 15.0, "direction": "backward",
                     "speed": {"factor": 0.8}}]});
    let (s, _) = simulate(&doc);
    // Paths: forward x = -5 - o + v t; backward x = L + 15 + o - 0.8 v t.
    let (mut u_max, mut e_max) = (0.0f64, 0.0f64);
    let t_end = s.steps as f64 * 2e-3;
    let grid = 20 * s.steps;
    for n in 0..=grid {
        let t = t_end * n as f64 / grid as f64;
        let (mut u, mut e) = (0.0, 0.0);
        for (o, p) in axles {
            for x in [-5.0 - o + v * t, l + 15.0 + o - 0.8 * v * t] {
                let (du, de) = influence(l, x);
                (u, e) = (u + p * du, e + p * de);
            }
        }
        (u_max, e_max) = (u_max.max(u), e_max.max(e));
    }
    assert!(
        close(s.static_deflection, u_max, 1e-5),
        "{} vs {u_max}",
        s.static_deflection
    );
    assert!(
        close(s.static_strain, e_max, 1e-5),
        "{} vs {e_max}",
        s.static_strain
    );
    // Both trucks are on the deck together at the peak: more than one truck alone gives.
    let one: f64 = axles.iter().map(|(_, p)| p).sum::<f64>() * l.powi(3) / (48.0 * EI);
    assert!(s.static_deflection > 0.6 * one && s.static_deflection < 2.0 * one);
    assert_eq!(s.static_axle_load.len(), 10);
}

#[test]
fn the_run_lasts_until_the_last_vehicle_has_left() {
    // A slow second truck sets the end: (approach + L + length) / speed, in steps of dt.
    let doc = json!({"bridge": {"modes": 3}, "speed": 20.0, "solver": {"time_step": 1e-3},
        "traffic": [{"vehicle": forces(1e5), "approach": 0.0},
                    {"vehicle": forces(1e5), "approach": 30.0, "speed": {"m_s": 10.0}}]});
    let (s, h) = simulate(&doc);
    let expected = ((30.0 + 40.0 + 4.0) / 10.0 / 1e-3 - 1e-9f64).ceil() as usize;
    assert_eq!(s.steps, expected);
    assert_eq!(h.time.len(), expected + 1);
    assert_eq!(s.peak_tyre_force.len(), 4);
}

#[test]
fn bad_traffic_documents_name_their_field_and_range() {
    let base = |traffic: Value| json!({"speed": 20.0, "traffic": traffic});
    let cases = [
        (json!([]), "traffic", "between 1 and 8"),
        (json!({}), "traffic", "array"),
        (json!([{"wheels": 4}]), "traffic[0].wheels", "unknown"),
        (
            json!([{"direction": "sideways"}]),
            "traffic[0].direction",
            "forward",
        ),
        (
            json!([{"approach": -1.0}]),
            "traffic[0].approach",
            "[0, 1000]",
        ),
        (
            json!([{}, {"speed": {"factor": 0.0}}]),
            "traffic[1].speed.factor",
            "(0, 4]",
        ),
        (
            json!([{"speed": {"m_s": 200.0}}]),
            "traffic[0].speed.m_s",
            "(0, 150]",
        ),
        (
            json!([{"speed": {"factor": 1.0, "m_s": 3.0}}]),
            "traffic[0].speed",
            "exactly one",
        ),
        (json!([{"speed": {}}]), "traffic[0].speed", "exactly one"),
        (
            json!([{"vehicle": {"preset": "bus"}}]),
            "traffic[0].vehicle.preset",
            "",
        ),
    ];
    for (traffic, field, words) in cases {
        let found = errors(&base(traffic.clone()));
        assert!(
            found.iter().any(|(f, m)| f == field && m.contains(words)),
            "{traffic}: {found:?}"
        );
    }
    let nine: Vec<Value> = (0..9).map(|_| json!({})).collect();
    assert!(errors(&base(json!(nine)))
        .iter()
        .any(|(f, _)| f == "traffic"));
    // `vehicle` and `approach` belong to each traffic vehicle.
    let both = json!({"speed": 20.0, "vehicle": {"preset": "paper_table2"}, "approach": 3.0,
        "traffic": [{}]});
    let found = errors(&both);
    for field in ["vehicle", "approach"] {
        assert!(
            found
                .iter()
                .any(|(f, m)| f == field && m.contains("traffic")),
            "{found:?}"
        );
    }
}

/// A small study of `scenario` over speeds 15-25 m/s, two bands, on the simple span.
fn study_of(scenario: Value) -> Value {
    json!({"name": "traffic", "samples": 8, "phase_sets": 1, "seed": 7,
        "outputs": ["dif_displacement", "dif_strain"],
        "model": {"kind": "vbi", "speed": {"min": 15.0, "max": 25.0},
            "bands": [{"name": "low", "min_hz": 0.2, "max_hz": 4.0},
                      {"name": "high", "min_hz": 4.0, "max_hz": 12.0}],
            "scenario": scenario}})
}

#[test]
fn a_study_of_a_traffic_of_one_is_the_plain_study_and_two_trucks_run() {
    // In a study the sampled speed drives each vehicle by its rule: a traffic of one at
    // `factor` 1 gives the plain study's outputs bit for bit; two trucks (the second 40 m
    // behind at 0.9 v) give other, finite outputs.
    let road = json!({"class": "A", "seed": 1, "frequencies": 60});
    let bridge = json!({"modes": 4});
    let plain = json!({"bridge": bridge, "road": road, "approach": 10.0,
        "vehicle": {"preset": "paper_table2"}});
    let one = json!({"bridge": bridge, "road": road,
        "traffic": [{"vehicle": {"preset": "paper_table2"}, "approach": 10.0}]});
    let two = json!({"bridge": bridge, "road": road,
        "traffic": [{"approach": 10.0}, {"approach": 50.0, "speed": {"factor": 0.9}}]});
    let outputs = |scenario: Value| {
        let study = common::study(&study_of(scenario));
        let plan = study.plan(64);
        common::evaluate(&study, &plan)
    };
    let (a, b, c) = (outputs(plain), outputs(one), outputs(two));
    assert_eq!(a, b);
    assert_ne!(a, c);
    let text = serde_json::to_string(&c).unwrap();
    assert!(!text.contains("null") && !text.contains("NaN"), "{text}");
}
