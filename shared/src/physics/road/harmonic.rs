//! A random road as a sum of harmonics (paper eqs. 15–16), turned into a sampled profile once
//! per run with one complex FFT per quantity instead of `steps x axles x N_d` cosines.
//!
//! In road coordinates `xi = x - x_ref` (`x_ref` = the front axle's position at t = 0) the road
//! is `r(xi) = sum_k C_k cos(kappa_k xi + Phi_k)` with `kappa_k = kappa_0 + k dkappa`: the
//! temporal grid at speed v gives `kappa_k = omega_k / v`, so the front axle sees
//! `r(t) = sum C_k cos(omega_k t + Phi_k)` and axle i, `s_i` behind it, sees `r(t - s_i / v)`.
//! With the spacing `h = 2 pi / (N dkappa)`, `r(xi_lo + m h) = Re[e^{i kappa_0 xi_m} E_m]` where
//! `E = IFFT(C_k e^{i (Phi_k + k dkappa xi_lo)})`, exactly at the nodes; the slope uses the
//! coefficients times `i kappa_k`, and the tyre envelope multiplies each by `sinc(kappa_k a / 2)`.

use super::envelope::harmonic_factor;
use super::profile::SampledProfile;
use super::pruned_fft::{PrunedInverse, Split};
use super::psd::RoadPsd;
use crate::physics::isa::Isa;
use crate::scenario::Formulation;
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlannerScalar};
use std::cell::RefCell;
use std::f64::consts::PI;
use std::sync::Arc;

/// FFT buffers reused by every run on a thread: a study's runs allocate no FFT memory. The
/// inputs beyond the first `written` entries are zero and stay so (the transforms only read
/// them), so a run writes its harmonics and clears only what a road with more harmonics left.
#[derive(Default)]
struct FftWork {
    /// Height coefficients, then zeros.
    a: Vec<Complex64>,
    /// Slope coefficients, then zeros.
    b: Vec<Complex64>,
    /// The transformed heights (rustfft's).
    ea: Vec<Complex64>,
    /// The transformed slopes (rustfft's).
    eb: Vec<Complex64>,
    /// The transformed heights (the pruned transform's).
    sa: Split,
    /// The transformed slopes (the pruned transform's).
    sb: Split,
    scratch: Vec<Complex64>,
    /// How many leading entries of `a` and `b` may be nonzero.
    written: usize,
}

thread_local! {
    static FFT_WORK: RefCell<FftWork> = RefCell::new(FftWork::default());
}

/// A harmonic road on a fixed grid, prepared for many runs.
#[derive(Clone)]
pub struct HarmonicRoad {
    formulation: Formulation,
    /// First grid point: `omega_l` (rad/s) or `n_min` (cycles/m).
    lo: f64,
    /// Grid step: `Delta omega` (rad/s) or `Delta n` (cycles/m).
    step: f64,
    count: usize,
    waviness: f64,
    /// `beta_k` at v = 1 m/s (m): `sqrt(S_FF(omega_k) Delta omega)` or `sqrt(G_d(n_k) Delta n)`.
    base: Vec<f64>,
    envelope: f64,
    fft: Arc<dyn Fft<f64>>,
    /// The same transform pruned to a run's harmonics and samples, where it applies.
    pruned: Option<PrunedInverse>,
}

impl std::fmt::Debug for HarmonicRoad {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HarmonicRoad")
            .field("formulation", &self.formulation)
            .field("lo", &self.lo)
            .field("step", &self.step)
            .field("count", &self.count)
            .field("envelope", &self.envelope)
            .field("fft_len", &self.fft.len())
            .finish()
    }
}

/// The per-harmonic terms of a harmonic road at one speed over one phase set and stretch
/// ([`HarmonicRoad::speed_terms`]).
#[derive(Debug, Clone)]
pub struct SpeedTerms {
    /// `kappa_0` (rad/m).
    k0: f64,
    /// Grid spacing (m).
    h: f64,
    /// The stretch's start in road coordinates (m).
    xi_lo: f64,
    /// The stretch (m, bridge coordinates).
    lo: f64,
    hi: f64,
    /// Per harmonic: `beta_k(v)` (m).
    scaled: Vec<f64>,
    /// Per harmonic: the envelope's factor, when there is an envelope.
    envelope: Option<Vec<f64>>,
    /// Per harmonic: `sin` and `cos` of `Phi_k + (kappa_k - kappa_0) xi_lo`.
    turn: Vec<(f64, f64)>,
    /// Per harmonic: `kappa_k` (rad/m).
    kappa: Vec<f64>,
}

