//! `GET /v1/studies/{id}/export[?format=json|csv][&inputs=all|groups|none]`, streamed: the
//! SALib export written one phase set at a time from a blocking task through a bounded channel,
//! so the server holds at most a few phase sets of it however large the study, and
//! gzip-compressed on the way when the client accepts it; `HEAD` says its size before it is
//! asked for (docs/service.md §2).
//!
//! JSON: with `inputs=all` (the default) the bytes are those of
//! `serde_json::to_string(&study.salib_export(&outputs))` over all done batches: the document's
//! head (problem, `second_order`, outputs) is the export of no batch with its empty
//! `phase_sets` array left open, then each complete phase set's design in order,
//! comma-separated, then the closing brackets. With `groups` or `none` the head also says
//! `inputs` and names X's columns (`x_columns`), and each phase set's `x` holds those columns:
//! one per group, or none. The problem dictionary is the whole one either way, so SALib's
//! `sobol.analyze(problem, Y)` reads any of them.
//!
//! CSV: a header line `phase_set,row,run,<X's columns>,<outputs>`, then one line per run of
//! each complete phase set in SALib's row order, every number in Rust's shortest round-trip
//! form, so the CSV reads back to the JSON export's values bit for bit.

use super::results::ResultsError;
use crate::queue::views;
use crate::store::Readers;
use axum::body::{Body, Bytes};
use axum::http::{header, HeaderMap};
use std::fmt::Write as _;
use std::io::Write as _;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use tokio::sync::mpsc;
use uuid::Uuid;
use vbi_shared::study::{SalibExport, SalibPhaseSet, Study};

/// Chunks (phase sets) serialised ahead of the client.
const CHUNKS_AHEAD: usize = 2;

/// The end of the head: the empty `phase_sets` array, the last field of the export.
const EMPTY_TAIL: &str = "[]}";

/// The key of the export's last field, before which a choice of inputs names X's columns.
const PHASE_SETS_KEY: &str = "\"phase_sets\":";

/// Why an export stopped mid-stream (its body then ends in an error).
#[derive(Debug, thiserror::Error)]
enum ExportError {
    /// A phase set's outputs could not be read.
    #[error(transparent)]
    Read(#[from] crate::queue::QueueError),
    /// A phase set's outputs do not make an export.
    #[error(transparent)]
    Aggregation(#[from] vbi_shared::study::AggregationError),
    /// A phase set does not serialise.
    #[error(transparent)]
    Serialise(#[from] serde_json::Error),
    /// A phase set lacks an output the head names.
    #[error("phase set {phase_set} has no output {name}")]
    MissingOutput {
        /// The phase set.
        phase_set: u32,
        /// The output.
        name: String,
    },
    /// The compression failed.
    #[error(transparent)]
    Compression(#[from] std::io::Error),
}

/// The layout of an export, the `format` query parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum ExportFormat {
    /// The `SalibExport` document (`application/json`), the default.
    Json,
    /// One line per run (`text/csv`): phase set, base row, run label, inputs, outputs.
    Csv,
}

impl ExportFormat {
    /// The format a `format` query value names (absent: JSON); `None` for an unknown one.
    pub(crate) fn parse(value: Option<&str>) -> Option<Self> {
        match value {
            None | Some("json") => Some(Self::Json),
            Some("csv") => Some(Self::Csv),
            Some(_) => None,
        }
    }

    /// The `Content-Type` of the body.
    pub(crate) fn content_type(self) -> &'static str {
        match self {
            Self::Json => "application/json",
            Self::Csv => "text/csv; charset=utf-8",
        }
    }
}

/// Which inputs an export carries, the `inputs` query parameter. The outputs are the same in
/// each; the inputs are most of an export's size (Table IV: 711 numbers a run beside 3 outputs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum ExportInputs {
    /// Every input of every run, one column per problem variable (the default).
    All,
    /// One column per group in the problem's order of groups: a group of one input is that
    /// input (the speed in m/s); a group of several is the mean of its inputs' columns (a band:
    /// the mean of its harmonics' Rayleigh probabilities u_k, larger when the band is rougher).
    Groups,
    /// No inputs: the outputs alone, which is all `sobol.analyze` needs beside the problem.
    None,
}

impl ExportInputs {
    /// The choice an `inputs` query value names (absent: all); `None` for an unknown one.
    pub(crate) fn parse(value: Option<&str>) -> Option<Self> {
        match value {
            None | Some("all") => Some(Self::All),
            Some("groups") => Some(Self::Groups),
            Some("none") => Some(Self::None),
            Some(_) => None,
        }
    }

