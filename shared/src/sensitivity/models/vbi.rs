//! The vehicle–bridge simulator as a study model: inputs are the speed and one standard
//! Rayleigh variate `U_k` per road harmonic (and, optionally, the phases `Phi_k`).
//!
//! The model passes `U_k` to the simulator, which scales `C_k = beta_k(v) U_k` with the run's own
//! speed (docs/statistics.md §1): the design's inputs stay independent although the road's
//! amplitudes depend on the speed.

use super::{FailedRun, Input, Law, Model, ModelError};
use crate::physics::{RoadInput, RunSummary, Simulator};
use crate::validation::ValidationErrors;
use std::f64::consts::PI;

/// An analysed output of a crossing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    /// Dynamic increment factor of mid-span deflection (-).
    DifDisplacement,
    /// Dynamic increment factor of mid-span strain (-).
    DifStrain,
    /// Max |mid-span acceleration| / g (-).
    NormalizedAcceleration,
    /// One of the three at an output section of a beam bridge (docs/physics.md §5.2),
    /// named `<output>@<section>`, e.g. `dif_strain@support_1`.
    At(SectionOutput),
}

/// Longest output name at a section: the longest quantity, `@`, the longest section name.
const MAX_SECTION_OUTPUT: usize = 24 + crate::scenario::bounds::MAX_SECTION_NAME;

/// An output at a named section of a beam bridge (docs/physics.md §5.2): which quantity, and
/// its whole name kept inline so that outputs stay plain values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SectionOutput {
    /// The quantity: one of the three mid-span outputs' kinds.
    quantity: Quantity,
    /// Bytes of the name `<output>@<section>` (ASCII).
    name: [u8; MAX_SECTION_OUTPUT],
    /// How many of them.
    len: u8,
    /// Where the section name starts (after the `@`).
    at: u8,
}

/// What an output measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Quantity {
    Displacement,
    Strain,
    Acceleration,
}

impl SectionOutput {
    /// The section's name.
    pub fn section(&self) -> &str {
        &self.full()[self.at as usize..]
    }

    fn full(&self) -> &str {
        // Built from ASCII only (`Output::from_name`).
        std::str::from_utf8(&self.name[..self.len as usize]).unwrap_or_default()
    }
}

impl Output {
    /// Every mid-span output, in the order of docs/physics.md §5.
    pub const ALL: [Output; 3] = [
        Output::DifDisplacement,
        Output::DifStrain,
        Output::NormalizedAcceleration,
    ];

    /// The output's name in study documents.
    pub fn name(&self) -> &str {
        match self {
            Output::DifDisplacement => "dif_displacement",
            Output::DifStrain => "dif_strain",
            Output::NormalizedAcceleration => "normalized_acceleration",
            Output::At(s) => s.full(),
        }
    }

    /// The output of that name: a mid-span one, or `<output>@<section>` with a section name
    /// of 1-32 of `a-z`, `0-9` and `_` (whether the bridge has it is
    /// [`check_outputs`]' question).
    pub(crate) fn from_name(name: &str) -> Option<Self> {
        if let Some(o) = Self::ALL.into_iter().find(|o| o.name() == name) {
            return Some(o);
        }
        let (base, section) = name.split_once('@')?;
        let quantity = match base {
            "dif_displacement" => Quantity::Displacement,
            "dif_strain" => Quantity::Strain,
            "normalized_acceleration" => Quantity::Acceleration,
            _ => return None,
        };
        let section_ok = (1..=crate::scenario::bounds::MAX_SECTION_NAME).contains(&section.len())
            && (section.bytes()).all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_');
        if !section_ok {
            return None;
        }
        let mut bytes = [0; MAX_SECTION_OUTPUT];
        bytes[..name.len()].copy_from_slice(name.as_bytes());
        Some(Output::At(SectionOutput {
            quantity,
            name: bytes,
            len: name.len() as u8,
            at: (base.len() + 1) as u8,
        }))
    }

    /// This output of a run's `summary`; NaN for a section the run does not have (which
    /// [`check_outputs`] refuses before any run).
    pub fn value(&self, summary: &RunSummary) -> f64 {
        match self {
            Output::DifDisplacement => summary.dif_displacement,
            Output::DifStrain => summary.dif_strain,
            Output::NormalizedAcceleration => summary.normalized_acceleration,
            Output::At(s) => {
                let found = summary.sections.iter().find(|x| x.name == s.section());
                found
                    .and_then(|x| match s.quantity {
                        Quantity::Displacement => x.dif_displacement,
                        Quantity::Strain => Some(x.dif_strain),
                        Quantity::Acceleration => x.normalized_acceleration,
                    })
                    .unwrap_or(f64::NAN)
            }
        }
    }
}

