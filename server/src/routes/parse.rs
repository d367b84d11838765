//! What every handler parses the same way: a body within its limit, a JSON body into its wire
//! type, an id from a path segment, path segments that must be UTF-8, and a query string that
//! may hold only the route's parameters.

use crate::problem::ApiError;
use axum::body::Bytes;
use axum::extract::path::ErrorKind;
use axum::extract::rejection::{BytesRejection, PathRejection};
use axum::extract::{FromRequestParts, Path, Query};
use axum::http::request::Parts;
use axum::http::StatusCode;
use serde::de::DeserializeOwned;
use serde::Deserialize;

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

/// A query string parsed into `T`, whose every parameter must be one `T` knows (`T` is
/// `#[serde(deny_unknown_fields)]`): an unknown parameter is a 400 `bad-parameter` naming it,
/// since a typo must not fall back to a default (docs/service.md §2).
pub(super) struct StrictQuery<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequestParts<S> for StrictQuery<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, ApiError> {
        match Query::<T>::try_from_uri(&parts.uri) {
            Ok(Query(q)) => Ok(StrictQuery(q)),
            Err(rejection) => Err(query_problem(&rejection.body_text())),
        }
    }
}

/// The query of a route that takes no parameters.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct NoQuery {}

/// The problem of a query serde refused: the unknown or bad parameter named.
fn query_problem(text: &str) -> ApiError {
    let text = text.trim_start_matches("Failed to deserialize query string: ");
    if let Some((_, rest)) = text.split_once("unknown field `") {
        let (name, allowed) = rest.split_once('`').unwrap_or((rest, ""));
        let allowed = allowed
            .trim_start_matches(", expected one of ")
            .trim_start_matches(", expected ")
            .replace('`', "");
        let message = if allowed.is_empty() || allowed.starts_with(", there are no") {
            "is not a parameter of this route, which takes none".to_string()
        } else {
            format!("is not a parameter of this route; its parameters are {allowed}")
        };
        return ApiError::bad_parameter(name, message);
    }
    ApiError::bad_parameter("query", text.to_string())
}

/// The path parameters of a route, as text: a segment that is not percent-encoded UTF-8 (`%ff`)
/// is a 400 `bad-parameter` naming the parameter, never a plain-text answer.
pub(super) struct Segments<T>(pub T);

impl<T: DeserializeOwned + Send, S: Send + Sync> FromRequestParts<S> for Segments<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        match Path::<T>::from_request_parts(parts, state).await {
            Ok(Path(t)) => Ok(Segments(t)),
            Err(PathRejection::FailedToDeserializePathParams(e)) => Err(match e.kind() {
                ErrorKind::InvalidUtf8InPathParam { key } => ApiError::bad_parameter(
                    key,
                    "must be UTF-8, percent-encoded (the path holds bytes that are not)",
                ),
                _ => ApiError::bad_parameter("path", e.body_text()),
            }),
            Err(e) => Err(ApiError::bad_parameter("path", e.body_text())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_parameter_is_named_with_the_route_s_parameters() {
        let e = query_problem(
            "Failed to deserialize query string: formt: unknown field `formt`, expected `format`",
        );
        let body = format!("{e:?}");
        assert!(body.contains("\"formt\""), "{body}");
        assert!(body.contains("its parameters are format"), "{body}");
        let none = format!(
            "{:?}",
            query_problem("unknown field `x`, there are no fields")
        );
        assert!(none.contains("which takes none"), "{none}");
    }
}
