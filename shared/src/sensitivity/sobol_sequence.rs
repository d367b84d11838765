//! Scrambled Sobol' points, any point computed directly from its index.
//!
//! Direction numbers come from Joe and Kuo's published table `new-joe-kuo-6.21201` (shipped by
//! the `sobol` crate), which covers 21 201 dimensions: the paper's study needs 2 x 711 = 1 422.
//! Point `i` is the XOR of the direction numbers selected by the bits of the Gray code of `i`
//! (the order of the Antonov–Saleev recurrence), so a worker computes rows `i..j` without the
//! points before them. The randomisation is a linear matrix scramble followed by a digital shift
//! (as SciPy's `Sobol(scramble=True)`), drawn from the study seed and the phase set: each phase
//! set gets an independent randomised net, and the estimators lose no accuracy.

use super::counter_rng::{CounterRng, Purpose};
use sobol::params::JoeKuoD6;
use std::sync::OnceLock;

/// Bits of precision of each coordinate; enough for 2^32 points.
const BITS: usize = 32;

/// Joe–Kuo's table, parsed once per process.
fn joe_kuo() -> &'static JoeKuoD6 {
    static TABLE: OnceLock<JoeKuoD6> = OnceLock::new();
    TABLE.get_or_init(JoeKuoD6::extended)
}

/// Dimensions the direction-number table provides.
pub fn max_dimensions() -> usize {
    joe_kuo().max_dims
}

/// Unscrambled direction numbers `v_{d,b}` (`b` = 0 is the most significant digit) of
/// dimensions `0..dims`, by the Bratley–Fox recurrence on Joe–Kuo's primitive polynomials.
pub fn direction_numbers(dims: usize) -> Vec<[u32; BITS]> {
    let table = joe_kuo();
    assert!(
        dims <= table.max_dims,
        "at most {} dimensions",
        table.max_dims
    );
    (0..dims)
        .map(|d| {
            let mut v = [0u32; BITS];
            if d == 0 {
                for (b, vb) in v.iter_mut().enumerate() {
                    *vb = 1 << (BITS - 1 - b);
                }
                return v;
            }
            let p = &table.dim_params[d - 1];
            let s = p.m.len();
            for (b, (vb, m)) in v.iter_mut().zip(&p.m).enumerate() {
                *vb = m << (BITS - 1 - b);
            }
            for b in s..BITS {
                let mut x = v[b - s] ^ (v[b - s] >> s);
                for k in 1..s {
                    if (p.a >> (s - 1 - k)) & 1 == 1 {
                        x ^= v[b - k];
                    }
                }
                v[b] = x;
            }
            v
        })
        .collect()
}

/// A randomised Sobol' sequence of fixed dimension; `Send + Sync`, immutable once built.
#[derive(Debug, Clone)]
pub struct ScrambledSobol {
    /// Scrambled direction numbers, `BITS` per dimension.
    directions: Vec<[u32; BITS]>,
    /// Digital shift per dimension.
    shifts: Vec<u32>,
}

impl ScrambledSobol {
    /// The sequence of `dims` dimensions randomised by `(seed, phase_set)`; `dims` must not exceed
    /// [`max_dimensions`] (study validation checks it).
    pub fn new(dims: usize, seed: u64, phase_set: u32) -> Self {
        let raw = direction_numbers(dims);
        let mut directions = Vec::with_capacity(dims);
        let mut shifts = Vec::with_capacity(dims);
        for (d, v) in raw.iter().enumerate() {
            let mut rng = CounterRng::new(seed, Purpose::Scramble, phase_set, d as u64);
            // Lower-triangular matrix with unit diagonal: output digit b mixes input digits
            // 0..=b (the more significant ones), which keeps the net's elementary intervals.
            let mut rows = [0u32; BITS];
            for (b, row) in rows.iter_mut().enumerate() {
                let above: u64 = !((1u64 << (BITS - b)) - 1) & 0xFFFF_FFFF;
                *row = (rng.next_u32() & above as u32) | (1 << (BITS - 1 - b));
            }
            let mut scrambled = [0u32; BITS];
            for (s, &vb) in scrambled.iter_mut().zip(v.iter()) {
                let mut out = 0u32;
                for (b, row) in rows.iter().enumerate() {
                    out |= ((row & vb).count_ones() & 1) << (BITS - 1 - b);
                }
                *s = out;
            }
            directions.push(scrambled);
            shifts.push(rng.next_u32());
        }
        Self { directions, shifts }
    }