    /// The query value of this choice.
    fn as_str(self) -> &'static str {
        match self {
            Self::All => "all",
            Self::Groups => "groups",
            Self::None => "none",
        }
    }
}

/// What an export is made of: its layout and which inputs it carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ExportChoice {
    /// JSON or CSV.
    pub(crate) format: ExportFormat,
    /// All inputs, one per group, or none.
    pub(crate) inputs: ExportInputs,
}

/// Whether the request's `Accept-Encoding` accepts gzip (`gzip`, `x-gzip` or `*`, with a
/// non-zero `q`).
pub(crate) fn accepts_gzip(headers: &HeaderMap) -> bool {
    headers
        .get_all(header::ACCEPT_ENCODING)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|coding| {
            let mut parts = coding.split(';').map(str::trim);
            let name = parts.next().unwrap_or_default().to_ascii_lowercase();
            let refused = parts.any(|p| {
                p.strip_prefix("q=")
                    .and_then(|q| q.trim().parse::<f64>().ok())
                    .is_some_and(|q| q <= 0.0)
            });
            ["gzip", "x-gzip", "*"].contains(&name.as_str()) && !refused
        })
}

/// The export of study `id` as `choice` says, as a streamed body, gzip-compressed when `gzip`;
/// 409 when the document's head cannot be made.
pub(crate) fn body(
    readers: Readers,
    id: Uuid,
    study: Arc<Study>,
    choice: ExportChoice,
    gzip: bool,
) -> Result<Body, ResultsError> {
    let empty = study.salib_export(&[])?;
    let layout = Layout::new(choice, &study, &empty)?;
    let (tx, rx) = mpsc::channel(CHUNKS_AHEAD);
    tokio::task::spawn_blocking(move || {
        let mut sink = Sink::new(tx.clone(), gzip);
        let abort = |why: ExportError| {
            tracing::error!(study = %id, error = %why, "export aborted");
            let _ = tx.blocking_send(Err(std::io::Error::other(why.to_string())));
        };
        if let Err(e) = stream(&readers, id, &study, &layout, &mut sink) {
            return abort(e);
        }
        if let Err(e) = sink.finish() {
            abort(e);
        }
    });
    Ok(Body::from_stream(Chunks(rx)))
}

/// The body of a `HEAD` answer: none, but of unknown length, as the streamed GET's is, so the
/// answer claims no `Content-Length` (a `0` would misstate the GET's size).
pub(crate) fn head_body() -> Body {
    let (_, rx) = mpsc::channel(1);
    Body::from_stream(Chunks(rx))
}

/// Sends the head, each complete phase set and the tail into `sink`; `Ok` also when the client
/// went away (nothing more to do), `Err` when a phase set cannot be read or laid out.
fn stream(
    readers: &Readers,
    id: Uuid,
    study: &Study,
    layout: &Layout,
    sink: &mut Sink,
) -> Result<(), ExportError> {
    if !sink.send(&layout.head)? {
        return Ok(());
    }
    let mut first = true;
    for r in 0..study.plan_phase_sets() {
        let outputs = readers.read_blocking(|c| views::phase_set_outputs(c, id, r))?;
        if outputs.is_empty() {
            continue;
        }
        let export = study.salib_export(&outputs)?;
        for set in export.phase_sets {
            let chunk = layout.phase_set(set, first)?;
            first = false;
            // A closed channel: the client went away; stop computing.
            if !sink.send(&chunk)? {
                return Ok(());
            }
        }
    }
    sink.send(layout.tail).map(|_| ())
}

