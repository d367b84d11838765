//! Browser safety: a web page the user visits must not be able to act on the server for them
//! (docs/service.md §4).
//!
//! - A foreign `Origin` (a page of another site) is refused: only origins on the allow list,
//!   and the server's own, pass.
//! - A foreign `Host` (a DNS-rebinding name that resolves to the server's address) is refused:
//!   only the loopback names, the bound address and the names on the allow list pass.
//! - JSON routes take `Content-Type: application/json` only, a type no page can send across
//!   origins without the browser asking first (and the server never says yes).
//! - A query parameter given twice is refused rather than guessed at.

use crate::problem::{ApiError, ProblemKind};
use axum::extract::{Request, State};
use axum::http::{header, HeaderMap};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::collections::HashSet;
use std::net::SocketAddr;
use std::sync::Arc;

/// The hosts and origins a request may name.
#[derive(Debug, Clone)]
pub struct Guard {
    /// Host names (lowercase, without port) accepted in `Host`.
    hosts: HashSet<String>,
    /// Any `Host` is accepted: the server listens on every address and no allow list was
    /// given (beyond loopback both tokens guard every route, so a rebinding page gains nothing).
    any_host: bool,
    /// Origins (`scheme://host[:port]`, lowercase) accepted besides the server's own.
    origins: HashSet<String>,
}

impl Guard {
    /// The guard of a server bound to `bound`, with the operator's extra hosts and origins.
    pub fn new(allowed_hosts: &[String], allowed_origins: &[String], bound: SocketAddr) -> Guard {
        let mut hosts: HashSet<String> = ["localhost", "127.0.0.1", "[::1]"]
            .into_iter()
            .map(String::from)
            .collect();
        hosts.insert(match bound.ip() {
            std::net::IpAddr::V4(ip) => ip.to_string(),
            std::net::IpAddr::V6(ip) => format!("[{ip}]"),
        });
        hosts.extend(allowed_hosts.iter().map(|h| host_name(h)));
        Guard {
            hosts,
            any_host: bound.ip().is_unspecified() && allowed_hosts.is_empty(),
            origins: allowed_origins
                .iter()
                .map(|o| o.trim().trim_end_matches('/').to_ascii_lowercase())
                .collect(),
        }
    }

    /// Checks the `Host` and `Origin` headers of a request.
    pub fn check(&self, headers: &HeaderMap) -> Result<(), ApiError> {
        let host = match headers.get(header::HOST) {
            None => None,
            Some(v) => Some(v.to_str().map_err(|_| refused("Host is not ASCII"))?),
        };
        if let Some(host) = host {
            if !self.any_host && !self.hosts.contains(&host_name(host)) {
                return Err(refused(format!(
                    "Host {:?} is not a name of this server; start it with --allowed-hosts to \
                     add one",
                    crate::settings::log_text(host)
                )));
            }
        }
        if let Some(origin) = headers.get(header::ORIGIN) {
            let origin = origin
                .to_str()
                .map_err(|_| refused("Origin is not ASCII"))?
                .trim_end_matches('/')
                .to_ascii_lowercase();
            let own = host.is_some_and(|h| {
                let h = h.to_ascii_lowercase();
                origin == format!("http://{h}") || origin == format!("https://{h}")
            });
            if !own && !self.origins.contains(&origin) {
                return Err(refused(format!(
                    "requests from pages of origin {:?} are refused; start the server with \
                     --allowed-origins to allow one",
                    crate::settings::log_text(&origin)
                )));
            }
        }
        Ok(())
    }
}

/// The host part of a `Host` header or an allow-list entry: lowercase, without port or final
/// dot (`[::1]:8080` is `[::1]`, `Example.COM.:80` is `example.com`).
fn host_name(host: &str) -> String {
    let host = host.trim().to_ascii_lowercase();
    let name = if host.starts_with('[') {
        host.split_inclusive(']')
            .next()
            .unwrap_or(&host)
            .to_string()
    } else {
        match host.rsplit_once(':') {
            Some((name, port)) if port.bytes().all(|b| b.is_ascii_digit()) => name.to_string(),
            _ => host,
        }
    };
    name.trim_end_matches('.').to_string()
}

