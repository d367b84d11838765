//! Observers of a crossing's runs: the summary maxima (always) and the full time history of a
//! lone run (on request).

use super::bridge::Bridge;
use serde::Serialize;

/// What the time loop of `L` runs at one speed hands its recorder after each step (and at
/// t = 0), docs/physics.md §4.1: per lane the mid-span response (statically corrected when the
/// bridge asks for it, §5), the geometry the lanes share, and per lane the axle forces and the road
/// under the tyres. A lone run is one lane.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a, const L: usize> {
    /// Time since the start (s).
    pub time: f64,
    /// Per lane: mid-span deflection (m, positive downward).
    pub deflection: [f64; L],
    /// Per lane: mid-span bottom-fibre strain (-, positive in tension).
    pub strain: [f64; L],
    /// Per lane: mid-span acceleration (m/s², positive upward).
    pub acceleration: [f64; L],
    /// Axle positions (m, from the left support).
    pub x: &'a [f64],
    /// Whether each axle is on the deck.
    pub on: &'a [bool],
    /// Per axle, per lane: downward force (N).
    pub force: &'a [[f64; L]],
    /// Per tyre, per lane: road height under it (m).
    pub road: &'a [[f64; L]],
    /// Per output section of a beam bridge (docs/physics.md §5.2), per lane: its response
    /// (statically corrected as the mid-span's is); empty for the simple span.
    pub sections: &'a [SectionSample<L>],
}

/// Every lane's response at one output section of a beam bridge after one step
/// (docs/physics.md §5.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionSample<const L: usize> {
    /// Deflection (m, positive downward).
    pub deflection: [f64; L],
    /// Bottom-fibre strain (-, positive in tension).
    pub strain: [f64; L],
    /// Acceleration (m/s², positive upward).
    pub acceleration: [f64; L],
}

impl<const L: usize> Default for SectionSample<L> {
    fn default() -> Self {
        Self {
            deflection: [0.0; L],
            strain: [0.0; L],
            acceleration: [0.0; L],
        }
    }
}

/// Running extremes of every lane's response at one output section (docs/physics.md §5.2):
/// both signs of deflection and strain (the governing one is chosen against the static
/// response), and the largest |acceleration|.
#[derive(Debug, Clone, Copy)]
pub struct SectionRecord<const L: usize> {
    /// Largest deflection (m, downward).
    pub max_deflection: [f64; L],
    /// Least deflection (m, downward; negative when the section rises).
    pub min_deflection: [f64; L],
    /// Largest strain (-).
    pub max_strain: [f64; L],
    /// Least strain (-; negative in compression, as over a support).
    pub min_strain: [f64; L],
    /// Largest |acceleration| (m/s²).
    pub max_acceleration: [f64; L],
}

impl<const L: usize> Default for SectionRecord<L> {
    fn default() -> Self {
        Self {
            max_deflection: [f64::NEG_INFINITY; L],
            min_deflection: [f64::INFINITY; L],
            max_strain: [f64::NEG_INFINITY; L],
            min_strain: [f64::INFINITY; L],
            max_acceleration: [0.0; L],
        }
    }
}

// Lane loops index several arrays by the same lane.
#[allow(clippy::needless_range_loop)]
impl<const L: usize> SectionRecord<L> {
    #[inline(always)]
    fn record(&mut self, s: &SectionSample<L>) {
        for l in 0..L {
            self.max_deflection[l] = self.max_deflection[l].max(s.deflection[l]);
            self.min_deflection[l] = self.min_deflection[l].min(s.deflection[l]);
            self.max_strain[l] = self.max_strain[l].max(s.strain[l]);
            self.min_strain[l] = self.min_strain[l].min(s.strain[l]);
            self.max_acceleration[l] = self.max_acceleration[l].max(s.acceleration[l].abs());
        }
    }
}

