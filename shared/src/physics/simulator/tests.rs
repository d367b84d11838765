//! Tests of the simulator's run paths against each other: every instruction set the time loop
//! is compiled for gives the same bits (docs/physics.md §4), and a cancelled run stops.

use super::*;
use crate::physics::recorder::Sample;
use crate::physics::road;
use crate::scenario::SimulationScenario;
use serde_json::{json, Value};
use std::sync::atomic::Ordering;

fn simulator(doc: Value) -> Simulator {
    let scenario = SimulationScenario::from_value(&doc, "").expect("test scenario is valid");
    Simulator::new(&scenario).expect("test scenario prepares")
}

/// Every vehicle kind, both schemes (and the iterated one), smooth, random and measured roads,
/// more modes than five.
fn scenarios() -> Vec<(Value, f64)> {
    let measured = json!({"profile": {"x": [-20.0, 5.0, 5.3, 5.6, 80.0],
                                      "r": [0.0, 0.0, 0.02, 0.0, 0.0]}});
    vec![
        (
            json!({"road": {"class": "A", "seed": 3}, "speed": 25.0}),
            25.0,
        ),
        (
            json!({"road": {"class": "C"}, "speed": 12.0,
                "solver": {"scheme": "staggered"}}),
            12.0,
        ),
        (
            json!({"road": {"class": "B"}, "speed": 30.0,
                "solver": {"scheme": "staggered", "iterations": 20, "tolerance": 1e-12}}),
            30.0,
        ),
        (json!({"speed": 36.0}), 36.0),
        (
            json!({"bridge": {"modes": 8}, "road": {"class": "A"}, "speed": 20.0}),
            20.0,
        ),
        (
            json!({"vehicle": {"kind": "quarter_car", "sprung_mass": 18e3, "unsprung_mass": 2e3,
                            "suspension_stiffness": 1e6, "suspension_damping": 2e4,
                            "tyre_stiffness": 8e6, "tyre_damping": 1e3},
                "road": measured, "speed": 22.0}),
            22.0,
        ),
        (
            json!({"vehicle": {"kind": "sprung_mass", "mass": 20e3, "stiffness": 4e6,
                            "damping": 2e4}, "road": {"class": "B"}, "speed": 15.0}),
            15.0,
        ),
        (
            json!({"vehicle": {"kind": "moving_forces",
                            "axles": [{"load": 1e5, "offset": 0.0}, {"load": 2e5, "offset": 4.0}]},
                "speed": 18.0}),
            18.0,
        ),
    ]
}

#[test]
fn every_instruction_set_gives_the_same_bits() {
    let isas = Isa::available();
    #[cfg(target_arch = "x86_64")]
    assert_eq!(
        isas.len(),
        1 + usize::from(std::is_x86_feature_detected!("avx2")),
        "AVX2 is offered exactly when the CPU has it"
    );
    for (doc, speed) in scenarios() {
        let sim = simulator(doc.clone());
        // Debug prints the shortest round-trip text of every f64 (and the sign of a zero), so
        // equal text is equal bits.
        let results: Vec<String> = isas
            .iter()
            .map(|&isa| {
                let how = Run { isa, cancel: None };
                let run = sim.history_run(speed, RoadInput::Scenario, how);
                format!("{:?}", run.expect("test scenario runs"))
            })
            .collect();
        for (isa, r) in isas.iter().zip(&results) {
            assert_eq!(r, &results[0], "{isa:?} differs from the baseline on {doc}");
        }
    }
}

#[test]
fn every_instruction_set_gives_the_same_bits_from_variates() {
    let sim = simulator(json!({"road": {"class": "A"}, "speed": 36.0}));
    let (rayleigh, phases) = road::seeded_variates(7, 710, crate::scenario::Amplitudes::Rayleigh);
    for speed in [10.0, 23.7, 36.0] {
        let input = RoadInput::Variates {
            rayleigh: &rayleigh,
            phases: &phases,
        };
        let runs: Vec<String> = Isa::available()
            .into_iter()
            .map(|isa| {
                let run = sim.summary_run(speed, input, Run { isa, cancel: None });
                format!("{:?}", run.expect("runs"))
            })
            .collect();
        assert!(runs.iter().all(|r| r == &runs[0]), "{runs:#?}");
    }
}

/// Counts samples, and sets `flag` once it has seen `at` of them.
struct SetFlagAt<'a> {
    flag: &'a AtomicBool,
    at: usize,
    seen: usize,
}

impl Recorder<1> for SetFlagAt<'_> {
    fn record(&mut self, _: &Sample<'_, 1>) {
        self.seen += 1;
        if self.seen == self.at {
            self.flag.store(true, Ordering::Relaxed);
        }
    }
}

#[test]
fn a_flag_set_during_a_run_stops_it_within_1024_steps() {
    let sim = simulator(json!({"road": {"class": "A"}, "speed": 10.0}));
    assert!(sim.steps_at(10.0) > 4000);
    let flag = AtomicBool::new(false);
    let mut rec = SetFlagAt {
        flag: &flag,
        at: 1500,
        seen: 0,
    };
    let (model, loads) = ((&sim.system, &sim.scheme), sim.weights());
    let err = sim
        .run(
            model,
            loads,
            10.0,
            RoadInput::Scenario,
            &sim.road,
            &mut rec,
            Run::cancellable(&flag),
        )
        .expect_err("a cancelled run is an error");
    assert_eq!(err, SimulationError::Cancelled);
    assert_eq!(err.field(), None);
    // Samples are t = 0 and one per step; the flag is read every 1024 steps.
    assert_eq!(rec.seen, 2048 + 1);
}