fn refused(detail: impl Into<String>) -> ApiError {
    ApiError::forbidden(detail)
}

/// Middleware of every route: `Host`, `Origin` and repeated query parameters.
pub async fn browser_safety(
    State(guard): State<Arc<Guard>>,
    request: Request,
    next: Next,
) -> Response {
    if let Err(e) = guard.check(request.headers()) {
        return e.into_response();
    }
    if let Some(query) = request.uri().query() {
        let mut seen = HashSet::new();
        for (key, _) in form_urlencoded::parse(query.as_bytes()) {
            if !seen.insert(key.clone()) {
                return ApiError::bad_parameter(
                    &crate::settings::log_text(&key),
                    "is given more than once; give each query parameter at most once",
                )
                .into_response();
            }
        }
    }
    next.run(request).await
}

/// Middleware of the routes that take a JSON body: `Content-Type: application/json` (with any
/// parameters, such as `charset=utf-8`), else 415.
pub async fn require_json(request: Request, next: Next) -> Response {
    let json = request
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split(';').next())
        .is_some_and(|t| t.trim().eq_ignore_ascii_case("application/json"));
    if !json {
        return ApiError::new(
            ProblemKind::UnsupportedMediaType,
            "this route takes a JSON body: send `Content-Type: application/json`",
        )
        .into_response();
    }
    next.run(request).await
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::{HeaderValue, StatusCode};

    fn headers(host: Option<&str>, origin: Option<&str>) -> HeaderMap {
        let mut h = HeaderMap::new();
        if let Some(v) = host {
            h.insert(header::HOST, HeaderValue::from_str(v).unwrap());
        }
        if let Some(v) = origin {
            h.insert(header::ORIGIN, HeaderValue::from_str(v).unwrap());
        }
        h
    }

    #[test]
    fn host_names_drop_ports_case_and_final_dots() {
        assert_eq!(host_name("LocalHost:8080"), "localhost");
        assert_eq!(host_name("[::1]:8080"), "[::1]");
        assert_eq!(host_name("[::1]"), "[::1]");
        assert_eq!(host_name("example.com.:80"), "example.com");
        assert_eq!(host_name("127.0.0.1"), "127.0.0.1");
    }

    #[test]
    fn loopback_server_refuses_foreign_hosts_and_origins() {
        let g = Guard::new(&[], &[], "127.0.0.1:8080".parse().unwrap());
        let status = |h, o| g.check(&headers(h, o)).err().map(|e| e.status());
        assert_eq!(status(Some("127.0.0.1:8080"), None), None);
        assert_eq!(status(Some("localhost:8080"), None), None);
        assert_eq!(status(None, None), None);
        // DNS rebinding: a name of the attacker's that resolves to 127.0.0.1.
        assert_eq!(
            status(Some("evil.example:8080"), None),
            Some(StatusCode::FORBIDDEN)
        );
        // A page of another site.
        assert_eq!(
            status(Some("127.0.0.1:8080"), Some("https://evil.example")),
            Some(StatusCode::FORBIDDEN)
        );
        assert_eq!(
            status(Some("127.0.0.1:8080"), Some("null")),
            Some(StatusCode::FORBIDDEN)
        );
        // The server's own origin.
        assert_eq!(
            status(Some("127.0.0.1:8080"), Some("http://127.0.0.1:8080")),
            None
        );
    }

    #[test]
    fn allow_lists_extend_the_defaults() {
        let g = Guard::new(
            &["vbi.lab.example".into()],
            &["https://dash.lab.example/".into()],
            "10.0.0.5:8080".parse().unwrap(),
        );
        let ok = |h, o| g.check(&headers(h, o)).is_ok();
        assert!(ok(Some("vbi.lab.example:8080"), None));
        assert!(ok(Some("10.0.0.5:8080"), None));
        assert!(!ok(Some("other.example"), None));
        assert!(ok(Some("10.0.0.5:8080"), Some("https://dash.lab.example")));
        assert!(!ok(Some("10.0.0.5:8080"), Some("https://evil.example")));
        let any = Guard::new(&[], &[], "0.0.0.0:8080".parse().unwrap());
        assert!(any.check(&headers(Some("server:8080"), None)).is_ok());
    }
}