/// Something that observes the `L` runs of a time loop step by step.
pub trait Recorder<const L: usize> {
    /// Called with the lanes' samples at t = 0 and after every step.
    fn record(&mut self, sample: &Sample<'_, L>);
}

impl<const L: usize, A: Recorder<L>, B: Recorder<L>> Recorder<L> for (A, B) {
    #[inline(always)]
    fn record(&mut self, sample: &Sample<'_, L>) {
        self.0.record(sample);
        self.1.record(sample);
    }
}

/// Running maxima and tyre-force statistics of `L` runs at one speed stepped together (a lone run
/// is one lane) (docs/physics.md §4.1): every quantity is kept as `[f64; L]`, so that one step's
/// bookkeeping of every run is a few vector operations. The runs' axles are at the same places,
/// so when an axle is on the deck is shared; each lane takes exactly the values it would take
/// for its run alone.
#[derive(Debug, Clone)]
pub struct SummaryRecorder<const L: usize = 1> {
    /// Per run: largest mid-span deflection (m, downward).
    pub max_deflection: [f64; L],
    /// Per run: when it occurred (s).
    pub max_deflection_time: [f64; L],
    /// Per run: largest mid-span strain (-).
    pub max_strain: [f64; L],
    /// Per run: largest |mid-span acceleration| (m/s²).
    pub max_acceleration: [f64; L],
    /// Per axle, per run, while on the deck: peak force (N).
    pub peak_force: Vec<[f64; L]>,
    /// Per axle, per run, while on the deck: least force (N).
    pub min_force: Vec<[f64; L]>,
    sum: Vec<[f64; L]>,
    sum_sq: Vec<[f64; L]>,
    count: Vec<usize>,
    /// Per run: least axle force over the whole run, approach included (N).
    pub min_force_overall: [f64; L],
    /// Per output section of a beam bridge: its extremes (docs/physics.md §5.2).
    pub sections: Vec<SectionRecord<L>>,
}

// Lane loops index several arrays by the same lane, and vectorise over the lanes.
#[allow(clippy::needless_range_loop)]
impl<const L: usize> SummaryRecorder<L> {
    /// A recorder of `L` runs of a vehicle with `axles` axles.
    pub fn new(axles: usize) -> Self {
        Self {
            max_deflection: [f64::NEG_INFINITY; L],
            max_deflection_time: [0.0; L],
            max_strain: [f64::NEG_INFINITY; L],
            max_acceleration: [0.0; L],
            peak_force: vec![[f64::NEG_INFINITY; L]; axles],
            min_force: vec![[f64::INFINITY; L]; axles],
            sum: vec![[0.0; L]; axles],
            sum_sq: vec![[0.0; L]; axles],
            count: vec![0; axles],
            min_force_overall: [f64::INFINITY; L],
            sections: Vec::new(),
        }
    }

    /// A recorder of `L` runs of a vehicle with `axles` axles over a bridge with `sections`
    /// output sections (docs/physics.md §5.2).
    pub fn with_sections(axles: usize, sections: usize) -> Self {
        Self {
            sections: vec![SectionRecord::default(); sections],
            ..Self::new(axles)
        }
    }

    /// Dynamic load coefficient per axle of run `l`: standard deviation of its force while on
    /// the deck over its static load (-); 0 for an axle that never reached the deck.
    pub fn dynamic_load_coefficients(&self, l: usize, weights: &[f64]) -> Vec<f64> {
        (0..weights.len())
            .map(|i| {
                let n = self.count[i] as f64;
                if n < 2.0 {
                    return 0.0;
                }
                let mean = self.sum[i][l] / n;
                let var = (self.sum_sq[i][l] / n - mean * mean).max(0.0);
                var.sqrt() / weights[i]
            })
            .collect()
    }

    /// Records every run's sample at `time` (s): mid-span deflection (m, downward), strain (-)
    /// and acceleration (m/s²) per run, whether each axle is on the deck, and `force(i)`, the
    /// downward force (N) of axle `i` per run.
    #[inline(always)]
    fn record_runs(
        &mut self,
        time: f64,
        (deflection, strain, acceleration): (&[f64; L], &[f64; L], &[f64; L]),
        on: &[bool],
        force: impl Fn(usize) -> [f64; L],
    ) {
        for l in 0..L {
            if deflection[l] > self.max_deflection[l] {
                self.max_deflection[l] = deflection[l];
                self.max_deflection_time[l] = time;
            }
            self.max_strain[l] = self.max_strain[l].max(strain[l]);
            self.max_acceleration[l] = self.max_acceleration[l].max(acceleration[l].abs());
        }
        for (i, &on) in on.iter().enumerate() {
            let p = force(i);
            for l in 0..L {
                self.min_force_overall[l] = self.min_force_overall[l].min(p[l]);
            }
            if on {
                let (peak, min) = (&mut self.peak_force[i], &mut self.min_force[i]);
                let (sum, sum_sq) = (&mut self.sum[i], &mut self.sum_sq[i]);
                for l in 0..L {
                    peak[l] = peak[l].max(p[l]);
                    min[l] = min[l].min(p[l]);
                    sum[l] += p[l];
                    sum_sq[l] += p[l] * p[l];
                }
                self.count[i] += 1;
            }
        }
    }
}

impl<const L: usize> Recorder<L> for SummaryRecorder<L> {
    #[inline(always)]
    fn record(&mut self, s: &Sample<'_, L>) {
        let response = (&s.deflection, &s.strain, &s.acceleration);
        self.record_runs(s.time, response, s.on, |i| s.force[i]);
        for (rec, sample) in self.sections.iter_mut().zip(s.sections) {
            rec.record(sample);
        }
    }
}

/// Time histories of one crossing (docs/physics.md §5).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct TimeHistory {
    /// Time (s).
    pub time: Vec<f64>,
    /// Mid-span deflection (m, positive downward).
    pub deflection: Vec<f64>,
    /// Quasi-static mid-span deflection under the static axle loads (m, positive downward).
    pub static_deflection: Vec<f64>,
    /// Mid-span bottom-fibre strain (-).
    pub strain: Vec<f64>,
    /// Mid-span acceleration (m/s², upward).
    pub acceleration: Vec<f64>,
    /// Downward force of each axle (N), axle-major.
    pub axle_force: Vec<Vec<f64>>,
    /// Road height under each tyre (m), tyre-major.
    pub road: Vec<Vec<f64>>,
    /// A beam bridge's output sections (docs/physics.md §5.2); absent for the simple span.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub sections: Vec<SectionHistory>,
}

