//! Limits every kind of study shares, so that a sweep and a sensitivity study refuse the same
//! sizes (docs/statistics.md §2.1, docs/physics.md §6.1).

/// Most model runs of one study (`R N (G + 2)`, or `R N (2G + 2)`; a sweep's points times its
/// realisations).
pub const MAX_TOTAL_RUNS: u64 = 20_000_000;
/// Most road harmonics a study may sample (each is an input; the Sobol' table has 21 201
/// dimensions and a row of phases-as-inputs needs `2 (1 + 2 K)` of them).
pub const MAX_HARMONICS: usize = 5000;
