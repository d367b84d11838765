//! Which vehicle and bridge modes a group of road harmonics excites, and at which speeds
//! (docs/statistics.md §1.3): a harmonic of wavelength λ drives the structure at the temporal
//! frequency `v / λ`, so a mode of frequency f is excited by the wavelengths of a band
//! `[λ_min, λ_max)` at exactly the speeds `v ∈ [f λ_min, f λ_max] ∩ [v_min, v_max]`. A band in
//! Hz holds fixed temporal frequencies: a mode inside it is excited at every speed (by the
//! wavelengths `v / f`), a mode outside it at none. A sentence per group says it in words.

use super::results::ModeSpeeds;
use crate::physics::eigen::EigenReport;

/// What a group's harmonics cover, in the unit that decides which modes they excite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Window {
    /// Road wavelengths `[lo, hi)` (m), the same at every speed (a spatial grid).
    Wavelength(f64, f64),
    /// Temporal frequencies `[lo, hi)` (Hz), the same at every speed (a temporal grid).
    Hz(f64, f64),
}

/// A readable name of a vehicle mode from its dominant degree of freedom: `body bounce`,
/// `pitch`, `trailer pitch`, `axle 2 hop`; an unknown degree of freedom names itself.
pub fn vehicle_mode_name(dof: &str) -> String {
    match dof {
        "y_T" | "y_s" => "body bounce".to_string(),
        "y" => "bounce".to_string(),
        "theta_T" => "pitch".to_string(),
        "theta_S" => "trailer pitch".to_string(),
        "y_u" => "axle hop".to_string(),
        _ => match dof.strip_prefix("y_").filter(|n| n.parse::<u32>().is_ok()) {
            Some(n) => format!("axle {n} hop"),
            None => dof.to_string(),
        },
    }
}

/// The speeds (m/s) within `[v_min, v_max]` at which `window` excites a mode of frequency `f`
/// (Hz), closed at both ends; `None` at no speed.
fn speeds(window: Window, f: f64, v_min: f64, v_max: f64) -> Option<(f64, f64)> {
    match window {
        Window::Hz(lo, hi) => (f >= lo && f < hi).then_some((v_min, v_max)),
        Window::Wavelength(lo, hi) => {
            let (a, b) = (f * lo, f * hi);
            if v_min == v_max {
                (a <= v_min && v_min < b).then_some((v_min, v_min))
            } else {
                let (a, b) = (a.max(v_min), b.min(v_max));
                (a < b).then_some((a, b))
            }
        }
    }
}

/// Every mode of `eigen` (vehicle first, then bridge) that `windows` excite at some speed of
/// `[v_min, v_max]` (m/s), one entry per window that does, in the order of the modes.
pub fn mode_speeds(
    windows: &[Window],
    v_min: f64,
    v_max: f64,
    eigen: &EigenReport,
) -> Vec<ModeSpeeds> {
    let vehicle = eigen.vehicle.modes.iter().enumerate().map(|(i, m)| {
        (
            "vehicle",
            i + 1,
            vehicle_mode_name(&m.dominant_dof),
            m.frequency_hz,
            Some(m.dominant_dof.clone()),
        )
    });
    let bridge = eigen
        .bridge
        .frequencies_hz
        .iter()
        .enumerate()
        .map(|(i, &f)| ("bridge", i + 1, format!("bridge mode {}", i + 1), f, None));
    let mut out = Vec::new();
    for (body, mode, name, f, dof) in vehicle.chain(bridge) {
        for &w in windows {
            if let Some((lo, hi)) = speeds(w, f, v_min, v_max) {
                out.push(ModeSpeeds {
                    body: body.to_string(),
                    mode,
                    name: name.clone(),
                    frequency_hz: f,
                    dof: dof.clone(),
                    min_speed: lo,
                    max_speed: hi,
                    min_wavelength_m: lo / f,
                    max_wavelength_m: hi / f,
                });
            }
        }
    }
    out
}