impl SpeedTerms {
    /// Grid nodes sampled over the stretch: it and one node beyond each end.
    fn samples(&self) -> usize {
        ((self.hi - self.lo) / self.h).ceil() as usize + 2
    }
}

impl HarmonicRoad {
    /// A road with `count` harmonics from `lo` to `hi` (rad/s for the temporal formulation,
    /// cycles/m for the spatial one), PSD `psd`, envelope window `envelope` (m).
    pub fn new(
        formulation: Formulation,
        lo: f64,
        hi: f64,
        count: usize,
        psd: RoadPsd,
        envelope: f64,
    ) -> Self {
        let step = (hi - lo) / count as f64;
        let base = (0..count)
            .map(|k| {
                let g = lo + k as f64 * step;
                match formulation {
                    Formulation::Temporal => (psd.temporal(g, 1.0) * step).sqrt(),
                    Formulation::Spatial => (psd.spatial(g) * step).sqrt(),
                }
            })
            .collect();
        // Samples per shortest wavelength >= 4 (>= 5.6 on the paper's grid): the Hermite
        // lookup is then within 0.5 % of the shortest, smallest harmonic.
        let need = (4.0 * (lo / step + count as f64)).ceil() as usize;
        let n = need.max(2 * count).max(64).next_power_of_two();
        // The scalar planner on purpose: rustfft's default planner picks AVX/FMA or SSE code by
        // the CPU it runs on, and those round differently, so workers on different machines
        // would give different bits; scalar code rounds alike on every machine (docs/physics.md
        // §3). The FFT is a few per cent of a run.
        let fft = FftPlannerScalar::new().plan_fft_inverse(n);
        let pruned = PrunedInverse::new(n).filter(|p| p.fits(count));
        Self {
            formulation,
            lo,
            step,
            count,
            waviness: psd.waviness,
            base,
            envelope,
            fft,
            pruned,
        }
    }

    /// Number of harmonics.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The formulation of the grid.
    pub fn formulation(&self) -> Formulation {
        self.formulation
    }

    /// First grid point and step (rad/s or cycles/m).
    pub fn grid(&self) -> (f64, f64) {
        (self.lo, self.step)
    }

    /// Highest spatial frequency seen by the tyres (cycles/m) at speed `v` (m/s).
    pub fn n_max(&self, v: f64) -> f64 {
        let hi = self.lo + self.count as f64 * self.step;
        match self.formulation {
            Formulation::Temporal => hi / (2.0 * PI * v),
            Formulation::Spatial => hi,
        }
    }

    /// Wavenumbers `kappa_0` and `dkappa` (rad/m) at speed `v` (m/s).
    pub fn wavenumbers(&self, v: f64) -> (f64, f64) {
        match self.formulation {
            Formulation::Temporal => (self.lo / v, self.step / v),
            Formulation::Spatial => (2.0 * PI * self.lo, 2.0 * PI * self.step),
        }
    }

    /// `beta_k(v)` (m): the Rayleigh scale of harmonic k at speed `v` (m/s).
    pub fn beta(&self, k: usize, v: f64) -> f64 {
        self.base[k] * self.speed_scale(v)
    }

    fn speed_scale(&self, v: f64) -> f64 {
        match self.formulation {
            Formulation::Temporal => v.powf(0.5 * (self.waviness - 1.0)),
            Formulation::Spatial => 1.0,
        }
    }

    /// The road `sum_k beta_k(v) U_k cos(kappa_k (x - x_ref) + Phi_k)`, enveloped, sampled over
    /// `[lo, hi]` (m, bridge coordinates), from standard Rayleigh variates `rayleigh` and phases
    /// `phases` (rad), one per harmonic.
    pub fn profile(
        &self,
        v: f64,
        rayleigh: &[f64],
        phases: &[f64],
        x_ref: f64,
        lo: f64,
        hi: f64,
    ) -> SampledProfile {
        self.profile_with(&self.speed_terms(v, phases, x_ref, lo, hi), rayleigh)
    }

