//! A CPU budget: a token bucket of CPU seconds that fills at a share of one core, with a bank,
//! so work the server does for many clients (spot checks, docs/service.md §4.1; partial
//! results, §3.5) costs it a bounded share of a core whatever their number.

use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The CPU seconds a budget may bank when idle, per unit of share: a share of 0.25 banks at
/// most 2.5 s, so a burst of work after a quiet spell is paid for, and over any window of T
/// seconds the work costs at most `share × (T + 10 s)` plus the work in flight.
pub const BURST_SECONDS: f64 = 10.0;

/// How a piece of work is admitted by a [`Bucket`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Priority {
    /// Whatever the balance: a study's first partial results (a reader must get an answer).
    Always,
    /// Before the others: while the bucket is less than one bank in debt (`share ×
    /// BURST_SECONDS`), so a new worker's first batches are checked even while sampled checks
    /// are being deferred, yet a flood of new workers costs at most one bank more. Past it
    /// they too are deferred (to the quorum); with a share of 0 there is no bank and nothing
    /// is admitted.
    First,
    /// While the bucket holds more than nothing; before any piece has been measured, one at a
    /// time.
    Sampled,
}

/// A token bucket of CPU time, on an explicit clock (s) so it is tested without one: it fills
/// at `share` seconds a second up to `share × BURST_SECONDS`; a piece of work of some units (a
/// spot check's rows, an aggregation's batches) is admitted while the bucket holds more than
/// nothing, paying the cost the last piece measured per unit in advance and the rest (or the
/// refund) when it ends. Before any piece has been measured, one runs at a time.
#[derive(Debug, Clone)]
pub struct Bucket {
    share: f64,
    balance: f64,
    at: f64,
    per_unit: Option<f64>,
    in_flight: u32,
}

impl Bucket {
    /// A full bucket for `share` of one core at time 0.
    pub fn new(share: f64) -> Bucket {
        Bucket {
            share,
            balance: share * BURST_SECONDS,
            at: 0.0,
            per_unit: None,
            in_flight: 0,
        }
    }

    /// Whether a piece of `units` units of `priority` may run at `now` (s). An admitted piece
    /// pays its estimate at once; it returns the estimate, to be given to [`Bucket::settle`].
    pub fn admit(&mut self, now: f64, units: u32, priority: Priority) -> Option<f64> {
        self.balance =
            (self.balance + self.share * (now - self.at).max(0.0)).min(self.share * BURST_SECONDS);
        self.at = self.at.max(now);
        let estimate = self.per_unit.map(|c| c * f64::from(units));
        let open = match (priority, estimate) {
            (Priority::Always, _) => true,
            (Priority::First, _) => self.balance > -self.share * BURST_SECONDS,
            (Priority::Sampled, Some(_)) => self.balance > 0.0,
            (Priority::Sampled, None) => self.balance > 0.0 && self.in_flight == 0,
        };
        if !open {
            return None;
        }
        let estimate = estimate.unwrap_or(0.0);
        self.balance -= estimate;
        self.in_flight += 1;
        Some(estimate)
    }

    /// A piece admitted with `estimate` took `seconds` for `units` units: the difference is
    /// paid (or refunded), and the cost per unit is learnt.
    pub fn settle(&mut self, estimate: f64, seconds: f64, units: u32) {
        self.balance += estimate - seconds;
        self.in_flight = self.in_flight.saturating_sub(1);
        if units > 0 {
            self.per_unit = Some(seconds / f64::from(units));
        }
    }

    /// Work that was not admitted took `seconds` (a computation taken over from one admitted
    /// that failed): it is paid, without counting as a piece in flight.
    pub fn charge(&mut self, seconds: f64) {
        self.balance -= seconds;
    }
}

/// A budget on the server's clock: a [`Bucket`] of a share of one core (the spot checks':
/// `--verify-cpu-share`).
#[derive(Debug)]
pub struct CpuBudget {
    origin: Instant,
    bucket: Mutex<Bucket>,
}

impl CpuBudget {
    /// A full budget of `share` of one core.
    pub fn new(share: f64) -> CpuBudget {
        CpuBudget {
            origin: Instant::now(),
            bucket: Mutex::new(Bucket::new(share)),
        }
    }

    /// See [`Bucket::admit`], now.
    pub fn admit(&self, units: u32, priority: Priority) -> Option<f64> {
        let now = self.origin.elapsed().as_secs_f64();
        self.bucket
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .admit(now, units, priority)
    }

    /// See [`Bucket::settle`].
    pub fn settle(&self, estimate: f64, took: Duration, units: u32) {
        self.bucket
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .settle(estimate, took.as_secs_f64(), units);
    }
}

