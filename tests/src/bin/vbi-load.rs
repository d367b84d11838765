//! `vbi-load`: the capacity simulation against a real `vbi-server` (docs/service.md §6). Starts
//! the server beside this binary with a fresh database, submits an Ishigami study of
//! `workers × batches-per-worker` batches of `rows` base rows, runs the simulated workers
//! (`vbi_tests::load`), then checks the served results against `vbi-worker study` of the same
//! definition, bit for bit, and prints one line of figures.
//!
//! Flags: `--workers N` (100), `--rows R` (8), `--batches-per-worker B` (3), `--run-ms MS`
//! (emulated compute per run, 25), `--connections C` (min(N, 1000)), `--wait S` (2),
//! `--threads-per-machine T` (1: each worker speaks the single routes; more: the workers are
//! grouped in machines of T threads, each sending its threads' items in one `POST /v1/exchanges`
//! a round trip), `--read-every-ms MS` (a client reads the study's status and results every MS ms during the load, 200), `--server-arg ARG` (repeatable, passed to the server), `--header` (print the
//! table's header), `--json` (print the figures as one JSON object instead, for
//! `.ci/bench-capacity`).

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use vbi_shared::api::MAX_EXCHANGE_ITEMS;
use vbi_tests::load::{cpu_seconds, metric, peak_rss_mb, simulate, Plan};

fn flag(args: &[String], name: &str, default: &str) -> String {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .cloned()
        .unwrap_or_else(|| default.to_string())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("vbi-load: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let number = |name: &str, default: &str| -> Result<f64, String> {
        flag(&args, name, default)
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0)
            .ok_or(format!("{name} must be a number >= 0"))
    };
    let workers = number("--workers", "100")?.max(1.0) as usize;
    let rows = number("--rows", "8")?.max(1.0) as u64;
    let per_worker = number("--batches-per-worker", "3")?.max(1.0) as u64;
    let connections = number("--connections", &workers.min(1000).to_string())?.max(1.0) as usize;
    let threads = number("--threads-per-machine", "1")?;
    if !(1.0..=MAX_EXCHANGE_ITEMS as f64).contains(&threads) || threads.fract() != 0.0 {
        return Err(format!(
            "--threads-per-machine must be a whole number from 1 to {MAX_EXCHANGE_ITEMS}"
        ));
    }
    let threads = threads as usize;
    let plan = Plan {
        workers,
        run_ms: number("--run-ms", "25")?,
        connections,
        wait_seconds: number("--wait", "2")?,
        read_every: Duration::from_secs_f64(number("--read-every-ms", "200")?.max(1.0) / 1e3),
        threads_per_machine: threads,
    };
    let extra: Vec<&String> = args
        .iter()
        .zip(args.iter().skip(1))
        .filter(|(a, _)| *a == "--server-arg")
        .map(|(_, v)| v)
        .collect();
    let beside = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(|d| d.to_path_buf()))
        .ok_or("cannot find this binary's directory")?;
    let batches = workers as u64 * per_worker;
    let definition = serde_json::json!({
        "name": "capacity simulation", "model": {"kind": "ishigami"},
        "samples": batches * rows, "phase_sets": 1, "sampler": "random", "seed": 7
    });
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let mut server = Command::new(beside.join("vbi-server"))
        .args(["--listen", "127.0.0.1:0", "--local-workers", "0"])
        .args(["--rows-per-batch", &rows.to_string()])
        .args(["--max-lease-waiters", &(workers + 16).to_string()])
        .args(["--max-connections", &(4 * connections + 64).to_string()])
        .args(&extra)
        .arg("--database")
        .arg(dir.path().join("load.sqlite"))
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .spawn()
        .map_err(|e| format!("spawning vbi-server: {e}"))?;
    let pid = server.id();
    let mut line = String::new();
    BufReader::new(server.stdout.take().ok_or("no stdout")?)
        .read_line(&mut line)
        .map_err(|e| e.to_string())?;
    let url = line.trim().trim_start_matches("listening on ").to_string();
    let address = url
        .trim_start_matches("http://")
        .parse()
        .map_err(|e| format!("{url}: {e}"))?;
    let runtime = tokio::runtime::Runtime::new().map_err(|e| e.to_string())?;
    let outcome = runtime.block_on(async {
        let admin = vbi_tests::load::http::Pool::new(address, 1);
        let metrics = || async {
            admin
                .send("GET", "/metrics", &[], &[])
                .await
                .map(|a| String::from_utf8_lossy(&a.body).into_owned())
                .unwrap_or_default()
        };
        let commits_before = metric(&metrics().await, "vbi_store_commits_total");
        let cpu_before = cpu_seconds(pid);
        let (id, report) = simulate(address, &definition, batches, &plan).await?;
        let cpu = cpu_seconds(pid) - cpu_before;
        let commits = metric(&metrics().await, "vbi_store_commits_total") - commits_before;
        // The partial results the readers got (aggregated, and served an older document), and
        // the batches held for the quorum (each handed in twice).
        let counted = {
            let m = metrics().await;
            let count = |name: &str| metric(&m, name) as u64;
            (
                count("vbi_partial_aggregations_total"),
                count("vbi_partial_results_stale_total"),
                count("vbi_quorum_held_total"),
            )
        };
        // The aggregation, then the results.
        let deadline = Instant::now() + Duration::from_secs(600);
        let results = loop {
            let status = admin
                .send("GET", &format!("/v1/studies/{id}"), &[], &[])
                .await
                .map_err(|e| e.to_string())?;
            let status: serde_json::Value =
                serde_json::from_slice(&status.body).map_err(|e| e.to_string())?;
            if status["state"] == "succeeded" {
                let r = admin
                    .send("GET", &format!("/v1/studies/{id}/results"), &[], &[])
                    .await
                    .map_err(|e| e.to_string())?;
                break serde_json::from_slice::<serde_json::Value>(&r.body)
                    .map_err(|e| e.to_string())?;
            }
            if Instant::now() > deadline || status["state"] == "failed" {
                return Err(format!("the study did not succeed: {status}"));
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        };
        Ok::<_, String>((report, cpu, commits, counted, results))
    });
    let rss = peak_rss_mb(pid);
    // SAFETY: kill(2) on our own child's pid, not yet reaped.
    unsafe { libc::kill(pid as i32, libc::SIGTERM) };
    let _ = server.wait();
    let (report, cpu, commits, (aggregations, stale, held), results) = outcome?;
    let local = local_results(&beside, &definition)?;
    let same = results["outputs"] == local["outputs"];
    let n = batches.max(1) as f64;
    let figures = serde_json::json!({
        "workers": workers,
        "batch_seconds": rows as f64 * 5.0 * plan.run_ms / 1e3,
        "batches": batches,
        "seconds": report.seconds,
        "claims_per_second": report.leases as f64 / report.seconds,
        "hand_ins_per_second": report.hand_ins as f64 / report.seconds,
        "lease_p50_s": report.lease_latency.quantile(0.5),
        "lease_p99_s": report.lease_latency.quantile(0.99),
        "hand_in_p50_s": report.hand_in_latency.quantile(0.5),
        "hand_in_p99_s": report.hand_in_latency.quantile(0.99),
        "read_p50_s": report.read_latency.quantile(0.5),
        "read_p99_s": report.read_latency.quantile(0.99),
        "busy": report.busy_fraction(workers),
        "server_cpu_ms_per_batch": cpu * 1e3 / n,
        "peak_rss_mb": rss,
        "commits_per_second": commits / report.seconds,
        "errors": report.errors,
        "duplicates": report.duplicates,
        "held_for_quorum": held,
        "lost": batches.saturating_sub(report.hand_ins.saturating_sub(held)),
        "results_equal": same,
        "threads_per_machine": threads,
        "machines": workers.div_ceil(threads),
        "requests_per_second": report.requests as f64 / report.seconds,
        "requests_per_batch": report.requests as f64 / n,
        "exchanges_per_second": report.exchanges as f64 / report.seconds,
        "items_per_exchange": report.exchange_items as f64 / report.exchanges.max(1) as f64,
        "partial_aggregations": aggregations,
        "partial_results_stale": stale,
        "server_cpu_ms_per_exchange": if report.exchanges > 0 {
            cpu * 1e3 / report.exchanges as f64
        } else {
            0.0
        },
    });
    if args.iter().any(|a| a == "--json") {
        println!("{figures}");
    } else {
        print_line(&figures, args.iter().any(|a| a == "--header"));
    }
    // Every batch handed in once, and once more for each held for the quorum.
    if report.hand_ins != batches + held || report.duplicates != 0 || !same {
        return Err(format!(
            "{} hand-ins for {batches} batches ({held} held for the quorum), {} duplicates, \
             results {}",
            report.hand_ins,
            report.duplicates,
            if same {
                "equal to the local run"
            } else {
                "DIFFERENT from the local run"
            }
        ));
    }
    Ok(())
}