#[test]
fn a_flag_set_before_or_by_another_thread_cancels_and_a_clear_one_does_not() {
    let sim = simulator(json!({"road": {"class": "A"}, "speed": 25.0}));
    let clear = AtomicBool::new(false);
    let plain = sim.simulate(25.0, RoadInput::Scenario).expect("runs");
    let cancellable = sim
        .simulate_cancellable(25.0, RoadInput::Scenario, &clear)
        .expect("a clear flag does not stop the run");
    assert_eq!(format!("{plain:?}"), format!("{cancellable:?}"));
    let set = AtomicBool::new(true);
    assert_eq!(
        sim.simulate_with_history_cancellable(25.0, RoadInput::Scenario, &set),
        Err(SimulationError::Cancelled)
    );
    assert_eq!(
        sim.simulate_cancellable(25.0, RoadInput::Scenario, &set),
        Err(SimulationError::Cancelled)
    );
    // A slow, fine crossing of about 1.3 million steps, stopped from another thread.
    let slow = simulator(json!({"speed": 0.5, "solver": {"time_step": 1e-4}}));
    let flag = AtomicBool::new(false);
    let result = std::thread::scope(|s| {
        let run = s.spawn(|| slow.simulate_cancellable(0.5, RoadInput::Scenario, &flag));
        std::thread::sleep(std::time::Duration::from_millis(20));
        flag.store(true, Ordering::Relaxed);
        run.join().expect("the run does not panic")
    });
    assert_eq!(result, Err(SimulationError::Cancelled));
}

/// Up to six roads for runs at one speed of `sim`: seeded random ones (and the scenario's own)
/// on a harmonic road, the scenario's own road otherwise.
fn lane_roads(sim: &Simulator, count: usize) -> Vec<(Vec<f64>, Vec<f64>)> {
    let harmonics = sim.road_grid().map_or(0, |g| g.count);
    (0..count as u64)
        .map(|seed| {
            road::seeded_variates(11 + seed, harmonics, crate::scenario::Amplitudes::Rayleigh)
        })
        .collect()
}

#[test]
fn runs_stepped_together_give_the_bits_of_each_run_alone() {
    let mut cases = scenarios();
    // Five modes, the count the lane loop is compiled for (and the paper's), with and without
    // the static correction.
    cases.extend([
        (
            json!({"bridge": {"static_correction": false}, "road": {"class": "B"}, "speed": 20.0}),
            20.0,
        ),
        (
            json!({"bridge": {"modes": 5}, "road": {"class": "A"}, "speed": 36.0}),
            36.0,
        ),
        (
            json!({"bridge": {"modes": 5, "static_correction": false},
                "vehicle": {"kind": "sprung_mass", "mass": 20e3, "stiffness": 4e6,
                            "damping": 2e4}, "road": {"class": "C"}, "speed": 11.0}),
            11.0,
        ),
    ]);
    for (doc, speed) in cases {
        let sim = simulator(doc.clone());
        let variates = lane_roads(&sim, 6);
        let random = sim.road_grid().is_some();
        for count in 1..=6 {
            // Lane 1 keeps the scenario's own road; the others draw their own when it is random.
            let roads: Vec<RoadInput<'_>> = variates[..count]
                .iter()
                .enumerate()
                .map(|(l, (rayleigh, phases))| match random && l != 1 {
                    true => RoadInput::Variates { rayleigh, phases },
                    false => RoadInput::Scenario,
                })
                .collect();
            for isa in Isa::available() {
                let together = sim.lanes_run(speed, &roads, isa);
                assert_eq!(together.len(), count);
                for (l, (run, road)) in together.iter().zip(&roads).enumerate() {
                    // The reference is the run alone, its samples fed to the one-run recorders.
                    let how = Run { isa, cancel: None };
                    let alone = sim
                        .history_run(speed, *road, how)
                        .map(|(summary, _)| summary);
                    assert!(alone.is_ok(), "{doc}: lane {l} runs alone");
                    assert_eq!(
                        format!("{run:?}"),
                        format!("{alone:?}"),
                        "{doc}: lane {l} of {count} on {isa:?}"
                    );
                    // A lone summary run gives the summary its history run gives.
                    assert_eq!(
                        format!("{:?}", sim.summary_run(speed, *road, how)),
                        format!("{alone:?}"),
                        "{doc}: lane {l} alone on {isa:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn a_group_keeps_each_runs_own_error() {
    let smooth = simulator(json!({"speed": 20.0}));
    let (rayleigh, phases) = road::seeded_variates(1, 710, crate::scenario::Amplitudes::Rayleigh);
    let variates = RoadInput::Variates {
        rayleigh: &rayleigh,
        phases: &phases,
    };
    let roads = [RoadInput::Scenario, variates, RoadInput::Scenario];
    let runs = smooth.simulate_lanes(20.0, &roads);
    assert_eq!(runs[1], Err(SimulationError::NotHarmonicRoad));
    for l in [0, 2] {
        assert_eq!(runs[l], smooth.simulate(20.0, RoadInput::Scenario));
        assert!(runs[l].is_ok());
    }
    let too_fast = smooth.simulate_lanes(21.0, &roads[..2]);
    assert_eq!(
        too_fast,
        vec![
            Err(SimulationError::SpeedOutOfRange {
                speed: 21.0,
                max: 20.0
            });
            2
        ]
    );
}
