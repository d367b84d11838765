//! Browser safety: foreign hosts and origins, content types, repeated query parameters.

use super::TestApp;
use axum::body::Body;
use axum::http::{Method, StatusCode};

const LEASE: &str = r#"{"worker":"w"}"#;

#[tokio::test]
async fn a_page_of_another_site_cannot_lease_or_submit() {
    let app = TestApp::new(&[]);
    app.submit_ishigami(8).await;
    // The page's fetch carries its own Origin; a form post a text/plain body.
    let foreign = app
        .post_with("/v1/leases", LEASE, &[("origin", "https://evil.example")])
        .await;
    let p = foreign.problem(StatusCode::FORBIDDEN);
    assert!(p["detail"].as_str().unwrap().contains("origin"), "{p}");
    let form = app
        .send(TestApp::request(
            Method::POST,
            "/v1/leases",
            &[("content-type", "text/plain")],
            LEASE,
        ))
        .await;
    form.problem(StatusCode::UNSUPPORTED_MEDIA_TYPE);
    let none = app
        .send(TestApp::request(Method::POST, "/v1/studies", &[], "{}"))
        .await;
    none.problem(StatusCode::UNSUPPORTED_MEDIA_TYPE);
    // Nothing was leased by any of them.
    let lease = app.post("/v1/leases", LEASE).await;
    assert_eq!(lease.status, StatusCode::OK);
    assert_eq!(lease.json()["attempt"], 1);
    // JSON with a charset is JSON.
    let charset = app
        .post_with(
            "/v1/leases",
            LEASE,
            &[("content-type", "application/json; charset=utf-8")],
        )
        .await;
    assert!(charset.status.is_success(), "{:?}", charset.status);
}

#[tokio::test]
async fn dns_rebinding_names_are_refused_on_every_route() {
    let app = TestApp::new(&[]);
    for (method, path) in [
        (Method::GET, "/v1/studies"),
        (Method::GET, "/healthz"),
        (Method::POST, "/v1/leases"),
    ] {
        let mut r = TestApp::request(
            method,
            path,
            &[("content-type", "application/json")],
            Body::from(LEASE),
        );
        r.headers_mut()
            .insert("host", "rebind.evil.example:8080".parse().unwrap());
        let a = app.send(r).await;
        let p = a.problem(StatusCode::FORBIDDEN);
        assert!(
            p["detail"].as_str().unwrap().contains("Host"),
            "{path}: {p}"
        );
    }
    let mut own = TestApp::request(Method::GET, "/healthz", &[], Body::empty());
    own.headers_mut()
        .insert("host", "localhost:8080".parse().unwrap());
    assert_eq!(app.send(own).await.status, StatusCode::OK);
}

#[tokio::test]
async fn configured_hosts_and_origins_are_accepted() {
    let app = TestApp::new(&[
        "--allowed-hosts",
        "vbi.lab.example",
        "--allowed-origins",
        "https://dash.lab.example",
    ]);
    let mut r = TestApp::request(
        Method::GET,
        "/v1/studies",
        &[("origin", "https://dash.lab.example")],
        Body::empty(),
    );
    r.headers_mut()
        .insert("host", "vbi.lab.example".parse().unwrap());
    assert_eq!(app.send(r).await.status, StatusCode::OK);
}

#[tokio::test]
async fn a_repeated_query_parameter_is_a_problem_naming_it() {
    let app = TestApp::new(&[]);
    let a = app.get("/v1/studies?state=running&state=failed").await;
    let p = a.problem(StatusCode::BAD_REQUEST);
    assert_eq!(p["errors"][0]["field"], "state", "{p}");
    // Percent-encoded, the same name.
    let a = app.get("/v1/studies?page_size=1&page%5Fsize=2").await;
    assert_eq!(
        a.problem(StatusCode::BAD_REQUEST)["errors"][0]["field"],
        "page_size"
    );
    // Any other bad query is a problem document too, not text.
    let a = app.get("/v1/studies?page_size=x").await;
    a.problem(StatusCode::BAD_REQUEST);
    let a = app.get("/v1/studies?state=running&page_size=2").await;
    assert_eq!(a.status, StatusCode::OK);
}
