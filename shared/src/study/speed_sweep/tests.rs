//! Speed sweeps against independent references: the closed-form moving-force solution
//! (Frýba), the beam's frequency formula through the bridge module, batching invariance and
//! field-named validation.

use crate::batch::BatchOutput;
use crate::physics::eigen;
use crate::scenario::ScenarioDocument;
use crate::study::{ResultsDocument, Study};
use crate::sweep::results::SweepResults;
use serde_json::{json, Value};
use std::f64::consts::PI;
use std::ops::ControlFlow;

fn run(study: &Study, rows: u32) -> Vec<BatchOutput> {
    study
        .plan(rows)
        .iter()
        .map(|b| {
            study
                .evaluate(b, &mut |_| ControlFlow::Continue(()))
                .unwrap()
                .unwrap()
        })
        .collect()
}

fn sweep_results(study: &Study, rows: u32) -> SweepResults {
    match study.aggregate_document(&run(study, rows)).unwrap() {
        ResultsDocument::SpeedSweep(r) => *r,
        ResultsDocument::Sensitivity(_) => panic!("a sweep gives sweep results"),
    }
}

/// A single moving force on a 20 m deck: 4 bridges of 2–3.5 Hz, speeds 5.5–26 m/s.
fn moving_force(speed_count: u32) -> Value {
    json!({
        "name": "moving force",
        "model": {
            "kind": "speed_sweep",
            "scenario": {
                // The plain 5-mode sum, as the 5-mode closed form it is compared with.
                "bridge": {"span": 20.0, "mass_per_length": 12000.0, "damping_ratio": 0.02,
                           "modes": 5, "static_correction": false},
                "vehicle": {"kind": "moving_forces", "axles": [{"load": 1.0e5, "offset": 0.0}]},
                "approach": 0.0
            },
            "speed": {"min": 5.5, "max": 26.0, "count": speed_count},
            "bridge_frequency": {"min_hz": 2.0, "max_hz": 3.5, "count": 4}
        },
        "outputs": ["dif_displacement", "normalized_acceleration"]
    })
}

/// Frýba's closed-form DIF of mid-span deflection under one constant force crossing a simply
/// supported beam from rest (docs/physics.md §7 gives q_j(t)), with `modes` modes of damping
/// `zeta`, as a function of the speed parameter alpha = omega_s / omega_1 alone: with omega_1 = 1,
/// mode j has omega_j = j², load frequency Omega_j = j alpha, and the force is on the deck for
/// t in [0, pi / alpha]. The reference is the same n-mode static maximum, scanned over x.
fn fryba_dif(alpha: f64, modes: usize, zeta: f64) -> f64 {
    let t_end = PI / alpha;
    let mut best = f64::NEG_INFINITY;
    let samples = 6000;
    for i in 0..=samples {
        let t = t_end * f64::from(i) / f64::from(samples);
        let mut u = 0.0;
        for j in 1..=modes {
            let phi = (j as f64 * PI / 2.0).sin();
            if phi.abs() < 0.5 {
                continue;
            }
            let (w, om) = ((j * j) as f64, j as f64 * alpha);
            let c = zeta * w;
            let wd = (w * w - c * c).sqrt();
            let d = (w * w - om * om).powi(2) + 4.0 * c * c * om * om;
            let q = ((w * w - om * om) * (om * t).sin() - 2.0 * c * om * (om * t).cos()
                + (-c * t).exp()
                    * (2.0 * c * om * (wd * t).cos()
                        + (om / wd) * (2.0 * c * c - (w * w - om * om)) * (wd * t).sin()))
                / d;
            u += q * phi;
        }
        best = best.max(u);
    }
    let mut stat = f64::NEG_INFINITY;
    for i in 0..=2000 {
        let x = f64::from(i) / 2000.0;
        let s: f64 = (1..=modes)
            .map(|j| (j as f64 * PI * x).sin() * (j as f64 * PI / 2.0).sin() / (j as f64).powi(4))
            .sum();
        stat = stat.max(s);
    }
    best / stat
}

