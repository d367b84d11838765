//! Errors as RFC 9457 problem details (`application/problem+json`): a stable `type` per kind of
//! problem, a `detail` naming the field and what is allowed, and every field error at once.

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use vbi_shared::api::Problem;
use vbi_shared::validation::ValidationErrors;

/// A kind of problem the API answers, one per kind of failure: the page at its `type`
/// (`/problems/{slug}`) says what it means and what to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProblemKind {
    /// The body is not JSON (or not UTF-8) (400).
    MalformedJson,
    /// A document with invalid fields (422).
    InvalidDocument,
    /// A bad query parameter or header (400).
    BadParameter,
    /// A body over the route's limit (413).
    BodyTooLarge,
    /// Not `Content-Type: application/json` (415).
    UnsupportedMediaType,
    /// No token, or an unknown one (401).
    Unauthorized,
    /// A token of the wrong role, a foreign page, a quarantined worker (403).
    Forbidden,
    /// No such resource (404).
    NotFound,
    /// The route exists but not with this method (405).
    MethodNotAllowed,
    /// The resource is not in a state that allows this (409).
    Conflict,
    /// The study's data do not allow these results (yet) (409).
    NoResults,
    /// A well-formed request the queue refuses (422).
    Rejected,
    /// A handed-in result differs from the server's recomputation (422).
    ResultMismatch,
    /// Too many unfinished studies (429).
    TooManyStudies,
    /// Every synchronous simulation slot is taken (503).
    Busy,
    /// The client went away before the answer (503).
    Cancelled,
    /// The database cannot be written (503).
    NotReady,
    /// The server failed (500).
    Internal,
}

impl ProblemKind {
    /// Every kind, in the order of the README's table.
    pub const ALL: [ProblemKind; 18] = [
        ProblemKind::MalformedJson,
        ProblemKind::InvalidDocument,
        ProblemKind::BadParameter,
        ProblemKind::BodyTooLarge,
        ProblemKind::UnsupportedMediaType,
        ProblemKind::Unauthorized,
        ProblemKind::Forbidden,
        ProblemKind::NotFound,
        ProblemKind::MethodNotAllowed,
        ProblemKind::Conflict,
        ProblemKind::NoResults,
        ProblemKind::Rejected,
        ProblemKind::ResultMismatch,
        ProblemKind::TooManyStudies,
        ProblemKind::Busy,
        ProblemKind::Cancelled,
        ProblemKind::NotReady,
        ProblemKind::Internal,
    ];

    /// The kind whose `type` ends in `slug`.
    pub fn from_slug(slug: &str) -> Option<ProblemKind> {
        ProblemKind::ALL.into_iter().find(|k| k.slug() == slug)
    }

    /// The last segment of its `type`.
    pub fn slug(self) -> &'static str {
        self.describe().1
    }

    /// The HTTP status it comes with.
    pub fn status(self) -> StatusCode {
        StatusCode::from_u16(self.describe().0).expect("a valid status code")
    }

    /// Its `title`.
    pub fn title(self) -> &'static str {
        self.describe().2
    }

    /// What it means and what to do about it, for a person.
    pub fn meaning(self) -> &'static str {
        self.describe().3
    }

    /// (status, slug, title, meaning).
    #[rustfmt::skip]
    fn describe(self) -> (u16, &'static str, &'static str, &'static str) {
        match self {
            ProblemKind::MalformedJson => (400, "malformed-json", "Malformed JSON",
                "The body is not JSON (or not UTF-8). Fix the syntax; `detail` names the line and column."),
            ProblemKind::InvalidDocument => (422, "invalid-document", "Invalid document",
                "The study definition or scenario is JSON but some fields are wrong: `errors` lists every \
                 one with its path (`model.scenario.bridge.span`) and the allowed kind and range. \
                 The JSON Schemas at /v1/schemas/study.json and /v1/schemas/scenario.json describe them."),
            ProblemKind::BadParameter => (400, "bad-parameter", "Bad parameter",
                "A query parameter or header is wrong; `errors[0].field` names it and says what is allowed."),
            ProblemKind::BodyTooLarge => (413, "body-too-large", "Body too large",
                "The body is over the route's limit (the server's --max-body-bytes for documents)."),
            ProblemKind::UnsupportedMediaType => (415, "unsupported-media-type", "Unsupported media type",
                "The route takes JSON: send `Content-Type: application/json`."),
            ProblemKind::Unauthorized => (401, "unauthorized", "Unauthorized",
                "No token, or an unknown one: send `Authorization: Bearer <token>`."),
            ProblemKind::Forbidden => (403, "forbidden", "Forbidden",
                "The token is valid but of a role that may not do this (reader, client, worker)."),
            ProblemKind::NotFound => (404, "not-found", "Not found",
                "No such study, batch, plot or route; /openapi.json lists the routes."),
            ProblemKind::MethodNotAllowed => (405, "method-not-allowed", "Method not allowed",
                "The route exists but not with this method; /openapi.json lists its methods."),
            ProblemKind::Conflict => (409, "conflict", "Conflict",
                "The resource is not in a state that allows this (cancel a finished study, delete a \
                 running one, a lease no longer held)."),
            ProblemKind::NoResults => (409, "no-results", "No results",
                "The study's data do not allow these results or this export (yet): see `detail`."),
            ProblemKind::Rejected => (422, "rejected", "Request rejected",
                "A well-formed request the queue refuses: an Idempotency-Key reused with another body, a \
                 result of the wrong shape, a different result for an attempt already committed."),
            ProblemKind::ResultMismatch => (422, "result-mismatch", "Result differs from the recomputation",
                "A worker's result disagreed with the server's own recomputation of sampled runs; the \
                 worker is quarantined."),
            ProblemKind::TooManyStudies => (429, "too-many-studies", "Too many unfinished studies",
                "The server's limit of unfinished studies is reached; wait (`Retry-After`) or cancel some."),
            ProblemKind::Busy => (503, "busy", "Busy",
                "Every slot for synchronous simulations is taken; retry after `Retry-After` seconds, or \
                 submit a study."),
            ProblemKind::Cancelled => (503, "cancelled", "Cancelled",
                "The client went away before the simulation finished; nobody reads this answer."),
            ProblemKind::NotReady => (503, "not-ready", "Not ready",
                "The server's database cannot be written; see the server's log."),
            ProblemKind::Internal => (500, "internal", "Internal error",
                "The server failed; the detail is in its log. Please report it."),
        }
    }
}

