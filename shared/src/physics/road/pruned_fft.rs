//! The road's inverse FFT, pruned to what a crossing uses (docs/physics.md §3): a run's
//! spectrum holds its harmonics only in its first few entries (710 of 4 096 on the paper's grid)
//! and the run samples only the first few outputs (the stretch the axles travel, about 5 %).
//!
//! rustfft's scalar plan for a length `16 * 4^k` is a digit-reversed transpose, a 16-point
//! butterfly on each of the `len / 16` columns, and `k` layers of radix-4 butterflies. This is
//! that plan with two cuts:
//! - each 16-point butterfly is written for the inputs it has: when only its first three can be
//!   nonzero (the spectrum is zero past `3 len / 16`), the operations it drops all have a zero
//!   operand (`x + 0 = x`, `x - 0 = x`, `0 w = 0` exactly), so what it keeps gives rustfft's
//!   values bit for bit;
//! - a radix-4 butterfly none of whose outputs reach a wanted output is skipped, and where only
//!   its first output is wanted only that one is formed.
//!
//! Every operation kept is rustfft's, on the same operands in the same order, so the wanted
//! outputs are rustfft's bits, for 0.62x the instructions on the paper's grid. (A dropped zero
//! could only change the sign of an output that is exactly zero.) The test compares the bits with
//! rustfft's own plan, so a rustfft whose plan changed would fail it rather than drift.

use rustfft::num_complex::Complex64;
use std::f64::consts::PI;

/// The pruned inverse transform of one length.
#[derive(Debug, Clone)]
pub struct PrunedInverse {
    /// Transform length.
    len: usize,
    /// Per column of the transpose, the 16-point chunk it lands in.
    chunk_of: Vec<usize>,
    /// The 16-point butterfly's twiddles `w^1`, `w^2`, `w^3`.
    base_twiddles: [Complex64; 3],
    /// The radix-4 layers' twiddles, bottom layer first, three per butterfly (rustfft's layout).
    twiddles: Vec<Complex64>,
}

/// rustfft's twiddle `e^{+2 pi i index / len}` of an inverse transform, computed as rustfft
/// computes it.
fn twiddle(index: usize, len: usize) -> Complex64 {
    let angle = -2f64 * PI / len as f64 * index as f64;
    Complex64::new(angle.cos(), angle.sin()).conj()
}

/// Multiplication by `i`: rustfft's quarter turn of an inverse transform.
#[inline(always)]
fn rotate(z: Complex64) -> Complex64 {
    Complex64::new(-z.im, z.re)
}

impl PrunedInverse {
    /// The transform of length `len`, when rustfft's scalar plan for it is the one this
    /// replicates: `len = 16 * 4^k` with `len >= 256`. Other lengths get `None` (and rustfft).
    pub fn new(len: usize) -> Option<Self> {
        let bits = len.trailing_zeros();
        if !len.is_power_of_two() || len < 256 || !bits.is_multiple_of(2) {
            return None;
        }
        let width = len / 16;
        let digits = (bits - 4) / 2;
        let chunk_of = (0..width)
            .map(|column| {
                let (mut value, mut reversed) = (column, 0);
                for _ in 0..digits {
                    reversed = reversed * 4 + value % 4;
                    value /= 4;
                }
                reversed
            })
            .collect();
        let mut twiddles = Vec::with_capacity(len);
        let mut columns = 16;
        while columns < len {
            for i in 0..columns {
                for k in 1..4 {
                    twiddles.push(twiddle(i * k, 4 * columns));
                }
            }
            columns *= 4;
        }
        Some(Self {
            len,
            chunk_of,
            base_twiddles: [twiddle(1, 16), twiddle(2, 16), twiddle(3, 16)],
            twiddles,
        })
    }

    /// Whether a spectrum that is zero past its first `nonzero` entries can be transformed here.
    pub fn fits(&self, nonzero: usize) -> bool {
        nonzero <= 3 * (self.len / 16)
    }

