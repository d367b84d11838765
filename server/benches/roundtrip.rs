//! Lease + result round trips per second on loopback (docs/service.md §5): the real
//! `vbi-server` (no embedded workers) and client threads that lease small Ishigami batches,
//! evaluate them and hand them in, as `vbi-worker` does. Also reports the server's peak
//! resident memory. Not run in CI: `cargo bench -p vbi-server --bench roundtrip`.
//!
//! Flags after `--`: `--clients N` (default 8), `--batches N` (default 8192),
//! `--synchronous full|normal` (default full), `--rows N` (base rows per batch, default 8),
//! `--per-exchange K` (default 0: each client leases and hands in one batch per request; K > 0:
//! each client is a worker process of K threads that hands in its K results and leases K
//! batches in one `POST /v1/exchanges`, docs/service.md §3.11).
//!
//! The figure to compare builds with is the server's CPU per batch (a lease and a hand-in):
//! its user + system time (`/proc/PID/stat`) over the round trips, from the submission to the
//! last hand-in, divided by the batches. `--verify-fraction F` is passed to the server
//! (default: the server's own). Under callgrind: `VBI_SERVER_WRAPPER="valgrind
//! --tool=callgrind --callgrind-out-file=/tmp/cg.out"` runs the server through that command.

use std::io::{BufRead, BufReader};
use std::ops::ControlFlow;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;
use vbi_shared::api::{
    Exchange, ExchangeAnswer, HandIn, Lease, ResultSubmission, LEASE_SECRET_HEADER,
};
use vbi_shared::batch::BatchOutput;
use vbi_shared::study::Study;

/// Time spent evaluating batches, summed over client threads (ns).
static EVAL_NS: AtomicU64 = AtomicU64::new(0);

fn flag(args: &[String], name: &str, default: &str) -> String {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .cloned()
        .unwrap_or_else(|| default.to_string())
}

/// A process's user + system CPU time (s), from `/proc/PID/stat` (clock ticks of 10 ms).
fn cpu_seconds(pid: &str) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let fields: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|f| f.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    (ticks(11) + ticks(12)) / 100.0
}

/// The spawned server, stopped with SIGTERM when dropped (so a server under callgrind writes its
/// profile), also when the bench panics: a server left running would keep the bench's output
/// pipes open and the bench would seem to hang.
struct Server(std::process::Child);

