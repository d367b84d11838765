//! Errors as RFC 9457 problem details (`application/problem+json`): a stable `type` per kind of
//! problem, a `detail` naming the field and what is allowed, and every field error at once.

use crate::aggregate::ResultsError;
use crate::queue::QueueError;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use vbi_shared::api::Problem;
use vbi_shared::validation::ValidationErrors;

/// An error answer of the API.
#[derive(Debug)]
pub struct ApiError {
    status: StatusCode,
    problem: Problem,
}

impl ApiError {
    /// A problem of kind `slug` (the `type` is `/problems/{slug}`).
    pub fn new(status: StatusCode, slug: &str, title: &str, detail: impl Into<String>) -> Self {
        ApiError {
            status,
            problem: Problem {
                kind: format!("/problems/{slug}"),
                title: title.to_string(),
                status: status.as_u16(),
                detail: detail.into(),
                errors: Vec::new(),
            },
        }
    }

    /// A body that is not JSON (400).
    pub fn malformed(detail: impl Into<String>) -> Self {
        Self::new(
            StatusCode::BAD_REQUEST,
            "malformed-json",
            "Malformed JSON",
            detail,
        )
    }

    /// A document with invalid fields (422), all of them listed.
    pub fn invalid(what: &str, errors: ValidationErrors) -> Self {
        let detail = match errors.errors.as_slice() {
            [one] if one.field.is_empty() => format!("invalid {what}: {}", one.message),
            [one] => format!("invalid {what}: {}: {}", one.field, one.message),
            many => format!("invalid {what}: {} errors, the first: {errors}", many.len())
                .lines()
                .next()
                .unwrap_or_default()
                .to_string(),
        };
        let mut e = Self::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "invalid-document",
            "Invalid document",
            detail,
        );
        e.problem.errors = errors.errors;
        e
    }

    /// A body over the size limit (413).
    pub fn too_large(limit: usize) -> Self {
        Self::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "body-too-large",
            "Body too large",
            format!("the body must be at most {limit} bytes"),
        )
    }

    /// No such resource (404).
    pub fn not_found(detail: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, "not-found", "Not found", detail)
    }

    /// A bad query parameter or header (400), naming it.
    pub fn bad_parameter(field: &str, message: impl Into<String>) -> Self {
        let message = message.into();
        let mut e = Self::new(
            StatusCode::BAD_REQUEST,
            "bad-parameter",
            "Bad parameter",
            format!("{field}: {message}"),
        );
        e.problem.errors = ValidationErrors::single(field, message).errors;
        e
    }

    /// No credentials, or unknown ones (401).
    pub fn unauthorized(detail: impl Into<String>) -> Self {
        Self::new(
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "Unauthorized",
            detail,
        )
    }

    /// Credentials of the wrong kind (403).
    pub fn forbidden(detail: impl Into<String>) -> Self {
        Self::new(StatusCode::FORBIDDEN, "forbidden", "Forbidden", detail)
    }

    /// A failure of the server itself (500); the detail stays in the log.
    pub fn internal(detail: impl std::fmt::Display) -> Self {
        tracing::error!(error = %detail, "internal error");
        Self::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            "internal",
            "Internal error",
            "the server failed; see its log",
        )
    }
}

impl ApiError {
    /// The HTTP status of this error (for the metrics of routes, and unit tests).
    pub(crate) fn status(&self) -> StatusCode {
        self.status
    }
}

impl From<ResultsError> for ApiError {
    /// Results or an export the study's data do not allow (409).
    fn from(e: ResultsError) -> Self {
        ApiError::new(
            StatusCode::CONFLICT,
            "no-results",
            "No results",
            e.to_string(),
        )
    }
}

impl From<QueueError> for ApiError {
    fn from(e: QueueError) -> Self {
        match e {
            QueueError::NotFound(d) => ApiError::not_found(d),
            QueueError::Conflict(d) => {
                ApiError::new(StatusCode::CONFLICT, "conflict", "Conflict", d)
            }
            QueueError::NotHolder(d) => {
                let mut e = ApiError::new(StatusCode::CONFLICT, "conflict", "Conflict", d.clone());
                e.problem.errors =
                    ValidationErrors::single(vbi_shared::api::LEASE_SECRET_HEADER, d).errors;
                e
            }
            QueueError::Invalid(d) => ApiError::new(
                StatusCode::UNPROCESSABLE_ENTITY,
                "rejected",
                "Request rejected",
                d,
            ),
            QueueError::Store(e) => ApiError::internal(e),
        }
    }
}

impl From<crate::store::StoreError> for ApiError {
    fn from(e: crate::store::StoreError) -> Self {
        ApiError::internal(e)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = serde_json::to_vec(&self.problem).unwrap_or_default();
        let mut response = (self.status, body).into_response();
        let headers = response.headers_mut();
        headers.insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/problem+json"),
        );
        if self.status == StatusCode::UNAUTHORIZED {
            headers.insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        response
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invalid_lists_every_field_and_names_the_first() {
        let mut errors = ValidationErrors::new();
        errors.push("samples", "must be in [2, 1000000]");
        errors.push("model.bands[1].min_hz", "overlaps bands[0]");
        let e = ApiError::invalid("study definition", errors);
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.problem.errors.len(), 2);
        assert!(e.problem.detail.contains("samples"), "{}", e.problem.detail);
        assert_eq!(e.problem.kind, "/problems/invalid-document");
    }
}
