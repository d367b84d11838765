//! The server's configuration: every flag has an environment variable and a default, and
//! `vbi-server --help` lists them all.

use super::connections::Connections;
use super::limits::Limits;
use super::storage::Synchronous;
use super::verification::Verification;
use std::net::SocketAddr;
use std::path::PathBuf;
use vbi_shared::study::BatchSizing;

/// How log lines are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line, for log collectors.
    Json,
}

/// Command line of `vbi-server`.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "vbi-server",
    version,
    about = "Serves the vbi study queue: accepts studies over a REST API, leases their batches to \
             workers, and aggregates Sobol' indices."
)]
pub struct Config {
    /// Address to listen on. Anything but loopback requires both tokens. Port 0 picks a free
    /// port; the bound address is printed on stdout.
    #[arg(long, env = "VBI_LISTEN", default_value = "127.0.0.1:8080")]
    pub listen: SocketAddr,

    /// SQLite database file (created if absent, migrated if older).
    #[arg(long, env = "VBI_DATABASE", default_value = "vbi.sqlite")]
    pub database: PathBuf,

    /// Embedded worker threads [default: the number of cores]; 0 runs none.
    #[arg(long, env = "VBI_LOCAL_WORKERS")]
    pub local_workers: Option<usize>,

    /// Token clients must send (`Authorization: Bearer ...`) to submit, cancel, delete and read.
    #[arg(long, env = "VBI_CLIENT_TOKEN", hide_env_values = true)]
    pub client_token: Option<String>,

    /// File holding the client token (first line), instead of --client-token.
    #[arg(long, env = "VBI_CLIENT_TOKEN_FILE", conflicts_with = "client_token")]
    pub client_token_file: Option<PathBuf>,

    /// Token workers must send to lease batches, heartbeat and hand in results.
    #[arg(long, env = "VBI_WORKER_TOKEN", hide_env_values = true)]
    pub worker_token: Option<String>,

    /// File holding the worker token (first line), instead of --worker-token.
    #[arg(long, env = "VBI_WORKER_TOKEN_FILE", conflicts_with = "worker_token")]
    pub worker_token_file: Option<PathBuf>,

    /// A token that may only read studies, workers and metrics (`GET` routes), for dashboards;
    /// the client token reads too. Reads are open only while no client token is set.
    #[arg(long, env = "VBI_READ_TOKEN", hide_env_values = true)]
    pub read_token: Option<String>,

    /// File holding the read token (first line), instead of --read-token.
    #[arg(long, env = "VBI_READ_TOKEN_FILE", conflicts_with = "read_token")]
    pub read_token_file: Option<PathBuf>,

