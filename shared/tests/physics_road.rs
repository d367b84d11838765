//! Road generator (docs/physics.md §3, §7): variance against the PSD integral, periodogram against the
//! PSD, and DIF -> 1 at crawling speed for random vehicles.

use proptest::prelude::*;
use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;
use serde_json::json;
use std::f64::consts::PI;
use vbi_shared::physics::road::envelope::harmonic_factor;
use vbi_shared::physics::road::{seeded_variates, HarmonicRoad, RoadPsd};
use vbi_shared::physics::{RoadInput, Simulator};
use vbi_shared::scenario::{Amplitudes, Formulation, RoadClass, ScenarioDocument, Speed};

const CLASSES: [RoadClass; 8] = [
    RoadClass::A,
    RoadClass::B,
    RoadClass::C,
    RoadClass::D,
    RoadClass::E,
    RoadClass::F,
    RoadClass::G,
    RoadClass::H,
];

/// Heights at the nodes of exactly one period `2 pi / dkappa` of the road.
fn one_period(road: &HarmonicRoad, v: f64, u: &[f64], phi: &[f64]) -> (Vec<f64>, f64) {
    let (_, dk) = road.wavenumbers(v);
    let period = 2.0 * PI / dk;
    let p = road.profile(v, u, phi, 0.0, 0.0, period);
    let n = (period / p.h).round() as usize;
    (p.height[..n].to_vec(), p.h)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn variance_equals_the_psd_integral(
        class in 0usize..8,
        waviness in 1.5f64..3.0,
        omega_min in 0.5f64..5.0,
        omega_max in 20.0f64..100.0,
        density in 10.0f64..30.0,
        v in 5.0f64..40.0,
    ) {
        // Dense enough that the left Riemann sum is within 10 % of the integral.
        let count = ((density * (omega_max - omega_min) / omega_min).ceil() as usize).min(4000);
        let psd = RoadPsd { gd_n0: CLASSES[class].gd_n0(), waviness };
        let road = HarmonicRoad::new(Formulation::Temporal, omega_min, omega_max, count, psd, 0.0);
        let integral = psd.temporal_variance(omega_min, omega_max, v);
        let d_omega = (omega_max - omega_min) / count as f64;
        // S_FF decreases, so 0 <= left sum - integral <= d_omega (S(lo) - S(hi)).
        let sum: f64 = (0..count).map(|k| road.beta(k, v).powi(2)).sum();
        let bound = d_omega * (psd.temporal(omega_min, v) - psd.temporal(omega_max, v));
        prop_assert!(sum >= integral * (1.0 - 1e-12) && sum - integral <= bound * (1.0 + 1e-9),
            "sum {sum} integral {integral} bound {bound}");
        // Ensemble of Rayleigh realisations: E[mean r^2 over a period] = sum beta_k^2.
        let r = 48;
        let means: Vec<f64> = (0..r)
            .map(|seed| {
                let (u, phi) = seeded_variates(seed, count, Amplitudes::Rayleigh);
                let (h, _) = one_period(&road, v, &u, &phi);
                h.iter().map(|x| x * x).sum::<f64>() / h.len() as f64
            })
            .collect();
        let mean = means.iter().sum::<f64>() / r as f64;
        let sd = (means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (r - 1) as f64).sqrt();
        let se = sd / (r as f64).sqrt();
        prop_assert!((mean - sum).abs() <= 4.5 * se, "mean {mean} sum {sum} se {se}");
    }
}

