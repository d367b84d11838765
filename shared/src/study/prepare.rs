//! Validation of a study definition and construction of its model and groups.

use super::bands;
use super::definition::*;
use super::results::{GroupDescription, GroupKind};
use super::road_grid::{Edges, GridKind, RoadGrid};
use crate::limits::{MAX_HARMONICS, MAX_TOTAL_RUNS};
use crate::physics::Simulator;
use crate::scenario::bounds::SPEED;
use crate::scenario::{Formulation, RoadSpec, ScenarioDocument, Speed};
use crate::sensitivity::design::{Group, SamplerKind};
use crate::sensitivity::models::g_function::GFunction;
use crate::sensitivity::models::ishigami::Ishigami;
use crate::sensitivity::models::vbi::{Output, VbiModel};
use crate::sensitivity::models::Model;
use crate::sensitivity::sobol_sequence;
use crate::validation::ValidationErrors;

/// A group with what the results document says about it.
#[derive(Debug, Clone)]
pub struct GroupInfo {
    /// Members and name.
    pub group: Group,
    /// Its description in results.
    pub description: GroupDescription,
}

/// What a valid definition builds.
pub struct Prepared {
    /// The model.
    pub model: Box<dyn Model>,
    /// Its groups, a partition of its inputs, in report order.
    pub groups: Vec<GroupInfo>,
    /// Work units of one run, at most (see [`crate::physics::cost::work`]); the
    /// number of inputs for an analytic model.
    pub work_per_run: u64,
}

/// Checks every field of `def` and builds its model; all problems are reported at once.
pub fn prepare(def: &StudyDefinition) -> Result<Prepared, ValidationErrors> {
    let mut errors = ValidationErrors::new();
    check_name(&def.name, &mut errors);
    errors.check(
        (MIN_SAMPLES..=MAX_SAMPLES).contains(&def.samples),
        "samples",
        format!(
            "must be an integer in [{MIN_SAMPLES}, {MAX_SAMPLES}], got {}",
            def.samples
        ),
    );
    errors.check(
        (1..=MAX_PHASE_SETS).contains(&def.phase_sets),
        "phase_sets",
        format!(
            "must be an integer in [1, {MAX_PHASE_SETS}], got {}",
            def.phase_sets
        ),
    );
    errors.check(
        (MIN_RESAMPLES..=MAX_RESAMPLES).contains(&def.resamples),
        "resamples",
        format!(
            "must be an integer in [{MIN_RESAMPLES}, {MAX_RESAMPLES}], got {}",
            def.resamples
        ),
    );
    errors.check(
        def.conf_level > 0.0 && def.conf_level < 1.0,
        "conf_level",
        format!(
            "must lie in the open interval (0, 1), got {}",
            def.conf_level
        ),
    );
    let built = match &def.model {
        ModelDefinition::Ishigami(m) => ishigami(m, &mut errors),
        ModelDefinition::GFunction(m) => g_function(m, &mut errors),
        ModelDefinition::Vbi(m) => vbi(m, def.outputs.as_deref(), &mut errors),
        ModelDefinition::SpeedSweep(_) => {
            // Study::new prepares a sweep with crate::sweep; this is the sensitivity path.
            errors.push("model.kind", "a speed_sweep is not a sensitivity study");
            None
        }
    };
    if matches!(
        def.model,
        ModelDefinition::Ishigami(_) | ModelDefinition::GFunction(_)
    ) {
        if let Some(outputs) = &def.outputs {
            errors.check(
                outputs.len() == 1 && outputs[0] == "y",
                "outputs",
                "an analytic model has the single output `y`: give [\"y\"] or leave it out",
            );
        }
    }
    if let Some(p) = &built {
        let g = p.groups.len() as u64;
        let runs_per_row = if def.second_order { 2 * g + 2 } else { g + 2 };
        // Saturating: samples and phase_sets are any u32 here, their own checks aside.
        let runs = u64::from(def.phase_sets)
            .saturating_mul(u64::from(def.samples))
            .saturating_mul(runs_per_row);
        errors.check(
            runs <= MAX_TOTAL_RUNS,
            "samples",
            format!(
                "the study needs phase_sets x samples x {runs_per_row} runs per row = {runs} \
                 runs; at most {MAX_TOTAL_RUNS} are allowed: lower samples or phase_sets"
            ),
        );
        let dims = 2 * p.model.inputs().len();
        if def.sampler == SamplerKind::Sobol {
            errors.check(
                dims <= sobol_sequence::max_dimensions(),
                "sampler",
                format!(
                    "Sobol' points of {dims} dimensions are needed; the direction numbers \
                     cover {}: use \"random\" or fewer inputs",
                    sobol_sequence::max_dimensions()
                ),
            );
        }
    }
    match built {
        Some(p) if errors.is_empty() => Ok(p),
        _ => Err(errors),
    }
}