#[test]
fn moving_force_ridges_are_frybas_resonances() {
    // The closed form's local maxima in alpha, refined by a parabola on a 2e-4 grid.
    let alphas: Vec<f64> = (0..=900).map(|i| 0.05 + 2e-4 * f64::from(i)).collect();
    let dif: Vec<f64> = alphas.iter().map(|&a| fryba_dif(a, 5, 0.02)).collect();
    let mut reference = Vec::new();
    for i in 1..alphas.len() - 1 {
        if dif[i] > dif[i - 1] && dif[i] >= dif[i + 1] {
            let curv = dif[i - 1] - 2.0 * dif[i] + dif[i + 1];
            reference.push(alphas[i] + 1e-4 * (dif[i - 1] - dif[i + 1]) / curv);
        }
    }
    // Near 1/(4k+3) for k = 1, 2, 3 (docs/physics.md §6.1), shifted up by the dynamic factor.
    assert_eq!(reference.len(), 4, "{reference:?}");
    let study = Study::from_value(&moving_force(206)).unwrap();
    let r = sweep_results(&study, 64);
    let fitted = r.outputs["dif_displacement"]
        .critical_ratios
        .as_ref()
        .unwrap();
    // The coarsest alpha step of the grid: 0.1 m/s on the 2 Hz bridge.
    let step = 0.1 / (2.0 * 2.0 * 20.0);
    for &a in reference.iter().filter(|&&a| a > 0.06) {
        let near = fitted
            .iter()
            .min_by(|x, y| (x.slope - a).abs().total_cmp(&(y.slope - a).abs()))
            .unwrap();
        assert!(
            (near.slope - a).abs() < 0.25 * step,
            "closed form {a:.5}, fitted {near:?} (all {fitted:?})"
        );
        assert!(near.maxima >= 3 && near.scatter < 0.25 * step, "{near:?}");
    }
    // The acceleration has maxima but no critical ratios.
    let acc = &r.outputs["normalized_acceleration"];
    assert!(acc.critical_ratios.is_none() && acc.paper_table_iii.is_none());
    assert_eq!(acc.grid.len(), 4 * 206);
}

#[test]
fn grid_gives_omega_s_and_the_bridge_modules_frequency() {
    let r = sweep_results(&Study::from_value(&moving_force(5)).unwrap(), 3);
    assert_eq!((r.points, r.bridges.len(), r.speeds.len()), (20, 4, 5));
    assert!(r.notes[0].contains("flexural rigidity"));
    for g in &r.outputs["dif_displacement"].grid {
        assert!((g.omega_s - PI * g.speed / 20.0).abs() < 1e-12);
        assert!((g.omega_b - 2.0 * PI * g.f_b).abs() < 1e-12);
    }
    for b in &r.bridges {
        // The bridge module's own first frequency for that rigidity (docs/physics.md §1).
        let mut scenario = moving_force(5)["model"]["scenario"].clone();
        scenario["bridge"]["flexural_rigidity"] = json!(b.flexural_rigidity);
        let doc = ScenarioDocument::from_value(&scenario, "").unwrap();
        let f1 = eigen::report(&doc.scenario).bridge.frequencies_hz[0];
        assert!((f1 / b.f_b - 1.0).abs() < 1e-12, "{f1} vs {}", b.f_b);
        // f_1 = (pi / (2 L²)) sqrt(EI / mu), solved for EI.
        let ei = 12000.0 * (2.0 * 400.0 * b.f_b / PI).powi(2);
        assert!((b.flexural_rigidity / ei - 1.0).abs() < 1e-12);
    }
}

/// A quarter car on a class A road, two realisations per point: the roads matter.
fn random_road() -> Value {
    json!({
        "name": "random roads",
        "model": {
            "kind": "speed_sweep",
            "scenario": {
                "bridge": {"span": 20.0, "modes": 3},
                "vehicle": {"kind": "quarter_car", "sprung_mass": 4000.0,
                            "suspension_stiffness": 4.0e5, "suspension_damping": 1.0e4,
                            "unsprung_mass": 500.0, "tyre_stiffness": 2.0e6,
                            "tyre_damping": 0.0},
                "road": {"class": "A", "frequencies": 40},
                "approach": 5.0
            },
            "speed": {"min": 15.0, "max": 25.0, "count": 5},
            "bridge_frequency": {"min_hz": 3.0, "max_hz": 4.0, "count": 3},
            "realisations": 2
        },
        "seed": 7
    })
}

