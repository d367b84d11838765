//! Reads: behind the client token when set; list pages without definitions unless asked.

use crate::helpers::{problem, raw, spawn_app, submit_ishigami};
use vbi_tests::Api;

#[test]
fn reads_need_the_client_or_read_token_once_tokens_are_set() {
    let app = spawn_app(&[
        "--client-token",
        "c-secret",
        "--worker-token",
        "w-secret",
        "--read-token",
        "r-secret",
    ]);
    let get = |token: Option<&str>, path: &str| {
        let auth = token.map(|t| format!("Bearer {t}"));
        let headers: Vec<(&str, &str)> = auth
            .as_deref()
            .map(|a| vec![("authorization", a)])
            .unwrap_or_default();
        raw(&app, "GET", path, &headers, "").status
    };
    for path in ["/v1/studies", "/v1/workers", "/metrics"] {
        assert_eq!(get(None, path), 401, "{path}");
        assert_eq!(get(Some("w-secret"), path), 403, "{path}");
        assert_eq!(get(Some("c-secret"), path), 200, "{path}");
        assert_eq!(get(Some("r-secret"), path), 200, "{path}");
    }
    assert_eq!(get(None, "/healthz"), 200);
    assert_eq!(get(None, "/openapi.json"), 200);
    // The read token cannot submit.
    let a = app.post("/v1/studies", "{}", Some("r-secret"));
    problem(&a, 403);
}

#[test]
fn list_pages_leave_definitions_out_unless_asked() {
    let app = spawn_app(&[]);
    let id = submit_ishigami(&app, 8);
    let summary = app.get("/v1/studies").json();
    assert_eq!(summary["studies"][0]["id"], id.as_str());
    assert!(
        summary["studies"][0].get("definition").is_none(),
        "{summary}"
    );
    let full = app.get("/v1/studies?view=full").json();
    assert_eq!(full["studies"][0]["definition"]["samples"], 8);
    let one = app.study(&id);
    assert_eq!(
        one["definition"]["samples"], 8,
        "a single study keeps its definition"
    );
    problem(&app.get("/v1/studies?view=all"), 400);
}
