//! The study path without the physics: batches of the Ishigami study (design rows, scrambled
//! Sobol' points, model runs) and the aggregation of a whole study (estimators, bootstrap,
//! averaging). Also the design cost of one row of the paper's 711-input study.
//! Run with `cargo bench -p vbi-shared --bench study -- --warm-up-time 1 --measurement-time 3`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use serde_json::json;
use std::hint::black_box;
use std::ops::ControlFlow;
use vbi_shared::sensitivity::design::{Design, Group, SamplerKind};
use vbi_shared::sensitivity::models::Law;
use vbi_shared::study::Study;

fn ishigami(sampler: &str) -> Study {
    Study::from_value(&json!({"name": "bench", "model": {"kind": "ishigami"},
        "samples": 10_000, "phase_sets": 4, "sampler": sampler}))
    .expect("benchmark study is valid")
}

fn batches(c: &mut Criterion) {
    let mut group = c.benchmark_group("ishigami batch of 10 000 rows (50 000 runs)");
    group.throughput(Throughput::Elements(50_000));
    for sampler in ["sobol", "random"] {
        let study = ishigami(sampler);
        let batch = study.plan(10_000)[0];
        group.bench_function(sampler, |b| {
            b.iter(|| {
                study
                    .evaluate(black_box(&batch), &mut |_| ControlFlow::Continue(()))
                    .unwrap()
            })
        });
    }
    group.finish();
}

fn aggregation(c: &mut Criterion) {
    let study = ishigami("sobol");
    let outputs: Vec<_> = study
        .plan(10_000)
        .iter()
        .map(|b| {
            study
                .evaluate(b, &mut |_| ControlFlow::Continue(()))
                .unwrap()
                .unwrap()
        })
        .collect();
    let mut group = c.benchmark_group("aggregate 4 phase sets x 10 000 rows, 100 resamples");
    group.sample_size(10);
    group.bench_function("ishigami", |b| {
        b.iter(|| study.aggregate(black_box(&outputs)).unwrap())
    });
    group.finish();
}

fn paper_row(c: &mut Criterion) {
    // 1 uniform + 710 Rayleigh inputs in 4 groups, as in the paper's study.
    let mut laws = vec![Law::Uniform {
        min: 10.0,
        max: 36.0,
    }];
    laws.extend([Law::Rayleigh; 710]);
    let groups = [
        Group {
            name: "speed".into(),
            members: vec![0],
        },
        Group {
            name: "low".into(),
            members: (1..263).collect(),
        },
        Group {
            name: "mid".into(),
            members: (263..619).collect(),
        },
        Group {
            name: "high".into(),
            members: (619..711).collect(),
        },
    ];
    let design = Design::new(laws, &groups, false, SamplerKind::Sobol, 1, 710);
    let ps = design.phase_set(0);
    let (mut a, mut b, mut x) = (vec![0.0; 711], vec![0.0; 711], vec![0.0; 711]);
    let mut row = 0u32;
    c.bench_function("paper design: one base row, its 6 runs' inputs", |bench| {
        bench.iter(|| {
            row = row.wrapping_add(1) % 1_000_000;
            ps.base_row(row, &mut a, &mut b);
            ps.to_inputs(&mut a);
            ps.to_inputs(&mut b);
            for t in 0..6 {
                ps.mix(t, &a, &b, &mut x);
            }
            black_box(&x);
        })
    });
    c.bench_function(
        "paper design: scramble of one phase set (1 422 dimensions)",
        |bench| bench.iter(|| black_box(design.phase_set(black_box(1)))),
    );
}

criterion_group!(benches, batches, aggregation, paper_row);
criterion_main!(benches);