/// The size of study `id`'s export as `choice` says, uncompressed, in bytes, without writing
/// it: its head and tail, and its first complete phase set's bytes once for every phase set
/// that has outputs (phase sets of one study are laid out alike, their numbers differ in
/// length by a few characters; a phase set still running counts as complete). Exact when the
/// study has one phase set; the cost of one phase set's export however large the study. 409
/// when the document's head cannot be made.
pub(crate) fn estimated_size(
    readers: &Readers,
    id: Uuid,
    study: &Study,
    choice: ExportChoice,
) -> Result<u64, ResultsError> {
    let empty = study.salib_export(&[])?;
    let layout = Layout::new(choice, study, &empty)?;
    let (sets, first) = readers.read_blocking(|c| views::phase_sets_done(c, id))?;
    let mut per_set = None;
    if let Some(r) = first {
        let outputs = readers.read_blocking(|c| views::phase_set_outputs(c, id, r))?;
        if let Some(set) = study.salib_export(&outputs)?.phase_sets.into_iter().next() {
            let chunk = layout
                .phase_set(set, false)
                .map_err(|e| ResultsError::Internal(e.to_string()))?;
            per_set = Some(chunk.len() as u64);
        }
    }
    let phase_sets = match (per_set, layout.choice.format) {
        (None, _) => 0,
        // The first JSON phase set has no comma before it.
        (Some(bytes), ExportFormat::Json) => sets * bytes - 1,
        (Some(bytes), ExportFormat::Csv) => sets * bytes,
    };
    Ok((layout.head.len() + layout.tail.len()) as u64 + phase_sets)
}

/// How the export's parts are written in one format.
struct Layout {
    choice: ExportChoice,
    /// The first chunk: the JSON document up to its `phase_sets` array, or the CSV header.
    head: String,
    /// The last chunk.
    tail: &'static str,
    /// Output names in the export's order (the CSV's last columns).
    outputs: Vec<String>,
    /// X's columns as the choice lays them out: for each, the problem's columns it is the
    /// mean of (`None`: every column as it is).
    columns: Option<Vec<Vec<usize>>>,
    /// The run labels of one base row in SALib's order: `A`, `AB_1..AB_G`, `BA_1..BA_G` (second
    /// order only), `B`.
    runs: Vec<String>,
}

impl Layout {
    /// The layout of `study`'s export, from its export of no batch.
    fn new(choice: ExportChoice, study: &Study, empty: &SalibExport) -> Result<Self, ResultsError> {
        let runs = run_labels(study.runs_per_row() as usize, empty.second_order);
        let (names, columns) = x_columns(choice.inputs, empty);
        let (head, tail) = match choice.format {
            ExportFormat::Json => {
                let text = serde_json::to_string(empty)
                    .map_err(|e| ResultsError::Internal(e.to_string()))?;
                let open = text.strip_suffix(EMPTY_TAIL).ok_or_else(|| {
                    ResultsError::Internal("the export does not end with its phase sets".into())
                })?;
                let open = match choice.inputs {
                    ExportInputs::All => open.to_string(),
                    inputs => {
                        let open = open.strip_suffix(PHASE_SETS_KEY).ok_or_else(|| {
                            ResultsError::Internal(
                                "the export's last field is not phase_sets".into(),
                            )
                        })?;
                        let names = serde_json::to_string(&names)
                            .map_err(|e| ResultsError::Internal(e.to_string()))?;
                        format!(
                            "{open}\"inputs\":\"{}\",\"x_columns\":{names},{PHASE_SETS_KEY}",
                            inputs.as_str()
                        )
                    }
                };
                (format!("{open}["), "]}")
            }
            ExportFormat::Csv => {
                let mut header = vec!["phase_set".to_string(), "row".into(), "run".into()];
                header.extend(names);
                header.extend(empty.outputs.iter().cloned());
                let fields: Vec<String> = header.iter().map(|c| quoted(c)).collect();
                (format!("{}\n", fields.join(",")), "")
            }
        };
        Ok(Self {
            choice,
            head,
            tail,
            outputs: empty.outputs.clone(),
            columns,
            runs,
        })
    }

