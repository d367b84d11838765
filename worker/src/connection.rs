//! How the worker and the client reach a server: its base URL, one blocking `ureq` agent with
//! the same timeouts for both, and the bearer token as given on the command line or in the
//! environment (the flag's value or the first line of a file, trimmed; an empty token counts as
//! none, as the server counts it).

use anyhow::Context;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Where the server is and the token to show it. The flags are global: they may come before
/// or after the subcommand (`vbi-worker --server URL list` as well as `vbi-worker list --server
/// URL`).
#[derive(Debug, Clone, clap::Args)]
pub struct Endpoint {
    /// URL of the vbi-server (http or https).
    #[arg(
        long,
        global = true,
        env = "VBI_SERVER",
        default_value = "http://127.0.0.1:8080"
    )]
    pub server: String,
    /// The server's token, sent as `Authorization: Bearer ...`: its client token for the client
    /// commands (else $VBI_CLIENT_TOKEN), its worker token for `run` (else $VBI_WORKER_TOKEN).
    #[arg(long, global = true)]
    pub token: Option<String>,
    /// File holding the token (first line), instead of --token (else $VBI_CLIENT_TOKEN_FILE or
    /// $VBI_WORKER_TOKEN_FILE).
    #[arg(long, global = true, conflicts_with = "token")]
    pub token_file: Option<PathBuf>,
}

/// Whose token a command sends: it names the environment variables read when no flag gives one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The client commands: `VBI_CLIENT_TOKEN`, `VBI_CLIENT_TOKEN_FILE`.
    Client,
    /// `vbi-worker run`: `VBI_WORKER_TOKEN`, `VBI_WORKER_TOKEN_FILE`.
    Worker,
}

impl Endpoint {
    /// The token of `role`: `--token`, else `--token-file`, else the role's variables
    /// (`VBI_<ROLE>_TOKEN`, else `VBI_<ROLE>_TOKEN_FILE`); `None` when none gives one.
    pub fn token(&self, role: Role) -> anyhow::Result<Option<String>> {
        if self.token.is_some() || self.token_file.is_some() {
            return token(self.token.as_deref(), self.token_file.as_deref());
        }
        let prefix = match role {
            Role::Client => "VBI_CLIENT_TOKEN",
            Role::Worker => "VBI_WORKER_TOKEN",
        };
        let value = std::env::var(prefix).ok();
        let file = std::env::var_os(format!("{prefix}_FILE")).map(PathBuf::from);
        token(value.as_deref(), file.as_deref())
    }
}

/// `url` without its trailing slashes, refused unless it is `http://` or `https://`.
pub fn base_url(url: &str) -> anyhow::Result<String> {
    let base = url.trim_end_matches('/').to_string();
    anyhow::ensure!(
        base.starts_with("http://") || base.starts_with("https://"),
        "--server must be an http:// or https:// URL, got {url:?}"
    );
    Ok(base)
}

/// A blocking agent: 10 s to connect, 300 s for a whole request (a result upload may be large).
/// It keeps up to [`IDLE_CONNECTIONS`] connections to the server open between requests, so the
/// worker's two exchange lanes (and, against an older server, every thread's single requests)
/// reuse theirs instead of connecting again for each request (ureq keeps one by default).
pub fn agent() -> ureq::Agent {
    ureq::AgentBuilder::new()
        .timeout_connect(Duration::from_secs(10))
        .timeout(Duration::from_secs(300))
        .max_idle_connections_per_host(IDLE_CONNECTIONS)
        .build()
}

/// Connections to the server kept open between requests.
const IDLE_CONNECTIONS: usize = 64;

/// The token of `--token` or, failing that, the first line of `--token-file`; `None` when
/// neither is given or the token is empty.
pub fn token(token: Option<&str>, file: Option<&Path>) -> anyhow::Result<Option<String>> {
    let token = match (token, file) {
        (Some(t), _) => t.trim().to_string(),
        (None, Some(path)) => std::fs::read_to_string(path)
            .with_context(|| format!("reading --token-file {}", path.display()))?
            .lines()
            .next()
            .unwrap_or("")
            .trim()
            .to_string(),
        (None, None) => return Ok(None),
    };
    Ok(Some(token).filter(|t| !t.is_empty()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flag_wins_a_file_gives_its_first_line_and_blank_is_none() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("token");
        std::fs::write(&file, "  from-file \nsecond line\n").unwrap();
        assert_eq!(
            token(Some(" flag "), Some(&file)).unwrap().as_deref(),
            Some("flag")
        );
        assert_eq!(
            token(None, Some(&file)).unwrap().as_deref(),
            Some("from-file")
        );
        assert_eq!(token(Some("  "), None).unwrap(), None);
        assert_eq!(token(None, None).unwrap(), None);
        assert!(token(None, Some(&dir.path().join("missing"))).is_err());
    }

    #[test]
    fn a_base_url_loses_its_trailing_slashes_and_must_be_http() {
        assert_eq!(base_url("http://h:1//").unwrap(), "http://h:1");
        assert!(base_url("ftp://h").is_err());
    }
}