/// An error answer of the API.
#[derive(Debug)]
pub struct ApiError {
    status: StatusCode,
    problem: Problem,
    /// Seconds after which the request may be retried (`Retry-After`).
    retry_after: Option<u32>,
}

impl ApiError {
    /// A problem of `kind` (the `type` is `/problems/{slug}`).
    pub fn new(kind: ProblemKind, detail: impl Into<String>) -> Self {
        ApiError {
            status: kind.status(),
            problem: Problem {
                kind: format!("/problems/{}", kind.slug()),
                title: kind.title().to_string(),
                status: kind.status().as_u16(),
                detail: detail.into(),
                errors: Vec::new(),
            },
            retry_after: None,
        }
    }

    /// This problem with a `Retry-After` of `seconds`.
    pub fn retry_after(mut self, seconds: u32) -> Self {
        self.retry_after = Some(seconds);
        self
    }

    /// This problem with `errors` naming `field` and `message` (a header or parameter the
    /// problem is about).
    pub fn naming(mut self, field: &str, message: impl Into<String>) -> Self {
        self.problem.errors = ValidationErrors::single(field, message).errors;
        self
    }

    /// This problem with `errors` listing every field error of `errors`.
    pub fn listing(mut self, errors: ValidationErrors) -> Self {
        self.problem.errors = errors.errors;
        self
    }

    /// A body that is not JSON (400).
    pub fn malformed(detail: impl Into<String>) -> Self {
        Self::new(ProblemKind::MalformedJson, detail)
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
        let mut e = Self::new(ProblemKind::InvalidDocument, detail);
        e.problem.errors = errors.errors;
        e
    }

    /// A body over the size limit (413).
    pub fn too_large(limit: usize) -> Self {
        Self::new(
            ProblemKind::BodyTooLarge,
            format!("the body must be at most {limit} bytes"),
        )
    }

    /// No such resource (404).
    pub fn not_found(detail: impl Into<String>) -> Self {
        Self::new(ProblemKind::NotFound, detail)
    }

    /// A bad query parameter or header (400), naming it.
    pub fn bad_parameter(field: &str, message: impl Into<String>) -> Self {
        let message = message.into();
        let mut e = Self::new(ProblemKind::BadParameter, format!("{field}: {message}"));
        e.problem.errors = ValidationErrors::single(field, message).errors;
        e
    }

    /// No credentials, or unknown ones (401).
    pub fn unauthorized(detail: impl Into<String>) -> Self {
        Self::new(ProblemKind::Unauthorized, detail)
    }

    /// Credentials of the wrong kind (403).
    pub fn forbidden(detail: impl Into<String>) -> Self {
        Self::new(ProblemKind::Forbidden, detail)
    }

    /// A failure of the server itself (500); the detail stays in the log.
    pub fn internal(detail: impl std::fmt::Display) -> Self {
        tracing::error!(error = %detail, "internal error");
        Self::new(ProblemKind::Internal, "the server failed; see its log")
    }
}

impl ApiError {
    /// This error as one item's outcome in an answer that carries one per item (an
    /// exchange): its problem document when it refuses the item, itself when the server
    /// failed (the whole request then fails).
    pub fn into_problem(self) -> Result<Problem, ApiError> {
        if self.status.is_server_error() {
            Err(self)
        } else {
            Ok(self.problem)
        }
    }
}

impl ApiError {
    /// The HTTP status of this error (for unit tests).
    #[cfg(test)]
    pub(crate) fn status(&self) -> StatusCode {
        self.status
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
        if let Some(seconds) = self.retry_after {
            headers.insert(header::RETRY_AFTER, HeaderValue::from(seconds));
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
        for kind in ProblemKind::ALL {
            let row = format!(
                "| `/problems/{}` | {} |",
                kind.slug(),
                kind.status().as_u16()
            );
            assert_eq!(
                readme.matches(&row).count(),
                1,
                "README lacks the row {row}"
            );
            assert_eq!(
                ProblemKind::ALL
                    .iter()
                    .filter(|k| k.slug() == kind.slug())
                    .count(),
                1
            );
            assert_eq!(ProblemKind::from_slug(kind.slug()), Some(kind));
        }
        assert_eq!(
            readme.matches("| `/problems/").count(),
            ProblemKind::ALL.len()
        );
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