    /// One phase set's chunk, its inputs as the choice lays them out; `first` when it is the
    /// first one sent.
    fn phase_set(&self, mut set: SalibPhaseSet, first: bool) -> Result<String, ExportError> {
        match &self.columns {
            None => {}
            // No inputs: no rows of X either (the CSV counts its runs by the outputs).
            Some(columns) if columns.is_empty() => set.x = Vec::new(),
            Some(columns) => set.x = set.x.iter().map(|row| project(row, columns)).collect(),
        }
        match self.choice.format {
            ExportFormat::Json => {
                let text = serde_json::to_string(&set)?;
                Ok(if first { text } else { format!(",{text}") })
            }
            ExportFormat::Csv => self.csv_rows(&set),
        }
    }

    /// The CSV lines of one phase set: one per run.
    fn csv_rows(&self, set: &SalibPhaseSet) -> Result<String, ExportError> {
        let columns: Vec<&Vec<f64>> = self
            .outputs
            .iter()
            .map(|name| {
                set.y.get(name).ok_or_else(|| ExportError::MissingOutput {
                    phase_set: set.phase_set,
                    name: name.clone(),
                })
            })
            .collect::<Result<_, _>>()?;
        let runs = columns.first().map_or(set.x.len(), |y| y.len());
        let mut out = String::new();
        for i in 0..runs {
            let (row, run) = (i / self.runs.len(), &self.runs[i % self.runs.len()]);
            let _ = write!(out, "{},{row},{run}", set.phase_set);
            let x = set.x.get(i).map_or(&[][..], Vec::as_slice);
            for v in x.iter().chain(columns.iter().map(|y| &y[i])) {
                // Display: Rust's shortest representation that parses back to the same f64.
                let _ = write!(out, ",{v}");
            }
            out.push('\n');
        }
        Ok(out)
    }
}

/// The names of X's columns under `inputs` and, unless every column is kept, the problem's
/// columns each is the mean of: the groups in order of first appearance (SALib's
/// `extract_group_names`; every input its own group when the problem has none), or none.
fn x_columns(inputs: ExportInputs, export: &SalibExport) -> (Vec<String>, Option<Vec<Vec<usize>>>) {
    let names = &export.problem.names;
    match inputs {
        ExportInputs::All => (names.clone(), None),
        ExportInputs::None => (Vec::new(), Some(Vec::new())),
        ExportInputs::Groups => {
            let group_of = export.problem.groups.as_ref().unwrap_or(names);
            let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
            for (i, g) in group_of.iter().enumerate() {
                match groups.iter_mut().find(|(name, _)| name == g) {
                    Some((_, members)) => members.push(i),
                    None => groups.push((g.clone(), vec![i])),
                }
            }
            let (names, members) = groups.into_iter().unzip();
            (names, Some(members))
        }
    }
}

/// A run's row of X reduced to `columns`: each the mean of the row's values at its members
/// (a member alone: its value, exactly).
fn project(row: &[f64], columns: &[Vec<usize>]) -> Vec<f64> {
    columns
        .iter()
        .map(|members| match members.as_slice() {
            [one] => row[*one],
            many => many.iter().map(|&i| row[i]).sum::<f64>() / many.len() as f64,
        })
        .collect()
}

