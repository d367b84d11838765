//! Prometheus text-format metrics: request counters kept in memory and queue gauges read from
//! the database at scrape time.

use crate::views::Gauges;
use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};

/// Counters since the server started.
#[derive(Debug, Default)]
pub struct Metrics {
    /// Studies accepted.
    pub studies_submitted: AtomicU64,
    /// Submissions refused as invalid.
    pub studies_rejected: AtomicU64,
    /// Batches leased.
    pub leases: AtomicU64,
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
    /// Aggregations of partial results (a running study's `GET …/results` of a new version).
    pub partial_aggregations: AtomicU64,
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
    pub fn render(&self, gauges: &Gauges, quarantined: i64) -> String {
        let mut out = String::new();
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
        ];
        for (name, help, value) in counters {
            let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} counter");
            let _ = writeln!(out, "{name} {}", value.load(Ordering::Relaxed));
        }
        let labelled = [
            ("vbi_studies", "Studies by state.", &gauges.studies),
            ("vbi_batches", "Batches by state.", &gauges.batches),
        ];
        for (name, help, values) in labelled {
            let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} gauge");
            for (state, n) in values {
                let _ = writeln!(out, "{name}{{state=\"{state}\"}} {n}");
            }
        }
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
        let text = m.render(&g, 1);
        assert!(text.contains("\nvbi_leases_total 1\n"), "{text}");
        assert!(text.contains("\nvbi_results_total 3\n"));
        assert!(text.contains("vbi_studies{state=\"running\"} 2"));
        assert!(text.contains("\nvbi_workers_quarantined 1\n"), "{text}");
        assert!(text.contains("vbi_batches{state=\"done\"} 7"));
        assert!(text.contains("# TYPE vbi_workers_recent gauge\nvbi_workers_recent 4"));
    }
}