impl Drop for Server {
    fn drop(&mut self) {
        // SAFETY: kill(2) on the child's pid, which has not been reaped.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let _ = self.0.wait();
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let clients: usize = flag(&args, "--clients", "8").parse().expect("--clients");
    let batches: u32 = flag(&args, "--batches", "8192").parse().expect("--batches");
    // Base rows per batch: a few microseconds of Ishigami work, so the service dominates.
    let rows: u32 = flag(&args, "--rows", "8").parse().expect("--rows");
    let synchronous = flag(&args, "--synchronous", "full");
    let verify = flag(&args, "--verify-fraction", "");
    let per_exchange: usize = flag(&args, "--per-exchange", "0")
        .parse()
        .expect("--per-exchange");
    let dir = tempfile::tempdir().expect("temporary directory");
    let wrapper = std::env::var("VBI_SERVER_WRAPPER").unwrap_or_default();
    let mut command: Vec<String> = wrapper.split_whitespace().map(String::from).collect();
    command.push(env!("CARGO_BIN_EXE_vbi-server").to_string());
    let mut server = Command::new(&command[0]);
    server
        .args(&command[1..])
        .args(["--listen", "127.0.0.1:0", "--local-workers", "0"])
        .args(["--rows-per-batch", &rows.to_string()])
        .args(["--synchronous", &synchronous]);
    if !verify.is_empty() {
        server.args(["--verify-fraction", &verify]);
    }
    let mut server = Server(
        server
            .arg("--database")
            .arg(dir.path().join("bench.sqlite"))
            .env("RUST_LOG", "warn")
            .stdout(Stdio::piped())
            .spawn()
            .expect("spawning vbi-server"),
    );
    let mut line = String::new();
    BufReader::new(server.0.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("the listening line");
    let url = line.trim().trim_start_matches("listening on ").to_string();
    let definition = serde_json::json!({
        "name": "roundtrip bench", "model": {"kind": "ishigami"},
        "samples": batches * rows, "phase_sets": 1, "sampler": "sobol", "seed": 1
    });
    let study = Arc::new(Study::from_value(&definition).expect("valid study"));
    ureq::post(&format!("{url}/v1/studies"))
        .send_json(&definition)
        .expect("submission");
    let done = Arc::new(AtomicU64::new(0));
    let pid = server.0.id().to_string();
    let cpu_before = cpu_seconds(&pid);
    let start = Instant::now();
    let threads: Vec<_> = (0..clients)
        .map(|i| {
            let (url, study, done) = (url.clone(), study.clone(), done.clone());
            std::thread::spawn(move || {
                let agent = ureq::agent();
                if per_exchange > 0 {
                    return exchanges(&agent, &url, &study, &done, i, per_exchange);
                }
                let body = format!(r#"{{"worker":"bench-{i}"}}"#);
                loop {
                    let response = agent
                        .post(&format!("{url}/v1/leases"))
                        .set("Content-Type", "application/json")
                        .send_string(&body)
                        .expect("lease");
                    if response.status() == 204 {
                        return;
                    }
                    let lease: Lease = response.into_json().expect("lease body");
                    let output = evaluate(&study, &lease);
                    let submission = ResultSubmission {
                        attempt: lease.attempt,
                        output,
                    };
                    agent
                        .post(&format!("{url}/v1/batches/{}/result", lease.batch_id))
                        .set(LEASE_SECRET_HEADER, lease.secret.as_str())
                        .send_json(&submission)
                        .expect("result");
                    done.fetch_add(1, Ordering::Relaxed);
                }
            })
        })
        .collect();
    threads
        .into_iter()
        .for_each(|t| t.join().expect("client thread"));
    let elapsed = start.elapsed().as_secs_f64();
    let n = done.load(Ordering::Relaxed);
    let server_cpu = cpu_seconds(&pid) - cpu_before;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    println!(
        "CPU over the round trips: server {server_cpu:.2} s, {:.3} ms per batch \
         (a lease and a hand-in); clients {:.2} s",
        server_cpu * 1e3 / done.load(Ordering::Relaxed).max(1) as f64,
        cpu_seconds("self")
    );
    let peak = status
        .lines()
        .find(|l| l.starts_with("VmHWM"))
        .unwrap_or("VmHWM: ?")
        .to_string();
    println!(
        "{n} lease+result round trips in {elapsed:.2} s with {clients} clients \
         ({per_exchange} batches an exchange), synchronous={synchronous}: {:.0} per second; \
         server {peak}",
        n as f64 / elapsed
    );
    println!(
        "of which evaluating batches: {:.1} ms per batch per client thread",
        EVAL_NS.load(Ordering::Relaxed) as f64 / 1e6 / n.max(1) as f64
    );
    drop(server);
}

/// One client as a worker process of `threads` threads: each exchange hands in the results of
/// the batches the last one leased and leases as many again, until no batch is left.
fn exchanges(
    agent: &ureq::Agent,
    url: &str,
    study: &Study,
    done: &AtomicU64,
    client: usize,
    threads: usize,
) {
    let names: Vec<String> = (0..threads)
        .map(|t| format!("bench-{client}-{t}"))
        .collect();
    let mut results: Vec<HandIn> = Vec::new();
    loop {
        let handed = results.len() as u64;
        let exchange = Exchange {
            results: std::mem::take(&mut results),
            heartbeats: Vec::new(),
            leases: names.clone(),
        };
        let answer: ExchangeAnswer = agent
            .post(&format!("{url}/v1/exchanges"))
            .send_json(&exchange)
            .expect("exchange")
            .into_json()
            .expect("exchange answer");
        assert!(
            answer.results.iter().all(|r| r.ack.is_some()),
            "a result was refused: {:?}",
            answer.results
        );
        done.fetch_add(handed, Ordering::Relaxed);
        let leases: Vec<Lease> = answer.leases.into_iter().filter_map(|l| l.lease).collect();
        if leases.is_empty() {
            return;
        }
        for lease in leases {
            let output = evaluate(study, &lease);
            results.push(HandIn {
                batch_id: lease.batch_id,
                secret: lease.secret,
                attempt: lease.attempt,
                output,
            });
        }
    }
}

/// Computes a leased batch as `vbi-worker` does, adding the time it took to [`EVAL_NS`].
fn evaluate(study: &Study, lease: &Lease) -> BatchOutput {
    let t = Instant::now();
    let output = study
        .evaluate(&lease.spec, &mut |_| ControlFlow::Continue(()))
        .expect("evaluation")
        .expect("not stopped");
    EVAL_NS.fetch_add(t.elapsed().as_nanos() as u64, Ordering::Relaxed);
    output
}
