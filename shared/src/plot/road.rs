//! Pictures of the road a crossing ran on (docs/physics.md §3): the profile under the front
//! axle, and its periodogram against the target ISO 8608 PSD, each as SVG text.

use super::simulation::{line_chart, Axes, Curve, PALETTE};
use super::PlotError;
use crate::physics::road::envelope::harmonic_factor;
use crate::physics::road::RoadPsd;
use plotters::prelude::*;
use rustfft::num_complex::Complex64;
use rustfft::FftPlannerScalar;
use std::f64::consts::PI;

/// Size of a road picture (px).
const SIZE: (u32, u32) = (960, 520);

/// What a road's periodogram is compared with: the ISO 8608 PSD over the band the road's
/// harmonics cover, and that PSD as the tyre sees it through its envelope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadTarget {
    /// The displacement PSD `G_d(n)`.
    pub psd: RoadPsd,
    /// Spatial frequencies the road's harmonics cover at the crossing's speed (cycles/m).
    pub band: (f64, f64),
    /// Length of the tyre's moving-average window (m; 0 for none).
    pub envelope: f64,
}

impl RoadTarget {
    /// The PSD of the enveloped road under a tyre (m³) at `n` (cycles/m): `G_d(n)` times the
    /// squared moving-average factor `sinc²(pi n a)`.
    pub(crate) fn under_tyre(&self, n: f64) -> f64 {
        self.psd.spatial(n) * harmonic_factor(2.0 * PI * n, self.envelope).powi(2)
    }
}

/// A one-sided PSD estimate: densities (m³, i.e. m² per cycle/m) at spatial frequencies
/// (cycles/m).
#[derive(Debug, Clone, PartialEq)]
pub struct Periodogram {
    /// Spatial frequencies `j / (M h)`, j = 1 .. M/2 - 1 (cycles/m).
    pub frequency: Vec<f64>,
    /// Densities at those frequencies (m³).
    pub density: Vec<f64>,
}

/// The Hann-windowed periodogram of heights `r` (m) sampled every `h` (m), mean removed:
/// `P_j = 2 h |sum_m w_m r_m e^(-2 pi i j m / M)|² / sum_m w_m²`, one-sided, so that its mean
/// level is the one-sided PSD `G_d` (the window keeps the leakage of a steep PSD's long waves
/// out of the short ones).
pub fn periodogram(r: &[f64], h: f64) -> Periodogram {
    let m = r.len();
    if m < 4 || h.is_nan() || h <= 0.0 {
        return Periodogram {
            frequency: Vec::new(),
            density: Vec::new(),
        };
    }
    let mean = r.iter().sum::<f64>() / m as f64;
    let window: Vec<f64> = (0..m)
        .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / m as f64).cos())
        .collect();
    let power: f64 = window.iter().map(|w| w * w).sum();
    let mut buffer: Vec<Complex64> = r
        .iter()
        .zip(&window)
        .map(|(v, w)| Complex64::new((v - mean) * w, 0.0))
        .collect();
    // The scalar planner, as the road itself uses (docs/physics.md §3): the same bits anywhere.
    FftPlannerScalar::new()
        .plan_fft_forward(m)
        .process(&mut buffer);
    let bins = 1..m / 2;
    Periodogram {
        frequency: bins.clone().map(|j| j as f64 / (m as f64 * h)).collect(),
        density: bins
            .map(|j| 2.0 * h * buffer[j].norm_sqr() / power)
            .collect(),
    }
}

/// The spacing of the uniformly spaced positions `x` (m), or why they are not.
fn spacing(x: &[f64]) -> Result<f64, PlotError> {
    if x.len() < 4 {
        return Err(PlotError(
            "the road profile has fewer than four samples".into(),
        ));
    }
    let h = (x[x.len() - 1] - x[0]) / (x.len() - 1) as f64;
    let uneven = x
        .windows(2)
        .any(|w| ((w[1] - w[0]) - h).abs() > 1e-6 * h.abs().max(1e-12));
    if h.is_nan() || h <= 0.0 || uneven {
        return Err(PlotError(
            "the road profile's positions are not evenly spaced and increasing".into(),
        ));
    }
    Ok(h)
}

/// The road profile under the front axle as SVG text: heights `r` (m, drawn in mm) at the
/// positions `x` (m from the left support) the axle passed.
pub fn profile_svg(x: &[f64], r: &[f64]) -> Result<String, PlotError> {
    let mm: Vec<f64> = r.iter().map(|v| v * 1e3).collect();
    line_chart(
        &Axes {
            title: "Road profile under the front axle",
            x: "position (m from the left support)",
            y: "road height (mm, upward)",
        },
        x,
        &[Curve {
            label: "under the front tyre (enveloped)".into(),
            y: &mm,
        }],
    )
}

