//! In-process tests of the routes: the whole router on a temporary database, driven request by
//! request without a socket.

mod guard;
mod limits;
mod ops;
mod results;
mod simulations;
mod verify;

use super::state::AppState;
use crate::settings::config::Config;
use crate::store::Store;
use axum::body::Body;
use axum::http::{header, HeaderMap, Method, Request, StatusCode};
use axum::Router;
use clap::Parser;
use serde_json::Value;
use std::ops::ControlFlow;
use tower::ServiceExt;
use vbi_shared::batch::{BatchOutput, BatchSpec};
use vbi_shared::study::Study;

/// The true output of a leased batch (a lease answer), computed as an honest worker would.
pub(crate) fn honest(lease: &Value) -> BatchOutput {
    let study = Study::from_value(&lease["definition"]).unwrap();
    let spec: BatchSpec = serde_json::from_value(lease["spec"].clone()).unwrap();
    study
        .evaluate(&spec, &mut |_| ControlFlow::Continue(()))
        .unwrap()
        .unwrap()
}

/// A router on its own temporary database.
pub(crate) struct TestApp {
    /// The state its handlers share.
    pub state: AppState,
    router: Router,
    _dir: tempfile::TempDir,
}

/// An answer of the router.
#[derive(Debug)]
pub(crate) struct Answer {
    pub status: StatusCode,
    pub headers: HeaderMap,
    pub body: Vec<u8>,
}

impl Answer {
    /// The body as JSON (panics when it is not).
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }

    /// The `Content-Type` header.
    pub fn content_type(&self) -> &str {
        self.headers
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
    }

    /// Asserts a problem document of `status` and returns it.
    pub fn problem(&self, status: StatusCode) -> Value {
        assert_eq!(
            self.status,
            status,
            "{}",
            String::from_utf8_lossy(&self.body)
        );
        assert_eq!(self.content_type(), "application/problem+json");
        let p = self.json();
        assert_eq!(p["status"], status.as_u16());
        p
    }
}

impl TestApp {
    /// A server configured by `args` (as on the command line) listening on 127.0.0.1:8080.
    pub fn new(args: &[&str]) -> TestApp {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("vbi.sqlite");
        let mut argv = vec!["vbi-server", "--database", db.to_str().unwrap()];
        argv.extend_from_slice(args);
        let config = Config::try_parse_from(argv).unwrap();
        let store = Store::open(&config.database, config.synchronous).unwrap();
        let state = AppState::new(&config, store, "127.0.0.1:8080".parse().unwrap()).unwrap();
        TestApp {
            router: super::router(state.clone()),
            state,
            _dir: dir,
        }
    }

    /// Sends a request as given.
    pub async fn send(&self, request: Request<Body>) -> Answer {
        let response = self.router.clone().oneshot(request).await.unwrap();
        let status = response.status();
        let headers = response.headers().clone();
        let body = axum::body::to_bytes(response.into_body(), usize::MAX)
            .await
            .unwrap()
            .to_vec();
        Answer {
            status,
            headers,
            body,
        }
    }

    /// A request to this server's own host with `headers` added.
    pub fn request(
        method: Method,
        path: &str,
        headers: &[(&str, &str)],
        body: impl Into<Body>,
    ) -> Request<Body> {
        let mut r = Request::builder()
            .method(method)
            .uri(path)
            .header(header::HOST, "127.0.0.1:8080");
        for (k, v) in headers {
            r = r.header(*k, *v);
        }
        r.body(body.into()).unwrap()
    }

    /// `GET path`.
    pub async fn get(&self, path: &str) -> Answer {
        self.send(Self::request(Method::GET, path, &[], Body::empty()))
            .await
    }

    /// `POST path` with a JSON body.
    pub async fn post(&self, path: &str, body: &str) -> Answer {
        self.post_with(path, body, &[]).await
    }

    /// `POST path` with a JSON body and extra headers.
    pub async fn post_with(&self, path: &str, body: &str, headers: &[(&str, &str)]) -> Answer {
        let mut all = vec![("content-type", "application/json")];
        all.extend_from_slice(headers);
        self.send(Self::request(Method::POST, path, &all, body.to_string()))
            .await
    }

    /// `POST path` about a batch of `lease` (a lease answer): with its `Lease-Secret`.
    pub async fn post_held(&self, path: &str, body: &str, lease: &Value) -> Answer {
        let secret = lease["secret"].as_str().expect("the lease has a secret");
        self.post_with(path, body, &[("lease-secret", secret)])
            .await
    }

    /// Submits an Ishigami study of `samples` rows; returns its id.
    pub async fn submit_ishigami(&self, samples: u32) -> String {
        let definition = serde_json::json!({
            "name": "t", "model": {"kind": "ishigami"}, "samples": samples,
            "phase_sets": 1, "sampler": "sobol", "seed": 1,
        });
        let a = self.post("/v1/studies", &definition.to_string()).await;
        assert_eq!(
            a.status,
            StatusCode::CREATED,
            "{}",
            String::from_utf8_lossy(&a.body)
        );
        a.json()["id"].as_str().unwrap().to_string()
    }

    /// Leases a batch as `worker`; returns the lease document.
    pub async fn lease(&self, worker: &str) -> Value {
        let a = self
            .post(
                "/v1/leases",
                &serde_json::json!({"worker": worker}).to_string(),
            )
            .await;
        assert_eq!(
            a.status,
            StatusCode::OK,
            "{}",
            String::from_utf8_lossy(&a.body)
        );
        a.json()
    }
}
