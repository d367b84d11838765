//! The server's limits: how much one request may ask of it. Each is a flag with an environment
//! variable and a default sane for one machine, listed by `vbi-server --help`
//! (docs/service.md §4).

/// Request limits, parsed with the rest of the configuration.
#[derive(Debug, Clone, Copy, clap::Args)]
#[command(next_help_heading = "Limits")]
pub struct Limits {
    /// Largest body of `POST /v1/leases`, `/heartbeat` and `/release` (bytes); larger get 413.
    #[arg(long, env = "VBI_MAX_CONTROL_BODY_BYTES", default_value_t = 4 << 10,
          value_parser = clap::value_parser!(u32).range(256..))]
    pub max_control_body_bytes: u32,

    /// Largest body of `POST /v1/batches/{id}/failure` (bytes); larger get 413.
    #[arg(long, env = "VBI_MAX_FAILURE_BODY_BYTES", default_value_t = 16 << 10,
          value_parser = clap::value_parser!(u32).range(256..))]
    pub max_failure_body_bytes: u32,

    /// Longest failure message a worker may report (characters); longer get 422.
    #[arg(long, env = "VBI_MAX_FAILURE_MESSAGE_CHARS", default_value_t = 4_000,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub max_failure_message_chars: u32,

    /// Most synchronous simulations (`POST /v1/simulations`) run at once; more get 503 with
    /// `Retry-After`.
    #[arg(long, env = "VBI_MAX_CONCURRENT_SIMULATIONS", default_value_t = 2,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub max_concurrent_simulations: u32,

    /// Most work one synchronous simulation may take (time steps x modes x road harmonics);
    /// more get 422 naming the scenario's fields.
    #[arg(long, env = "VBI_MAX_SIMULATION_WORK", default_value_t = 2e9)]
    pub max_simulation_work: f64,

    /// Most work one study may take (runs x time steps x modes x road harmonics, the run at the
    /// slowest speed counted for every run); more get 422 naming `samples`. The paper's Table IV
    /// study is 1.09e12.
    #[arg(long, env = "VBI_MAX_STUDY_WORK", default_value_t = 1e14)]
    pub max_study_work: f64,

    /// Longest a worker may ask `POST /v1/leases?wait=S` to hold its request until a batch is
    /// leasable (s); a longer `wait` gets 400 naming `wait`. 0 turns long polls off.
    #[arg(long, env = "VBI_MAX_LEASE_WAIT_SECONDS", default_value_t = 30.0,
          value_parser = lease_wait_seconds)]
    pub max_lease_wait_seconds: f64,

    /// Most lease requests held waiting for work at once; beyond them a request with `wait`
    /// is answered at once (`204` when there is no work), as without it.
    #[arg(long, env = "VBI_MAX_LEASE_WAITERS", default_value_t = 256,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub max_lease_waiters: u32,

    /// Most unfinished (pending, running or cancelling) studies at once; more get 429 with
    /// `Retry-After`.
    #[arg(long, env = "VBI_MAX_PENDING_STUDIES", default_value_t = 100,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub max_pending_studies: u32,

    /// Most CPU the partial results of running studies may take, as a share of one core (0 to
    /// 1, 0 excluded): a read that finds a study's done batches moved is served the last
    /// document computed (older, with its `Age`) while the budget is spent, so a huge study read
    /// in a tight loop costs at most this share; a study's first read is always computed.
    #[arg(long, env = "VBI_PARTIAL_RESULTS_CPU_SHARE", default_value_t = 0.1,
          value_parser = partial_results_cpu_share)]
    pub partial_results_cpu_share: f64,
}

/// Permits of the CPU work one request may start: a request that finds none waits (spot
/// checks) or is answered 503 (synchronous simulations).
#[derive(Debug)]
pub struct Gates {
    /// One permit per synchronous simulation that may run.
    pub simulations: std::sync::Arc<tokio::sync::Semaphore>,
    /// One permit per spot check that may run.
    pub spot_checks: std::sync::Arc<tokio::sync::Semaphore>,
    /// One permit per lease request that may wait for work.
    pub lease_waits: std::sync::Arc<tokio::sync::Semaphore>,
}

impl Gates {
    /// The permits `limits` and `verification` allow.
    pub fn new(limits: &Limits, verification: &super::verification::Verification) -> Gates {
        use std::sync::Arc;
        use tokio::sync::Semaphore;
        Gates {
            simulations: Arc::new(Semaphore::new(limits.max_concurrent_simulations as usize)),
            spot_checks: Arc::new(Semaphore::new(verification.verify_concurrency as usize)),
            lease_waits: Arc::new(Semaphore::new(limits.max_lease_waiters as usize)),
        }
    }
}

/// Most a server lets a lease request wait (s): beyond it, proxies and clients time out.
pub const LEASE_WAIT_CEILING: f64 = 300.0;

fn lease_wait_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && (0.0..=LEASE_WAIT_CEILING).contains(&s) => Ok(s),
        _ => Err(format!(
            "must be a number of seconds in [0, {LEASE_WAIT_CEILING}], got {text:?}"
        )),
    }
}

fn partial_results_cpu_share(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(f) if f > 0.0 && f <= 1.0 => Ok(f),
        _ => Err(format!(
            "must be a share of one core in (0, 1], got {text:?}"
        )),
    }
}

/// Longest text taken from a client into a log line (characters).
const LOG_TEXT_CHARS: usize = 200;

/// Text from a client made safe for a log line: at most a couple of hundred characters, with
/// control characters (newlines among them) escaped, so it cannot forge lines or flood the log.
pub fn log_text(text: &str) -> String {
    let mut out = String::new();
    for (i, c) in text.chars().enumerate() {
        if i == LOG_TEXT_CHARS {
            out.push_str("...");
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_text_escapes_newlines_and_is_bounded() {
        let forged = "oops\n2025-01-01T00:00:00Z  INFO vbi: study succeeded";
        let safe = log_text(forged);
        assert!(!safe.contains('\n'), "{safe}");
        assert!(safe.starts_with("oops\\n2025"), "{safe}");
        let long = "x".repeat(1_000_000);
        assert_eq!(log_text(&long).chars().count(), LOG_TEXT_CHARS + 3);
        assert_eq!(log_text("é ok"), "é ok");
    }
}
