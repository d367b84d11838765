//! `spawn_app`: the whole application in this process, on a random loopback port with a fresh
//! temporary database, for tests of the HTTP behaviour that need no separate process; and what
//! those tests share: raw requests, problem documents, honest batch outputs.

use clap::Parser;
use serde_json::{json, Value};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::ops::ControlFlow;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;
use vbi_server::config::Config;
use vbi_server::Application;
use vbi_shared::batch::{BatchOutput, BatchSpec};
use vbi_shared::study::Study;
use vbi_tests::{Api, Reply};

/// A running in-process server; stopped (and every background task joined) when dropped.
pub struct TestApp {
    /// `http://127.0.0.1:PORT`.
    pub url: String,
    /// The database file.
    pub database: std::path::PathBuf,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    server: Option<JoinHandle<anyhow::Result<()>>>,
    dir: Option<tempfile::TempDir>,
}

/// Starts the application as `vbi-server ARGS` would, on `127.0.0.1:0` with a fresh database
/// and no embedded workers unless `args` has `--local-workers`.
pub fn spawn_app(args: &[&str]) -> TestApp {
    spawn_app_in(tempfile::tempdir().expect("temporary directory"), args)
}

/// [`spawn_app`] on the database `vbi.sqlite` of `dir` (kept, or created).
pub fn spawn_app_in(dir: tempfile::TempDir, args: &[&str]) -> TestApp {
    let database = dir.path().join("vbi.sqlite");
    let mut argv = vec!["vbi-server", "--listen", "127.0.0.1:0"];
    if !args.contains(&"--local-workers") {
        argv.extend(["--local-workers", "0"]);
    }
    argv.extend(["--database", database.to_str().expect("UTF-8 path")]);
    argv.extend(args);
    let config = Config::try_parse_from(argv).expect("valid flags");
    let (port_tx, port_rx) = mpsc::channel();
    let (shutdown, stop) = tokio::sync::oneshot::channel::<()>();
    let server = std::thread::spawn(move || {
        let runtime = tokio::runtime::Runtime::new()?;
        runtime.block_on(async move {
            let app = Application::build(config).await?;
            let _ = port_tx.send(app.port());
            app.run_until(async {
                let _ = stop.await;
            })
            .await
        })
    });
    let port = port_rx
        .recv_timeout(Duration::from_secs(30))
        .expect("the application did not start");
    TestApp {
        url: format!("http://127.0.0.1:{port}"),
        database: dir.path().join("vbi.sqlite"),
        shutdown: Some(shutdown),
        server: Some(server),
        dir: Some(dir),
    }
}

impl TestApp {
    /// Shuts the application down and returns how `run_until` ended.
    pub fn stop(mut self) -> anyhow::Result<()> {
        self.shut_down()
    }

    /// Shuts the application down and hands back its directory, files kept, for a restart.
    pub fn stop_keeping_files(mut self) -> tempfile::TempDir {
        let _ = self.shut_down();
        self.dir.take().expect("the application's directory")
    }

    fn shut_down(&mut self) -> anyhow::Result<()> {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        match self.server.take() {
            Some(thread) => thread.join().expect("the server thread panicked"),
            None => Ok(()),
        }
    }
}

impl Api for TestApp {
    fn url(&self) -> &str {
        &self.url
    }
}

impl Drop for TestApp {
    fn drop(&mut self) {
        let _ = self.shut_down();
    }
}

/// An answer with its headers, of a request sent as raw HTTP/1.1: for the headers the client
/// library sets itself (`Host`, `Content-Type`) and the ones its `Reply` leaves out.
#[derive(Debug)]
pub struct RawReply {
    /// Status code.
    pub status: u16,
    /// Headers, names in lower case.
    pub headers: Vec<(String, String)>,
    /// Body text (chunked bodies decoded).
    pub body: String,
}

impl RawReply {
    /// The value of header `name` (lower case), if sent.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    /// The body parsed as JSON (panics when it is not).
    pub fn json(&self) -> Value {
        serde_json::from_str(&self.body).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.body))
    }

    /// Asserts a problem document of `status` and returns it.
    pub fn problem(&self, status: u16) -> Value {
        assert_eq!(self.status, status, "{}", self.body);
        assert_eq!(
            self.header("content-type"),
            Some("application/problem+json")
        );
        let p = self.json();
        assert_eq!(p["status"], status);
        p
    }
}

/// Opens a connection to `app` and writes `method path` with exactly `headers` (a `Host` of
/// the server's own address unless given) and `body`; the caller reads the answer.
pub fn raw_send(
    app: &TestApp,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &str,
) -> TcpStream {
    let address = app.url.trim_start_matches("http://");
    let mut head = format!("{method} {path} HTTP/1.1\r\nConnection: close\r\n");
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        head.push_str(&format!("Host: {address}\r\n"));
    }
    for (k, v) in headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str(&format!("Content-Length: {}\r\n\r\n", body.len()));
    let mut stream = TcpStream::connect(address).expect("connecting to the application");
    stream
        .set_read_timeout(Some(Duration::from_secs(60)))
        .unwrap();
    stream.write_all(head.as_bytes()).unwrap();
    // A server may answer a body over its limit and close before reading the rest: what it
    // answered is read all the same.
    let _ = stream.write_all(body.as_bytes());
    stream
}

