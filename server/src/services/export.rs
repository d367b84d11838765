//! `GET /v1/studies/{id}/export[?format=json|csv]`, streamed: the SALib export written one
//! phase set at a time from a blocking task through a bounded channel, so the server holds at
//! most a few phase sets of it however large the study, and gzip-compressed on the way when the
//! client accepts it (docs/service.md §2).
//!
//! JSON: the bytes are those of `serde_json::to_string(&study.salib_export(&outputs))` over all
//! done batches: the document's head (problem, `second_order`, outputs) is the export of no
//! batch with its empty `phase_sets` array left open, then each complete phase set's design in
//! order, comma-separated, then the closing brackets.
//!
//! CSV: a header line `phase_set,row,run,<inputs>,<outputs>`, then one line per run of each
//! complete phase set in SALib's row order, every number in Rust's shortest round-trip form,
//! so the CSV reads back to the JSON export's values bit for bit.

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

/// The export of study `id` in `format` as a streamed body, gzip-compressed when `gzip`; 409
/// when the document's head cannot be made.
pub(crate) fn body(
    readers: Readers,
    id: Uuid,
    study: Arc<Study>,
    format: ExportFormat,
    gzip: bool,
) -> Result<Body, ResultsError> {
    let empty = study.salib_export(&[])?;
    let layout = Layout::new(format, &study, &empty)?;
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
        for set in &export.phase_sets {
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

/// How the export's parts are written in one format.
struct Layout {
    format: ExportFormat,
    /// The first chunk: the JSON document up to its `phase_sets` array, or the CSV header.
    head: String,
    /// The last chunk.
    tail: &'static str,
    /// Output names in the export's order (the CSV's last columns).
    outputs: Vec<String>,
    /// The run labels of one base row in SALib's order: `A`, `AB_1..AB_G`, `BA_1..BA_G` (second
    /// order only), `B`.
    runs: Vec<String>,
}

impl Layout {
    /// The layout of `study`'s export, from its export of no batch.
    fn new(format: ExportFormat, study: &Study, empty: &SalibExport) -> Result<Self, ResultsError> {
        let runs = run_labels(study.runs_per_row() as usize, empty.second_order);
        let (head, tail) = match format {
            ExportFormat::Json => {
                let text = serde_json::to_string(empty)
                    .map_err(|e| ResultsError::Internal(e.to_string()))?;
                let open = text.strip_suffix(EMPTY_TAIL).ok_or_else(|| {
                    ResultsError::Internal("the export does not end with its phase sets".into())
                })?;
                (format!("{open}["), "]}")
            }
            ExportFormat::Csv => {
                let mut columns = vec!["phase_set".to_string(), "row".into(), "run".into()];
                columns.extend(empty.problem.names.iter().cloned());
                columns.extend(empty.outputs.iter().cloned());
                let fields: Vec<String> = columns.iter().map(|c| quoted(c)).collect();
                (format!("{}\n", fields.join(",")), "")
            }
        };
        Ok(Self {
            format,
            head,
            tail,
            outputs: empty.outputs.clone(),
            runs,
        })
    }

    /// One phase set's chunk; `first` when it is the first one sent.
    fn phase_set(&self, set: &SalibPhaseSet, first: bool) -> Result<String, ExportError> {
        match self.format {
            ExportFormat::Json => {
                let text = serde_json::to_string(set)?;
                Ok(if first { text } else { format!(",{text}") })
            }
            ExportFormat::Csv => self.csv_rows(set),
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
        let mut out = String::new();
        for (i, x) in set.x.iter().enumerate() {
            let (row, run) = (i / self.runs.len(), &self.runs[i % self.runs.len()]);
            let _ = write!(out, "{},{row},{run}", set.phase_set);
            for v in x.iter().chain(columns.iter().map(|y| &y[i])) {
                // Display: Rust's shortest representation that parses back to the same f64.
                let _ = write!(out, ",{v}");
            }
            out.push('\n');
        }
        Ok(out)
    }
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
    fn run_labels_follow_salibs_row_order() {
        assert_eq!(run_labels(5, false), ["A", "AB_1", "AB_2", "AB_3", "B"]);
        assert_eq!(
            run_labels(8, true),
            ["A", "AB_1", "AB_2", "AB_3", "BA_1", "BA_2", "BA_3", "B"]
        );
    }
}