/// The periodogram of the road under the front axle (heights `r`, m, at evenly spaced `x`, m)
/// as SVG text, log-log, against the target PSD and its enveloped form when the road is a random
/// one; only the target's band is drawn then.
pub fn periodogram_svg(
    x: &[f64],
    r: &[f64],
    target: Option<&RoadTarget>,
) -> Result<String, PlotError> {
    let h = spacing(x)?;
    let p = periodogram(r, h);
    let keep = |n: f64| target.is_none_or(|t| n >= t.band.0 && n <= t.band.1);
    let points: Vec<(f64, f64)> = p
        .frequency
        .iter()
        .zip(&p.density)
        .filter(|(n, d)| keep(**n) && **d > 0.0)
        .map(|(n, d)| (*n, *d))
        .collect();
    if points.len() < 2 {
        return Err(PlotError(
            "the road profile is too short for a periodogram in the PSD's band".into(),
        ));
    }
    draw_periodogram(&points, target).map_err(|e| PlotError(e.to_string()))
}

fn draw_periodogram(
    points: &[(f64, f64)],
    target: Option<&RoadTarget>,
) -> Result<String, Box<dyn std::error::Error>> {
    let (n0, n1) = match target {
        Some(t) => t.band,
        None => (points[0].0, points[points.len() - 1].0),
    };
    // The target on a log-spaced grid of 200 frequencies across the band.
    let grid: Vec<f64> = (0..200)
        .map(|i| n0 * (n1 / n0).powf(f64::from(i) / 199.0))
        .collect();
    let lines: Vec<(String, Vec<(f64, f64)>)> = target
        .map(|t| {
            let mut l = vec![(
                "target ISO 8608 PSD G_d(n)".to_string(),
                grid.iter().map(|&n| (n, t.psd.spatial(n))).collect(),
            )];
            if t.envelope > 0.0 {
                l.push((
                    format!("G_d(n) through the {} m tyre envelope", t.envelope),
                    grid.iter()
                        .map(|&n| (n, t.under_tyre(n)))
                        .filter(|p| p.1 > 0.0)
                        .collect(),
                ));
            }
            l
        })
        .unwrap_or_default();
    let values = points
        .iter()
        .chain(lines.iter().flat_map(|l| l.1.iter()))
        .map(|p| p.1);
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let (y0, y1) = (lo / 2.0, hi * 2.0);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Periodogram of the road under the front axle",
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d((n0..n1).log_scale(), (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .light_line_style(WHITE.mix(0.0))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_desc("spatial frequency n (cycles/m)")
            .y_desc("displacement PSD (m³)")
            .x_label_formatter(&|v| format!("{}", (v * 1e4).round() / 1e4))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        let grey = RGBColor(120, 120, 120);
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 2, grey.filled())))?
            .label("periodogram (Hann window)")
            .legend(move |(a, b)| Circle::new((a + 10, b), 3, grey.filled()));
        for (i, (label, line)) in lines.iter().enumerate() {
            let colour = PALETTE[(i * 3) % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    line.iter().copied(),
                    colour.stroke_width(2),
                ))?
                .label(label.clone())
                .legend(move |(a, b)| {
                    PathElement::new([(a, b), (a + 20, b)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::LowerLeft)
            .draw()?;
        root.present()?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::super::simulation::tests::{assert_drawn, polylines};
    use super::*;
    use crate::physics::road::{seeded_variates, HarmonicRoad};
    use crate::scenario::{Amplitudes, Formulation};

    const PSD: RoadPsd = RoadPsd {
        gd_n0: 16e-6,
        waviness: 2.0,
    };

    #[test]
    fn white_noise_has_its_flat_density() {
        // Independent N(0, s²) heights every h have the one-sided density 2 s² h.
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let (s, h, m) = (2e-3, 0.05, 1 << 14);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let normal = Normal::new(0.0, s).unwrap();
        let r: Vec<f64> = (0..m).map(|_| normal.sample(&mut rng)).collect();
        let p = periodogram(&r, h);
        assert_eq!(p.frequency.len(), m / 2 - 1);
        assert!((p.frequency[0] - 1.0 / (m as f64 * h)).abs() < 1e-15);
        let mean = p.density.iter().sum::<f64>() / p.density.len() as f64;
        // Each ordinate is the density times chi²₂/2; Hann makes neighbours correlated, about
        // doubling the variance of the mean: 4 sigma is 4 sqrt(2 / K).
        let spread = 4.0 * (2.0 / p.density.len() as f64).sqrt();
        let expected = 2.0 * s * s * h;
        assert!(
            (mean / expected - 1.0).abs() < spread,
            "{mean} vs {expected}"
        );
    }

    #[test]
    fn a_harmonic_road_s_periodogram_has_the_psd_s_level_within_its_chi_square_spread() {
        // A spatial grid of 2000 harmonics from n = 20 dn, dn = 1 / 200 m: one period of the road
        // is 200 m, so each harmonic falls on a bin of a 200 m record and, for Rayleigh
        // amplitudes, each ordinate over G_d is chi²₂/2 (mean 1), with the Hann window's
        // neighbour correlation about doubling the variance of the mean of K of them.
        let (dn, count) = (1.0 / 200.0, 2000);
        let (lo, hi) = (20.0 * dn, 20.0 * dn + count as f64 * dn);
        let road = HarmonicRoad::new(Formulation::Spatial, lo, hi, count, PSD, 0.0);
        let (rayleigh, phases) = seeded_variates(11, count, Amplitudes::Rayleigh);
        let m = 8192;
        let h = 200.0 / m as f64;
        let profile = road.profile(20.0, &rayleigh, &phases, 0.0, -1.0, 201.0);
        let x: Vec<f64> = (0..m).map(|i| i as f64 * h).collect();
        let r: Vec<f64> = x.iter().map(|&x| profile.eval(x).0).collect();
        let p = periodogram(&r, h);
        // Bins strictly inside the band, clear of its edges' half-filled neighbours.
        let ratios: Vec<f64> = p
            .frequency
            .iter()
            .zip(&p.density)
            .filter(|(n, _)| **n > lo + 1.5 * dn && **n < hi - 1.5 * dn)
            .map(|(n, d)| d / PSD.spatial(*n))
            .collect();
        assert!(ratios.len() > 1900, "{}", ratios.len());
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        let spread = 4.0 * (2.0 / ratios.len() as f64).sqrt();
        assert!(
            (mean - 1.0).abs() < spread,
            "mean ratio {mean}, 4 sigma {spread}"
        );
        // Outside the band the road has no power: below lo the density is a leak, tiny.
        let below: Vec<f64> = p
            .frequency
            .iter()
            .zip(&p.density)
            .filter(|(n, _)| **n < lo - 3.0 * dn)
            .map(|(n, d)| d / PSD.spatial(*n))
            .collect();
        assert!(below.iter().all(|q| *q < 1e-3), "{below:?}");
    }

    #[test]
    fn the_envelope_filters_as_a_squared_sinc() {
        let t = RoadTarget {
            psd: PSD,
            band: (0.01, 3.0),
            envelope: 0.24,
        };
        assert!((t.under_tyre(0.0001) / PSD.spatial(0.0001) - 1.0).abs() < 1e-6);
        // The first zero of sinc(pi n a) is at n = 1 / a.
        assert!(t.under_tyre(1.0 / 0.24) < 1e-30);
        let n = 1.0;
        let x = PI * n * 0.24;
        let want = PSD.spatial(n) * (x.sin() / x).powi(2);
        assert!((t.under_tyre(n) / want - 1.0).abs() < 1e-12);
    }

    #[test]
    fn profile_and_periodogram_pictures_draw_the_data() {
        let m = 2000;
        let h = 0.04;
        let x: Vec<f64> = (0..m).map(|i| -10.0 + i as f64 * h).collect();
        let r: Vec<f64> = x
            .iter()
            .map(|x| 2e-3 * (0.7 * x).sin() + 5e-4 * (5.0 * x).cos())
            .collect();
        let svg = profile_svg(&x, &r).unwrap();
        assert_drawn(&polylines(&svg)[0], &x, &r);
        let t = RoadTarget {
            psd: PSD,
            band: (0.011, 0.48),
            envelope: 0.24,
        };
        let svg = periodogram_svg(&x, &r, Some(&t)).unwrap();
        // One dot per bin in the band: bins j / (M h) from 0.011 to 0.48 cycles/m.
        let dots = (1..m / 2)
            .map(|j| j as f64 / (m as f64 * h))
            .filter(|n| *n >= 0.011 && *n <= 0.48)
            .count();
        assert_eq!(
            svg.matches("<circle").count(),
            dots + 1,
            "dots and the legend's"
        );
        // The target is a straight line of slope -w in log-log: equal pixel slopes along it.
        let target = &polylines(&svg)[0];
        let slope = |a: (f64, f64), b: (f64, f64)| (b.1 - a.1) / (b.0 - a.0);
        let (first, last) = (target[0], target[target.len() - 1]);
        let mid = target[target.len() / 2];
        assert!((slope(first, mid) / slope(mid, last) - 1.0).abs() < 0.02);
        assert!(
            slope(first, last) > 0.0,
            "the PSD falls: pixel y grows downward"
        );
        assert!(svg.contains("0.24 m tyre envelope"));
        let uneven: Vec<f64> = x.iter().map(|v| v * v).collect();
        assert!(periodogram_svg(&uneven, &r, None).is_err());
    }
}