/// A study's name: not blank, at most [`MAX_NAME_CHARS`] characters, no control characters.
pub fn check_name(name: &str, errors: &mut ValidationErrors) {
    errors.check(
        !name.trim().is_empty()
            && name.chars().count() <= MAX_NAME_CHARS
            && !crate::validation::has_control(name),
        "name",
        format!(
            "must be a non-empty name of at most {MAX_NAME_CHARS} characters, with no control \
             characters (line breaks, escapes, bidirectional overrides)"
        ),
    );
}

/// One group per input of an analytic model, named `x1`, `x2`, ...
fn singletons(n: usize) -> Vec<GroupInfo> {
    (0..n)
        .map(|i| info(format!("x{}", i + 1), GroupKind::Input, vec![i], None))
        .collect()
}

fn info(name: String, kind: GroupKind, members: Vec<usize>, band: Option<&Band>) -> GroupInfo {
    GroupInfo {
        description: GroupDescription {
            name: name.clone(),
            kind,
            inputs: members.len(),
            min_hz: band.and_then(|b| b.min_hz),
            max_hz: band.and_then(|b| b.max_hz),
            min_wavelength_m: band.and_then(|b| b.min_wavelength_m),
            max_wavelength_m: band.and_then(|b| b.max_wavelength_m),
            min_cycles_per_m: band.and_then(|b| b.min_cycles_per_m),
            max_cycles_per_m: band.and_then(|b| b.max_cycles_per_m),
            coverage: None,
        },
        group: Group { name, members },
    }
}

fn ishigami(m: &IshigamiDefinition, errors: &mut ValidationErrors) -> Option<Prepared> {
    errors.range("model.a", m.a, -1e6, 1e6);
    errors.range("model.b", m.b, -1e6, 1e6);
    Some(Prepared {
        model: Box::new(Ishigami::new(m.a, m.b)),
        groups: singletons(3),
        work_per_run: 3,
    })
}

fn g_function(m: &GFunctionDefinition, errors: &mut ValidationErrors) -> Option<Prepared> {
    let n = m.a.len();
    if !(1..=MAX_G_INPUTS).contains(&n) {
        errors.push(
            "model.a",
            format!("must hold between 1 and {MAX_G_INPUTS} coefficients, got {n}"),
        );
        return None;
    }
    for (i, a) in m.a.iter().enumerate() {
        errors.range(format!("model.a[{i}]"), *a, 0.0, 1e12);
    }
    let groups = match &m.groups {
        None => singletons(n),
        Some(groups) => {
            if groups.len() > MAX_GROUPS {
                errors.push(
                    "model.groups",
                    format!("at most {MAX_GROUPS} groups, got {}", groups.len()),
                );
                return None;
            }
            let mut owner = vec![None; n];
            let mut out = Vec::new();
            for (g, members) in groups.iter().enumerate() {
                errors.check(
                    !members.is_empty(),
                    format!("model.groups[{g}]"),
                    "must list at least one input index",
                );
                for (j, &i) in members.iter().enumerate() {
                    let field = format!("model.groups[{g}][{j}]");
                    if i >= n {
                        errors.push(field, format!("input index {i} outside 0..{n} (0-based)"));
                    } else if let Some(other) = owner[i] {
                        errors.push(field, format!("input {i} is already in group {other}"));
                    } else {
                        owner[i] = Some(g);
                    }
                }
                let mut sorted: Vec<usize> = members.iter().copied().filter(|&i| i < n).collect();
                sorted.sort_unstable();
                sorted.dedup();
                out.push(info(format!("g{}", g + 1), GroupKind::Group, sorted, None));
            }
            let rest: Vec<usize> = (0..n).filter(|&i| owner[i].is_none()).collect();
            if !rest.is_empty() {
                out.push(info("rest".to_string(), GroupKind::Rest, rest, None));
            }
            out
        }
    };
    Some(Prepared {
        model: Box::new(GFunction::new(m.a.clone())),
        groups,
        work_per_run: n as u64,
    })
}

