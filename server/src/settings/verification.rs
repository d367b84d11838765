//! How often handed-in results are recomputed (docs/service.md §4): the settings of the spot
//! checks and of the quorum, parsed with the rest of the configuration.

/// How often handed-in results are recomputed.
#[derive(Debug, Clone, Copy, clap::Args)]
#[command(next_help_heading = "Verification of workers")]
pub struct Verification {
    /// Fraction of the rows of each handed-in batch recomputed and compared bit for bit
    /// (0 to 1).
    #[arg(long, env = "VBI_VERIFY_FRACTION", default_value_t = 0.01, value_parser = fraction)]
    pub verify_fraction: f64,

    /// Each worker's first this many accepted batches get at least one row recomputed.
    #[arg(long, env = "VBI_VERIFY_FIRST_BATCHES", default_value_t = 3)]
    pub verify_first_batches: u32,

    /// Most rows recomputed per batch.
    #[arg(long, env = "VBI_VERIFY_MAX_ROWS", default_value_t = 4,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub verify_max_rows: u32,

    /// Fraction of the batches handed in over HTTP that are computed a second time by another
    /// worker and committed only when both agree bit for bit (0: off, to 1: every batch);
    /// each worker has at least one of every ceil(1 / fraction) of its batches so checked.
    #[arg(long, env = "VBI_QUORUM_FRACTION", default_value_t = 0.0, value_parser = fraction)]
    pub quorum_fraction: f64,

    /// Most CPU the spot checks may take, as a share of one core (0: none, every check goes to
    /// the quorum; above 1 with --verify-concurrency above 1): a check past it is not run on
    /// the server, and its batch goes to the quorum, computed again by another worker and
    /// compared bit for bit, so a big crowd is checked as well as a small one. A worker's first
    /// batches come first, up to one bank (10 s of the share) in debt.
    #[arg(long, env = "VBI_VERIFY_CPU_SHARE", default_value_t = 0.25, value_parser = cpu_share)]
    pub verify_cpu_share: f64,

    /// Most spot checks computed at once (each on a blocking thread).
    #[arg(long, env = "VBI_VERIFY_CONCURRENCY", default_value_t = 1,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub verify_concurrency: u32,
}

fn cpu_share(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(f) if (0.0..=256.0).contains(&f) => Ok(f),
        _ => Err(format!(
            "must be a share of one core in [0, 256], got {text:?}"
        )),
    }
}

fn fraction(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(f) if (0.0..=1.0).contains(&f) => Ok(f),
        _ => Err(format!("must be a number in [0, 1], got {text:?}")),
    }
}
