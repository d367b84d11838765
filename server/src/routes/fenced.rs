//! The one opening of every fenced worker route (`/v1/batches/{id}/…`): the batch id from the
//! path, the `Lease-Secret` header checked against the batch's lease before the body is read
//! (so a sender that does not hold the lease gets nothing parsed, recomputed or logged), then
//! the body read within the route's limit and parsed (docs/service.md §3.3). A result's limit
//! is the size of the batch it hands in, so no body costs more than a small multiple of it
//! (docs/service.md §4).

use super::parse::{body, json, path_id};
use super::state::AppState;
use crate::problem::ApiError;
use axum::body::{Body, Bytes};
use axum::extract::{FromRequest, Path, Request};
use axum::RequestExt;
use http_body_util::Limited;
use serde::de::DeserializeOwned;
use vbi_shared::api::LEASE_SECRET_HEADER;
use vbi_shared::api::{FailureReport, Heartbeat, LeaseSecret, Release, ResultSubmission};

/// The body of a fenced request: what it is called in errors, its limit, and how it parses.
pub trait FencedBody: DeserializeOwned + Send + Sized {
    /// Its name in a problem's detail.
    const WHAT: &'static str;
    /// Whether it hands in a result (a refusal before the body is read then counts as a
    /// refused result).
    const HAND_IN: bool = false;

    /// The route's body limit (bytes), for a batch whose result holds `values` numbers.
    fn limit(state: &AppState, _values: u64) -> usize {
        state.limits.max_control_body_bytes as usize
    }

    /// Parses the body: 400 when it is not JSON, 422 naming the field otherwise.
    fn parse(bytes: &[u8]) -> Result<Self, ApiError> {
        json(bytes, Self::WHAT)
    }
}

impl FencedBody for Heartbeat {
    const WHAT: &'static str = "heartbeat";
}

impl FencedBody for Release {
    const WHAT: &'static str = "release";
}

impl FencedBody for FailureReport {
    const WHAT: &'static str = "failure report";

    fn limit(state: &AppState, _values: u64) -> usize {
        state.limits.max_failure_body_bytes as usize
    }
}

impl FencedBody for ResultSubmission {
    const WHAT: &'static str = "result";
    const HAND_IN: bool = true;

    fn limit(state: &AppState, values: u64) -> usize {
        let owed = RESULT_BYTES_PER_VALUE
            .saturating_mul(values)
            .saturating_add(RESULT_BYTES_BESIDE_VALUES);
        usize::try_from(owed).map_or(state.max_result_bytes, |owed| {
            owed.min(state.max_result_bytes)
        })
    }

    fn parse(bytes: &[u8]) -> Result<Self, ApiError> {
        // The slow path, only to name the bad field.
        serde_json::from_slice(bytes).or_else(|_| json(bytes, Self::WHAT))
    }
}

/// Most bytes a result may spend on one value: the longest shortest-round-trip `f64`
/// (`-2.2250738585072014e-308`, 24 characters), its comma, and room for indentation.
const RESULT_BYTES_PER_VALUE: u64 = 48;

/// Bytes a result may spend beside its values: the attempt, the batch's rows, the keys.
const RESULT_BYTES_BESIDE_VALUES: u64 = 4 << 10;

/// A fenced request: its batch, the lease secret it holds, and its parsed body. Refused with
/// 404 for no such batch (or an id that is not one), 400 when the secret is missing or not
/// text, 409 naming `Lease-Secret` when it is not the lease's secret, then 413, 400 or 422
/// for the body.
pub struct Fenced<T> {
    /// The batch.
    pub batch: i64,
    /// The secret of its lease.
    pub secret: LeaseSecret,
    /// The parsed body.
    pub body: T,
}

impl<T: FencedBody> FromRequest<AppState> for Fenced<T> {
    type Rejection = ApiError;

    async fn from_request(mut request: Request, state: &AppState) -> Result<Self, ApiError> {
        let Path(id) = request
            .extract_parts_with_state::<Path<String>, _>(state)
            .await
            .map_err(|_| ApiError::not_found("no such route; see /openapi.json"))?;
        let batch: i64 = path_id(&id, "batch")?;
        let secret = request
            .headers()
            .get(LEASE_SECRET_HEADER)
            .and_then(|v| v.to_str().ok())
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .ok_or_else(|| {
                ApiError::bad_parameter(
                    LEASE_SECRET_HEADER,
                    "required: the secret the lease answer gave for this batch",
                )
            })?;
        let secret = LeaseSecret::new(secret);
        let values = state
            .leases
            .check_holder(batch, &secret, T::HAND_IN)
            .await?;
        let limit = T::limit(state, values);
        // Read while it streams: a body stops being read (413) at its limit, so a huge one
        // is never held whole.
        let request = request.map(|b| Body::new(Limited::new(b, limit)));
        let bytes = body(Bytes::from_request(request, state).await, limit)?;
        Ok(Fenced {
            batch,
            secret,
            body: T::parse(&bytes)?,
        })
    }
}