/// The labels of the runs of one base row (docs/statistics.md §2): `A`, `AB_g` for each group
/// g, `BA_g` with second order, then `B`.
fn run_labels(runs_per_row: usize, second_order: bool) -> Vec<String> {
    let groups = if second_order {
        runs_per_row.saturating_sub(2) / 2
    } else {
        runs_per_row.saturating_sub(2)
    };
    let mut labels = vec!["A".to_string()];
    labels.extend((1..=groups).map(|g| format!("AB_{g}")));
    if second_order {
        labels.extend((1..=groups).map(|g| format!("BA_{g}")));
    }
    labels.push("B".to_string());
    labels
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn quoted(field: &str) -> String {
    if field.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}

/// The writing end: chunks into the channel, through a gzip encoder when asked.
struct Sink {
    tx: mpsc::Sender<Result<Bytes, std::io::Error>>,
    gzip: Option<libflate::gzip::Encoder<Vec<u8>>>,
}

impl Sink {
    /// A sink into `tx`, compressing when `gzip`.
    fn new(tx: mpsc::Sender<Result<Bytes, std::io::Error>>, gzip: bool) -> Self {
        let gzip = gzip.then(|| libflate::gzip::Encoder::new(Vec::new()).expect("into memory"));
        Self { tx, gzip }
    }

    /// Sends `text` (compressed and flushed, so each phase set reaches the client as it is
    /// made); `Ok(false)` when the client went away.
    fn send(&mut self, text: &str) -> Result<bool, ExportError> {
        let bytes = match &mut self.gzip {
            None => text.as_bytes().to_vec(),
            Some(encoder) => {
                encoder
                    .write_all(text.as_bytes())
                    .and_then(|()| encoder.flush())?;
                std::mem::take(encoder.as_inner_mut())
            }
        };
        Ok(bytes.is_empty() || self.tx.blocking_send(Ok(Bytes::from(bytes))).is_ok())
    }

    /// Ends the gzip stream (its last block and trailer).
    fn finish(self) -> Result<(), ExportError> {
        if let Some(encoder) = self.gzip {
            let rest = encoder.finish().into_result()?;
            let _ = self.tx.blocking_send(Ok(Bytes::from(rest)));
        }
        Ok(())
    }
}

/// The receiving end of the channel as a stream of body chunks.
struct Chunks(mpsc::Receiver<Result<Bytes, std::io::Error>>);

impl futures_core::Stream for Chunks {
    type Item = Result<Bytes, std::io::Error>;

    fn poll_next(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Self::Item>> {
        self.0.poll_recv(cx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    fn headers(value: &str) -> HeaderMap {
        let mut h = HeaderMap::new();
        h.insert(
            header::ACCEPT_ENCODING,
            HeaderValue::from_str(value).unwrap(),
        );
        h
    }

    #[test]
    fn gzip_is_used_only_when_accepted_with_a_positive_q() {
        assert!(accepts_gzip(&headers("gzip")));
        assert!(accepts_gzip(&headers("br;q=1.0, GZIP;q=0.5")));
        assert!(accepts_gzip(&headers("*")));
        assert!(!accepts_gzip(&headers("gzip;q=0")));
        assert!(!accepts_gzip(&headers("deflate, br")));
        assert!(!accepts_gzip(&HeaderMap::new()));
    }

    #[test]
    fn unknown_input_choices_are_refused_and_absent_means_all() {
        assert_eq!(ExportInputs::parse(None), Some(ExportInputs::All));
        for choice in [ExportInputs::All, ExportInputs::Groups, ExportInputs::None] {
            assert_eq!(ExportInputs::parse(Some(choice.as_str())), Some(choice));
        }
        assert_eq!(ExportInputs::parse(Some("some")), None);
    }

    #[test]
    fn a_group_column_is_its_lone_member_exactly_or_the_mean_of_its_members() {
        let row = [25.1, 0.25, 0.5, 0.75, 0.1];
        let columns = vec![vec![0], vec![1, 2, 3], vec![4]];
        assert_eq!(project(&row, &columns), [25.1, 0.5, 0.1]);
        assert_eq!(project(&row, &[]), Vec::<f64>::new());
    }

    #[test]
    fn run_labels_follow_salibs_row_order() {
        assert_eq!(run_labels(5, false), ["A", "AB_1", "AB_2", "AB_3", "B"]);
        assert_eq!(
            run_labels(8, true),
            ["A", "AB_1", "AB_2", "AB_3", "BA_1", "BA_2", "BA_3", "B"]
        );
    }
}
