//! Tokens (in process): each route needs its role's token when tokens are set; no token or an
//! unknown one is 401 (with `WWW-Authenticate: Bearer`), the other role's token 403; reads take
//! the client token or the read-only one. The process-level behaviour (refusing to listen
//! beyond loopback without tokens, tokens kept out of the log) is tested on the real binary in
//! `tests/e2e/auth.rs`.

use crate::helpers::{spawn_app, TestApp};
use vbi_tests::{ishigami, request, Api, Reply};

const CLIENT: &str = "client-secret";
const WORKER: &str = "worker-secret";
const READER: &str = "read-secret";

fn app() -> TestApp {
    spawn_app(&[
        "--client-token",
        CLIENT,
        "--worker-token",
        WORKER,
        "--read-token",
        READER,
    ])
}

fn send(app: &TestApp, method: &str, path: &str, body: Option<&str>, token: Option<&str>) -> Reply {
    let headers = [("Content-Type", "application/json")];
    request(method, &format!("{}{path}", app.url), body, token, &headers)
}

/// Asserts the answers of `path` to no token, an unknown one and each role's token.
fn assert_roles(app: &TestApp, method: &str, path: &str, body: Option<&str>, allowed: &[&str]) {
    for token in [None, Some("guess")] {
        let reply = send(app, method, path, body, token);
        assert_eq!(
            reply.status, 401,
            "{method} {path} with {token:?}: {}",
            reply.body
        );
        assert_eq!(reply.content_type, "application/problem+json");
        assert_eq!(reply.json()["type"], "/problems/unauthorized");
    }
    for token in [CLIENT, WORKER, READER] {
        let reply = send(app, method, path, body, Some(token));
        if allowed.contains(&token) {
            assert!(
                ![401, 403].contains(&reply.status),
                "{method} {path} with {token}: {} {}",
                reply.status,
                reply.body
            );
        } else {
            assert_eq!(
                reply.status, 403,
                "{method} {path} with {token}: {}",
                reply.body
            );
            assert_eq!(reply.json()["type"], "/problems/forbidden");
        }
    }
}

#[test]
fn each_route_takes_its_role_token_and_refuses_the_others() {
    let app = app();
    let study = ishigami("auth", 8, 1).to_string();
    // Client routes: the client token only.
    assert_roles(&app, "POST", "/v1/studies", Some(&study), &[CLIENT]);
    let created = send(&app, "POST", "/v1/studies", Some(&study), Some(CLIENT));
    assert_eq!(created.status, 201, "{}", created.body);
    let id = created.json()["id"].as_str().unwrap().to_string();
    // Reads: the client token or the read-only one, not the worker's.
    for path in [
        "/v1/studies".to_string(),
        format!("/v1/studies/{id}"),
        format!("/v1/studies/{id}/results"),
        format!("/v1/studies/{id}/export"),
        "/v1/workers".to_string(),
        "/metrics".to_string(),
    ] {
        assert_roles(&app, "GET", &path, None, &[CLIENT, READER]);
    }
    // Worker routes: the worker token only (a lease answer proves it).
    let lease_body = r#"{"worker":"w"}"#;
    assert_roles(&app, "POST", "/v1/leases", Some(lease_body), &[WORKER]);
    for route in ["heartbeat", "result", "failure", "release"] {
        let path = format!("/v1/batches/1/{route}");
        assert_roles(&app, "POST", &path, Some("{}"), &[WORKER]);
    }
    // Cancel and delete: the client's.
    assert_roles(
        &app,
        "POST",
        &format!("/v1/studies/{id}/cancel"),
        Some(""),
        &[CLIENT],
    );
    assert_roles(
        &app,
        "DELETE",
        &format!("/v1/studies/{id}"),
        None,
        &[CLIENT],
    );
    // Health and the API document stay open.
    assert_eq!(app.get("/healthz").status, 200);
    assert_eq!(app.get("/openapi.json").status, 200);
}

#[test]
fn an_unauthorized_answer_names_the_scheme_and_tokens_go_only_in_the_header() {
    let app = app();
    let reply = send(&app, "GET", "/v1/studies", None, None);
    assert_eq!(reply.status, 401);
    let head = ureq::get(&format!("{}/v1/studies", app.url)).call();
    match head {
        Err(ureq::Error::Status(401, r)) => {
            assert_eq!(r.header("WWW-Authenticate"), Some("Bearer"));
        }
        other => panic!("expected 401, got {other:?}"),
    }
    // A token in the query string is not a credential.
    let in_url = send(
        &app,
        "GET",
        &format!("/v1/studies?token={CLIENT}"),
        None,
        None,
    );
    assert!(matches!(in_url.status, 400 | 401), "{}", in_url.status);
}
