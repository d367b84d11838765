//! Browser safety: foreign hosts and origins, content types, repeated query parameters.

use crate::helpers::{problem, raw, spawn_app, submit_ishigami};
use vbi_tests::Api;

const LEASE: &str = r#"{"worker":"w"}"#;
const JSON: (&str, &str) = ("content-type", "application/json");

#[test]
fn a_page_of_another_site_cannot_lease_or_submit() {
    let app = spawn_app(&[]);
    submit_ishigami(&app, 8);
    // The page's fetch carries its own Origin; a form post a text/plain body.
    let foreign = raw(
        &app,
        "POST",
        "/v1/leases",
        &[JSON, ("origin", "https://evil.example")],
        LEASE,
    );
    let p = foreign.problem(403);
    assert!(p["detail"].as_str().unwrap().contains("origin"), "{p}");
    let form = raw(
        &app,
        "POST",
        "/v1/leases",
        &[("content-type", "text/plain")],
        LEASE,
    );
    form.problem(415);
    let none = raw(&app, "POST", "/v1/studies", &[], "{}");
    none.problem(415);
    // Nothing was leased by any of them.
    let lease = app.post("/v1/leases", LEASE, None);
    assert_eq!(lease.status, 200);
    assert_eq!(lease.json()["attempt"], 1);
    // JSON with a charset is JSON.
    let charset = raw(
        &app,
        "POST",
        "/v1/leases",
        &[("content-type", "application/json; charset=utf-8")],
        LEASE,
    );
    assert!((200..300).contains(&charset.status), "{}", charset.status);
}

#[test]
fn dns_rebinding_names_are_refused_on_every_route() {
    let app = spawn_app(&[]);
    let port = app.url.rsplit(':').next().unwrap();
    let rebind = format!("rebind.evil.example:{port}");
    for (method, path) in [
        ("GET", "/v1/studies"),
        ("GET", "/healthz"),
        ("POST", "/v1/leases"),
    ] {
        let a = raw(&app, method, path, &[JSON, ("host", &rebind)], LEASE);
        let p = a.problem(403);
        assert!(
            p["detail"].as_str().unwrap().contains("Host"),
            "{path}: {p}"
        );
    }
    let own = format!("localhost:{port}");
    assert_eq!(
        raw(&app, "GET", "/healthz", &[("host", &own)], "").status,
        200
    );
}

#[test]
fn configured_hosts_and_origins_are_accepted() {
    let app = spawn_app(&[
        "--allowed-hosts",
        "vbi.lab.example",
        "--allowed-origins",
        "https://dash.lab.example",
    ]);
    let a = raw(
        &app,
        "GET",
        "/v1/studies",
        &[
            ("origin", "https://dash.lab.example"),
            ("host", "vbi.lab.example"),
        ],
        "",
    );
    assert_eq!(a.status, 200);
}

#[test]
fn a_repeated_query_parameter_is_a_problem_naming_it() {
    let app = spawn_app(&[]);
    let a = app.get("/v1/studies?state=running&state=failed");
    let p = problem(&a, 400);
    assert_eq!(p["errors"][0]["field"], "state", "{p}");
    // Percent-encoded, the same name.
    let a = app.get("/v1/studies?page_size=1&page%5Fsize=2");
    assert_eq!(problem(&a, 400)["errors"][0]["field"], "page_size");
    // Any other bad query is a problem document too, not text.
    let a = app.get("/v1/studies?page_size=x");
    problem(&a, 400);
    let a = app.get("/v1/studies?state=running&page_size=2");
    assert_eq!(a.status, 200);
}