/// Reads the whole answer from a connection opened by [`raw_send`].
pub fn raw_answer(mut stream: TcpStream) -> RawReply {
    let mut bytes = Vec::new();
    if let Err(e) = stream.read_to_end(&mut bytes) {
        // A connection reset after a refusal of an unread body still delivered the answer.
        assert!(!bytes.is_empty(), "reading the answer: {e}");
    }
    let text = String::from_utf8(bytes).expect("a UTF-8 answer");
    let (head, body) = text.split_once("\r\n\r\n").expect("a complete answer");
    let mut lines = head.split("\r\n");
    let status = lines
        .next()
        .and_then(|l| l.split(' ').nth(1))
        .and_then(|s| s.parse().ok())
        .expect("a status line");
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    let chunked = headers
        .iter()
        .any(|(k, v)| k == "transfer-encoding" && v.contains("chunked"));
    let body = if chunked {
        dechunk(body)
    } else {
        body.to_string()
    };
    RawReply {
        status,
        headers,
        body,
    }
}

/// `method path` with exactly `headers` and `body`, as raw HTTP/1.1.
pub fn raw(
    app: &TestApp,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &str,
) -> RawReply {
    raw_answer(raw_send(app, method, path, headers, body))
}

/// The data of a chunked body.
fn dechunk(mut rest: &str) -> String {
    let mut data = String::new();
    while let Some((size, after)) = rest.split_once("\r\n") {
        let size = usize::from_str_radix(size.trim(), 16).expect("a chunk size");
        if size == 0 {
            break;
        }
        data.push_str(&after[..size]);
        rest = &after[size + 2..];
    }
    data
}

/// Asserts that `reply` is a problem document of `status` and returns it.
pub fn problem(reply: &Reply, status: u16) -> Value {
    assert_eq!(reply.status, status, "{}", reply.body);
    assert_eq!(reply.content_type, "application/problem+json");
    let p = reply.json();
    assert_eq!(p["status"], status);
    p
}

/// The true output of a leased batch (a lease answer), computed as an honest worker would.
pub fn honest(lease: &Value) -> BatchOutput {
    let study = Study::from_value(&lease["definition"]).unwrap();
    let spec: BatchSpec = serde_json::from_value(lease["spec"].clone()).unwrap();
    study
        .evaluate(&spec, &mut |_| ControlFlow::Continue(()))
        .unwrap()
        .unwrap()
}

/// What a liar among honest workers came to (`run_with_a_liar`).
pub struct LiarRun {
    /// The liar's lies handed in (each one value one unit in the last place off).
    pub lies: u32,
    /// Whether the liar was refused: its hand-in rejected (422) or its lease refused (403).
    pub quarantined: bool,
}

/// Leases and hands in the batches of study `id` (of `batches` batches) round-robin for a
/// `liar` and two honest workers, the liar honest for its first `honest_batches` hand-ins and
/// then changing one value of one row of each: the set-up of the quorum's and the spot-check
/// budget's tests. Every refusal must be the liar's `result-mismatch`.
pub fn run_with_a_liar(app: &TestApp, id: &str, batches: u64, honest_batches: u32) -> LiarRun {
    let (mut handed, mut lies, mut quarantined) = (0, 0, false);
    for _ in 0..200 {
        if app.study(id)["progress"]["batches"]["done"] == batches {
            break;
        }
        for worker in ["liar", "honest-a", "honest-b"] {
            if worker == "liar" && quarantined {
                continue;
            }
            let a = app.post("/v1/leases", &json!({"worker": worker}).to_string(), None);
            if a.status == 204 {
                continue;
            }
            if worker == "liar" && a.status == 403 {
                quarantined = true;
                continue;
            }
            assert_eq!(a.status, 200, "{worker}: {}", a.body);
            let lease = a.json();
            let mut output = honest(&lease);
            let lie = worker == "liar" && handed >= honest_batches;
            if lie {
                let v = &mut output.values[1];
                *v = f64::from_bits(v.to_bits() ^ 1);
            }
            let body = json!({"attempt": lease["attempt"], "output": output}).to_string();
            let reply = app.post_held(
                &format!("/v1/batches/{}/result", lease["batch_id"]),
                &body,
                &lease,
            );
            if worker == "liar" {
                handed += 1;
                lies += u32::from(lie);
            }
            match reply.status {
                200 => {}
                422 => {
                    assert_eq!(worker, "liar", "{}", reply.body);
                    assert_eq!(problem(&reply, 422)["type"], "/problems/result-mismatch");
                    quarantined = true;
                }
                _ => panic!("{worker}: {} {}", reply.status, reply.body),
            }
        }
    }
    LiarRun { lies, quarantined }
}

/// The definition of an Ishigami study of `samples` rows.
pub fn ishigami_definition(samples: u32) -> Value {
    json!({
        "name": "t", "model": {"kind": "ishigami"}, "samples": samples,
        "phase_sets": 1, "sampler": "sobol", "seed": 1,
    })
}

/// Submits an Ishigami study of `samples` rows; returns its id.
pub fn submit_ishigami(app: &TestApp, samples: u32) -> String {
    app.submit(&ishigami_definition(samples))
}

/// Leases a batch as `worker`; returns the lease document.
pub fn lease(app: &TestApp, worker: &str) -> Value {
    let reply = app.post("/v1/leases", &json!({"worker": worker}).to_string(), None);
    assert_eq!(reply.status, 200, "{}", reply.body);
    reply.json()
}

/// Asks for a lease as `worker` when there is no work: answered `204` at once.
pub fn no_lease(app: &TestApp, worker: &str) {
    let reply = app.post("/v1/leases", &json!({"worker": worker}).to_string(), None);
    assert_eq!(reply.status, 204, "{}", reply.body);
}

/// Waits until the server's convergence check of study `id` has run: it changes the version of
/// the study's partial results, so a test counting their aggregations waits for it first.
pub fn wait_checked(app: &TestApp, id: &str) {
    vbi_tests::wait_until(Duration::from_secs(60), || {
        app.study(id)["convergence"]["status"] != "pending"
    });
}
