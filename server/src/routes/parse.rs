//! What every handler parses the same way: a body within its limit, a JSON body into its wire
//! type, an id from a path segment.

use crate::problem::ApiError;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::http::StatusCode;
use serde::de::DeserializeOwned;

/// The body of a request, or 413 when over the route's limit.
pub(super) fn body(body: Result<Bytes, BytesRejection>, limit: usize) -> Result<Bytes, ApiError> {
    body.map_err(|rejection| {
        if rejection.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::too_large(limit)
        } else {
            ApiError::malformed(rejection.body_text())
        }
    })
}

/// Parses a JSON body into `T`: 400 when it is not JSON, 422 naming the field otherwise.
pub(super) fn json<T: DeserializeOwned>(bytes: &[u8], what: &str) -> Result<T, ApiError> {
    let value: serde_json::Value = serde_json::from_slice(bytes)
        .map_err(|e| ApiError::malformed(format!("the body is not valid JSON: {e}")))?;
    vbi_shared::validation::from_value(&value, "").map_err(|e| ApiError::invalid(what, e))
}

/// Parses an id from a path segment (404 when it is not one).
pub(super) fn path_id<T: std::str::FromStr>(text: &str, what: &str) -> Result<T, ApiError> {
    text.parse()
        .map_err(|_| ApiError::not_found(format!("no {what} {text:?}")))
}
