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
/// and is what a server limits. Smooth and measured roads count one harmonic. A traffic of
/// several vehicles adds `steps × n³ / 3` for the dense solve of its stacked system of
/// `n` = vehicle DOFs + modes a step (docs/physics.md §9).
pub fn work(scenario: &SimulationScenario) -> u64 {
    let modes = scenario.scenario().bridge().modes() as u64;
    let harmonics = scenario.scenario().road().harmonics().max(1) as u64;
    let steps = steps(scenario) as u64;
    let traffic = scenario.scenario().traffic();
    let stacked = modes
        + traffic
            .iter()
            .map(|t| t.vehicle.model().dofs() as u64)
            .sum::<u64>();
    let solve = match traffic.is_empty() {
        true => 0,
        false => steps.saturating_mul(stacked.pow(3) / 3),
    };
    steps
        .saturating_mul(modes)
        .saturating_mul(harmonics)
        .saturating_add(solve)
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

    #[test]
    fn a_traffic_adds_its_dense_solve_a_step() {
        // Two 8-DOF trucks on 7 modes: n = 23, n³/3 = 4055 a step; the second truck, 30 m
        // further back, ends the run at (40 + 40 + 12.8) / 20 m/s = 4.64 s.
        let s = SimulationScenario::from_value(
            &json!({"speed": 20.0, "bridge": {"modes": 7}, "solver": {"time_step": 0.001},
                    "traffic": [{"approach": 10.0}, {"approach": 40.0}]}),
            "",
        )
        .unwrap();
        assert_eq!(steps(&s), 4640);
        assert_eq!(work(&s), 4640 * 7 + 4640 * (23u64.pow(3) / 3));
    }
}