/// The most of `spent` ((start s, cost s) in time order) that starts within any window of
/// `window` seconds: what a budget's tests bound.
#[cfg(test)]
pub(crate) fn most_in_window(spent: &[(f64, f64)], window: f64) -> f64 {
    let mut most: f64 = 0.0;
    for (i, &(start, _)) in spent.iter().enumerate() {
        let w: f64 = spent[i..]
            .iter()
            .take_while(|(t, _)| *t < start + window)
            .map(|(_, c)| c)
            .sum();
        most = most.max(w);
    }
    most
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flood of `rate` hand-ins a second for `seconds`, each with `rows` rows chosen that
    /// cost `cost` s a row to recompute, `burst` of them arriving at once before any ends, on
    /// a bucket of `share`: the recompute time spent in every window of `window` s at most,
    /// and the hand-ins checked and deferred.
    fn flood(share: f64, rate: u32, seconds: u32, cost: f64, burst: u32) -> (f64, f64, u64, u64) {
        let mut b = Bucket::new(share);
        let (mut spent, mut checked, mut deferred) = (Vec::new(), 0u64, 0u64);
        let step = f64::from(burst) / f64::from(rate);
        let mut t = 0.0;
        while t < f64::from(seconds) {
            let admitted: Vec<f64> = (0..burst)
                .filter_map(|_| match b.admit(t, 1, Priority::Sampled) {
                    Some(e) => Some(e),
                    None => {
                        deferred += 1;
                        None
                    }
                })
                .collect();
            for e in admitted {
                // The cost varies ±50 % around its mean, deterministically.
                let took = cost * (0.5 + (checked as f64 * 0.618_034).fract());
                b.settle(e, took, 1);
                spent.push((t, took));
                checked += 1;
            }
            t += step;
        }
        let total: f64 = spent.iter().map(|(_, c)| c).sum();
        (total, most_in_window(&spent, 10.0), checked, deferred)
    }

    #[test]
    fn a_flood_of_hand_ins_costs_at_most_the_share_and_the_rest_is_deferred() {
        // 10 000 workers on 1 s batches: 10 000 checks a second of 2 ms each would take 20
        // cores; a quarter of one is 0.25 s a second, plus the bank of 2.5 s, plus at most one
        // check's overshoot (3 ms at +50 %) per burst in flight.
        for burst in [1, 50] {
            let (total, most, checked, deferred) = flood(0.25, 10_000, 60, 0.002, burst);
            let overshoot = f64::from(burst) * 0.003;
            assert!(
                total <= 0.25 * (60.0 + BURST_SECONDS) + overshoot,
                "burst {burst}: {total:.3} s over 60 s"
            );
            assert!(
                most <= 0.25 * (10.0 + BURST_SECONDS) + overshoot,
                "burst {burst}: {most:.3} s in a 10 s window"
            );
            // The budget is spent, not wasted: at least 90 % of it went on checks.
            assert!(total >= 0.9 * 0.25 * 60.0, "burst {burst}: {total:.3} s");
            // Every hand-in is either checked or deferred (to the quorum).
            assert_eq!(checked + deferred, 600_000);
            assert!(deferred > 590_000, "{deferred} deferred");
        }
        // Under the share, nothing is deferred: 10 checks a second of 2 ms is 2 % of a core.
        let (_, _, checked, deferred) = flood(0.25, 10, 60, 0.002, 1);
        assert_eq!((checked, deferred), (600, 0));
    }

    #[test]
    fn a_workers_first_batches_come_first_within_one_bank_of_debt() {
        // A share of 0.25 banks 2.5 s. Drained by sampled checks of 1 s a row, measured.
        let mut b = Bucket::new(0.25);
        let e = b.admit(0.0, 1, Priority::Sampled).expect("a full bucket");
        b.settle(e, 2.5, 1);
        assert_eq!(b.admit(0.0, 1, Priority::Sampled), None, "drained");
        // A new worker's first batch is still checked, paying its estimate in advance...
        assert_eq!(b.admit(0.0, 1, Priority::First), Some(2.5));
        b.settle(2.5, 2.5, 1);
        // ...until the debt reaches one bank: then it too is deferred.
        assert_eq!(b.admit(0.0, 1, Priority::First), None, "one bank in debt");
        // The debt is paid back at the share: 10 s later the bucket is at 0, 20 s later full.
        assert_eq!(b.admit(10.0, 1, Priority::Sampled), None);
        assert!(b.admit(10.0, 1, Priority::First).is_some());
        // With no share there is no bank: every check goes to the quorum.
        let mut none = Bucket::new(0.0);
        assert_eq!(none.admit(0.0, 1, Priority::First), None);
        assert_eq!(none.admit(0.0, 1, Priority::Sampled), None);
        assert!(none.admit(0.0, 1, Priority::Always).is_some());
    }

    #[test]
    fn a_flood_of_new_workers_costs_at_most_one_bank_beyond_the_share() {
        // 10 000 new workers a second, each handing in a first batch whose check costs 2 ms
        // (20 cores' worth), for 60 s, on a share of 0.25: the first batches' checks cost at
        // most 0.25 × (60 s + two banks of 10 s), plus one check's overshoot.
        let mut b = Bucket::new(0.25);
        let (mut spent, mut checked) = (Vec::new(), 0u64);
        for i in 0..600_000u64 {
            let t = i as f64 / 10_000.0;
            if let Some(e) = b.admit(t, 1, Priority::First) {
                b.settle(e, 0.002, 1);
                spent.push((t, 0.002));
                checked += 1;
            }
        }
        let total: f64 = spent.iter().map(|(_, c)| c).sum();
        assert!(
            total <= 0.25 * (60.0 + 2.0 * BURST_SECONDS) + 0.002,
            "{total:.3} s"
        );
        assert!(most_in_window(&spent, 10.0) <= 0.25 * (10.0 + 2.0 * BURST_SECONDS) + 0.002);
        // The budget is spent on them, not wasted.
        assert!(total >= 0.9 * 0.25 * 60.0, "{total:.3} s");
        assert!(checked < 600_000 / 50, "{checked} checked");
    }
}
