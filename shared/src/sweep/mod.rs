//! Speed studies (docs/physics.md §6.1): the simulator over a grid of speeds and first bridge
//! frequencies, the local maxima of each output along the speed, and the critical frequency
//! ratios of the paper's Fig. 5 and Table III.
//!
//! A [`SpeedSweep`] is prepared once from a validated definition (one [`Simulator`] per bridge,
//! whose `flexural_rigidity` gives it the requested frequency at the scenario's mass and span)
//! and then runs any grid point on its own: point `p` is bridge `p / speeds`, speed
//! `p % speeds`, and realisation `r` of its road is drawn from `(seed, r, p)` alone, so the
//! study runs through the same batches, queue and workers as a sensitivity study and gives
//! identical results for any batching.

pub(crate) mod definition;
pub(crate) mod grid;
mod prepare;
pub mod results;
pub(crate) mod ridges;

use crate::physics::{HarmonicGrid, RoadInput, Simulator};
use crate::sensitivity::counter_rng::{CounterRng, Purpose};
use crate::sensitivity::models::vbi::Output;
use crate::sensitivity::models::{Law, ModelError};
use grid::BridgePoint;
use results::{GridValue, PaperRatio, SweepOutput};
use ridges::LocalMaximum;
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// A speed study prepared to run its grid points.
#[derive(Debug)]
pub struct SpeedSweep {
    speeds: Vec<f64>,
    omega_s: Vec<f64>,
    bridges: Vec<BridgePoint>,
    simulators: Vec<Simulator>,
    span: f64,
    mass_per_length: f64,
    /// The road's harmonics when realisations are drawn.
    road: Option<HarmonicGrid>,
    realisations: u32,
    selected: Vec<Output>,
    output_names: Vec<String>,
    seed: u64,
    work_per_run: u64,
}

/// A run of a grid point that failed.
#[derive(Debug, Clone, PartialEq)]
pub struct PointError {
    /// Which run: speed, bridge and realisation, for messages.
    pub run: String,
    /// Why.
    pub source: ModelError,
}

impl SpeedSweep {
    /// Grid points, bridges × speeds.
    pub fn points(&self) -> u32 {
        (self.speeds.len() * self.bridges.len()) as u32
    }

    /// Runs of one grid point: its realisations, or 1 on the scenario's road.
    pub(crate) fn runs_per_point(&self) -> u32 {
        self.realisations.max(1)
    }

    /// Names of the analysed outputs, in the order of a run's values.
    pub fn output_names(&self) -> &[String] {
        &self.output_names
    }

    /// Work units of one run, at most: `steps × modes × max(harmonics, 1)` of the longest
    /// crossing (the lowest speed on the stiffest bridge, whose time step is the shortest).
    pub fn work_per_run(&self) -> u64 {
        self.work_per_run
    }

    /// The speeds (m/s).
    pub fn speeds(&self) -> &[f64] {
        &self.speeds
    }

    /// The bridges, lowest frequency first.
    pub fn bridges(&self) -> &[BridgePoint] {
        &self.bridges
    }

    /// Speed circular frequencies `omega_s = pi v / L` of the speeds (rad/s).
    pub fn omega_s(&self) -> &[f64] {
        &self.omega_s
    }

    /// Mass per length of every bridge (kg/m).
    pub fn mass_per_length(&self) -> f64 {
        self.mass_per_length
    }

    /// Random roads per point (0: the scenario's road as given).
    pub fn realisations(&self) -> u32 {
        self.realisations
    }

    /// Span of every bridge (m).
    pub fn span(&self) -> f64 {
        self.span
    }

    /// Runs grid point `point` (`< points()`), appending per run its outputs to `values`.
    pub(crate) fn evaluate_point(
        &self,
        point: u32,
        values: &mut Vec<f64>,
    ) -> Result<(), PointError> {
        let n = self.speeds.len();
        let (b, s) = (point as usize / n, point as usize % n);
        let (simulator, speed) = (&self.simulators[b], self.speeds[s]);
        let run = |r: Option<u32>| match r {
            Some(r) => format!(
                "v = {speed} m/s, f_b = {} Hz, realisation {r}",
                self.bridges[b].f_b
            ),
            None => format!("v = {speed} m/s, f_b = {} Hz", self.bridges[b].f_b),
        };
        match self.road {
            None => {
                let summary = simulator
                    .simulate(speed, RoadInput::Scenario)
                    .map_err(|e| PointError {
                        run: run(None),
                        source: e.into(),
                    })?;
                self.push(&summary, values);
            }
            Some(grid) => {
                let (mut rayleigh, mut phases) = (vec![0.0; grid.count], vec![0.0; grid.count]);
                for r in 0..self.realisations {
                    // docs/physics.md §6.1: a sweep has no Saltelli design, so its `Sample`
                    // streams are free to draw the roads, one stream per (realisation, point).
                    let mut rng = CounterRng::new(self.seed, Purpose::Sample, r, u64::from(point));
                    for u in rayleigh.iter_mut() {
                        *u = Law::Rayleigh.from_unit(rng.next_open01());
                    }
                    for p in phases.iter_mut() {
                        *p = 2.0 * PI * rng.next_open01();
                    }
                    let road = RoadInput::Variates {
                        rayleigh: &rayleigh,
                        phases: &phases,
                    };
                    let summary = simulator.simulate(speed, road).map_err(|e| PointError {
                        run: run(Some(r)),
                        source: e.into(),
                    })?;
                    self.push(&summary, values);
                }
            }
        }
        Ok(())
    }