    /// Seconds a lease lasts without a heartbeat (s).
    #[arg(long, env = "VBI_LEASE_SECONDS", default_value_t = 60.0,
          value_parser = positive_seconds)]
    pub lease_seconds: f64,

    /// The longest one lease may be kept by heartbeats, from its claim (s); past it the lease
    /// expires and the batch is leased again, so no worker holds a batch for ever.
    #[arg(long, env = "VBI_MAX_LEASE_LIFETIME_SECONDS", default_value_t = 3600.0,
          value_parser = positive_seconds)]
    pub max_lease_lifetime_seconds: f64,

    /// The most batches one worker name may hold leased at once; a lease request beyond it is
    /// refused (409), so one worker cannot take every batch.
    #[arg(long, env = "VBI_MAX_LEASES_PER_WORKER", default_value_t = 4,
          value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub max_leases_per_worker: u32,

    /// How long the record of a worker not seen is kept (s); a quarantined worker's is kept.
    #[arg(long, env = "VBI_WORKER_RETENTION_SECONDS", default_value_t = 604_800.0,
          value_parser = retention_seconds)]
    pub worker_retention_seconds: f64,

    /// Failed or expired attempts after which a batch, and its study, fail.
    #[arg(long, env = "VBI_MAX_ATTEMPTS", default_value_t = 3,
          value_parser = clap::value_parser!(u32).range(1..=100))]
    pub max_attempts: u32,

    /// Base rows per batch [default: sized from the study's cost, see --batch-seconds].
    #[arg(long, env = "VBI_ROWS_PER_BATCH",
          value_parser = clap::value_parser!(u32).range(1..))]
    pub rows_per_batch: Option<u32>,

    /// Duration a simulator study's batch aims at on one core (s): its rows are the most whose
    /// runs take at most this long, by the study's work per run and --work-unit-nanoseconds.
    /// Short, so that the workers finish a study together (one idles at most a batch at the
    /// end) for a lease round trip of a few milliseconds each.
    #[arg(long, env = "VBI_BATCH_SECONDS", default_value_t = BatchSizing::DEFAULT.batch_seconds,
          value_parser = positive_seconds)]
    pub batch_seconds: f64,

    /// Cost of one work unit (a time step of one mode and one road harmonic) on one core
    /// (ns); the default is from the paper's study (about 2 100 runs/s per core of 1.77e7
    /// units: 0.027 ns). Only batch sizes depend on it, never results.
    #[arg(long, env = "VBI_WORK_UNIT_NANOSECONDS", default_value_t = BatchSizing::DEFAULT.work_unit_ns,
          value_parser = work_unit_ns)]
    pub work_unit_nanoseconds: f64,

    /// Lease-and-hand-in pairs a second this server sustains (its measured ceiling,
    /// docs/service.md §6): a study is cut, at submission, extension and each checkpoint, so
    /// that its active workers (embedded, and HTTP workers seen in the last 5 minutes) hand
    /// in at most half of it. Only batch sizes depend on it, never results.
    #[arg(long, env = "VBI_HAND_IN_CEILING", default_value_t = 2000.0,
          value_parser = hand_in_ceiling)]
    pub hand_in_ceiling: f64,

    /// Largest study definition accepted (bytes); larger bodies get 413.
    #[arg(long, env = "VBI_MAX_BODY_BYTES", default_value_t = 1 << 20)]
    pub max_body_bytes: usize,

    /// Largest batch result a worker may hand in (bytes).
    #[arg(long, env = "VBI_MAX_RESULT_BYTES", default_value_t = 256 << 20)]
    pub max_result_bytes: usize,

    /// Largest exchange a worker process may send (bytes): the results, heartbeats and lease
    /// requests of its threads in one `POST /v1/exchanges` (docs/service.md §3.10). A larger
    /// result goes on its own route, bounded by `--max-result-bytes`.
    #[arg(long, env = "VBI_MAX_EXCHANGE_BYTES", default_value_t = 64 << 20)]
    pub max_exchange_bytes: usize,

    /// How commits are synced to disk: `full` survives power loss, `normal` only crashes.
    #[arg(long, env = "VBI_SYNCHRONOUS", value_enum, default_value_t = Synchronous::Full)]
    pub synchronous: Synchronous,

    /// Log format.
    #[arg(long, env = "VBI_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,

    /// Host names this server answers to besides `localhost`, `127.0.0.1`, `[::1]` and the
    /// listen address (comma-separated); requests naming another `Host` get 403, so a
    /// DNS-rebinding page cannot reach the server. Listening on every address (0.0.0.0) with
    /// no list accepts any host: both tokens then guard every route.
    #[arg(long, env = "VBI_ALLOWED_HOSTS", value_delimiter = ',')]
    pub allowed_hosts: Vec<String>,

    /// Web origins (`https://host[:port]`, comma-separated) whose pages may call the API;
    /// requests with another `Origin` get 403 [default: none but the server's own].
    #[arg(long, env = "VBI_ALLOWED_ORIGINS", value_delimiter = ',')]
    pub allowed_origins: Vec<String>,

    /// How much one request may ask of the server.
    #[command(flatten)]
    pub limits: Limits,

    /// How long a client may take to send a request, and how many are served at once.
    #[command(flatten)]
    pub connections: Connections,

    /// How often handed-in results are recomputed.
    #[command(flatten)]
    pub verification: Verification,

    /// Something other than serving.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands of `vbi-server`; without one it serves.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum Command {
    /// Copies the database (--database) into a new file while the server may be running: a
    /// consistent snapshot of every committed write. Never copy or delete the `-wal` file by
    /// hand; it holds commits not yet in the main file.
    Backup {
        /// The new file to write (must not exist).
        path: PathBuf,
    },
}

fn retention_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && (0.1..=3.2e7).contains(&s) => Ok(s),
        _ => Err(format!(
            "must be a number of seconds in [0.1, 3.2e7] (a year), got {text:?}"
        )),
    }
}

fn positive_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && (0.1..=86_400.0).contains(&s) => Ok(s),
        _ => Err(format!(
            "must be a number of seconds in [0.1, 86400], got {text:?}"
        )),
    }
}

fn work_unit_ns(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(ns) if ns.is_finite() && (1e-6..=1e6).contains(&ns) => Ok(ns),
        _ => Err(format!(
            "must be a number of nanoseconds in [1e-6, 1e6], got {text:?}"
        )),
    }
}

fn hand_in_ceiling(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(c) if c.is_finite() && (1.0..=1e9).contains(&c) => Ok(c),
        _ => Err(format!(
            "must be a number of hand-ins a second in [1, 1e9], got {text:?}"
        )),
    }
}

impl Config {
    /// The embedded worker threads: `--local-workers`, or the number of cores.
    pub fn embedded_workers(&self) -> usize {
        self.local_workers.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        })
    }
}

/// Reads a token from a flag or a file; an empty token counts as none.
pub fn token(value: &Option<String>, file: &Option<PathBuf>) -> anyhow::Result<Option<String>> {
    let token = match (value, file) {
        (Some(v), _) => Some(v.trim().to_string()),
        (None, Some(path)) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| anyhow::anyhow!("reading token file {}: {e}", path.display()))?;
            Some(text.lines().next().unwrap_or("").trim().to_string())
        }
        (None, None) => None,
    };
    Ok(token.filter(|t| !t.is_empty()))
}