/// Prints the figures as one line of the table, under its header when `header`.
fn print_line(f: &serde_json::Value, header: bool) {
    if header {
        println!(
            "{:>6} {:>7} {:>8} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>6} {:>8} {:>7} \
             {:>7} {:>6} {:>5} {:>6} {:>4} {:>7} {:>7}",
            "N",
            "batch_s",
            "claims/s",
            "hand/s",
            "lease_p50",
            "lease_p99",
            "hand_p50",
            "hand_p99",
            "read_p50",
            "read_p99",
            "busy",
            "cpu_ms/b",
            "rss_MB",
            "commit/s",
            "errors",
            "dupl",
            "equal",
            "T",
            "exch/s",
            "items/x"
        );
    }
    let x = |k: &str| f[k].as_f64().unwrap_or(f64::NAN);
    println!(
        "{:>6} {:>7.2} {:>8.0} {:>8.0} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>6.3} \
         {:>8.3} {:>7.1} {:>7.0} {:>6} {:>5} {:>6} {:>4} {:>7.0} {:>7.1}",
        f["workers"],
        x("batch_seconds"),
        x("claims_per_second"),
        x("hand_ins_per_second"),
        x("lease_p50_s"),
        x("lease_p99_s"),
        x("hand_in_p50_s"),
        x("hand_in_p99_s"),
        x("read_p50_s"),
        x("read_p99_s"),
        x("busy"),
        x("server_cpu_ms_per_batch"),
        x("peak_rss_mb"),
        x("commits_per_second"),
        f["errors"],
        f["duplicates"],
        f["results_equal"],
        f["threads_per_machine"],
        x("exchanges_per_second"),
        x("items_per_exchange")
    );
}

/// `vbi-worker study` of `definition`, the reference the served results must equal.
fn local_results(
    beside: &std::path::Path,
    definition: &serde_json::Value,
) -> Result<serde_json::Value, String> {
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let file = dir.path().join("study.json");
    std::fs::write(&file, definition.to_string()).map_err(|e| e.to_string())?;
    let out = Command::new(beside.join("vbi-worker"))
        .arg("study")
        .arg(&file)
        .output()
        .map_err(|e| format!("running vbi-worker study: {e}"))?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    serde_json::from_slice(&out.stdout).map_err(|e| e.to_string())
}
