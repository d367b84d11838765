//! Counter-based random numbers: every random quantity of a study is a pure function of
//! `(study seed, purpose, phase set, index)`, so any worker regenerates any row on its own.
//!
//! Each `(purpose, phase set, index)` triple selects its own ChaCha8 stream under a key derived
//! from the study seed; no state is carried from one row (or one batch) to the next. That is what
//! makes results independent of batch sizes, batch order, retries and the number of workers.

use rand::RngCore;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// What a stream of random numbers is used for; distinct purposes never share a stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Purpose {
    /// Coordinates of the pseudo-random sampler (rows of A and B).
    Sample = 1,
    /// The scrambling matrices and digital shifts of the Sobol' sampler.
    Scramble = 2,
    /// The fixed phases `Phi_k` of one phase set.
    Phases = 3,
    /// Row indices drawn by the bootstrap.
    Bootstrap = 4,
    /// The independent roads of the convergence check's harmonics refinement (phase set = 0
    /// at the study's grid, 1 at the refined one; index = road), docs/physics.md §8.
    CheckRoad = 5,
}

/// Bits of the stream number given to the index (row, resample or dimension).
const INDEX_BITS: u32 = 40;
/// Bits of the stream number given to the phase set.
const PHASE_SET_BITS: u32 = 20;

/// Largest index a stream can be addressed by (rows, resamples, dimensions).
pub const MAX_INDEX: u64 = (1 << INDEX_BITS) - 1;
/// Largest phase set index a stream can be addressed by.
pub const MAX_PHASE_SET: u32 = (1 << PHASE_SET_BITS) - 1;

/// A random stream addressed by `(seed, purpose, phase set, index)`.
#[derive(Debug, Clone)]
pub struct CounterRng {
    inner: ChaCha8Rng,
}

impl CounterRng {
    /// The stream of `purpose` for `phase_set` and `index` (row, resample or dimension) of the
    /// study seeded with `seed`. `index` must be at most [`MAX_INDEX`] and `phase_set` at most
    /// [`MAX_PHASE_SET`] (study validation keeps them far below).
    pub fn new(seed: u64, purpose: Purpose, phase_set: u32, index: u64) -> Self {
        debug_assert!(index <= MAX_INDEX && phase_set <= MAX_PHASE_SET);
        let mut key = [0u8; 32];
        let mut state = seed;
        for chunk in key.chunks_exact_mut(8) {
            chunk.copy_from_slice(&splitmix64(&mut state).to_le_bytes());
        }
        let mut inner = ChaCha8Rng::from_seed(key);
        let stream = ((purpose as u64) << (INDEX_BITS + PHASE_SET_BITS))
            | (u64::from(phase_set) << INDEX_BITS)
            | (index & MAX_INDEX);
        inner.set_stream(stream);
        Self { inner }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.inner.next_u64()
    }

    /// The next 32 random bits.
    pub fn next_u32(&mut self) -> u32 {
        self.inner.next_u32()
    }

    /// A uniform number in the open interval (0, 1): 53 random bits, offset by half a step so
    /// that neither 0 nor 1 occurs (the Rayleigh transform takes `ln(1 - u)`).
    pub fn next_open01(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform integer in `0..n` (`n > 0`) by Lemire's multiply-shift; the bias is below
    /// `n / 2^64`, far below anything a bootstrap can see.
    pub fn next_below(&mut self, n: u64) -> u64 {
        ((u128::from(self.next_u64()) * u128::from(n)) >> 64) as u64
    }
}

/// SplitMix64 step: expands the study seed into a ChaCha key.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stream_is_a_function_of_its_address_only() {
        let mut a = CounterRng::new(7, Purpose::Sample, 3, 12345);
        let first: Vec<u64> = (0..5).map(|_| a.next_u64()).collect();
        // Draw other streams in between; the address alone fixes the numbers.
        let _ = CounterRng::new(7, Purpose::Sample, 3, 12346).next_u64();
        let mut again = CounterRng::new(7, Purpose::Sample, 3, 12345);
        let second: Vec<u64> = (0..5).map(|_| again.next_u64()).collect();
        assert_eq!(first, second);
        // Changing any part of the address changes the stream.
        for mut other in [
            CounterRng::new(8, Purpose::Sample, 3, 12345),
            CounterRng::new(7, Purpose::Phases, 3, 12345),
            CounterRng::new(7, Purpose::Sample, 4, 12345),
            CounterRng::new(7, Purpose::Sample, 3, 12344),
        ] {
            assert_ne!(other.next_u64(), first[0]);
        }
    }

    #[test]
    fn uniforms_are_open_and_have_the_uniform_moments() {
        let n = 200_000;
        let mut sum = 0.0;
        let mut sum2 = 0.0;
        for i in 0..n {
            let u = CounterRng::new(1, Purpose::Sample, 0, i).next_open01();
            assert!(u > 0.0 && u < 1.0);
            sum += u;
            sum2 += u * u;
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        // Standard errors: 1/sqrt(12 n) = 6.5e-4 for the mean, about 2e-4 for the variance.
        assert!((mean - 0.5).abs() < 4.0 * 6.5e-4, "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 4.0 * 2.0e-4, "variance {var}");
    }

    #[test]
    fn integers_below_n_cover_the_range_evenly() {
        let mut rng = CounterRng::new(9, Purpose::Bootstrap, 0, 0);
        let mut counts = [0u32; 10];
        for _ in 0..100_000 {
            counts[rng.next_below(10) as usize] += 1;
        }
        // Binomial(1e5, 0.1): sd = 95; allow 5 sd.
        for c in counts {
            assert!((c as i64 - 10_000).abs() < 475, "{counts:?}");
        }
    }
}