fn vbi(
    m: &VbiDefinition,
    outputs: Option<&[String]>,
    errors: &mut ValidationErrors,
) -> Option<Prepared> {
    let selected = select_outputs(outputs, errors);
    vbi_model(m, selected, errors)
}

/// The simulator's outputs a study analyses: `outputs` by name, or all of them when absent.
pub fn select_outputs(outputs: Option<&[String]>, errors: &mut ValidationErrors) -> Vec<Output> {
    let mut selected = Vec::new();
    match outputs {
        None => selected.extend(Output::ALL),
        Some(list) => {
            errors.check(!list.is_empty(), "outputs", "must name at least one output");
            for (i, name) in list.iter().enumerate() {
                match Output::from_name(name) {
                    Some(o) if selected.contains(&o) => {
                        errors.push(format!("outputs[{i}]"), format!("`{name}` is given twice"))
                    }
                    Some(o) => selected.push(o),
                    None => errors.push(
                        format!("outputs[{i}]"),
                        format!(
                            "unknown output `{name}`; allowed: dif_displacement, dif_strain, \
                             normalized_acceleration, or one of them at a beam bridge's section \
                             as `<output>@<section>` (e.g. dif_strain@support_1)"
                        ),
                    ),
                }
            }
        }
    }
    selected
}