#[test]
fn any_batching_gives_identical_results() {
    let study = Study::from_value(&random_road()).unwrap();
    assert_eq!((study.total_runs(), study.runs_per_row()), (30, 2));
    let text = |rows| {
        serde_json::to_string(&study.aggregate_document(&run(&study, rows)).unwrap()).unwrap()
    };
    let one = text(1);
    assert_eq!(one, text(3));
    assert_eq!(one, text(7));
    let r: SweepResults = serde_json::from_str(&one).unwrap();
    let g = &r.outputs["dif_displacement"].grid[0];
    // Two different roads: a spread, and p95 between the mean and the larger run.
    let (mean, std, p95) = (g.mean.unwrap(), g.std.unwrap(), g.p95.unwrap());
    assert!(std > 0.0 && p95 > mean && g.value == mean, "{g:?}");
    // Batches given in reverse order aggregate to the same document.
    let mut outputs = run(&study, 4);
    outputs.reverse();
    assert_eq!(
        one,
        serde_json::to_string(&study.aggregate_document(&outputs).unwrap()).unwrap()
    );
    // Missing a batch: partial, no outputs.
    outputs.pop();
    let partial = study.aggregate_document(&outputs).unwrap();
    let ResultsDocument::SpeedSweep(p) = partial else {
        panic!("sweep")
    };
    assert!(p.partial && p.outputs.is_empty());
    assert!(study.aggregate(&outputs).is_err() && study.salib_export(&outputs).is_err());
}

fn fields(doc: Value) -> Vec<String> {
    let mut f: Vec<String> = Study::from_value(&doc)
        .unwrap_err()
        .errors
        .into_iter()
        .map(|e| e.field)
        .collect();
    f.sort();
    f
}

#[test]
fn bad_sweeps_are_refused_with_their_fields() {
    let with = |path: &[&str], value: Value| {
        let mut doc = moving_force(5);
        let mut at = &mut doc;
        for p in &path[..path.len() - 1] {
            at = &mut at[*p];
        }
        at[path[path.len() - 1]] = value;
        doc
    };
    assert_eq!(
        fields(with(&["model", "speed", "count"], json!(0))),
        ["model.speed.count"]
    );
    assert_eq!(
        fields(with(&["model", "bridge_frequency", "count"], json!(201))),
        ["model.bridge_frequency.count"]
    );
    assert_eq!(
        fields(with(&["model", "speed", "min"], json!(30.0))),
        ["model.speed.max"]
    );
    assert_eq!(
        fields(with(&["model", "bridge_frequency", "min_hz"], json!(-2.0))),
        ["model.bridge_frequency.min_hz"]
    );
    // 1e-3 Hz needs EI below the scenario's bound of 1e6 N m².
    let low = fields(with(&["model", "bridge_frequency", "min_hz"], json!(1e-3)));
    assert_eq!(low, ["model.bridge_frequency.min_hz"]);
    let big = with(&["model", "speed", "count"], json!(1000));
    let big = {
        let mut b = big;
        b["model"]["bridge_frequency"]["count"] = json!(100);
        b
    };
    assert_eq!(fields(big), ["model.speed.count"]);
    assert_eq!(
        fields(with(
            &["model", "scenario", "bridge", "flexural_rigidity"],
            json!(1e11)
        )),
        ["model.scenario.bridge.flexural_rigidity"]
    );
    assert_eq!(
        fields(with(&["model", "scenario", "speed"], json!(20.0))),
        ["model.scenario.speed"]
    );
    // A finite-element beam's first frequency is not the closed form the sweep inverts.
    let beam = fields(with(
        &["model", "scenario", "bridge", "kind"],
        json!("beam"),
    ));
    assert!(
        beam.contains(&"model.scenario.bridge.kind".to_string()),
        "{beam:?}"
    );
    // Realisations need a random road; the default road is smooth.
    assert_eq!(
        fields(with(&["model", "realisations"], json!(3))),
        ["model.realisations"]
    );
    // Counts at the edge of u32 are refused by name, not overflowed into a panic.
    let huge = {
        let mut h = with(&["model", "speed", "count"], json!(u32::MAX));
        h["model"]["bridge_frequency"]["count"] = json!(u32::MAX);
        h["model"]["realisations"] = json!(u32::MAX);
        fields(h)
    };
    for field in ["model.speed.count", "model.realisations"] {
        assert!(huge.contains(&field.to_string()), "{huge:?}");
    }
    assert_eq!(fields(with(&["samples"], json!(8))), ["samples"]);
    assert_eq!(fields(with(&["outputs"], json!(["dif"]))), ["outputs[0]"]);
    assert_eq!(
        fields(with(&["model", "speed", "step"], json!(1))),
        ["model.speed.step"]
    );
}