    /// Writes the first `wanted` outputs of rustfft's inverse transform of `input` (of length
    /// `len`, zero past the entries [`PrunedInverse::fits`] allows) to `out[..wanted]`, with its
    /// bits; the rest of `out` (also of length `len`) is left with intermediate values.
    pub fn process(&self, input: &[Complex64], out: &mut [Complex64], wanted: usize) {
        let len = self.len;
        assert!(input.len() == len && out.len() == len);
        let width = len / 16;
        let wanted = wanted.min(len);
        // The transpose and the 16-point butterflies, on inputs zero past their third.
        let [w1, w2, w3] = self.base_twiddles;
        let root2 = 0.5f64.sqrt();
        for (column, &chunk) in self.chunk_of.iter().enumerate() {
            let (x0, x1, x2) = (
                input[column],
                input[column + width],
                input[column + 2 * width],
            );
            // The 8-point butterfly of the even inputs (x0, x2, zeros)...
            let t = [
                x2,
                (rotate(x2) + x2) * root2,
                rotate(x2),
                (rotate(x2) - x2) * root2,
            ];
            let even = [
                x0 + t[0],
                x0 + t[1],
                x0 + t[2],
                x0 + t[3],
                x0 - t[0],
                x0 - t[1],
                x0 - t[2],
                x0 - t[3],
            ];
            // ... and the odd inputs' (x1, zeros) four-point butterflies, twiddled.
            let odd = [x1, x1 * w1, x1 * w2, x1 * w3];
            let y: &mut [Complex64; 16] = (&mut out[16 * chunk..16 * chunk + 16])
                .try_into()
                .expect("a chunk is 16 long");
            for i in 0..4 {
                y[i] = even[i] + odd[i];
                y[4 + i] = even[4 + i] + rotate(odd[i]);
                y[8 + i] = even[i] - odd[i];
                y[12 + i] = even[4 + i] - rotate(odd[i]);
            }
        }
        // The radix-4 layers: in each chunk of `4 columns`, butterfly `i` writes outputs
        // `i + q columns`; only those below `wanted` are read later.
        let mut columns = 16;
        let mut twiddles = &self.twiddles[..];
        while columns < len {
            let active = columns.min(wanted);
            let first_only = wanted <= columns;
            for chunk in out.chunks_exact_mut(4 * columns) {
                let (d0, rest) = chunk.split_at_mut(columns);
                let (d1, rest) = rest.split_at_mut(columns);
                let (d2, d3) = rest.split_at_mut(columns);
                for i in 0..active {
                    let w = &twiddles[3 * i..3 * i + 3];
                    let s0 = d0[i];
                    let s1 = d1[i] * w[0];
                    let s2 = d2[i] * w[1];
                    let s3 = d3[i] * w[2];
                    let (a0, a2) = (s0 + s2, s0 - s2);
                    let a1 = s1 + s3;
                    d0[i] = a0 + a1;
                    if !first_only {
                        let a3 = rotate(s1 - s3);
                        d1[i] = a2 + a3;
                        d2[i] = a0 - a1;
                        d3[i] = a2 - a3;
                    }
                }
            }
            twiddles = &twiddles[3 * columns..];
            columns *= 4;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rustfft::FftPlannerScalar;

    #[test]
    fn the_wanted_outputs_are_rustffts_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for len in [256, 1024, 4096, 16384] {
            let pruned = PrunedInverse::new(len).expect("16 * 4^k");
            let fft = FftPlannerScalar::new().plan_fft_inverse(len);
            let most = 3 * len / 16;
            assert!(pruned.fits(most) && !pruned.fits(most + 1));
            for nonzero in [1, 2, len / 16, len / 16 + 1, most / 2, most - 1, most] {
                let mut input = vec![Complex64::new(0.0, 0.0); len];
                for z in &mut input[..nonzero] {
                    *z = Complex64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
                }
                let mut expected = vec![Complex64::new(0.0, 0.0); len];
                let mut scratch = vec![Complex64::new(0.0, 0.0); fft.get_immutable_scratch_len()];
                fft.process_immutable_with_scratch(&input, &mut expected, &mut scratch);
                for wanted in [1, 15, 16, 17, 63, 200, len / 4 + 3, len - 1, len, len + 9] {
                    let mut out = vec![Complex64::new(f64::NAN, f64::NAN); len];
                    pruned.process(&input, &mut out, wanted);
                    for m in 0..wanted.min(len) {
                        assert_eq!(
                            (out[m].re.to_bits(), out[m].im.to_bits()),
                            (expected[m].re.to_bits(), expected[m].im.to_bits()),
                            "len {len}, {nonzero} harmonics, {wanted} wanted: output {m}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn only_rustffts_radix_4_plans_over_16_points_are_pruned() {
        for len in [64, 128, 512, 2048, 4095, 3 * 1024] {
            assert!(PrunedInverse::new(len).is_none(), "{len}");
        }
    }
}