/// A number for a sentence: `digits` decimals, trailing zeros dropped (`36`, `11.3`).
fn num(x: f64, digits: usize) -> String {
    let text = format!("{x:.digits$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// The speeds `a`–`b` in words: `from 11.3 to 22.6 m/s`, `at 20 m/s`.
fn speed_words(a: f64, b: f64) -> String {
    if num(a, 1) == num(b, 1) {
        format!("at {} m/s", num(a, 1))
    } else {
        format!("from {} to {} m/s", num(a, 1), num(b, 1))
    }
}

/// The sentence of a group `name` whose harmonics excite `modes` over `[v_min, v_max]` (m/s):
/// `8-16 m: body bounce 1.41 Hz from 11.3 to 22.6 m/s and pitch 1.59 Hz from 12.7 to 25.4 m/s.`;
/// a band in Hz says at every speed, with the wavelengths that excite the mode.
pub fn explain(name: &str, modes: &[ModeSpeeds], hz_band: bool, v_min: f64, v_max: f64) -> String {
    if modes.is_empty() {
        return format!(
            "{name}: no vehicle or bridge mode {}.",
            speed_words(v_min, v_max)
        );
    }
    let parts: Vec<String> = modes
        .iter()
        .map(|m| {
            let f = num(m.frequency_hz, 2);
            if hz_band {
                format!(
                    "{} {f} Hz at every speed (wavelengths {} to {} m)",
                    m.name,
                    num(m.min_wavelength_m, 1),
                    num(m.max_wavelength_m, 1)
                )
            } else {
                format!(
                    "{} {f} Hz {}",
                    m.name,
                    speed_words(m.min_speed, m.max_speed)
                )
            }
        })
        .collect();
    let list = match parts.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} and {last}", rest.join(", ")),
        None => String::new(),
    };
    format!("{name}: {list}.")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::eigen::{BridgeEigen, VehicleEigen, VehicleMode};

    fn eigen() -> EigenReport {
        let mode = |f: f64, dof: &str| VehicleMode {
            frequency_hz: f,
            dominant_dof: dof.to_string(),
            energy_share: vec![],
            inertia_share: vec![],
            shape: vec![],
        };
        EigenReport {
            vehicle: VehicleEigen {
                frequencies_hz: vec![1.5, 2.0, 12.0],
                modes: vec![mode(1.5, "y_T"), mode(2.0, "theta_T"), mode(12.0, "y_3")],
                note: None,
            },
            traffic: vec![],
            bridge: BridgeEigen {
                frequencies_hz: vec![3.0, 12.0],
            },
        }
    }

    #[test]
    fn names_come_from_the_dominant_degree_of_freedom() {
        assert_eq!(vehicle_mode_name("y_T"), "body bounce");
        assert_eq!(vehicle_mode_name("theta_S"), "trailer pitch");
        assert_eq!(vehicle_mode_name("y_4"), "axle 4 hop");
        assert_eq!(vehicle_mode_name("y_u"), "axle hop");
        assert_eq!(vehicle_mode_name("q_x"), "q_x");
    }

    #[test]
    fn a_wavelength_band_excites_each_mode_between_f_lambda_min_and_f_lambda_max() {
        // 8-16 m over 10-36 m/s: 1.5 Hz from 12 to 24, 2 Hz from 16 to 32, 3 Hz from 24 to
        // 36 (48 cut at 36); 12 Hz needs 96 m/s.
        let m = mode_speeds(&[Window::Wavelength(8.0, 16.0)], 10.0, 36.0, &eigen());
        let got: Vec<(&str, f64, f64)> = m
            .iter()
            .map(|m| (m.name.as_str(), m.min_speed, m.max_speed))
            .collect();
        assert_eq!(
            got,
            [
                ("body bounce", 12.0, 24.0),
                ("pitch", 16.0, 32.0),
                ("bridge mode 1", 24.0, 36.0)
            ]
        );
        assert_eq!((m[2].min_wavelength_m, m[2].max_wavelength_m), (8.0, 12.0));
        assert_eq!(
            explain("8-16 m", &m, false, 10.0, 36.0),
            "8-16 m: body bounce 1.5 Hz from 12 to 24 m/s, pitch 2 Hz from 16 to 32 m/s and \
             bridge mode 1 3 Hz from 24 to 36 m/s."
        );
        // One speed: only the modes whose wavelength v / f lies in [8, 16).
        let one = mode_speeds(&[Window::Wavelength(8.0, 16.0)], 20.0, 20.0, &eigen());
        assert_eq!(one.len(), 2);
        assert_eq!(
            explain("8-16 m", &one, false, 20.0, 20.0),
            "8-16 m: body bounce 1.5 Hz at 20 m/s and pitch 2 Hz at 20 m/s."
        );
    }

    #[test]
    fn a_hz_band_excites_the_modes_inside_it_at_every_speed() {
        let m = mode_speeds(&[Window::Hz(10.0, 12.5)], 10.0, 30.0, &eigen());
        assert_eq!(m.len(), 2);
        assert_eq!(
            (m[0].name.as_str(), m[0].dof.as_deref()),
            ("axle 3 hop", Some("y_3"))
        );
        assert_eq!((m[0].min_speed, m[0].max_speed), (10.0, 30.0));
        assert_eq!(m[1].name, "bridge mode 2");
        assert!(explain("10-12.5 Hz", &m, true, 10.0, 30.0)
            .contains("axle 3 hop 12 Hz at every speed (wavelengths 0.8 to 2.5 m)"));
        let none = mode_speeds(&[Window::Hz(4.0, 8.0)], 10.0, 30.0, &eigen());
        assert_eq!(
            explain("4-8 Hz", &none, true, 10.0, 30.0),
            "4-8 Hz: no vehicle or bridge mode from 10 to 30 m/s."
        );
    }
}
