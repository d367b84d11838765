//! What one simulation will cost, known before it runs: its time step, its time steps and its
//! work units, as a server limits them (docs/physics.md §4).

use super::{steps_of, time_step_of};
use crate::scenario::SimulationScenario;

/// The time step of the run (s): the solver's, or the automatic one for this speed
/// (docs/physics.md §4).
pub fn time_step(scenario: &SimulationScenario) -> f64 {
    time_step_of(scenario.scenario(), scenario.speed().get())
}

/// Time steps of the crossing (approach, span, vehicle length and free-vibration tail).
pub fn steps(scenario: &SimulationScenario) -> usize {
    steps_of(
        scenario.scenario(),
        scenario.speed().get(),
        time_step(scenario),
    )
}

/// Work units of the run: `steps × modes × max(harmonics, 1)`, saturating. A step costs a
/// few operations per mode for the bridge and, on a random road, the road realisation is
/// generated over the crossing once per run from its harmonics; their product bounds both,
/// and is what a server limits. Smooth and measured roads count one harmonic.
pub fn work(scenario: &SimulationScenario) -> u64 {
    let modes = scenario.scenario().bridge().modes() as u64;
    let harmonics = scenario.scenario().road().harmonics().max(1) as u64;
    (steps(scenario) as u64)
        .saturating_mul(modes)
        .saturating_mul(harmonics)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn cost_estimate_counts_steps_modes_and_harmonics() {
        let s = SimulationScenario::from_value(
            &json!({"speed": 20.0, "road": {"class": "A", "frequencies": 100},
                    "bridge": {"modes": 7}, "solver": {"time_step": 0.001}}),
            "",
        )
        .unwrap();
        assert_eq!(time_step(&s), 0.001);
        // (10 m approach + 40 m span + 12.8 m truck) / 20 m/s = 3.14 s of 1 ms steps.
        assert_eq!(steps(&s), 3140);
        assert_eq!(work(&s), 3140 * 7 * 100);
    }
}
