//! Prometheus text-format metrics: counters kept in memory (the queue's events, and HTTP
//! requests with their latency per route), queue gauges read from the database at scrape time
//! (every state listed, 0 when empty), and the build's version.

use axum::extract::{MatchedPath, Request, State};
use axum::middleware::Next;
use axum::response::Response;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;
use vbi_shared::api::StudyState;

/// Upper bounds of the buckets of the request latency histogram (s).
pub const LATENCY_BUCKETS: [f64; 10] = [
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0, 10.0,
];

/// Every batch state, as the database and `BatchCounts` name them.
const BATCH_STATES: [&str; 5] = ["queued", "leased", "done", "failed", "cancelled"];

/// Database counts shown by `/metrics`.
pub struct Gauges {
    /// Studies per state.
    pub studies: Vec<(String, i64)>,
    /// Batches per state.
    pub batches: Vec<(String, i64)>,
    /// Workers seen in the last minute.
    pub workers_recent: i64,
}

/// What the queue's gauges read from the database at scrape time.
pub struct Scrape {
    /// Studies and batches by state, and workers seen recently.
    pub gauges: Gauges,
    /// Workers whose results failed a spot check.
    pub quarantined: i64,
    /// Model runs whose results are committed, over the studies stored.
    pub runs_done: i64,
}

/// Requests answered and their latencies, per method and route (the route's template,
/// `/v1/studies/{id}`, so ids do not multiply the series).
#[derive(Debug, Default)]
pub struct HttpMetrics {
    routes: Mutex<BTreeMap<(String, String), RouteStats>>,
}

#[derive(Debug, Default, Clone)]
struct RouteStats {
    by_status: BTreeMap<u16, u64>,
    buckets: [u64; LATENCY_BUCKETS.len()],
    count: u64,
    seconds: f64,
}

impl HttpMetrics {
    /// Counts one answer of `status` to `method route` that took `seconds` to its head.
    pub fn observe(&self, method: &str, route: &str, status: u16, seconds: f64) {
        let mut routes = self.routes.lock().unwrap_or_else(|p| p.into_inner());
        let stats = routes
            .entry((method.to_string(), route.to_string()))
            .or_default();
        *stats.by_status.entry(status).or_default() += 1;
        for (bucket, le) in stats.buckets.iter_mut().zip(LATENCY_BUCKETS) {
            if seconds <= le {
                *bucket += 1;
            }
        }
        stats.count += 1;
        stats.seconds += seconds;
    }

    fn render(&self, out: &mut String) {
        let routes = self
            .routes
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone();
        let _ = writeln!(
            out,
            "# HELP vbi_http_requests_total HTTP requests answered, by method, route and status.
             # TYPE vbi_http_requests_total counter"
        );
        for ((method, route), stats) in &routes {
            let labels = format!("method=\"{method}\",route=\"{}\"", escape(route));
            for (status, n) in &stats.by_status {
                let _ = writeln!(
                    out,
                    "vbi_http_requests_total{{{labels},status=\"{status}\"}} {n}"
                );
            }
        }
        let _ = writeln!(
            out,
            "# HELP vbi_http_request_duration_seconds Time to the head of each answer, by method \
             and route (s).\n# TYPE vbi_http_request_duration_seconds histogram"
        );
        let name = "vbi_http_request_duration_seconds";
        for ((method, route), stats) in &routes {
            let labels = format!("method=\"{method}\",route=\"{}\"", escape(route));
            for (n, le) in stats.buckets.iter().zip(LATENCY_BUCKETS) {
                let _ = writeln!(out, "{name}_bucket{{{labels},le=\"{le}\"}} {n}");
            }
            let _ = writeln!(out, "{name}_bucket{{{labels},le=\"+Inf\"}} {}", stats.count);
            let _ = writeln!(out, "{name}_sum{{{labels}}} {}", stats.seconds);
            let _ = writeln!(out, "{name}_count{{{labels}}} {}", stats.count);
        }
    }
}

