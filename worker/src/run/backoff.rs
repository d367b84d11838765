//! Retry delays for a worker whose server is away.

use std::time::Duration;

/// Exponential backoff with full jitter: delays grow 0.1 s, 0.2 s, 0.4 s ... up to the cap,
/// each drawn uniformly below its bound so many workers do not retry in step.
pub(super) struct Backoff {
    attempt: u32,
    cap: f64,
    state: u64,
}

impl Backoff {
    pub(super) fn new(cap_seconds: f64, seed: u64) -> Backoff {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        Backoff {
            attempt: 0,
            cap: cap_seconds,
            state: (nanos ^ (seed.wrapping_add(1)).wrapping_mul(0x9E37_79B9_7F4A_7C15)) | 1,
        }
    }

    pub(super) fn reset(&mut self) {
        self.attempt = 0;
    }

    /// A uniform number in [0, 1) (xorshift64*; quality is ample for jitter).
    pub(super) fn unit(&mut self) -> f64 {
        self.state ^= self.state >> 12;
        self.state ^= self.state << 25;
        self.state ^= self.state >> 27;
        (self.state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The bound of the current attempt (s), before jitter.
    fn bound(&self) -> f64 {
        (0.1 * 2f64.powi(self.attempt.min(30) as i32)).min(self.cap)
    }

    pub(super) fn next_delay(&mut self) -> Duration {
        let bound = self.bound();
        self.attempt += 1;
        Duration::from_secs_f64(bound * (0.5 + 0.5 * self.unit()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_grows_to_the_cap_with_jitter_and_resets() {
        let mut b = Backoff::new(2.0, 7);
        let delays: Vec<f64> = (0..10).map(|_| b.next_delay().as_secs_f64()).collect();
        // Each delay lies in [bound/2, bound] with bound = min(0.1 * 2^k, 2).
        for (k, d) in delays.iter().enumerate() {
            let bound = (0.1 * 2f64.powi(k as i32)).min(2.0);
            assert!(*d >= bound / 2.0 && *d <= bound, "delay {k} = {d}");
        }
        assert!(delays[9] >= 1.0, "capped delays stay near the cap");
        b.reset();
        assert!(b.next_delay().as_secs_f64() <= 0.1);
    }

    #[test]
    fn jitter_is_uniform_enough() {
        let mut b = Backoff::new(1.0, 3);
        let n = 10_000;
        let mean = (0..n).map(|_| b.unit()).sum::<f64>() / n as f64;
        // The mean of n uniforms has standard deviation 1 / sqrt(12 n) = 0.0029.
        assert!((mean - 0.5).abs() < 0.015, "mean {mean}");
    }
}
