//! Errors as RFC 9457 problem details (`application/problem+json`): a stable `type` per kind of
//! problem, a `detail` naming the field and what is allowed, and every field error at once.

use crate::aggregate::ResultsError;
use crate::queue::QueueError;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use vbi_shared::api::Problem;
use vbi_shared::validation::ValidationErrors;

/// A kind of problem the API answers: the page at its `type` (`/problems/{slug}`) says what it
/// means and what to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProblemKind {
    /// The last segment of its `type`.
    pub slug: &'static str,
    /// The HTTP status it comes with.
    pub status: u16,
    /// Its `title`.
    pub title: &'static str,
    /// What it means and what to do about it, for a person.
    pub meaning: &'static str,
}

/// Every kind of problem the server answers; [`ApiError::new`] refuses (in debug builds) a kind
/// not listed, so the list, its pages and the README table stay complete.
pub const KINDS: &[ProblemKind] = &[
    kind(400, "malformed-json", "Malformed JSON",
         "The body is not JSON (or not UTF-8). Fix the syntax; `detail` names the line and column."),
    kind(422, "invalid-document", "Invalid document",
         "The study definition or scenario is JSON but some fields are wrong: `errors` lists every \
          one with its path (`model.scenario.bridge.span`) and the allowed kind and range. \
          The JSON Schemas at /v1/schemas/study.json and /v1/schemas/scenario.json describe them."),
    kind(400, "bad-parameter", "Bad parameter",
         "A query parameter or header is wrong; `errors[0].field` names it and says what is allowed."),
    kind(413, "body-too-large", "Body too large",
         "The body is over the route's limit (the server's --max-body-bytes for documents)."),
    kind(415, "unsupported-media-type", "Unsupported media type",
         "The route takes JSON: send `Content-Type: application/json`."),
    kind(401, "unauthorized", "Unauthorized",
         "No token, or an unknown one: send `Authorization: Bearer <token>`."),
    kind(403, "forbidden", "Forbidden",
         "The token is valid but of a role that may not do this (reader, client, worker)."),
    kind(404, "not-found", "Not found",
         "No such study, batch, plot or route; /openapi.json lists the routes."),
    kind(405, "method-not-allowed", "Method not allowed",
         "The route exists but not with this method; /openapi.json lists its methods."),
    kind(409, "conflict", "Conflict",
         "The resource is not in a state that allows this (cancel a finished study, delete a \
          running one, a lease no longer held)."),
    kind(409, "no-results", "No results",
         "The study's data do not allow these results or this export (yet): see `detail`."),
    kind(422, "rejected", "Request rejected",
         "A well-formed request the queue refuses: an Idempotency-Key reused with another body, a \
          result of the wrong shape, a different result for an attempt already committed."),
    kind(422, "result-mismatch", "Result differs from the recomputation",
         "A worker's result disagreed with the server's own recomputation of sampled runs; the \
          worker is quarantined."),
    kind(429, "too-many-studies", "Too many unfinished studies",
         "The server's limit of unfinished studies is reached; wait (`Retry-After`) or cancel some."),
    kind(503, "busy", "Busy",
         "Every slot for synchronous simulations is taken; retry after `Retry-After` seconds, or \
          submit a study."),
    kind(503, "cancelled", "Cancelled",
         "The client went away before the simulation finished; nobody reads this answer."),
    kind(503, "not-ready", "Not ready",
         "The server's database cannot be written; see the server's log."),
    kind(500, "internal", "Internal error",
         "The server failed; the detail is in its log. Please report it."),
];

const fn kind(
    status: u16,
    slug: &'static str,
    title: &'static str,
    meaning: &'static str,
) -> ProblemKind {
    ProblemKind {
        slug,
        status,
        title,
        meaning,
    }
}

/// An error answer of the API.
#[derive(Debug)]
pub struct ApiError {
    status: StatusCode,
    problem: Problem,
}

impl ApiError {
    /// A problem of kind `slug` (the `type` is `/problems/{slug}`).
    pub fn new(status: StatusCode, slug: &str, title: &str, detail: impl Into<String>) -> Self {
        debug_assert!(
            KINDS
                .iter()
                .any(|k| k.slug == slug && k.status == status.as_u16() && k.title == title),
            "problem type {slug} ({status}, {title:?}) is not in problem::KINDS"
        );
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
    fn every_problem_type_is_in_the_readme_table_once() {
        let readme = include_str!("../../README.md");
        for kind in KINDS {
            let row = format!("| `/problems/{}` | {} |", kind.slug, kind.status);
            assert_eq!(
                readme.matches(&row).count(),
                1,
                "README lacks the row {row}"
            );
            assert_eq!(KINDS.iter().filter(|k| k.slug == kind.slug).count(), 1);
        }
        assert_eq!(readme.matches("| `/problems/").count(), KINDS.len());
    }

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
