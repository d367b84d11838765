//! The worker's side of the HTTP API: one blocking `ureq` agent (http and https through
//! rustls), the worker token, and server answers sorted into what the loop must do about them.

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::time::Duration;
use vbi_shared::api::{
    Exchange, ExchangeAnswer, FailureReport, Heartbeat, HeartbeatAnswer, Lease, LeaseRequest,
    LeaseSecret, Problem, Release, ResultAck, ResultSubmission, LEASE_SECRET_HEADER,
};

/// Why a request did not get the answer hoped for, by what the worker does next.
#[derive(Debug, Clone, thiserror::Error)]
pub enum Refusal {
    /// The server could not be reached, or the connection broke: retry with backoff.
    #[error("server unreachable: {0}")]
    Transport(String),
    /// The server failed (5xx): retry with backoff.
    #[error("server error: {0}")]
    Server(String),
    /// The token is missing or wrong (401/403): stop.
    #[error("{0}")]
    Auth(String),
    /// The lease is no longer ours (409): drop the batch.
    #[error("{0}")]
    Conflict(String),
    /// No such batch (404): drop it.
    #[error("{0}")]
    NotFound(String),
    /// The server refused the request as wrong (other 4xx).
    #[error("{0}")]
    Rejected(String),
}

impl Refusal {
    /// The refusal of an answer with HTTP status `code` and the problem's `detail`.
    fn of_status(code: u16, detail: String) -> Refusal {
        match code {
            401 | 403 => Refusal::Auth(detail),
            404 => Refusal::NotFound(detail),
            409 => Refusal::Conflict(detail),
            500.. => Refusal::Server(format!("{code}: {detail}")),
            _ => Refusal::Rejected(format!("{code}: {detail}")),
        }
    }

    /// The refusal of one item of an exchange: the same as its single route's answer with
    /// that problem document would have been.
    pub fn of_problem(problem: &Problem) -> Refusal {
        Refusal::of_status(problem.status, problem.detail.clone())
    }
}

/// A connection to one vbi-server.
pub struct Client {
    agent: ureq::Agent,
    base: String,
    authorization: Option<String>,
}

impl Client {
    /// A client of the server at `url` (`http://host:port` or `https://...`).
    pub fn new(url: &str, token: Option<String>) -> anyhow::Result<Client> {
        Ok(Client {
            agent: crate::connection::agent(),
            base: crate::connection::base_url(url)?,
            authorization: token.map(|t| format!("Bearer {t}")),
        })
    }

    /// Asks for a batch, letting the server hold the request up to `wait` while it has none
    /// (a long poll; zero asks for an answer at once); `None` when it had no work.
    pub fn lease(&self, worker: &str, wait: Duration) -> Result<Option<Lease>, Refusal> {
        let request = LeaseRequest {
            worker: worker.to_string(),
        };
        let response = if wait.is_zero() {
            self.post("/v1/leases", &request)?
        } else {
            let path = format!("/v1/leases?wait={}", wait.as_secs_f64());
            // The answer may take the whole wait; beyond it, the usual slack of a request.
            let timeout = wait + Duration::from_secs(30);
            self.send(self.request(&path).timeout(timeout), &request)?
        };
        if response.status() == 204 {
            return Ok(None);
        }
        read(response).map(Some)
    }

    /// Extends a lease, waiting at most `timeout` for the answer: a heartbeat stuck on a dead
    /// connection must not hold up the batch past its lease (the next one may get through).
    pub fn heartbeat(
        &self,
        batch: i64,
        secret: &LeaseSecret,
        beat: &Heartbeat,
        timeout: Duration,
    ) -> Result<HeartbeatAnswer, Refusal> {
        let request = self.held(&format!("/v1/batches/{batch}/heartbeat"), secret);
        read(self.send(request.timeout(timeout), beat)?)
    }

    /// Hands in a result.
    pub fn result(
        &self,
        batch: i64,
        secret: &LeaseSecret,
        result: &ResultSubmission,
    ) -> Result<ResultAck, Refusal> {
        let request = self.held(&format!("/v1/batches/{batch}/result"), secret);
        read(self.send(request, result)?)
    }

    /// Sends one exchange (`POST /v1/exchanges`, docs/service.md §3.11), letting the server
    /// hold it up to `wait` when it carries only lease requests and none can be granted (zero
    /// asks for an answer at once), and waiting at most `timeout` beyond that wait.
    pub fn exchange(
        &self,
        exchange: &Exchange,
        wait: Duration,
        timeout: Duration,
    ) -> Result<ExchangeAnswer, Refusal> {
        let request = if wait.is_zero() {
            self.request("/v1/exchanges")
        } else {
            self.request(&format!("/v1/exchanges?wait={}", wait.as_secs_f64()))
        };
        read(self.send(request.timeout(wait + timeout), exchange)?)
    }

    /// Reports a failed batch.
    pub fn failure(
        &self,
        batch: i64,
        secret: &LeaseSecret,
        attempt: u32,
        message: &str,
    ) -> Result<(), Refusal> {
        let report = FailureReport {
            attempt,
            message: message.to_string(),
        };
        let request = self.held(&format!("/v1/batches/{batch}/failure"), secret);
        self.send(request, &report).map(drop)
    }

    /// Gives a batch back.
    pub fn release(&self, batch: i64, secret: &LeaseSecret, attempt: u32) -> Result<(), Refusal> {
        let request = self.held(&format!("/v1/batches/{batch}/release"), secret);
        self.send(request, &Release { attempt }).map(drop)
    }

    /// A POST about a leased batch: with the token and the lease's secret.
    fn held(&self, path: &str, secret: &LeaseSecret) -> ureq::Request {
        self.request(path).set(LEASE_SECRET_HEADER, secret.as_str())
    }

    fn post(&self, path: &str, body: &impl Serialize) -> Result<ureq::Response, Refusal> {
        self.send(self.request(path), body)
    }

    /// A POST to `path` with the token.
    fn request(&self, path: &str) -> ureq::Request {
        let request = self.agent.post(&format!("{}{path}", self.base));
        match &self.authorization {
            Some(auth) => request.set("Authorization", auth),
            None => request,
        }
    }

    /// Sends `body` as JSON and sorts the answer into a response or a refusal.
    fn send(
        &self,
        request: ureq::Request,
        body: &impl Serialize,
    ) -> Result<ureq::Response, Refusal> {
        let text = serde_json::to_string(body).map_err(|e| Refusal::Rejected(e.to_string()))?;
        match request
            .set("Content-Type", "application/json")
            .send_string(&text)
        {
            Ok(response) => Ok(response),
            Err(ureq::Error::Status(code, response)) => {
                Err(Refusal::of_status(code, problem_detail(response)))
            }
            Err(ureq::Error::Transport(t)) => Err(Refusal::Transport(t.to_string())),
        }
    }
}

fn read<T: DeserializeOwned>(response: ureq::Response) -> Result<T, Refusal> {
    let text = response
        .into_string()
        .map_err(|e| Refusal::Transport(e.to_string()))?;
    serde_json::from_str(&text).map_err(|e| Refusal::Server(format!("unreadable answer: {e}")))
}

/// The `detail` of a problem+json answer, or its raw text.
fn problem_detail(response: ureq::Response) -> String {
    let text = response.into_string().unwrap_or_default();
    serde_json::from_str::<serde_json::Value>(&text)
        .ok()
        .and_then(|v| v.get("detail").and_then(|d| d.as_str()).map(str::to_string))
        .unwrap_or(text)
}
