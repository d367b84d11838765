//! A bearer token as given on the command line: the flag's value or the first line of a file,
//! trimmed; an empty token counts as none (as the server counts it).

use anyhow::Context;
use std::path::Path;

/// The token of `--token` or, failing that, the first line of `--token-file`; `None` when
/// neither is given or the token is empty.
pub fn resolve(token: Option<&str>, file: Option<&Path>) -> anyhow::Result<Option<String>> {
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
            resolve(Some(" flag "), Some(&file)).unwrap().as_deref(),
            Some("flag")
        );
        assert_eq!(
            resolve(None, Some(&file)).unwrap().as_deref(),
            Some("from-file")
        );
        assert_eq!(resolve(Some("  "), None).unwrap(), None);
        assert_eq!(resolve(None, None).unwrap(), None);
        assert!(resolve(None, Some(&dir.path().join("missing"))).is_err());
    }
}