    /// What [`HarmonicRoad::profile`] computes from the speed `v` (m/s), the phases (rad), the
    /// reference `x_ref` and the stretch `[lo, hi]` (m) alone: the runs at one speed over one
    /// phase set share it and differ only in their amplitudes (docs/physics.md §4.1).
    pub fn speed_terms(&self, v: f64, phases: &[f64], x_ref: f64, lo: f64, hi: f64) -> SpeedTerms {
        let (k0, dk) = self.wavenumbers(v);
        let xi_lo = lo - x_ref;
        let scale = self.speed_scale(v);
        let kappa: Vec<f64> = (0..self.count).map(|k| k0 + k as f64 * dk).collect();
        SpeedTerms {
            k0,
            h: 2.0 * PI / (self.fft.len() as f64 * dk),
            xi_lo,
            lo,
            hi,
            scaled: self.base.iter().map(|b| b * scale).collect(),
            envelope: (self.envelope > 0.0).then(|| {
                kappa
                    .iter()
                    .map(|&k| harmonic_factor(k, self.envelope))
                    .collect()
            }),
            turn: (0..self.count)
                .map(|k| (phases[k] + k as f64 * dk * xi_lo).sin_cos())
                .collect(),
            kappa,
        }
    }

    /// [`HarmonicRoad::profile`] from the terms of its speed and phases and the run's own
    /// standard Rayleigh variates `rayleigh`.
    pub fn profile_with(&self, terms: &SpeedTerms, rayleigh: &[f64]) -> SampledProfile {
        let n = self.fft.len();
        FFT_WORK.with_borrow_mut(|work| {
            let zero = Complex64::new(0.0, 0.0);
            let FftWork {
                a,
                b,
                ea,
                eb,
                sa,
                sb,
                scratch,
                written,
            } = work;
            // The harmonics fill a[..count] and b[..count]; the rest of the grid is zero.
            for buffer in [&mut *a, &mut *b] {
                if buffer.len() != n {
                    buffer.clear();
                    buffer.resize(n, zero);
                } else if *written > self.count {
                    buffer[self.count..*written].fill(zero);
                }
            }
            *written = self.count;
            for k in 0..self.count {
                let kappa = terms.kappa[k];
                let mut amp = terms.scaled[k] * rayleigh[k];
                if let Some(envelope) = &terms.envelope {
                    amp *= envelope[k];
                }
                let (s, c) = terms.turn[k];
                a[k] = Complex64::new(amp * c, amp * s);
                b[k] = Complex64::new(-kappa * amp * s, kappa * amp * c);
            }
            if let Some(pruned) = &self.pruned {
                // rustfft's transform of what the run has, to the samples it reads.
                let wanted = terms.samples();
                let isa = Isa::detect();
                pruned.process(isa, a, sa, wanted);
                pruned.process(isa, b, sb, wanted);
                self.sample(terms, n, |i| sa.at(i), |i| sb.at(i))
            } else {
                // Out of place from inputs left intact: the same arithmetic as the in-place
                // transform, without its copy back or a refill of the zeros.
                for buffer in [&mut *ea, &mut *eb] {
                    buffer.resize(n, zero);
                }
                scratch.resize(self.fft.get_immutable_scratch_len(), zero);
                self.fft.process_immutable_with_scratch(a, ea, scratch);
                self.fft.process_immutable_with_scratch(b, eb, scratch);
                self.sample(terms, n, |i| ea[i], |i| eb[i])
            }
        })
    }

