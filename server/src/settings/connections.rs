//! How long the server waits on a client and how many it serves at once: the bounds that keep
//! half-sent requests from holding sockets for ever, and a shutdown from waiting on them
//! (docs/service.md §4, §5).

use std::time::Duration;

/// Connection bounds, parsed with the rest of the configuration.
#[derive(Debug, Clone, Copy, clap::Args)]
#[command(next_help_heading = "Connections")]
pub struct Connections {
    /// Longest a connection may take to send a request's headers, counted from the
    /// connection's opening or the end of its previous answer (s); then it is closed. Also
    /// closes keep-alive connections idle this long.
    #[arg(long, env = "VBI_HEADER_READ_SECONDS", default_value_t = 10.0,
          value_parser = timeout_seconds)]
    pub header_read_seconds: f64,

    /// Longest a request body may go without sending a byte (s); then the request fails
    /// and its connection is closed. Long polls wait on the answer, not the body: not bounded.
    #[arg(long, env = "VBI_BODY_IDLE_SECONDS", default_value_t = 30.0,
          value_parser = timeout_seconds)]
    pub body_idle_seconds: f64,

    /// Most connections open at once; beyond them new connections wait in the listen queue
    /// until one closes. Lowered to fit the process's descriptor limit, which the server
    /// raises to its hard limit at start.
    #[arg(long, env = "VBI_MAX_CONNECTIONS", default_value_t = 4096,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub max_connections: u32,

    /// Longest a shutdown waits for open requests to finish (s); then it closes them.
    #[arg(long, env = "VBI_SHUTDOWN_GRACE_SECONDS", default_value_t = 10.0,
          value_parser = timeout_seconds)]
    pub shutdown_grace_seconds: f64,
}

impl Connections {
    /// The header read bound.
    pub fn header_read(&self) -> Duration {
        Duration::from_secs_f64(self.header_read_seconds)
    }

    /// The body idle bound.
    pub fn body_idle(&self) -> Duration {
        Duration::from_secs_f64(self.body_idle_seconds)
    }

    /// The shutdown's wait for open requests.
    pub fn shutdown_grace(&self) -> Duration {
        Duration::from_secs_f64(self.shutdown_grace_seconds)
    }
}

fn timeout_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && (0.05..=3_600.0).contains(&s) => Ok(s),
        _ => Err(format!(
            "must be a number of seconds in [0.05, 3600], got {text:?}"
        )),
    }
}
