//! Bearer tokens: one for clients (submit, cancel, delete), one for workers (lease, heartbeat,
//! result). Compared in constant time; never logged. Missing or unknown credentials are `401`,
//! the other kind's token is `403`.

use crate::problem::ApiError;
use axum::http::{header, HeaderMap};

/// Who a route is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// People and scripts that submit and manage studies.
    Client,
    /// Processes that compute batches.
    Worker,
}

/// The configured tokens; a role without a token is open (loopback only).
#[derive(Clone, Default)]
pub struct Tokens {
    /// Token of [`Role::Client`].
    pub client: Option<String>,
    /// Token of [`Role::Worker`].
    pub worker: Option<String>,
}

impl std::fmt::Debug for Tokens {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tokens")
            .field("client", &self.client.as_ref().map(|_| "<set>"))
            .field("worker", &self.worker.as_ref().map(|_| "<set>"))
            .finish()
    }
}

impl Tokens {
    /// True when both roles need a token (required to listen beyond loopback).
    pub fn complete(&self) -> bool {
        self.client.is_some() && self.worker.is_some()
    }

    /// Checks the `Authorization` header of a request to a route of `role`.
    pub fn check(&self, role: Role, headers: &HeaderMap) -> Result<(), ApiError> {
        let (needed, other) = match role {
            Role::Client => (&self.client, &self.worker),
            Role::Worker => (&self.worker, &self.client),
        };
        let Some(needed) = needed else {
            return Ok(());
        };
        let given = headers
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .map(str::trim);
        let Some(given) = given else {
            return Err(ApiError::unauthorized(
                "this route needs an `Authorization: Bearer <token>` header",
            ));
        };
        if constant_time_eq(given.as_bytes(), needed.as_bytes()) {
            Ok(())
        } else if other
            .as_ref()
            .is_some_and(|o| constant_time_eq(given.as_bytes(), o.as_bytes()))
        {
            Err(ApiError::forbidden(match role {
                Role::Client => "a worker token cannot be used for client routes",
                Role::Worker => "a client token cannot be used for worker routes",
            }))
        } else {
            Err(ApiError::unauthorized("the token is not valid"))
        }
    }
}

/// Compares two byte strings in time that depends only on their lengths, not on where they
/// differ, so a token cannot be guessed byte by byte from response times.
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    let n = a.len().max(b.len());
    let mut diff = u8::from(a.len() != b.len());
    for i in 0..n {
        let x = a.get(i).copied().unwrap_or(0);
        let y = b.get(i).copied().unwrap_or(0);
        diff |= x ^ y;
    }
    std::hint::black_box(diff) == 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::{HeaderValue, StatusCode};

    fn headers(token: Option<&str>) -> HeaderMap {
        let mut h = HeaderMap::new();
        if let Some(t) = token {
            h.insert(
                header::AUTHORIZATION,
                HeaderValue::from_str(&format!("Bearer {t}")).unwrap(),
            );
        }
        h
    }

    #[test]
    fn compares_exactly() {
        assert!(constant_time_eq(b"abc", b"abc"));
        assert!(!constant_time_eq(b"abc", b"abd"));
        assert!(!constant_time_eq(b"abc", b"abcd"));
        assert!(!constant_time_eq(b"", b"a"));
    }

    #[test]
    fn statuses_by_kind_of_credential() {
        let t = Tokens {
            client: Some("c".into()),
            worker: Some("w".into()),
        };
        let status = |role, token| t.check(role, &headers(token)).err().map(|e| e.status());
        assert_eq!(status(Role::Client, Some("c")), None);
        assert_eq!(status(Role::Worker, Some("w")), None);
        assert_eq!(status(Role::Client, None), Some(StatusCode::UNAUTHORIZED));
        assert_eq!(
            status(Role::Client, Some("x")),
            Some(StatusCode::UNAUTHORIZED)
        );
        assert_eq!(status(Role::Client, Some("w")), Some(StatusCode::FORBIDDEN));
        assert_eq!(status(Role::Worker, Some("c")), Some(StatusCode::FORBIDDEN));
        assert!(Tokens::default()
            .check(Role::Client, &headers(None))
            .is_ok());
    }
}
