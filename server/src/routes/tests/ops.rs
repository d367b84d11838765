//! Health and reads: readiness probes a write; reads are behind the client token when set.

use super::TestApp;
use crate::store::StoreError;
use axum::body::Body;
use axum::http::{Method, StatusCode};

#[tokio::test]
async fn healthz_is_not_ready_when_the_database_refuses_writes() {
    let app = TestApp::new(&[]);
    assert_eq!(app.get("/healthz").await.status, StatusCode::OK);
    // What a file that became read-only does: reads work, every write is refused.
    app.state
        .store
        .writer
        .write(|c| {
            c.execute_batch("PRAGMA query_only = ON")
                .map_err(StoreError::from)
        })
        .await
        .unwrap();
    assert_eq!(
        app.get("/v1/studies").await.status,
        StatusCode::OK,
        "reads still work"
    );
    let a = app.get("/healthz").await;
    let p = a.problem(StatusCode::SERVICE_UNAVAILABLE);
    assert!(
        p["detail"].as_str().unwrap().contains("cannot be written"),
        "{p}"
    );
}

#[tokio::test]
async fn reads_need_the_client_or_read_token_once_tokens_are_set() {
    let app = TestApp::new(&[
        "--client-token",
        "c-secret",
        "--worker-token",
        "w-secret",
        "--read-token",
        "r-secret",
    ]);
    let get = |token: Option<&'static str>, path: &'static str| {
        let auth = token.map(|t| format!("Bearer {t}"));
        let headers: Vec<(&str, &str)> = auth
            .as_deref()
            .map(|a| vec![("authorization", a)])
            .unwrap_or_default();
        let r = TestApp::request(Method::GET, path, &headers, Body::empty());
        let app = &app;
        async move { app.send(r).await.status }
    };
    for path in ["/v1/studies", "/v1/workers", "/metrics"] {
        assert_eq!(get(None, path).await, StatusCode::UNAUTHORIZED, "{path}");
        assert_eq!(
            get(Some("w-secret"), path).await,
            StatusCode::FORBIDDEN,
            "{path}"
        );
        assert_eq!(get(Some("c-secret"), path).await, StatusCode::OK, "{path}");
        assert_eq!(get(Some("r-secret"), path).await, StatusCode::OK, "{path}");
    }
    assert_eq!(get(None, "/healthz").await, StatusCode::OK);
    assert_eq!(get(None, "/openapi.json").await, StatusCode::OK);
    // The read token cannot submit.
    let a = app
        .post_with("/v1/studies", "{}", &[("authorization", "Bearer r-secret")])
        .await;
    a.problem(StatusCode::FORBIDDEN);
}

#[tokio::test]
async fn list_pages_leave_definitions_out_unless_asked() {
    let app = TestApp::new(&[]);
    let id = app.submit_ishigami(8).await;
    let summary = app.get("/v1/studies").await.json();
    assert_eq!(summary["studies"][0]["id"], id.as_str());
    assert!(
        summary["studies"][0].get("definition").is_none(),
        "{summary}"
    );
    let full = app.get("/v1/studies?view=full").await.json();
    assert_eq!(full["studies"][0]["definition"]["samples"], 8);
    let one = app.get(&format!("/v1/studies/{id}")).await.json();
    assert_eq!(
        one["definition"]["samples"], 8,
        "a single study keeps its definition"
    );
    app.get("/v1/studies?view=all")
        .await
        .problem(StatusCode::BAD_REQUEST);
}