/// Checks that every output at a section names one of the bridge's `sections` (name, and
/// whether a support holds it) and asks for what it has (a held section has a strain only),
/// recording errors against `outputs[i]`.
pub fn check_outputs(
    selected: &[Output],
    sections: &[(&str, bool)],
    errors: &mut ValidationErrors,
) {
    let names: Vec<&str> = sections.iter().map(|s| s.0).collect();
    for (i, o) in selected.iter().enumerate() {
        let Output::At(s) = o else { continue };
        let field = format!("outputs[{i}]");
        match sections.iter().find(|x| x.0 == s.section()) {
            None if sections.is_empty() => errors.push(
                field,
                format!(
                    "`{}` asks for a section, and only a beam bridge (model.scenario.bridge.kind \
                     \"beam\") has sections; the simple span's outputs are dif_displacement, \
                     dif_strain, normalized_acceleration",
                    o.name()
                ),
            ),
            None => errors.push(
                field,
                format!(
                    "`{}`: the bridge has no section `{}`; its sections are {}",
                    o.name(),
                    s.section(),
                    names.join(", ")
                ),
            ),
            Some((_, true)) if s.quantity != Quantity::Strain => errors.push(
                field,
                format!(
                    "`{}`: section `{}` sits on a support, whose deflection and acceleration are \
                     zero; ask for dif_strain@{}",
                    o.name(),
                    s.section(),
                    s.section()
                ),
            ),
            Some(_) => {}
        }
    }
}

/// The simulator prepared for a study's runs.
#[derive(Debug)]
pub struct VbiModel {
    simulator: Simulator,
    harmonics: usize,
    phases_are_inputs: bool,
    selected: Vec<Output>,
    inputs: Vec<Input>,
    outputs: Vec<String>,
}

impl VbiModel {
    /// The model over the road's `harmonics` (temporal or spatial grid) with speeds uniform on
    /// `[speed_min, speed_max]` (m/s; one speed when they are equal),
    /// analysing `selected`; with `phases_are_inputs` each run draws its own phases (a group of
    /// their own) instead of sharing its phase set's.
    pub fn new(
        simulator: Simulator,
        harmonics: usize,
        speed_min: f64,
        speed_max: f64,
        phases_are_inputs: bool,
        selected: Vec<Output>,
    ) -> Self {
        let mut inputs = vec![Input {
            name: "speed".to_string(),
            law: Law::Uniform {
                min: speed_min,
                max: speed_max,
            },
        }];
        inputs.extend((0..harmonics).map(|k| Input {
            name: format!("U_{k}"),
            law: Law::Rayleigh,
        }));
        if phases_are_inputs {
            inputs.extend((0..harmonics).map(|k| Input {
                name: format!("Phi_{k}"),
                law: Law::Uniform {
                    min: 0.0,
                    max: 2.0 * PI,
                },
            }));
        }
        let outputs = selected.iter().map(|o| o.name().to_string()).collect();
        Self {
            simulator,
            harmonics,
            phases_are_inputs,
            selected,
            inputs,
            outputs,
        }
    }
}

impl Model for VbiModel {
    fn inputs(&self) -> &[Input] {
        &self.inputs
    }

    fn fixed_phase_count(&self) -> usize {
        if self.phases_are_inputs {
            0
        } else {
            self.harmonics
        }
    }

    fn outputs(&self) -> &[String] {
        &self.outputs
    }

    fn evaluate(&self, x: &[f64], phases: &[f64], out: &mut [f64]) -> Result<(), ModelError> {
        let summary = self.simulator.simulate(x[0], self.road(x, phases))?;
        self.write(&summary, out);
        Ok(())
    }

    /// The runs grouped by speed (bitwise equal: in a Saltelli row, A and its band mixes, and B
    /// and its speed mix), each group crossing the bridge together
    /// ([`Simulator::simulate_lanes`], docs/physics.md §4.1).
    fn evaluate_many(&self, xs: &[f64], phases: &[f64], out: &mut [f64]) -> Result<(), FailedRun> {
        let (d, n) = (self.inputs.len(), self.outputs.len());
        let runs: Vec<&[f64]> = xs.chunks_exact(d).collect();
        // Each run's result with its position, groups in order of their first run.
        let mut results: Vec<(usize, Result<RunSummary, ModelError>)> =
            Vec::with_capacity(runs.len());
        let mut grouped = vec![false; runs.len()];
        for r in 0..runs.len() {
            if grouped[r] {
                continue;
            }
            let speed = runs[r][0];
            let group: Vec<usize> = (r..runs.len())
                .filter(|&s| runs[s][0].to_bits() == speed.to_bits())
                .collect();
            let roads: Vec<RoadInput<'_>> = group
                .iter()
                .map(|&s| {
                    grouped[s] = true;
                    self.road(runs[s], phases)
                })
                .collect();
            let summaries = self.simulator.simulate_lanes(speed, &roads);
            for (&s, summary) in group.iter().zip(summaries) {
                results.push((s, summary.map_err(ModelError::from)));
            }
        }
        results.sort_by_key(|(run, _)| *run);
        for ((run, result), o) in results.into_iter().zip(out.chunks_exact_mut(n)) {
            match result {
                Ok(summary) => self.write(&summary, o),
                Err(error) => return Err(FailedRun { run, error }),
            }
        }
        Ok(())
    }
}