/// A label value with `\`, `"` and newlines escaped as the text format asks.
fn escape(value: &str) -> String {
    value
        .replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

/// Middleware: counts every answer and its latency under the route that matched (`unmatched`
/// for the fallback).
pub async fn track(State(metrics): State<Arc<Metrics>>, request: Request, next: Next) -> Response {
    let method = request.method().to_string();
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map_or("unmatched", MatchedPath::as_str)
        .to_string();
    let start = Instant::now();
    let response = next.run(request).await;
    metrics.http.observe(
        &method,
        &route,
        response.status().as_u16(),
        start.elapsed().as_secs_f64(),
    );
    response
}

/// Counters since the server started.
#[derive(Debug, Default)]
pub struct Metrics {
    /// Studies accepted.
    pub studies_submitted: AtomicU64,
    /// Submissions refused as invalid.
    pub studies_rejected: AtomicU64,
    /// Batches leased.
    pub leases: AtomicU64,
    /// Exchanges answered (`POST /v1/exchanges`, each many items of one worker process).
    pub exchanges: AtomicU64,
    /// Heartbeats accepted.
    pub heartbeats: AtomicU64,
    /// Results committed.
    pub results: AtomicU64,
    /// Repeated results acknowledged.
    pub results_duplicate: AtomicU64,
    /// Results refused (stale attempt, wrong shape).
    pub results_refused: AtomicU64,
    /// Failed attempts reported by workers.
    pub failures: AtomicU64,
    /// Leases that expired without a heartbeat.
    pub leases_expired: AtomicU64,
    /// Rows of well-formed results handed in by workers over HTTP.
    pub result_rows: AtomicU64,
    /// Handed-in batches spot-checked.
    pub spot_checks: AtomicU64,
    /// Rows recomputed by spot checks.
    pub spot_check_rows: AtomicU64,
    /// Spot checks whose recomputation differed (each quarantined a worker).
    pub spot_check_mismatches: AtomicU64,
    /// Time spent recomputing (µs).
    pub spot_check_micros: AtomicU64,
    /// Spot checks past the CPU budget whose batches were held for the quorum instead (a
    /// second hand-in of a held batch is checked by the comparison, not counted here).
    pub spot_checks_deferred: AtomicU64,
    /// Aggregations of partial results (a running study's `GET …/results` of a new version).
    pub partial_aggregations: AtomicU64,
    /// Reads of partial results served the last document computed, of an older version,
    /// because recomputing was past `--partial-results-cpu-share`.
    pub partial_results_stale: AtomicU64,
    /// Hand-ins held for the quorum, to be computed again by another worker.
    pub quorum_held: AtomicU64,
    /// Second hand-ins that differed from the first (each quarantined a worker).
    pub quorum_mismatches: AtomicU64,
    /// HTTP requests and latencies per route.
    pub http: HttpMetrics,
    /// The store's committed transactions (each a group of requests), once the server has
    /// connected its writer's count (docs/service.md §3.8).
    pub store_commits: std::sync::OnceLock<Arc<AtomicU64>>,
}

impl Metrics {
    /// Adds `n` to a counter.
    pub fn add(&self, counter: &AtomicU64, n: u64) {
        counter.fetch_add(n, Ordering::Relaxed);
    }

    /// Adds one to a counter.
    pub fn inc(&self, counter: &AtomicU64) {
        self.add(counter, 1);
    }

    /// Renders counters and gauges in the Prometheus text exposition format.
    pub fn render(&self, scrape: &Scrape) -> String {
        let (gauges, quarantined) = (&scrape.gauges, scrape.quarantined);
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# HELP vbi_build_info The version of this server.\n# TYPE vbi_build_info gauge\n\
             vbi_build_info{{version=\"{}\"}} 1",
            env!("CARGO_PKG_VERSION")
        );
        let counters = [
            (
                "vbi_studies_submitted_total",
                "Studies accepted.",
                &self.studies_submitted,
            ),
            (
                "vbi_studies_rejected_total",
                "Study submissions refused.",
                &self.studies_rejected,
            ),
            (
                "vbi_leases_total",
                "Batches leased to workers.",
                &self.leases,
            ),
            (
                "vbi_exchanges_total",
                "Exchanges answered (heartbeats, results and leases of many worker threads).",
                &self.exchanges,
            ),
            (
                "vbi_heartbeats_total",
                "Heartbeats accepted.",
                &self.heartbeats,
            ),
            (
                "vbi_results_total",
                "Batch results committed.",
                &self.results,
            ),
            (
                "vbi_results_duplicate_total",
                "Repeated results acknowledged.",
                &self.results_duplicate,
            ),
            (
                "vbi_results_refused_total",
                "Batch results refused.",
                &self.results_refused,
            ),
            (
                "vbi_batch_failures_total",
                "Failed attempts reported by workers.",
                &self.failures,
            ),
            (
                "vbi_leases_expired_total",
                "Leases that expired without heartbeat.",
                &self.leases_expired,
            ),
            (
                "vbi_result_rows_total",
                "Rows of well-formed results handed in over HTTP.",
                &self.result_rows,
            ),
            (
                "vbi_spot_checks_total",
                "Handed-in batches spot-checked.",
                &self.spot_checks,
            ),
            (
                "vbi_spot_check_rows_total",
                "Rows recomputed by spot checks.",
                &self.spot_check_rows,
            ),
            (
                "vbi_spot_check_mismatches_total",
                "Spot checks that differed from the handed-in values.",
                &self.spot_check_mismatches,
            ),
            (
                "vbi_spot_check_microseconds_total",
                "Time spent recomputing rows for spot checks (microseconds).",
                &self.spot_check_micros,
            ),
            (
                "vbi_partial_aggregations_total",
                "Partial results aggregated (once per study version read).",
                &self.partial_aggregations,
            ),
            (
                "vbi_partial_results_stale_total",
                "Reads of partial results served an older document (past --partial-results-cpu-share).",
                &self.partial_results_stale,
            ),
            (
                "vbi_spot_checks_deferred_total",
                "Spot checks past --verify-cpu-share whose batches were held for the quorum instead.",
                &self.spot_checks_deferred,
            ),
            (
                "vbi_quorum_held_total",
                "Hand-ins held for the quorum, computed again by another worker.",
                &self.quorum_held,
            ),
            (
                "vbi_quorum_mismatches_total",
                "Second hand-ins that differed from the first.",
                &self.quorum_mismatches,
            ),
        ];
        for (name, help, value) in counters {
            let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} counter");
            let _ = writeln!(out, "{name} {}", value.load(Ordering::Relaxed));
        }
        if let Some(commits) = self.store_commits.get() {
            let name = "vbi_store_commits_total";
            let _ = writeln!(
                out,
                "# HELP {name} Transactions the store committed (each a group of requests).\n\
                 # TYPE {name} counter\n{name} {}",
                commits.load(Ordering::Relaxed)
            );
        }
        let study_states: Vec<&str> = StudyState::ALL.iter().map(|s| s.as_str()).collect();
        let labelled = [
            (
                "vbi_studies",
                "Studies by state.",
                &gauges.studies,
                &study_states[..],
            ),
            (
                "vbi_batches",
                "Batches by state.",
                &gauges.batches,
                &BATCH_STATES[..],
            ),
        ];
        for (name, help, values, states) in labelled {
            let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} gauge");
            // Every state, 0 when none is in it, so a dashboard's series never vanish.
            let others = values
                .iter()
                .map(|(s, _)| s.as_str())
                .filter(|s| !states.contains(s));
            for state in states.iter().copied().chain(others) {
                let n = values
                    .iter()
                    .find(|(s, _)| s == state)
                    .map_or(0, |(_, n)| *n);
                let _ = writeln!(out, "{name}{{state=\"{state}\"}} {n}");
            }
        }
        let _ = writeln!(
            out,
            "# HELP vbi_runs_done Model runs whose results are committed, over the studies \
             stored.\n# TYPE vbi_runs_done gauge\nvbi_runs_done {}",
            scrape.runs_done
        );
        let _ = writeln!(
            out,
            "# HELP vbi_workers_recent Workers seen in the last minute.\n\
             # TYPE vbi_workers_recent gauge\nvbi_workers_recent {}",
            gauges.workers_recent
        );
        let _ = writeln!(
            out,
            "# HELP vbi_workers_quarantined Workers whose results failed a spot check.\n\
             # TYPE vbi_workers_quarantined gauge\nvbi_workers_quarantined {quarantined}"
        );
        self.http.render(&mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_counters_and_labelled_gauges() {
        let m = Metrics::default();
        m.inc(&m.leases);
        m.add(&m.results, 3);
        let g = Gauges {
            studies: vec![("running".into(), 2)],
            batches: vec![("queued".into(), 5), ("done".into(), 7)],
            workers_recent: 4,
        };
        let text = m.render(&Scrape {
            gauges: g,
            quarantined: 1,
            runs_done: 96,
        });
        assert!(text.contains("\nvbi_leases_total 1\n"), "{text}");
        assert!(text.contains("\nvbi_results_total 3\n"));
        assert!(text.contains("vbi_studies{state=\"running\"} 2"));
        assert!(text.contains("\nvbi_workers_quarantined 1\n"), "{text}");
        assert!(text.contains("vbi_batches{state=\"done\"} 7"));
        assert!(text.contains("# TYPE vbi_workers_recent gauge\nvbi_workers_recent 4"));
        assert!(text.contains("\nvbi_runs_done 96\n"));
        // States with nothing in them are there, as 0.
        assert!(text.contains("vbi_studies{state=\"pending\"} 0"), "{text}");
        assert!(text.contains("vbi_studies{state=\"cancelled\"} 0"));
        assert!(text.contains("vbi_batches{state=\"leased\"} 0"));
        assert_eq!(text.matches("vbi_batches{state=").count(), 5);
        assert!(text.contains(&format!(
            "vbi_build_info{{version=\"{}\"}} 1",
            env!("CARGO_PKG_VERSION")
        )));
    }

    #[test]
    fn requests_are_counted_per_route_in_cumulative_buckets() {
        let m = Metrics::default();
        m.http.observe("GET", "/v1/studies/{id}", 200, 0.003);
        m.http.observe("GET", "/v1/studies/{id}", 404, 0.2);
        m.http.observe("POST", "/v1/studies", 201, 20.0);
        let text = m.render(&Scrape {
            gauges: Gauges {
                studies: vec![],
                batches: vec![],
                workers_recent: 0,
            },
            quarantined: 0,
            runs_done: 0,
        });
        let get = "method=\"GET\",route=\"/v1/studies/{id}\"";
        assert!(text.contains(&format!(
            "vbi_http_requests_total{{{get},status=\"200\"}} 1"
        )));
        assert!(text.contains(&format!(
            "vbi_http_requests_total{{{get},status=\"404\"}} 1"
        )));
        let bucket = |labels: &str, le: &str| {
            let line = format!("vbi_http_request_duration_seconds_bucket{{{labels},le=\"{le}\"}} ");
            let at = text
                .find(&line)
                .unwrap_or_else(|| panic!("{line} in {text}"));
            text[at + line.len()..]
                .lines()
                .next()
                .unwrap()
                .parse::<u64>()
                .unwrap()
        };
        assert_eq!(bucket(get, "0.001"), 0);
        assert_eq!(bucket(get, "0.005"), 1);
        assert_eq!(bucket(get, "0.25"), 2);
        assert_eq!(bucket(get, "+Inf"), 2);
        let post = "method=\"POST\",route=\"/v1/studies\"";
        assert_eq!(bucket(post, "10"), 0, "20 s lies above the last bound");
        assert_eq!(bucket(post, "+Inf"), 1);
        assert!(text.contains(&format!(
            "vbi_http_request_duration_seconds_sum{{{get}}} 0.203"
        )));
        assert!(text.contains(&format!(
            "vbi_http_request_duration_seconds_count{{{post}}} 1"
        )));
        assert_eq!(escape("a\"b\\c"), "a\\\"b\\\\c");
    }
}