/// The time histories at one output section of a beam bridge (docs/physics.md §5.2).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SectionHistory {
    /// The section's name.
    pub name: String,
    /// Its position (m from the left abutment).
    pub x: f64,
    /// Deflection (m, positive downward).
    pub deflection: Vec<f64>,
    /// Bottom-fibre strain (-, tension positive).
    pub strain: Vec<f64>,
    /// Acceleration (m/s², upward).
    pub acceleration: Vec<f64>,
}

impl TimeHistory {
    /// The history as CSV text: one row per sample, a header naming each column with its unit.
    pub fn to_csv(&self) -> String {
        use std::fmt::Write;
        let mut out =
            String::from("time_s,deflection_m,static_deflection_m,strain,acceleration_m_s2");
        for i in 0..self.axle_force.len() {
            let _ = write!(out, ",axle{}_force_n", i + 1);
        }
        for i in 0..self.road.len() {
            let _ = write!(out, ",road{}_m", i + 1);
        }
        for s in &self.sections {
            let n = &s.name;
            let _ = write!(out, ",{n}_deflection_m,{n}_strain,{n}_acceleration_m_s2");
        }
        out.push('\n');
        for n in 0..self.time.len() {
            let _ = write!(
                out,
                "{},{},{},{},{}",
                self.time[n],
                self.deflection[n],
                self.static_deflection[n],
                self.strain[n],
                self.acceleration[n]
            );
            for f in &self.axle_force {
                let _ = write!(out, ",{}", f[n]);
            }
            for r in &self.road {
                let _ = write!(out, ",{}", r[n]);
            }
            for s in &self.sections {
                let _ = write!(
                    out,
                    ",{},{},{}",
                    s.deflection[n], s.strain[n], s.acceleration[n]
                );
            }
            out.push('\n');
        }
        out
    }
}

/// Records every sample into a [`TimeHistory`].
#[derive(Debug, Clone)]
pub struct HistoryRecorder {
    /// What has been recorded.
    pub history: TimeHistory,
    bridge: Bridge,
    weights: Vec<f64>,
    tyres: usize,
}

impl HistoryRecorder {
    /// A recorder for a vehicle with static loads `weights` (N) and `tyres` tyres on `bridge`.
    pub fn new(bridge: &Bridge, weights: &[f64], tyres: usize) -> Self {
        Self {
            history: TimeHistory {
                axle_force: vec![Vec::new(); weights.len()],
                road: vec![Vec::new(); tyres],
                sections: bridge
                    .sections
                    .iter()
                    .map(|s| SectionHistory {
                        name: s.name.clone(),
                        x: s.x,
                        ..SectionHistory::default()
                    })
                    .collect(),
                ..TimeHistory::default()
            },
            bridge: bridge.clone(),
            weights: weights.to_vec(),
            tyres,
        }
    }
}

impl Recorder<1> for HistoryRecorder {
    fn record(&mut self, s: &Sample<'_, 1>) {
        let h = &mut self.history;
        h.time.push(s.time);
        h.deflection.push(s.deflection[0]);
        h.static_deflection
            .push(-self.bridge.static_midspan(s.x, &self.weights).0);
        h.strain.push(s.strain[0]);
        h.acceleration.push(s.acceleration[0]);
        for (f, [p]) in h.axle_force.iter_mut().zip(s.force) {
            f.push(*p);
        }
        for (r, [v]) in h.road.iter_mut().zip(&s.road[..self.tyres]) {
            r.push(*v);
        }
        for (h, s) in h.sections.iter_mut().zip(s.sections) {
            h.deflection.push(s.deflection[0]);
            h.strain.push(s.strain[0]);
            h.acceleration.push(s.acceleration[0]);
        }
    }
}
