//! Validation of a speed study's definition and construction of its bridges' simulators
//! (docs/physics.md §6.1).

use super::definition::SpeedSweepDefinition;
use super::grid::{frequency_for, linspace, omega_s, BridgePoint};
use super::SpeedSweep;
use crate::limits::{MAX_HARMONICS, MAX_TOTAL_RUNS};
use crate::physics::{Simulator, MAX_STEPS};
use crate::scenario::bounds::{FLEXURAL_RIGIDITY, SPEED};
use crate::scenario::{Formulation, RoadSpec, ScenarioDocument, Speed};
use crate::sensitivity::models::vbi::Output;
use crate::validation::{join_path, ValidationErrors};

/// Most speeds of a sweep.
const MAX_SWEEP_SPEEDS: u32 = 1000;
/// Most bridges of a sweep.
const MAX_SWEEP_BRIDGES: u32 = 200;
/// Most grid points (speeds × bridges) of a sweep.
const MAX_SWEEP_POINTS: u32 = 20_000;
/// Most random roads per grid point.
const MAX_SWEEP_REALISATIONS: u32 = 1000;

const RIGIDITY_FIELD: &str = "model.scenario.bridge.flexural_rigidity";

impl SpeedSweep {
    /// Checks every field of a sweep's model and builds it, reporting problems into `errors`;
    /// `selected` are the outputs to analyse and `seed` the study's seed.
    pub fn prepare(
        m: &SpeedSweepDefinition,
        selected: Vec<Output>,
        seed: u64,
        errors: &mut ValidationErrors,
    ) -> Option<Self> {
        let before = errors.errors.len();
        // A sweep's bridges are simple spans, which have no sections.
        crate::sensitivity::models::vbi::check_outputs(&selected, &[], errors);
        // Counts and the speed range.
        count(errors, "model.speed.count", m.speed.count, MAX_SWEEP_SPEEDS);
        count(
            errors,
            "model.bridge_frequency.count",
            m.bridge_frequency.count,
            MAX_SWEEP_BRIDGES,
        );
        let points = u64::from(m.speed.count).saturating_mul(u64::from(m.bridge_frequency.count));
        errors.check(
            points <= u64::from(MAX_SWEEP_POINTS),
            "model.speed.count",
            format!(
                "the grid has model.speed.count x model.bridge_frequency.count = {points} \
                 points; at most {MAX_SWEEP_POINTS} are allowed"
            ),
        );
        errors.check(
            m.realisations <= MAX_SWEEP_REALISATIONS,
            "model.realisations",
            format!(
                "must be an integer in [0, {MAX_SWEEP_REALISATIONS}], got {}",
                m.realisations
            ),
        );
        // Saturating: the counts are checked above but still arbitrary here.
        let runs = points.saturating_mul(u64::from(m.realisations.max(1)));
        errors.check(
            runs <= MAX_TOTAL_RUNS,
            "model.realisations",
            format!(
                "the sweep needs {points} points x {} runs = {runs} runs; at most \
                 {MAX_TOTAL_RUNS} are allowed",
                m.realisations.max(1)
            ),
        );
        SPEED.check_at(errors, "model.speed.min".into(), m.speed.min);
        SPEED.check_at(errors, "model.speed.max".into(), m.speed.max);
        ordered(
            errors,
            "model.speed",
            "min",
            "max",
            m.speed.min,
            m.speed.max,
            m.speed.count,
            "m/s",
        );
        let f = &m.bridge_frequency;
        for (name, value) in [("min_hz", f.min_hz), ("max_hz", f.max_hz)] {
            errors.check(
                value.is_finite() && value > 0.0,
                format!("model.bridge_frequency.{name}"),
                format!(
                    "must be a positive frequency (Hz), got {value}: a first frequency f needs \
                     EI = mu (2 L^2 f / pi)^2, and f <= 0 needs a rigidity that is not positive"
                ),
            );
        }
        ordered(
            errors,
            "model.bridge_frequency",
            "min_hz",
            "max_hz",
            f.min_hz,
            f.max_hz,
            f.count,
            "Hz",
        );
        // The scenario, first as given: no speed, no rigidity (the sweep sets it).
        if let Some(bridge) = m.scenario.get("bridge").and_then(|b| b.as_object()) {
            if bridge.contains_key("flexural_rigidity") {
                errors.push(
                    RIGIDITY_FIELD,
                    "must be absent in a speed_sweep: each bridge's rigidity is set from \
                     model.bridge_frequency at the scenario's mass and span",
                );
            }
            // The rigidity from a first frequency is the closed form of one simply supported
            // span (docs/physics.md §6.1); a beam bridge's first frequency is not.
            if bridge.get("kind").is_some_and(|k| k != "simply_supported") {
                errors.push(
                    "model.scenario.bridge.kind",
                    "must be absent or \"simply_supported\" in a speed_sweep: each bridge's \
                     rigidity is set from its first frequency by the closed form of one simply \
                     supported span",
                );
            }
        }
        let doc = match ScenarioDocument::from_value(&m.scenario, "model.scenario") {
            Ok(doc) => doc,
            Err(e) => {
                errors.extend_prefixed("", e);
                return None;
            }
        };
        if doc.speed.is_some() {
            errors.push(
                "model.scenario.speed",
                "must be absent in a speed_sweep: the speeds are model.speed",
            );
        }
        let (span, mu) = (
            doc.scenario.bridge().span(),
            doc.scenario.bridge().mass_per_length(),
        );
        // The frequencies the rigidity bound allows at this mass and span.
        let (f_lo, f_hi) = (
            frequency_for(FLEXURAL_RIGIDITY.min, span, mu),
            frequency_for(FLEXURAL_RIGIDITY.max, span, mu),
        );
        for (name, value) in [("min_hz", f.min_hz), ("max_hz", f.max_hz)] {
            if value.is_finite() && value > 0.0 && !(f_lo..=f_hi).contains(&value) {
                errors.push(
                    format!("model.bridge_frequency.{name}"),
                    format!(
                        "must lie in [{f_lo:.4}, {f_hi:.4}] Hz for this span ({span} m) and mass \
                         ({mu} kg/m): {} allows EI in [{:e}, {:e}] N m^2, got {value} Hz",
                        FLEXURAL_RIGIDITY.field, FLEXURAL_RIGIDITY.min, FLEXURAL_RIGIDITY.max
                    ),
                );
            }
        }
        let random_temporal = matches!(
            doc.scenario.road(),
            RoadSpec::Random(r) if r.formulation() == Formulation::Temporal
        );
        if m.realisations > 0 && !random_temporal {
            errors.push(
                "model.realisations",
                "realisations > 0 draw random roads from the scenario's road spectrum: give \
                 model.scenario.road a class or gd_n0 (temporal formulation), or set \
                 realisations to 0 to run the scenario's road as given",
            );
        }
        if errors.errors.len() > before {
            return None;
        }
        // One simulator per bridge, each from the scenario with its own rigidity.
        let design = Speed::new(m.speed.max, "model.speed.max").ok()?;
        let speeds = linspace(m.speed.min, m.speed.max, m.speed.count);
        let bridges: Vec<BridgePoint> = linspace(f.min_hz, f.max_hz, f.count)
            .into_iter()
            .map(|f_b| BridgePoint::new(f_b, span, mu))
            .collect();
        let harmonics = doc.scenario.road().harmonics().max(1) as u64;
        let modes = doc.scenario.bridge().modes() as u64;
        let mut simulators = Vec::with_capacity(bridges.len());
        let mut work_per_run = 0u64;
        for bridge in &bridges {
            let mut value = m.scenario.clone();
            if let Some(obj) = value.as_object_mut() {
                let b = obj.entry("bridge").or_insert_with(|| serde_json::json!({}));
                if let Some(b) = b.as_object_mut() {
                    b.insert(
                        "flexural_rigidity".to_string(),
                        serde_json::json!(bridge.flexural_rigidity),
                    );
                }
            }
            let scenario = match ScenarioDocument::from_value(&value, "model.scenario") {
                Ok(doc) => doc.scenario,
                Err(e) => {
                    errors.extend_prefixed("", e);
                    return None;
                }
            };
            let simulator = match Simulator::with_design_speed(&scenario, design) {
                Ok(s) => s,
                Err(e) => {
                    let field = e.field().map_or("model.scenario".to_string(), |f| {
                        join_path("model.scenario", f)
                    });
                    errors.push(field, format!("for f_b = {} Hz: {e}", bridge.f_b));
                    return None;
                }
            };
            let steps = simulator.steps_at(m.speed.min);
            if steps > MAX_STEPS {
                errors.push(
                    "model.speed.min",
                    format!(
                        "a crossing at {} m/s of the bridge of f_b = {} Hz takes {steps} time \
                         steps of {} s; at most {MAX_STEPS} are allowed: raise model.speed.min, \
                         lower model.bridge_frequency.max_hz or model.scenario.bridge.modes",
                        m.speed.min,
                        bridge.f_b,
                        simulator.time_step()
                    ),
                );
                return None;
            }
            work_per_run = work_per_run.max(
                (steps as u64)
                    .saturating_mul(modes)
                    .saturating_mul(harmonics),
            );
            simulators.push(simulator);
        }
        let road = if m.realisations > 0 {
            let Some(grid) = simulators[0].road_grid() else {
                errors.push(
                    "model.scenario.road",
                    "realisations > 0 need a random temporal road, whose harmonics are drawn",
                );
                return None;
            };
            if grid.count > MAX_HARMONICS {
                errors.push(
                    "model.scenario.road.frequencies",
                    format!(
                        "a sweep draws at most {MAX_HARMONICS} harmonics, got {}",
                        grid.count
                    ),
                );
                return None;
            }
            Some(grid)
        } else {
            None
        };
        Some(Self {
            omega_s: speeds.iter().map(|&v| omega_s(v, span)).collect(),
            speeds,
            bridges,
            simulators,
            span,
            mass_per_length: mu,
            road,
            realisations: m.realisations,
            output_names: selected.iter().map(|o| o.name().to_string()).collect(),
            selected,
            seed,
            work_per_run,
        })
    }
}

/// A grid's count in `[1, max]`.
fn count(errors: &mut ValidationErrors, field: &str, n: u32, max: u32) {
    errors.check(
        (1..=max).contains(&n),
        field,
        format!("must be an integer in [1, {max}], got {n}"),
    );
}

/// `lo <= hi`, and `lo < hi` when the grid has more than one value.
#[allow(clippy::too_many_arguments)]
fn ordered(
    errors: &mut ValidationErrors,
    prefix: &str,
    lo_name: &str,
    hi_name: &str,
    lo: f64,
    hi: f64,
    count: u32,
    unit: &str,
) {
    if !(lo.is_finite() && hi.is_finite()) {
        return;
    }
    if lo > hi || (count > 1 && lo == hi) {
        errors.push(
            format!("{prefix}.{hi_name}"),
            format!(
                "must exceed {prefix}.{lo_name} = {lo} {unit} (or equal it with count 1), got \
                 {hi} {unit}"
            ),
        );
    }
}