impl VbiModel {
    /// The road of the run with inputs `x`, given its phase set's fixed `phases` (rad).
    fn road<'a>(&self, x: &'a [f64], phases: &'a [f64]) -> RoadInput<'a> {
        let k = self.harmonics;
        let rayleigh = &x[1..1 + k];
        let phases = if self.phases_are_inputs {
            &x[1 + k..1 + 2 * k]
        } else {
            phases
        };
        RoadInput::Variates { rayleigh, phases }
    }

    /// The selected outputs of `summary`, into `out`.
    fn write(&self, summary: &RunSummary, out: &mut [f64]) {
        for (o, which) in out.iter_mut().zip(&self.selected) {
            *o = which.value(summary);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::SimulationScenario;
    use crate::sensitivity::design::{Design, Group, SamplerKind};

    /// The Table IV model on the paper's 710 harmonics, speeds 10-36 m/s, every output.
    fn model() -> VbiModel {
        let doc = serde_json::json!({"road": {"class": "A"}, "speed": 36.0});
        let scenario = SimulationScenario::from_value(&doc, "").expect("valid scenario");
        let sim = Simulator::new(&scenario).expect("scenario prepares");
        VbiModel::new(sim, 710, 10.0, 36.0, false, Output::ALL.to_vec())
    }

    /// Speed and three bands of harmonics, as in Table IV.
    fn groups() -> Vec<Group> {
        let band = |name: &str, k: std::ops::Range<usize>| Group {
            name: name.to_string(),
            members: k.map(|k| 1 + k).collect(),
        };
        vec![
            Group {
                name: "speed".to_string(),
                members: vec![0],
            },
            band("low", 0..200),
            band("mid", 200..400),
            band("high", 400..710),
        ]
    }

    #[test]
    fn a_row_evaluated_at_once_gives_the_bits_of_its_runs_one_by_one() {
        let model = model();
        let laws = model.inputs().iter().map(|i| i.law).collect::<Vec<_>>();
        let (d, n) = (model.inputs().len(), model.outputs().len());
        // First order (6 runs a row: 4 at A's speed, 2 at B's) and second order (10 runs).
        for (second_order, rows) in [(false, 2), (true, 1)] {
            let design = Design::new(
                laws.clone(),
                &groups(),
                second_order,
                SamplerKind::Sobol,
                5,
                710,
            );
            let runs = design.layout().runs_per_row();
            let ps = design.phase_set(0);
            let (mut a, mut b) = (vec![0.0; d], vec![0.0; d]);
            for row in 0..rows {
                ps.base_row(row, &mut a, &mut b);
                let mut xs = vec![0.0; runs * d];
                for (t, x) in xs.chunks_exact_mut(d).enumerate() {
                    ps.run_inputs(t, &a, &b, x);
                }
                let mut together = vec![0.0; runs * n];
                model
                    .evaluate_many(&xs, ps.phases(), &mut together)
                    .expect("the row runs");
                for (t, (x, y)) in xs.chunks_exact(d).zip(together.chunks_exact(n)).enumerate() {
                    let mut alone = vec![0.0; n];
                    model
                        .evaluate(x, ps.phases(), &mut alone)
                        .expect("the run runs");
                    let bits = |v: &[f64]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(
                        bits(y),
                        bits(&alone),
                        "row {row}, run {t}: {y:?} vs {alone:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_first_failing_run_of_a_row_is_reported_with_its_place() {
        let model = model();
        let (d, n) = (model.inputs().len(), model.outputs().len());
        let (rayleigh, phases) =
            crate::physics::road::seeded_variates(2, 710, crate::scenario::Amplitudes::Rayleigh);
        // Runs 0 and 2 share a speed; run 1 is too fast, and so is run 3.
        let speeds = [20.0, 40.0, 20.0, 41.0];
        let xs: Vec<f64> = speeds
            .iter()
            .flat_map(|&v| std::iter::once(v).chain(rayleigh.iter().copied()))
            .collect();
        let mut out = vec![f64::NAN; speeds.len() * n];
        let failed = model.evaluate_many(&xs, &phases, &mut out).unwrap_err();
        assert_eq!(failed.run, 1);
        assert_eq!(failed.error.field().as_deref(), Some("model.speed.max"));
        let mut alone = vec![0.0; n];
        model
            .evaluate(&xs[..d], &phases, &mut alone)
            .expect("run 0 runs");
        assert_eq!(&out[..n], &alone[..]);
    }
}