    /// Point `index` as uniforms in (0, 1), written to `out` (one per dimension). Each
    /// coordinate is the centre of its 2^-32 cell, so 0 and 1 never occur.
    pub fn point(&self, index: u32, out: &mut [f64]) {
        let gray = index ^ (index >> 1);
        for ((o, dirs), shift) in out.iter_mut().zip(&self.directions).zip(&self.shifts) {
            let mut x = *shift;
            let mut g = gray;
            while g != 0 {
                let b = g.trailing_zeros() as usize;
                x ^= dirs[b];
                g &= g - 1;
            }
            *o = (f64::from(x) + 0.5) * (1.0 / 4_294_967_296.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sobol::Sobol;

    /// Unscrambled point `index` by the Gray-code rule, as integers.
    fn raw_point(dirs: &[[u32; BITS]], index: u32) -> Vec<u32> {
        let gray = index ^ (index >> 1);
        dirs.iter()
            .map(|v| {
                (0..BITS)
                    .filter(|b| (gray >> b) & 1 == 1)
                    .fold(0u32, |x, b| x ^ v[b])
            })
            .collect()
    }

    #[test]
    fn direct_points_equal_the_sobol_crate_recurrence() {
        // Second method: the `sobol` crate's own Antonov–Saleev iterator on the same table,
        // over dimensions that reach deep into the 21 201-dimension file.
        let dims = 1500;
        let dirs = direction_numbers(dims);
        let reference = Sobol::<u32>::new(dims, joe_kuo());
        for (i, point) in reference.take(70).enumerate() {
            assert_eq!(raw_point(&dirs, i as u32), point, "point {i}");
        }
    }

    #[test]
    fn scrambled_points_stratify_like_a_net() {
        // The first 2^m points of a (scrambled) Sobol' sequence put exactly one point in each
        // of the 2^m intervals [k/2^m, (k+1)/2^m) of every single coordinate.
        let seq = ScrambledSobol::new(40, 42, 3);
        let m = 8;
        let n = 1u32 << m;
        let mut counts = vec![vec![0u32; n as usize]; 40];
        let mut x = vec![0.0; 40];
        for i in 0..n {
            seq.point(i, &mut x);
            for (d, &u) in x.iter().enumerate() {
                counts[d][(u * f64::from(n)) as usize] += 1;
            }
        }
        assert!(counts.iter().all(|c| c.iter().all(|&k| k == 1)));
    }

    #[test]
    fn scrambling_depends_on_seed_and_phase_set() {
        let mut a = vec![0.0; 4];
        let mut b = vec![0.0; 4];
        ScrambledSobol::new(4, 1, 0).point(5, &mut a);
        ScrambledSobol::new(4, 1, 1).point(5, &mut b);
        assert_ne!(a, b);
        ScrambledSobol::new(4, 2, 0).point(5, &mut b);
        assert_ne!(a, b);
        ScrambledSobol::new(4, 1, 0).point(5, &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn scrambled_estimate_of_a_smooth_integral_is_accurate() {
        // integral of prod_d (1 + (x_d - 1/2)) over [0,1]^6 = 1; QMC error ~ 1/N.
        let seq = ScrambledSobol::new(6, 11, 0);
        let n = 4096;
        let mut x = vec![0.0; 6];
        let mut sum = 0.0;
        for i in 0..n {
            seq.point(i, &mut x);
            sum += x.iter().map(|u| 0.5 + u).product::<f64>();
        }
        assert!((sum / f64::from(n) - 1.0).abs() < 2e-3);
    }
}
