//! One simulation, run synchronously for `POST /v1/simulations`: a scenario document (the one
//! `vbi-worker simulate` takes) parsed, validated, bounded and run, stopping once its client
//! went away.

use std::sync::atomic::{AtomicBool, Ordering};
use vbi_shared::physics::{cost, RoadInput, SimulationError, Simulator};
use vbi_shared::scenario::SimulationScenario;
use vbi_shared::validation::{read_json_slice, JsonError, ValidationErrors};

/// Most time steps of a run whose time history is returned: a history holds a dozen numbers per
/// step, so this bounds one answer to a few tens of megabytes.
const MAX_HISTORY_STEPS: usize = 200_000;

/// Why a simulation gave no summary.
#[derive(Debug, thiserror::Error)]
pub enum SimulationRefusal {
    /// The body is not JSON.
    #[error("the body is not valid JSON: {0}")]
    Malformed(ValidationErrors),
    /// The scenario's fields are wrong, it asks too much work, or its run is refused.
    #[error("{0}")]
    Invalid(ValidationErrors),
    /// A time history was asked of a run too long to return one.
    #[error(
        "a time history is returned for at most {MAX_HISTORY_STEPS} steps; this run takes \
         {steps}: ask without history, or raise the speed or solver.time_step"
    )]
    HistoryTooLong {
        /// The run's time steps.
        steps: usize,
    },
    /// The client went away before the run finished.
    #[error("the client went away")]
    Cancelled,
    /// The answer does not serialise.
    #[error(transparent)]
    Serialise(#[from] serde_json::Error),
}

/// Parses, validates, bounds and runs the scenario in `bytes`; stops early once `cancel` is
/// raised, even in the middle of the crossing.
pub fn run(
    bytes: &[u8],
    history: bool,
    max_work: f64,
    cancel: &AtomicBool,
) -> Result<serde_json::Value, SimulationRefusal> {
    // Not JSON (or JSON no value holds) is malformed; a duplicate key is an invalid field.
    let value = read_json_slice(bytes).map_err(|e| match e {
        JsonError::Malformed(e) => SimulationRefusal::Malformed(e),
        JsonError::Duplicate(e) => SimulationRefusal::Invalid(e),
    })?;
    let scenario =
        SimulationScenario::from_value(&value, "").map_err(SimulationRefusal::Invalid)?;
    let speed = scenario.speed().get();
    let work = cost::work(&scenario) as f64;
    if work > max_work {
        let mut errors = ValidationErrors::new();
        let message = format!(
            "the run takes {} time steps x {} modes x road harmonics = {work:.3e}, over \
             the server's limit of {max_work:.3e} (--max-simulation-work): lower \
             bridge.modes or road.frequencies, raise solver.time_step or speed, or run it \
             with vbi-worker simulate",
            cost::steps(&scenario),
            scenario.scenario().bridge().modes()
        );
        for field in ["bridge.modes", "road.frequencies", "solver.time_step"] {
            errors.push(field, message.clone());
        }
        return Err(SimulationRefusal::Invalid(errors));
    }
    if cancel.load(Ordering::Relaxed) {
        return Err(SimulationRefusal::Cancelled);
    }
    let refused = |e: SimulationError| match e {
        // The crossing stopped because the client left: nobody reads this answer.
        SimulationError::Cancelled => SimulationRefusal::Cancelled,
        e => {
            let field = e.field().unwrap_or_default();
            SimulationRefusal::Invalid(ValidationErrors::single(field, e.to_string()))
        }
    };
    let simulator = Simulator::new(&scenario).map_err(refused)?;
    if !history {
        let summary = simulator
            .simulate_cancellable(speed, RoadInput::Scenario, cancel)
            .map_err(refused)?;
        return Ok(serde_json::to_value(summary)?);
    }
    let steps = simulator.steps_at(speed);
    if steps > MAX_HISTORY_STEPS {
        return Err(SimulationRefusal::HistoryTooLong { steps });
    }
    let (summary, history) = simulator
        .simulate_with_history_cancellable(speed, RoadInput::Scenario, cancel)
        .map_err(refused)?;
    let mut answer = serde_json::to_value(summary)?;
    answer["history"] = serde_json::to_value(history)?;
    Ok(answer)
}
