//! Student's t quantile, for the interval of a mean over phase sets (docs/statistics.md §4.1):
//! `t = F^-1(0.5 + conf / 2; R - 1)` (SciPy's `t.ppf`).
//!
//! The CDF is the regularised incomplete beta function `F(t; n) = 1 - I_x(n/2, 1/2) / 2` with
//! `x = n / (n + t^2)` for `t > 0` (Abramowitz & Stegun 26.7.1), evaluated by its continued
//! fraction (Lentz's method); the quantile inverts it by bisection to the last bit. One and two
//! degrees of freedom have closed forms, used as they are.

use std::f64::consts::PI;

/// The `p` quantile of Student's t with `df` degrees of freedom (`df >= 1`, `p` in (0, 1)).
pub fn quantile(p: f64, df: u32) -> f64 {
    assert!(
        df >= 1 && p > 0.0 && p < 1.0,
        "t quantile of p = {p}, df = {df}"
    );
    if p < 0.5 {
        return -quantile(1.0 - p, df);
    }
    match df {
        1 => (PI * (p - 0.5)).tan(),
        2 => (2.0 * p - 1.0) / (2.0 * p * (1.0 - p)).sqrt(),
        _ => {
            let n = f64::from(df);
            let mut hi = 1.0;
            while cdf(hi, n) < p {
                hi *= 2.0;
            }
            let mut lo = 0.0;
            loop {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    return mid;
                }
                if cdf(mid, n) < p {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
        }
    }
}

/// `P(T <= t)` for `t >= 0` and `n` degrees of freedom.
fn cdf(t: f64, n: f64) -> f64 {
    1.0 - 0.5 * incomplete_beta(n / (n + t * t), 0.5 * n, 0.5)
}

/// The regularised incomplete beta function `I_x(a, b)`.
fn incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    // The continued fraction converges fast for x < (a + 1) / (a + b + 2); use the symmetry
    // I_x(a, b) = 1 - I_{1-x}(b, a) otherwise.
    if x < (a + 1.0) / (a + b + 2.0) {
        front * continued_fraction(x, a, b) / a
    } else {
        1.0 - front * continued_fraction(1.0 - x, b, a) / b
    }
}

/// The continued fraction of the incomplete beta function, by the modified Lentz method.
fn continued_fraction(x: f64, a: f64, b: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..1000 {
        let m = f64::from(m);
        let m2 = 2.0 * m;
        for aa in [
            m * (b - m) * x / ((qam + m2) * (a + m2)),
            -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
        ] {
            d = 1.0 + aa * d;
            if d.abs() < TINY {
                d = TINY;
            }
            c = 1.0 + aa / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            h *= d * c;
        }
        if (d * c - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h
}

/// `ln Gamma(x)` for `x > 0`, by the Lanczos approximation (g = 7, 9 terms; about 1e-15).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Gamma(x) Gamma(1 - x) = pi / sin(pi x).
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let sum = G
        .iter()
        .enumerate()
        .skip(1)
        .fold(G[0], |s, (i, g)| s + g / (x + i as f64));
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_scipy() {
        // scipy.stats.t.ppf(p, df), SciPy 1.17.
        let table = [
            (0.975, 1, 12.706204736174694),
            (0.975, 2, 4.302652729749462),
            (0.975, 3, 3.1824463052837078),
            (0.975, 4, 2.7764451051977934),
            (0.975, 9, 2.262157162798205),
            (0.975, 29, 2.045229642132703),
            (0.975, 99, 1.9842169515864174),
            (0.975, 999, 1.9623414611334493),
            (0.95, 9, 1.833112932656237),
            (0.995, 3, 5.840909309733355),
            (0.9995, 2, 31.599054576445365),
            (0.75, 5, 0.7266868438004226),
            (0.55, 7, 0.13029279659177756),
        ];
        for (p, df, want) in table {
            let got = quantile(p, df);
            assert!(
                (got - want).abs() <= 1e-12 * want,
                "t({p}, {df}) = {got}, want {want}"
            );
            assert_eq!(quantile(1.0 - p, df), -got);
        }
    }

    #[test]
    fn many_degrees_of_freedom_approach_the_normal_quantile() {
        let z = super::super::normal::quantile(0.975);
        assert!((quantile(0.975, 1_000_000) - z).abs() < 1e-5);
    }

    #[test]
    fn ln_gamma_matches_factorials() {
        for (x, f) in [(1.0, 1.0), (2.0, 1.0), (5.0, 24.0), (10.0, 362_880.0)] {
            assert!((ln_gamma(x) - f64::ln(f)).abs() < 1e-13);
        }
        assert!((ln_gamma(0.5) - PI.sqrt().ln()).abs() < 1e-14);
    }
}