#[test]
fn periodogram_follows_the_psd_times_the_envelope() {
    // Harmonics on exact FFT bins of one period (omega_l = 17 d_omega), mean-square amplitudes:
    // the one-sided periodogram 2 |X_b / N|^2 / dn equals G_d(n_b) sinc^2(kappa a / 2).
    let (d_omega, count, v, a) = (0.1, 700, 20.0, 0.24);
    let psd = RoadPsd {
        gd_n0: RoadClass::C.gd_n0(),
        waviness: 2.0,
    };
    let lo = 17.0 * d_omega;
    let road = HarmonicRoad::new(
        Formulation::Temporal,
        lo,
        lo + count as f64 * d_omega,
        count,
        psd,
        a,
    );
    let (u, phi) = seeded_variates(9, count, Amplitudes::MeanSquare);
    let (h, dx) = one_period(&road, v, &u, &phi);
    let n = h.len();
    let mut x: Vec<Complex64> = h.iter().map(|&r| Complex64::new(r, 0.0)).collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut x);
    let dn = 1.0 / (n as f64 * dx);
    for k in (0..count).step_by(7) {
        let b = 17 + k;
        let nb = b as f64 * dn;
        let estimate = 2.0 * (x[b].norm() / n as f64).powi(2) / dn;
        let expected = psd.spatial(nb) * harmonic_factor(2.0 * PI * nb, a).powi(2);
        assert!(
            (estimate - expected).abs() < 1e-6 * expected,
            "bin {b}: {estimate} vs {expected}"
        );
    }
    // Nothing outside the band.
    let leak: f64 = (1..17)
        .chain(17 + count..n / 2)
        .map(|b| x[b].norm())
        .fold(0.0, f64::max);
    assert!(leak < 1e-9 * x[17].norm());
}

#[test]
fn spatial_grid_does_not_move_with_speed() {
    let psd = RoadPsd {
        gd_n0: 64e-6,
        waviness: 2.0,
    };
    let road = HarmonicRoad::new(Formulation::Spatial, 0.01, 0.5, 200, psd, 0.0);
    assert_eq!(road.wavenumbers(10.0), road.wavenumbers(30.0));
    assert_eq!(road.beta(5, 10.0), road.beta(5, 30.0));
    let dn = 0.49 / 200.0;
    assert!((road.beta(5, 10.0).powi(2) - psd.spatial(0.01 + 5.0 * dn) * dn).abs() < 1e-18);
    // Temporal grid: beta_k(v)^2 = S_FF(omega_k, v) d_omega.
    let t = HarmonicRoad::new(Formulation::Temporal, 1.74, 75.54, 710, psd, 0.0);
    let w = 1.74 + 100.0 * (75.54 - 1.74) / 710.0;
    let expect = psd.temporal(w, 25.0) * (75.54 - 1.74) / 710.0;
    assert!((t.beta(100, 25.0).powi(2) - expect).abs() < 1e-12 * expect);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    #[test]
    fn dif_tends_to_one_at_crawling_speed(
        body in 2e3f64..4e4,
        axle in 2e2f64..4e3,
        bounce_hz in 1.0f64..4.0,
        hop_hz in 8.0f64..15.0,
        damping in 0.0f64..0.2,
        sprung in proptest::bool::ANY,
    ) {
        let ks = body * (2.0 * PI * bounce_hz).powi(2);
        let kt = axle * (2.0 * PI * hop_hz).powi(2);
        let vehicle = if sprung {
            json!({"kind": "sprung_mass", "mass": body, "stiffness": ks,
                   "damping": 2.0 * damping * (ks * body).sqrt()})
        } else {
            json!({"kind": "quarter_car", "sprung_mass": body, "unsprung_mass": axle,
                   "suspension_stiffness": ks, "suspension_damping": 2.0 * damping * (ks * body).sqrt(),
                   "tyre_stiffness": kt, "tyre_damping": 0.0})
        };
        let s = ScenarioDocument::from_value(&json!({"vehicle": vehicle, "solver": {"time_step": 0.004}}), "").unwrap();
        let speed = Speed::new(0.5, "speed").unwrap();
        let r = Simulator::with_design_speed(&s.scenario, speed).unwrap().simulate(0.5, RoadInput::Scenario).unwrap();
        prop_assert!((r.dif_displacement - 1.0).abs() < 2e-3, "{}", r.dif_displacement);
        prop_assert!((r.dif_strain - 1.0).abs() < 2e-3, "{}", r.dif_strain);
    }
}
