//! `GET /v1/studies/{id}/export`, streamed: the SALib export written one phase set at a time
//! from a blocking task through a bounded channel, so the server holds at most a few phase
//! sets of it however large the study (docs/service.md §2).
//!
//! The bytes are those of `serde_json::to_string(&study.salib_export(&outputs))` over all done
//! batches: the document's head (problem, `second_order`, outputs) is the export of no batch
//! with its empty `phase_sets` array left open, then each complete phase set's design in order,
//! comma-separated, then the closing brackets.

use crate::aggregate::ResultsError;
use crate::problem::ApiError;
use crate::state::AppState;
use crate::views;
use axum::body::{Body, Bytes};
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use tokio::sync::mpsc;
use uuid::Uuid;
use vbi_shared::study::Study;

/// Chunks (phase sets) serialised ahead of the client.
const CHUNKS_AHEAD: usize = 2;

/// The end of the head: the empty `phase_sets` array, the last field of the export.
const EMPTY_TAIL: &str = "[]}";

/// The export of study `id` as a streamed body; 409 when the document's head cannot be made.
pub(crate) fn body(state: AppState, id: Uuid, study: Arc<Study>) -> Result<Body, ApiError> {
    let head = serde_json::to_string(&study.salib_export(&[]).map_err(ResultsError::from)?)
        .map_err(ApiError::internal)?;
    let head = head
        .strip_suffix(EMPTY_TAIL)
        .ok_or_else(|| ApiError::internal("the export does not end with its phase sets"))?
        .to_string();
    let (tx, rx) = mpsc::channel(CHUNKS_AHEAD);
    tokio::task::spawn_blocking(move || {
        let send = |chunk: String| tx.blocking_send(Ok(Bytes::from(chunk))).is_ok();
        let abort = |why: String| {
            tracing::error!(study = %id, error = %why, "export aborted");
            let _ = tx.blocking_send(Err(std::io::Error::other(why)));
        };
        if !send(format!("{head}[")) {
            return;
        }
        let mut first = true;
        for r in 0..study.plan_phase_sets() {
            let read = state
                .store
                .readers
                .read_blocking(|c| views::phase_set_outputs(c, id, r));
            let outputs = match read {
                Ok(outputs) if outputs.is_empty() => continue,
                Ok(outputs) => outputs,
                Err(e) => return abort(e.to_string()),
            };
            let export = match study.salib_export(&outputs) {
                Ok(export) => export,
                Err(e) => return abort(e.to_string()),
            };
            for set in &export.phase_sets {
                let text = match serde_json::to_string(set) {
                    Ok(text) => text,
                    Err(e) => return abort(e.to_string()),
                };
                let chunk = if first { text } else { format!(",{text}") };
                first = false;
                // A closed channel: the client went away; stop computing.
                if !send(chunk) {
                    return;
                }
            }
        }
        send("]}".to_string());
    });
    Ok(Body::from_stream(Chunks(rx)))
}

/// The receiving end of the channel as a stream of body chunks.
struct Chunks(mpsc::Receiver<Result<Bytes, std::io::Error>>);

impl futures_core::Stream for Chunks {
    type Item = Result<Bytes, std::io::Error>;

    fn poll_next(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Self::Item>> {
        self.0.poll_recv(cx)
    }
}
