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
//! The values are kept split into real and imaginary parts and the radix-4 butterflies taken
//! four columns at a time, so that they vectorise; like the time loop the transform is compiled
//! for the x86-64 baseline and for AVX2, without fused multiply-add, the copy chosen at run time.
//!
//! Every operation kept is rustfft's, on the same operands in the same order, so the wanted
//! outputs are rustfft's bits on every instruction set: a run's two transforms on the paper's
//! grid take 0.18 M instructions on average over Table IV's runs, against rustfft's 0.81 M. (A
//! dropped zero could only change the sign of an output that is exactly zero.) The test compares
//! the bits with rustfft's own plan, so a rustfft whose plan changed would fail it rather than
//! drift.

use crate::physics::isa::Isa;
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;

/// A transform's values split into their real and imaginary parts, so that the butterflies over
/// consecutive columns vectorise.
#[derive(Debug, Clone, Default)]
pub struct Split {
    /// Real parts.
    pub re: Vec<f64>,
    /// Imaginary parts.
    pub im: Vec<f64>,
}

impl Split {
    /// Value `i`.
    #[inline(always)]
    pub fn at(&self, i: usize) -> Complex64 {
        Complex64::new(self.re[i], self.im[i])
    }
}

/// The pruned inverse transform of one length.
#[derive(Debug, Clone)]
pub struct PrunedInverse {
    /// Transform length.
    len: usize,
    /// Per column of the transpose, the 16-point chunk it lands in.
    chunk_of: Vec<usize>,
    /// The 16-point butterfly's twiddles `w^1`, `w^2`, `w^3`.
    base_twiddles: [Complex64; 3],
    /// The radix-4 layers' twiddles, bottom layer first: per layer of `c` columns, the real and
    /// then the imaginary parts of `w^k` (`k` = 1, 2, 3) of every column, `6 c` values.
    twiddles: Vec<f64>,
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

/// Butterflies at a time in the radix-4 layers: four `f64` fill an AVX2 register.
const BLOCK: usize = 4;

/// The real and the imaginary parts of `B` complex values.
type Values<const B: usize> = ([f64; B], [f64; B]);

/// `B` complex values from `at` on, as real and imaginary parts.
#[inline(always)]
fn load<const B: usize>(re: &[f64], im: &[f64], at: usize) -> Values<B> {
    let part = |v: &[f64]| *v[at..].first_chunk::<B>().expect("a whole block");
    (part(re), part(im))
}

/// Stores `B` complex values at `at`.
#[inline(always)]
fn store<const B: usize>(re: &mut [f64], im: &mut [f64], at: usize, z: Values<B>) {
    re[at..at + B].copy_from_slice(&z.0);
    im[at..at + B].copy_from_slice(&z.1);
}

/// `z w` of `B` pairs, as `Complex64` multiplies (`z` on the left, as rustfft has it).
#[inline(always)]
fn mul<const B: usize>(z: Values<B>, w: Values<B>) -> Values<B> {
    let (mut re, mut im) = ([0.0; B], [0.0; B]);
    for k in 0..B {
        re[k] = z.0[k] * w.0[k] - z.1[k] * w.1[k];
        im[k] = z.0[k] * w.1[k] + z.1[k] * w.0[k];
    }
    (re, im)
}

/// `a + b` (or `a - b`, when `sub`) of `B` pairs.
#[inline(always)]
fn add<const B: usize>(a: Values<B>, b: Values<B>, sub: bool) -> Values<B> {
    let (mut re, mut im) = ([0.0; B], [0.0; B]);
    for k in 0..B {
        (re[k], im[k]) = if sub {
            (a.0[k] - b.0[k], a.1[k] - b.1[k])
        } else {
            (a.0[k] + b.0[k], a.1[k] + b.1[k])
        };
    }
    (re, im)
}

/// `B` radix-4 butterflies from column `i` of a chunk whose quarters are `re` and `im` (`c`
/// values each), with the layer's twiddles `w` (real and imaginary parts of `w^1`, `w^2`,
/// `w^3`): rustfft's `butterfly_4`, all four outputs or, when `first_only`, the first.
#[inline(always)]
fn butterflies<const B: usize>(
    re: &mut [f64],
    im: &mut [f64],
    w: &[&[f64]; 6],
    c: usize,
    i: usize,
    first_only: bool,
) {
    let d = |q: usize| load::<B>(re, im, q * c + i);
    let tw = |k: usize| load::<B>(w[2 * k], w[2 * k + 1], i);
    let s0 = d(0);
    let s1 = mul(d(1), tw(0));
    let s2 = mul(d(2), tw(1));
    let s3 = mul(d(3), tw(2));
    let (a0, a2) = (add(s0, s2, false), add(s0, s2, true));
    let a1 = add(s1, s3, false);
    store(re, im, i, add(a0, a1, false));
    if !first_only {
        // `rotate(s1 - s3)`.
        let (dr, di) = add(s1, s3, true);
        let a3 = (di.map(|v| -v), dr);
        store(re, im, c + i, add(a2, a3, false));
        store(re, im, 2 * c + i, add(a0, a1, true));
        store(re, im, 3 * c + i, add(a2, a3, true));
    }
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
        let mut twiddles = Vec::with_capacity(2 * len);
        let mut columns = 16;
        while columns < len {
            for k in 1..4 {
                let w: Vec<Complex64> = (0..columns).map(|i| twiddle(i * k, 4 * columns)).collect();
                twiddles.extend(w.iter().map(|w| w.re));
                twiddles.extend(w.iter().map(|w| w.im));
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
    /// `len`, zero past the entries [`PrunedInverse::fits`] allows) to `out` (resized to `len`),
    /// with its bits; the rest of `out` is left with intermediate values.
    /// It runs on instruction set `isa`; every set gives the same bits.
    pub fn process(&self, isa: Isa, input: &[Complex64], out: &mut Split, wanted: usize) {
        #[cfg(target_arch = "x86_64")]
        if isa.is_avx2() {
            // SAFETY: an `Isa` holds AVX2 only when the CPU has it.
            return unsafe { self.process_avx2(input, out, wanted) };
        }
        let _ = isa;
        self.transform(input, out, wanted);
    }

    /// The transform compiled with AVX2 (and without FMA: the same operations as the baseline).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn process_avx2(&self, input: &[Complex64], out: &mut Split, wanted: usize) {
        self.transform(input, out, wanted);
    }

    /// [`PrunedInverse::process`], inlined into each instruction set's copy.
    #[inline(always)]
    fn transform(&self, input: &[Complex64], out: &mut Split, wanted: usize) {
        let len = self.len;
        assert!(input.len() == len);
        out.re.resize(len, 0.0);
        out.im.resize(len, 0.0);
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
            let mut y = [Complex64::new(0.0, 0.0); 16];
            for i in 0..4 {
                y[i] = even[i] + odd[i];
                y[4 + i] = even[4 + i] + rotate(odd[i]);
                y[8 + i] = even[i] - odd[i];
                y[12 + i] = even[4 + i] - rotate(odd[i]);
            }
            let at = 16 * chunk;
            let (re, im) = (&mut out.re[at..at + 16], &mut out.im[at..at + 16]);
            for (k, y) in y.iter().enumerate() {
                (re[k], im[k]) = (y.re, y.im);
            }
        }
        // The radix-4 layers: in each chunk of `4 columns`, butterfly `i` writes outputs
        // `i + q columns`; only those below `wanted` are read later.
        let mut columns = 16;
        let mut twiddles = &self.twiddles[..];
        while columns < len {
            let active = columns.min(wanted);
            let first_only = wanted <= columns;
            let (layer, rest) = twiddles.split_at(6 * columns);
            let w: [&[f64]; 6] = std::array::from_fn(|k| &layer[k * columns..(k + 1) * columns]);
            for (re, im) in out
                .re
                .chunks_exact_mut(4 * columns)
                .zip(out.im.chunks_exact_mut(4 * columns))
            {
                let blocks = active / BLOCK * BLOCK;
                for i in (0..blocks).step_by(BLOCK) {
                    butterflies::<BLOCK>(re, im, &w, columns, i, first_only);
                }
                for i in blocks..active {
                    butterflies::<1>(re, im, &w, columns, i, first_only);
                }
            }
            twiddles = rest;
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
    fn the_wanted_outputs_are_rustffts_bits_on_every_instruction_set() {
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
                let wanted = [1, 15, 16, 17, 63, 200, len / 4 + 3, len - 1, len, len + 9];
                for (isa, wanted) in Isa::available()
                    .into_iter()
                    .flat_map(|isa| wanted.map(|w| (isa, w)))
                {
                    let mut out = Split {
                        re: vec![f64::NAN; len],
                        im: vec![f64::NAN; len],
                    };
                    pruned.process(isa, &input, &mut out, wanted);
                    for (m, e) in expected.iter().enumerate().take(wanted) {
                        assert_eq!(
                            (out.re[m].to_bits(), out.im[m].to_bits()),
                            (e.re.to_bits(), e.im.to_bits()),
                            "{isa:?}, len {len}, {nonzero} harmonics, {wanted} wanted: output {m}"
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