    /// Heights and slopes over the terms' stretch `[lo, hi]` (m) from the `n` transformed
    /// coefficients `a(m)` (height) and `b(m)` (slope): `r(xi_lo + m h) = Re[e^{i kappa_0 xi_m}
    /// a_m]`, periodic in `m` with the grid.
    fn sample(
        &self,
        terms: &SpeedTerms,
        n: usize,
        a: impl Fn(usize) -> Complex64,
        b: impl Fn(usize) -> Complex64,
    ) -> SampledProfile {
        let SpeedTerms {
            k0, h, xi_lo, lo, ..
        } = *terms;
        let samples = terms.samples();
        let mut height = Vec::with_capacity(samples);
        let mut slope = Vec::with_capacity(samples);
        let (rs, rc) = (k0 * h).sin_cos();
        let rot = Complex64::new(rc, rs);
        let mut w = Complex64::new(0.0, 0.0);
        for m in 0..samples {
            if m % 1024 == 0 {
                let (s, c) = (k0 * (xi_lo + m as f64 * h)).sin_cos();
                w = Complex64::new(c, s);
            }
            let i = m % n;
            height.push((w * a(i)).re);
            slope.push((w * b(i)).re);
            w *= rot;
        }
        SampledProfile {
            x0: lo,
            h,
            inv_h: 1.0 / h,
            height,
            slope,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_road_after_one_with_more_harmonics_gets_the_bits_of_fresh_buffers() {
        // The thread's FFT inputs keep their zeros between runs; a road with fewer harmonics on
        // the same grid length must not see the longer road's coefficients.
        let psd = RoadPsd {
            gd_n0: 64e-6,
            waviness: 2.0,
        };
        let long = HarmonicRoad::new(Formulation::Temporal, 1.74, 75.54, 710, psd, 0.24);
        let short = HarmonicRoad::new(Formulation::Temporal, 1.74, 75.54, 600, psd, 0.24);
        assert_eq!(long.fft.len(), short.fft.len());
        let variates = |n: usize| -> (Vec<f64>, Vec<f64>) {
            let u = (0..n).map(|k| 1.0 + (k as f64 * 0.37).sin()).collect();
            let phi = (0..n).map(|k| (k as f64 * 1.93) % (2.0 * PI)).collect();
            (u, phi)
        };
        let ((ul, pl), (us, ps)) = (variates(710), variates(600));
        let fresh = {
            let short = short.clone();
            let (us, ps) = (us.clone(), ps.clone());
            std::thread::spawn(move || short.profile(25.0, &us, &ps, -10.0, -23.0, 45.0))
                .join()
                .expect("a fresh thread")
        };
        let _ = long.profile(25.0, &ul, &pl, -10.0, -23.0, 45.0);
        let after = short.profile(25.0, &us, &ps, -10.0, -23.0, 45.0);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&after.height), bits(&fresh.height));
        assert_eq!(bits(&after.slope), bits(&fresh.slope));
    }

    #[test]
    fn fft_profile_equals_the_direct_cosine_sum() {
        // Second method: the plain sum of cosines and its derivative.
        let psd = RoadPsd {
            gd_n0: 64e-6,
            waviness: 2.0,
        };
        let road = HarmonicRoad::new(Formulation::Temporal, 1.74, 75.54, 710, psd, 0.24);
        let v = 25.0;
        let u: Vec<f64> = (0..710)
            .map(|k| 0.5 + (k as f64 * 0.37).sin().abs())
            .collect();
        let phi: Vec<f64> = (0..710).map(|k| (k as f64 * 1.93) % (2.0 * PI)).collect();
        let x_ref = -10.0;
        let p = road.profile(v, &u, &phi, x_ref, -23.0, 45.0);
        let (k0, dk) = road.wavenumbers(v);
        let direct = |x: f64| {
            let mut r = 0.0;
            let mut d = 0.0;
            for k in 0..710 {
                let kappa = k0 + k as f64 * dk;
                let c = road.beta(k, v) * u[k] * harmonic_factor(kappa, 0.24);
                let arg = kappa * (x - x_ref) + phi[k];
                r += c * arg.cos();
                d -= c * kappa * arg.sin();
            }
            (r, d)
        };
        let rms = (p.height.iter().map(|r| r * r).sum::<f64>() / p.height.len() as f64).sqrt();
        let srms = (p.slope.iter().map(|r| r * r).sum::<f64>() / p.slope.len() as f64).sqrt();
        // At the nodes the FFT is exact.
        for m in [0, 17, 100] {
            let (r, d) = direct(p.x0 + m as f64 * p.h);
            assert!((p.height[m] - r).abs() < 1e-9 * rms);
            assert!((p.slope[m] - d).abs() < 1e-9 * srms);
        }
        // Between nodes the Hermite lookup is within a fraction of a percent of the rms.
        for x in [-20.1234, -3.3, 0.77, 12.5, 39.99] {
            let (r, d) = direct(x);
            let (pr, pd) = p.eval(x);
            assert!((pr - r).abs() < 2e-3 * rms, "{pr} vs {r}");
            assert!((pd - d).abs() < 2e-2 * srms, "{pd} vs {d}");
        }
    }
}