    fn push(&self, summary: &crate::physics::RunSummary, values: &mut Vec<f64>) {
        values.extend(self.selected.iter().map(|o| o.value(summary)));
    }

    /// The per-output results from every point's values in point order (per point, per run,
    /// per output), as `SpeedSweep::evaluate_point` appends them.
    pub fn outputs(&self, values: &[f64]) -> BTreeMap<String, SweepOutput> {
        let (n_out, runs) = (self.selected.len(), self.runs_per_point() as usize);
        let n = self.speeds.len();
        let mut out = BTreeMap::new();
        for (o, which) in self.selected.iter().enumerate() {
            let mut grid = Vec::with_capacity(self.points() as usize);
            let mut maxima: Vec<LocalMaximum> = Vec::new();
            for (b, bridge) in self.bridges.iter().enumerate() {
                let start = grid.len();
                for (s, &speed) in self.speeds.iter().enumerate() {
                    let p = b * n + s;
                    let x: Vec<f64> = (0..runs)
                        .map(|r| values[(p * runs + r) * n_out + o])
                        .collect();
                    let mut g = GridValue {
                        speed,
                        omega_s: self.omega_s[s],
                        f_b: bridge.f_b,
                        omega_b: bridge.omega_b,
                        value: x[0],
                        mean: None,
                        std: None,
                        p95: None,
                    };
                    if self.road.is_some() {
                        let (mean, std, p95) = results::summary(&x);
                        (g.value, g.mean, g.std, g.p95) = (mean, Some(mean), Some(std), Some(p95));
                    }
                    grid.push(g);
                }
                let y: Vec<f64> = grid[start..].iter().map(|g| g.value).collect();
                maxima.extend(ridges::maxima_along_speed(
                    &self.speeds,
                    &self.omega_s,
                    &y,
                    bridge.f_b,
                    bridge.omega_b,
                ));
            }
            let fitted = (*which != Output::NormalizedAcceleration).then(|| {
                ridges::critical_ratios(&maxima)
                    .into_iter()
                    .map(|c| c.on_span(self.span))
                    .collect::<Vec<_>>()
            });
            let paper = fitted
                .as_ref()
                .and_then(|f| PaperRatio::table(which.name(), f));
            out.insert(
                which.name().to_string(),
                SweepOutput {
                    grid,
                    maxima,
                    critical_ratios: fitted,
                    paper_table_iii: paper,
                },
            );
        }
        out
    }

    /// Notes that go with every results document of a sweep.
    pub fn notes(&self) -> Vec<String> {
        let mut notes = vec![
            format!(
                "The bridge frequency f_b varies through the flexural rigidity EI = mu (2 L^2 f_b \
                 / pi)^2 at fixed mass (mu = {} kg/m) and span (L = {} m); omega_s = pi v / L \
                 (paper eq. 17), omega_b = 2 pi f_b.",
                self.mass_per_length, self.span
            ),
            format!(
                "Local maxima are interior grid samples along the speed, refined by a parabola; \
                 critical ratios are least-squares lines omega_s = FR_c omega_b through the \
                 origin, one per ridge of maxima (maxima sorted by omega_s / omega_b, cut where \
                 neighbours differ by more than {:.0} %, at least {} maxima); the acceleration \
                 gets none, as in the paper.",
                100.0 * ridges::RIDGE_GAP,
                ridges::MIN_RIDGE_MAXIMA
            ),
        ];
        notes.push(if self.road.is_some() {
            format!(
                "Each point is the mean of {} random roads from the scenario's road spectrum, \
                 drawn from (seed, realisation, point); std and p95 are over those roads.",
                self.realisations
            )
        } else {
            "Each point is one run on the scenario's road as given (smooth unless the \
             scenario gives a road)."
                .to_string()
        });
        notes
    }
}