fn vbi_model(
    m: &VbiDefinition,
    selected: Vec<Output>,
    errors: &mut ValidationErrors,
) -> Option<Prepared> {
    // Speed: the simulator's own bound.
    let speed_min = SPEED.check_at(errors, "model.speed.min".into(), m.speed.min);
    let speed_max = SPEED.check_at(errors, "model.speed.max".into(), m.speed.max);
    let speed_ok = SPEED.contains(speed_min) && SPEED.contains(speed_max);
    if speed_ok && speed_min > speed_max {
        errors.push(
            "model.speed.max",
            format!(
                "must be at least model.speed.min = {} m/s, got {} m/s",
                m.speed.min, m.speed.max
            ),
        );
    }
    let resolved = bands::resolve(&m.bands, errors);
    let checked = resolved
        .as_ref()
        .and_then(|(list, paths)| bands::check(list, *paths, errors));
    // Scenario, then the road's grid.
    let scenario = match ScenarioDocument::from_value(&m.scenario, "model.scenario") {
        Ok(doc) if doc.speed.is_some() => {
            errors.push(
                "model.scenario.speed",
                "must be absent in a study: the speed is an input, drawn from model.speed",
            );
            return None;
        }
        Ok(doc) => doc.scenario,
        Err(e) => {
            errors.extend_prefixed("", e);
            return None;
        }
    };
    let RoadSpec::Random(road) = scenario.road() else {
        errors.push(
            "model.scenario.road",
            "a study needs a random road (a class or gd_n0 with its temporal or spatial \
             frequency grid), whose harmonics are the inputs",
        );
        return None;
    };
    let (Ok(min), Ok(max)) = (
        Speed::new(speed_min, "model.speed.min"),
        Speed::new(speed_max, "model.speed.max"),
    ) else {
        return None;
    };
    if min > max {
        return None;
    }
    let simulator = match Simulator::with_design_speed(&scenario, max) {
        Ok(s) => s,
        Err(e) => {
            let field = e.field().map_or("model.scenario".to_string(), |f| {
                crate::validation::join_path("model.scenario", f)
            });
            errors.push(field, e.to_string());
            return None;
        }
    };
    crate::sensitivity::models::vbi::check_outputs(&selected, &simulator.sections(), errors);
    let steps = simulator.steps_at(min.get());
    if steps > crate::physics::MAX_STEPS {
        errors.push(
            "model.speed.min",
            format!(
                "a crossing at {} m/s takes {steps} time steps of {} s; at most {} are allowed: \
                 raise model.speed.min or model.scenario.solver.time_step",
                m.speed.min,
                simulator.time_step(),
                crate::physics::MAX_STEPS
            ),
        );
        return None;
    }
    let (Some((bands, paths)), Some(edges)) = (resolved, checked) else {
        // Which harmonics a band holds means nothing while the bands themselves are wrong.
        return None;
    };
    if road.frequencies() > MAX_HARMONICS {
        errors.push(
            "model.scenario.road.frequencies",
            format!(
                "a study samples at most {MAX_HARMONICS} harmonics, got {}",
                road.frequencies()
            ),
        );
        return None;
    }
    let grid = match road.formulation() {
        Formulation::Temporal => {
            let Some(grid) = simulator.road_grid() else {
                errors.push(
                    "model.scenario.road",
                    "the road has no temporal harmonic grid",
                );
                return None;
            };
            RoadGrid::temporal(&grid)
        }
        Formulation::Spatial => {
            let (lo, hi) = road.grid();
            RoadGrid::spatial(lo, hi, road.frequencies())
        }
    };
    let k = grid.count();
    let before = errors.errors.len();
    for (i, e) in edges.iter().enumerate() {
        if e.grid_kind() != grid.kind() {
            let (given, wanted) = match grid.kind() {
                GridKind::Temporal => (
                    "wavelengths or cycles/m",
                    "a temporal grid: give min_hz and max_hz, or make the road's formulation \
                     \"spatial\"",
                ),
                GridKind::Spatial => (
                    "Hz",
                    "a spatial grid (formulation \"spatial\"): give min_wavelength_m and \
                     max_wavelength_m, or min_cycles_per_m and max_cycles_per_m",
                ),
            };
            errors.push(
                paths.band(i),
                format!("is given in {given}, but the road's harmonics lie on {wanted}"),
            );
        }
    }
    if errors.errors.len() > before {
        return None;
    }
    let mut owner: Vec<Option<usize>> = vec![None; k];
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); bands.len()];
    for (b, e) in edges.iter().enumerate() {
        for h in grid.members(*e) {
            if owner[h].is_none() {
                owner[h] = Some(b);
                members[b].push(h);
            }
        }
    }
    for (i, (b, mem)) in bands.iter().zip(&members).enumerate() {
        if mem.is_empty() {
            let (lo, hi) = edges[i].pair();
            let unit = edges[i].unit();
            let hint = match paths {
                bands::Paths::List => "",
                bands::Paths::Scan => {
                    ": raise model.scenario.road.frequencies, lower per_octave or narrow the scan"
                }
            };
            errors.push(
                paths.band(i),
                format!(
                    "`{}` [{lo}, {hi}) {unit} holds no harmonic of the road's grid ({}){hint}",
                    b.name,
                    grid.describe()
                ),
            );
        }
    }
    let eigen = crate::physics::eigen::report(&scenario);
    let cover = |name: &str, mem: &[usize], e: Option<Edges>| {
        grid.coverage(name, mem, e, min.get(), max.get(), &eigen)
    };
    let mut groups = vec![info("speed".to_string(), GroupKind::Speed, vec![0], None)];
    for ((b, mem), e) in bands.iter().zip(members).zip(&edges) {
        let mut g = info(
            b.name.clone(),
            GroupKind::Band,
            mem.iter().map(|h| 1 + h).collect(),
            Some(b),
        );
        g.description.coverage = cover(&b.name, &mem, Some(*e));
        groups.push(g);
    }
    let rest: Vec<usize> = (0..k).filter(|&h| owner[h].is_none()).collect();
    if !rest.is_empty() {
        let mut g = info(
            "rest".to_string(),
            GroupKind::Rest,
            rest.iter().map(|h| 1 + h).collect(),
            None,
        );
        g.description.coverage = cover("rest", &rest, None);
        groups.push(g);
    }
    if m.phases_as_group {
        groups.push(info(
            "phases".to_string(),
            GroupKind::Phases,
            (1 + k..1 + 2 * k).collect(),
            None,
        ));
    }
    let work_per_run = (steps as u64)
        .saturating_mul(scenario.bridge().modes() as u64)
        .saturating_mul(k.max(1) as u64);
    let model = VbiModel::new(
        simulator,
        k,
        min.get(),
        max.get(),
        m.phases_as_group,
        selected,
    );
    Some(Prepared {
        model: Box::new(model),
        groups,
        work_per_run,
    })
}
