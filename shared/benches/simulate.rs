//! One crossing of the README's benchmark case: Pirton Lane, `paper_table2`, 5 modes, class A
//! road on the paper's 710-frequency grid, 25 m/s; coupled, staggered, and on a smooth road; and
//! a group of four coupled runs at that speed over four roads stepped together
//! (`Simulator::simulate_lanes`, docs/physics.md §4.1), whose throughput is per crossing.
//! Run with `cargo bench -p vbi-shared --bench simulate -- --warm-up-time 1 --measurement-time 3`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use serde_json::json;
use std::hint::black_box;
use vbi_shared::physics::road::seeded_variates;
use vbi_shared::physics::{RoadInput, Simulator};
use vbi_shared::scenario::Amplitudes;
use vbi_shared::scenario::SimulationScenario;

fn simulator(road: serde_json::Value, scheme: &str) -> Simulator {
    let scenario = SimulationScenario::from_value(
        &json!({"bridge": {"modes": 5}, "road": road, "speed": 25.0,
                "solver": {"scheme": scheme}}),
        "",
    )
    .expect("benchmark scenario is valid");
    Simulator::new(&scenario).expect("benchmark scenario prepares")
}

fn crossing(c: &mut Criterion) {
    let (rayleigh, phases) = seeded_variates(1, 710, Amplitudes::Rayleigh);
    let input = RoadInput::Variates {
        rayleigh: &rayleigh,
        phases: &phases,
    };
    let coupled = simulator(json!({"class": "A"}), "coupled");
    c.bench_function("coupled, class A road", |b| {
        b.iter(|| coupled.simulate(black_box(25.0), input).unwrap())
    });
    let staggered = simulator(json!({"class": "A"}), "staggered");
    c.bench_function("staggered, class A road", |b| {
        b.iter(|| staggered.simulate(black_box(25.0), input).unwrap())
    });
    let smooth = simulator(serde_json::Value::Null, "coupled");
    c.bench_function("coupled, smooth road", |b| {
        b.iter(|| {
            smooth
                .simulate(black_box(25.0), RoadInput::Scenario)
                .unwrap()
        })
    });
}

fn lanes(c: &mut Criterion) {
    let variates: Vec<_> = (1..=4)
        .map(|seed| seeded_variates(seed, 710, Amplitudes::Rayleigh))
        .collect();
    let roads: Vec<RoadInput<'_>> = variates
        .iter()
        .map(|(rayleigh, phases)| RoadInput::Variates { rayleigh, phases })
        .collect();
    let coupled = simulator(json!({"class": "A"}), "coupled");
    let mut group = c.benchmark_group("4 coupled runs at one speed, class A roads");
    group.throughput(Throughput::Elements(4));
    group.bench_function("stepped together", |b| {
        b.iter(|| coupled.simulate_lanes(black_box(25.0), &roads))
    });
    group.bench_function("one by one", |b| {
        b.iter(|| {
            roads
                .iter()
                .map(|&r| coupled.simulate(black_box(25.0), r))
                .collect::<Vec<_>>()
        })
    });
    group.finish();
}

criterion_group!(benches, crossing, lanes);
criterion_main!(benches);
