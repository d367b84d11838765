//! Bearer tokens: one for clients (submit, cancel, delete, and reads), one for workers (lease,
//! heartbeat, result), and optionally one that only reads. Compared in constant time; never
//! logged, never taken from a URL. Missing or unknown credentials are `401`, the other kind's
//! token is `403`.

use crate::problem::ApiError;
use axum::http::{header, HeaderMap};

/// Who a route is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// People and scripts that submit and manage studies.
    Client,
    /// Processes that compute batches.
    Worker,
    /// Dashboards and scripts that only read studies, workers and metrics: the client token
    /// or the read token.
    Reader,
}

/// The configured tokens; a role without a token is open (loopback only).
#[derive(Clone, Default)]
pub struct Tokens {
    /// Token of [`Role::Client`].
    pub client: Option<String>,
    /// Token of [`Role::Worker`].
    pub worker: Option<String>,
    /// A token that reads only (besides the client token, which reads too).
    pub read: Option<String>,
}

impl std::fmt::Debug for Tokens {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tokens")
            .field("client", &self.client.as_ref().map(|_| "<set>"))
            .field("worker", &self.worker.as_ref().map(|_| "<set>"))
            .field("read", &self.read.as_ref().map(|_| "<set>"))
            .finish()
    }
}

impl Tokens {
    /// The tokens of a configuration, from flags, environment or files. Refuses identical
    /// client and worker tokens: with one secret for both roles, neither route set is guarded
    /// against the other, and a `403` could never be told from a success.
    pub fn from_config(config: &crate::settings::config::Config) -> anyhow::Result<Tokens> {
        let tokens = Tokens {
            client: crate::settings::config::token(
                &config.client_token,
                &config.client_token_file,
            )?,
            worker: crate::settings::config::token(
                &config.worker_token,
                &config.worker_token_file,
            )?,
            read: crate::settings::config::token(&config.read_token, &config.read_token_file)?,
        };
        let pairs = [
            ("client", &tokens.client, "worker", &tokens.worker),
            ("client", &tokens.client, "read", &tokens.read),
            ("worker", &tokens.worker, "read", &tokens.read),
        ];
        for (a, x, b, y) in pairs {
            if let (Some(x), Some(y)) = (x, y) {
                if constant_time_eq(x.as_bytes(), y.as_bytes()) {
                    anyhow::bail!(
                        "the {a} token and the {b} token are identical: give each role its own \
                         secret (--{a}-token and --{b}-token, or their files)"
                    );
                }
            }
        }
        if tokens.read.is_some() && tokens.client.is_none() {
            anyhow::bail!("a read token guards nothing without a client token: set --client-token");
        }
        Ok(tokens)
    }

    /// True when both roles need a token (required to listen beyond loopback).
    pub fn complete(&self) -> bool {
        self.client.is_some() && self.worker.is_some()
    }

    /// Checks the `Authorization` header of a request to a route of `role`.
    pub fn check(&self, role: Role, headers: &HeaderMap) -> Result<(), ApiError> {
        let (needed, also, other) = match role {
            Role::Client => (&self.client, &None, &self.worker),
            Role::Worker => (&self.worker, &None, &self.client),
            Role::Reader => (&self.client, &self.read, &self.worker),
        };
        let Some(needed) = needed else {
            return Ok(());
        };
        let given = headers
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(bearer)
            .map(str::trim);
        let Some(given) = given else {
            return Err(ApiError::unauthorized(
                "this route needs an `Authorization: Bearer <token>` header",
            ));
        };
        let is = |t: &Option<String>| {
            t.as_ref()
                .is_some_and(|t| constant_time_eq(given.as_bytes(), t.as_bytes()))
        };
        if constant_time_eq(given.as_bytes(), needed.as_bytes()) || is(also) {
            Ok(())
        } else if is(other) || (role != Role::Reader && is(&self.read)) {
            Err(ApiError::forbidden(match role {
                Role::Client => "only the client token can be used for client routes",
                Role::Worker => "only the worker token can be used for worker routes",
                Role::Reader => "a worker token cannot be used to read studies",
            }))
        } else {
            Err(ApiError::unauthorized("the token is not valid"))
        }
    }
}

/// The credentials of an `Authorization` value of the `Bearer` scheme, whose name is
/// case-insensitive (RFC 9110 §11.1): `Bearer`, `bearer` and `BEARER` are the same scheme.
fn bearer(value: &str) -> Option<&str> {
    let (scheme, credentials) = value.split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then_some(credentials)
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
            read: Some("r".into()),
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
        assert_eq!(status(Role::Reader, Some("c")), None);
        assert_eq!(status(Role::Reader, Some("r")), None);
        assert_eq!(status(Role::Reader, None), Some(StatusCode::UNAUTHORIZED));
        assert_eq!(status(Role::Reader, Some("w")), Some(StatusCode::FORBIDDEN));
        assert_eq!(status(Role::Client, Some("r")), Some(StatusCode::FORBIDDEN));
        assert_eq!(status(Role::Worker, Some("r")), Some(StatusCode::FORBIDDEN));
        assert!(Tokens::default()
            .check(Role::Client, &headers(None))
            .is_ok());
    }

    #[test]
    fn identical_client_and_worker_tokens_are_refused() {
        use clap::Parser;
        let config = |c: &str, w: &str| {
            crate::settings::config::Config::try_parse_from([
                "vbi-server",
                "--client-token",
                c,
                "--worker-token",
                w,
            ])
            .unwrap()
        };
        let err = Tokens::from_config(&config("same", " same ")).unwrap_err();
        assert!(err.to_string().contains("identical"), "{err}");
        let ok = Tokens::from_config(&config("one", "two")).unwrap();
        assert!(ok.complete());
    }
}
