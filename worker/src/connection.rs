//! How the worker and the client reach a server: its base URL, one blocking `ureq` agent with
//! the same timeouts for both, and the bearer token as given on the command line (the flag's
//! value or the first line of a file, trimmed; an empty token counts as none, as the server
//! counts it).

use anyhow::Context;
use std::path::Path;
use std::time::Duration;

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
pub fn agent() -> ureq::Agent {
    ureq::AgentBuilder::new()
        .timeout_connect(Duration::from_secs(10))
        .timeout(Duration::from_secs(300))
        .build()
}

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
