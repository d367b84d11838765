//! Pictures of one crossing (docs/physics.md §5): the time histories of mid-span deflection
//! (with its quasi-static line), strain, acceleration and tyre forces, a beam bridge's
//! deflection and strain at each of its sections (§5.2), and the paper's Fig. 2 decomposition of
//! the deflection, each as SVG text.

use super::PlotError;
use crate::physics::recorder::TimeHistory;
use crate::physics::Decomposition;
use plotters::prelude::*;

/// Size of a time-history picture (px).
const SIZE: (u32, u32) = (960, 480);

/// Colours of successive curves (matplotlib's `tab10`, readable side by side).
pub(super) const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// One curve of a line chart: its legend label and its values (one per abscissa).
pub(super) struct Curve<'a> {
    /// Legend label.
    pub label: String,
    /// Values, one per abscissa.
    pub y: &'a [f64],
}

/// Axis descriptions and title of a line chart.
pub(super) struct Axes<'a> {
    /// Title above the chart.
    pub title: &'a str,
    /// Description of the abscissa (with unit).
    pub x: &'a str,
    /// Description of the ordinate (with unit).
    pub y: &'a str,
}

/// The range of `values` widened by 5 % each side (a unit range around a constant).
pub(super) fn padded_range<'a>(values: impl Iterator<Item = &'a f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 };
    (lo - pad, hi + pad)
}

/// A line chart of `curves` over the abscissae `x`, with a legend, as SVG text.
pub(super) fn line_chart(
    axes: &Axes<'_>,
    x: &[f64],
    curves: &[Curve<'_>],
) -> Result<String, PlotError> {
    draw_lines(axes, x, curves).map_err(|e| PlotError(e.to_string()))
}

fn draw_lines(
    axes: &Axes<'_>,
    x: &[f64],
    curves: &[Curve<'_>],
) -> Result<String, Box<dyn std::error::Error>> {
    if x.len() < 2 {
        return Err(format!("{}: fewer than two samples to draw", axes.title).into());
    }
    let (x0, x1) = (x[0], x[x.len() - 1]);
    let (y0, y1) = padded_range(curves.iter().flat_map(|c| c.y.iter()));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(axes.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(75)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE.mix(0.0))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_desc(axes.x)
            .y_desc(axes.y)
            .draw()?;
        for (i, curve) in curves.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    x.iter().zip(curve.y).map(|(&a, &b)| (a, b)),
                    colour.stroke_width(2),
                ))?
                .label(curve.label.clone())
                .legend(move |(a, b)| {
                    PathElement::new([(a, b), (a + 20, b)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
        root.present()?;
    }
    Ok(svg)
}

/// `values` times `factor` (a change of unit for the picture).
fn scaled(values: &[f64], factor: f64) -> Vec<f64> {
    values.iter().map(|v| v * factor).collect()
}

/// The file names (without `.svg`) [`history_svgs`] writes, in order.
pub(crate) const HISTORY_PLOTS: [&str; 4] = ["deflection", "strain", "acceleration", "tyre_forces"];

/// The pictures of a crossing's time histories, as `(name, SVG text)` in the order of
/// `HISTORY_PLOTS`: mid-span deflection (mm, downward) with the quasi-static deflection under
/// the static axle loads, strain (µε), acceleration (m/s², upward) and each axle's force (kN).
pub fn history_svgs(history: &TimeHistory) -> Result<Vec<(String, String)>, PlotError> {
    let t = &history.time;
    let (deflection, quasi_static) = (
        scaled(&history.deflection, 1e3),
        scaled(&history.static_deflection, 1e3),
    );
    let strain = scaled(&history.strain, 1e6);
    let forces: Vec<Vec<f64>> = history.axle_force.iter().map(|f| scaled(f, 1e-3)).collect();
    let pictures = [
        line_chart(
            &Axes {
                title: "Mid-span deflection",
                x: "time (s)",
                y: "deflection (mm, downward)",
            },
            t,
            &[
                Curve {
                    label: "dynamic".into(),
                    y: &deflection,
                },
                Curve {
                    label: "quasi-static".into(),
                    y: &quasi_static,
                },
            ],
        )?,
        line_chart(
            &Axes {
                title: "Mid-span bottom-fibre strain",
                x: "time (s)",
                y: "strain (microstrain, tension +)",
            },
            t,
            &[Curve {
                label: "strain".into(),
                y: &strain,
            }],
        )?,
        line_chart(
            &Axes {
                title: "Mid-span acceleration",
                x: "time (s)",
                y: "acceleration (m/s², upward)",
            },
            t,
            &[Curve {
                label: "acceleration".into(),
                y: &history.acceleration,
            }],
        )?,
        line_chart(
            &Axes {
                title: "Tyre forces",
                x: "time (s)",
                y: "axle force (kN, downward)",
            },
            t,
            &forces
                .iter()
                .enumerate()
                .map(|(i, f)| Curve {
                    label: format!("axle {}", i + 1),
                    y: f,
                })
                .collect::<Vec<_>>(),
        )?,
    ];
    let mut out: Vec<(String, String)> = HISTORY_PLOTS
        .iter()
        .map(|n| n.to_string())
        .zip(pictures)
        .collect();
    out.extend(section_svgs(history)?);
    Ok(out)
}

/// One curve per `(label, values)`.
fn curves(v: &[(String, Vec<f64>)]) -> Vec<Curve<'_>> {
    v.iter()
        .map(|(label, y)| Curve {
            label: label.clone(),
            y,
        })
        .collect()
}

/// A beam bridge's section histories (docs/physics.md §5.2), none for the simple span:
/// `sections_deflection` (mm, downward; the sections a support does not hold) and
/// `sections_strain` (µε, every section, hogging negative), one curve per section.
fn section_svgs(history: &TimeHistory) -> Result<Vec<(String, String)>, PlotError> {
    if history.sections.is_empty() {
        return Ok(Vec::new());
    }
    let moving: Vec<_> = (history.sections.iter())
        .filter(|s| s.deflection.iter().any(|u| *u != 0.0))
        .map(|s| (s.name.clone(), scaled(&s.deflection, 1e3)))
        .collect();
    let strains: Vec<_> = (history.sections.iter())
        .map(|s| (s.name.clone(), scaled(&s.strain, 1e6)))
        .collect();
    let mut out = Vec::new();
    if !moving.is_empty() {
        let axes = Axes {
            title: "Deflection at the sections",
            x: "time (s)",
            y: "deflection (mm, downward)",
        };
        let svg = line_chart(&axes, &history.time, &curves(&moving))?;
        out.push(("sections_deflection".to_string(), svg));
    }
    let axes = Axes {
        title: "Bottom-fibre strain at the sections",
        x: "time (s)",
        y: "strain (microstrain, tension +)",
    };
    let svg = line_chart(&axes, &history.time, &curves(&strains))?;
    out.push(("sections_strain".to_string(), svg));
    Ok(out)
}

/// The paper's Fig. 2 as SVG text: the total mid-span deflection (mm, downward) and its three
/// parts, moving weight, deck-motion source (I) and road source (II), over time.
pub fn decomposition_svg(d: &Decomposition) -> Result<String, PlotError> {
    let parts = [
        ("total", &d.total),
        ("moving weight", &d.moving_weight),
        ("source I: deck motion", &d.deck_source),
        ("source II: road", &d.road_source),
    ];
    let mm: Vec<(String, Vec<f64>)> = parts
        .iter()
        .map(|(label, v)| (label.to_string(), scaled(v, 1e3)))
        .collect();
    line_chart(
        &Axes {
            title: "Decomposition of the mid-span deflection",
            x: "time (s)",
            y: "deflection (mm, downward)",
        },
        &d.time,
        &mm.iter()
            .map(|(label, y)| Curve {
                label: label.clone(),
                y,
            })
            .collect::<Vec<_>>(),
    )
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// The points of every `<polyline>` of an SVG drawn in a colour of [`PALETTE`] (the curves
    /// and their legend lines, not the axes' and ticks' black ones), in order.
    pub fn polylines(svg: &str) -> Vec<Vec<(f64, f64)>> {
        let colours: Vec<String> = PALETTE
            .iter()
            .map(|c| format!("stroke=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2))
            .collect();
        svg.split("<polyline")
            .skip(1)
            .map(|rest| &rest[..rest.find("/>").expect("end of polyline")])
            .filter(|element| {
                let upper = element.to_ascii_uppercase().replace("STROKE=", "stroke=");
                colours.iter().any(|c| upper.contains(c.as_str()))
            })
            .map(|element| {
                let start = element.find("points=\"").expect("points attribute") + 8;
                let end = start + element[start..].find('"').expect("end of points");
                element[start..end]
                    .split_whitespace()
                    .map(|p| {
                        let (a, b) = p.split_once(',').expect("x,y");
                        (a.parse().unwrap(), b.parse().unwrap())
                    })
                    .collect()
            })
            .collect()
    }

    /// Least-squares `p = a + b v`; returns `(a, b, largest residual)`.
    fn affine(v: &[f64], p: &[f64]) -> (f64, f64, f64) {
        let n = v.len() as f64;
        let (mv, mp) = (v.iter().sum::<f64>() / n, p.iter().sum::<f64>() / n);
        let sxy: f64 = v.iter().zip(p).map(|(a, b)| (a - mv) * (b - mp)).sum();
        let sxx: f64 = v.iter().map(|a| (a - mv).powi(2)).sum();
        let b = sxy / sxx;
        let a = mp - b * mv;
        let worst = v
            .iter()
            .zip(p)
            .map(|(x, y)| (a + b * x - y).abs())
            .fold(0.0, f64::max);
        (a, b, worst)
    }

    /// Asserts that `line` is the samples `(t, y)` mapped to pixels by one affine map per axis
    /// (time to the right, values upward), to the pixel rounding, and returns the value map's
    /// slope and intercept (px per unit, px).
    pub fn assert_drawn(line: &[(f64, f64)], t: &[f64], y: &[f64]) -> (f64, f64) {
        assert_eq!(line.len(), t.len(), "one point per sample");
        let px: Vec<f64> = line.iter().map(|p| p.0).collect();
        let py: Vec<f64> = line.iter().map(|p| p.1).collect();
        let (_, bx, ex) = affine(t, &px);
        let (ay, by, ey) = affine(y, &py);
        assert!(bx > 0.0 && by < 0.0, "time runs right and values up");
        assert!(ex <= 1.0 && ey <= 1.0, "off by {ex} px and {ey} px");
        (by, ay)
    }

    fn history() -> TimeHistory {
        let n = 400;
        let time: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let wave = |f: f64, a: f64| -> Vec<f64> {
            time.iter()
                .map(|t| a * (f * t).sin() * (1.0 + 0.3 * (3.0 * f * t).cos()))
                .collect()
        };
        TimeHistory {
            static_deflection: wave(1.0, 3e-3),
            deflection: wave(1.1, 3.4e-3),
            strain: wave(1.3, 2.5e-5),
            acceleration: wave(17.0, 0.2),
            axle_force: vec![
                wave(5.0, 6e4).iter().map(|f| f + 5e4).collect(),
                wave(7.0, 8e4).iter().map(|f| f + 1e5).collect(),
            ],
            road: vec![wave(2.0, 1e-3), wave(2.0, 1e-3)],
            time,
            sections: Vec::new(),
        }
    }

    #[test]
    fn each_history_is_drawn_point_for_point_in_its_unit() {
        let h = history();
        let svgs = history_svgs(&h).unwrap();
        let names: Vec<&str> = svgs.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, HISTORY_PLOTS);
        let lines: Vec<Vec<Vec<(f64, f64)>>> = svgs.iter().map(|(_, s)| polylines(s)).collect();
        // Deflection and its quasi-static line share one value axis, in mm.
        let d = &lines[0];
        assert_eq!(d.len(), 2 + 2, "two curves and their legend lines");
        let (dy, _) = assert_drawn(&d[0], &h.time, &h.deflection);
        let (sy, _) = assert_drawn(&d[1], &h.time, &h.static_deflection);
        assert!(
            (dy / sy - 1.0).abs() < 0.01,
            "one scale for both: {dy} {sy}"
        );
        assert_drawn(&lines[1][0], &h.time, &h.strain);
        assert_drawn(&lines[2][0], &h.time, &h.acceleration);
        let (f1, _) = assert_drawn(&lines[3][0], &h.time, &h.axle_force[0]);
        let (f2, _) = assert_drawn(&lines[3][1], &h.time, &h.axle_force[1]);
        assert!((f1 / f2 - 1.0).abs() < 0.01);
        // The value axis is labelled in the unit the description names: the deflection axis's
        // tick labels span the samples in mm (3.4 mm at most, well above 1e-2).
        assert!(svgs[0].1.contains("deflection (mm, downward)"));
        assert!(svgs[3].1.contains("axle 2"));
        let ticks: Vec<f64> = svgs[0]
            .1
            .split("<text")
            .filter_map(|t| t.split('>').nth(1)?.split('<').next()?.trim().parse().ok())
            .collect();
        let top = ticks.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        assert!(top > 1.0 && top < 10.0, "deflection ticks in mm, top {top}");
    }

    #[test]
    fn decomposition_draws_four_curves_whose_parts_add_up() {
        let h = history();
        let d = Decomposition {
            time: h.time.clone(),
            moving_weight: h.static_deflection.clone(),
            deck_source: h.strain.iter().map(|s| s * 10.0).collect(),
            road_source: h.road[0].clone(),
            total: (0..h.time.len())
                .map(|i| h.static_deflection[i] + h.strain[i] * 10.0 + h.road[0][i])
                .collect(),
        };
        let svg = decomposition_svg(&d).unwrap();
        let lines = polylines(&svg);
        let parts = [&d.total, &d.moving_weight, &d.deck_source, &d.road_source];
        let maps: Vec<(f64, f64)> = lines
            .iter()
            .zip(parts)
            .map(|(line, y)| assert_drawn(line, &d.time, y))
            .collect();
        assert_eq!(
            lines.len(),
            4 + 4,
            "four curves and their four legend lines"
        );
        for (slope, zero) in &maps {
            assert!((slope / maps[0].0 - 1.0).abs() < 0.01, "one value axis");
            assert!((zero - maps[0].1).abs() <= 1.0, "one zero line");
        }
        // Pixel offsets from the zero line add up as the parts do (each rounded to a pixel).
        let zero = maps[0].1;
        for (i, total) in lines[0].iter().enumerate() {
            let sum: f64 = lines[1..4].iter().map(|l| l[i].1 - zero).sum();
            assert!((total.1 - zero - sum).abs() <= 3.0, "sample {i}");
        }
        assert!(svg.contains("source II: road"));
    }

    #[test]
    fn each_section_is_drawn_point_for_point_and_a_held_one_has_no_deflection() {
        let mut h = history();
        let section = |name: &str, deflection: Vec<f64>, strain: Vec<f64>| {
            crate::physics::recorder::SectionHistory {
                name: name.into(),
                x: 0.0,
                acceleration: vec![0.0; deflection.len()],
                deflection,
                strain,
            }
        };
        let n = h.time.len();
        h.sections = vec![
            section("mid_span_1", h.deflection.clone(), h.strain.clone()),
            section("support_1", vec![0.0; n], scaled(&h.strain, -0.4)),
        ];
        let svgs = history_svgs(&h).unwrap();
        let names: Vec<&str> = svgs.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names[4..], ["sections_deflection", "sections_strain"]);
        // The curves, without their two-point legend lines.
        let curves = |svg: &str| -> Vec<Vec<(f64, f64)>> {
            polylines(svg).into_iter().filter(|l| l.len() > 2).collect()
        };
        let deflection = curves(&svgs[4].1);
        // One curve: the held support is left out.
        assert_eq!(deflection.len(), 1);
        assert_drawn(&deflection[0], &h.time, &scaled(&h.deflection, 1e3));
        let strain = curves(&svgs[5].1);
        assert_eq!(strain.len(), 2);
        assert_drawn(&strain[0], &h.time, &scaled(&h.strain, 1e6));
        assert_drawn(&strain[1], &h.time, &scaled(&h.strain, -0.4e6));
        assert!(svgs[5].1.contains("support_1"));
    }

    #[test]
    fn too_short_a_history_is_an_error_not_a_panic() {
        let h = TimeHistory {
            time: vec![0.0],
            deflection: vec![0.0],
            static_deflection: vec![0.0],
            strain: vec![0.0],
            acceleration: vec![0.0],
            axle_force: vec![vec![0.0]],
            road: vec![vec![0.0]],
            sections: Vec::new(),
        };
        let e = history_svgs(&h).unwrap_err();
        assert!(e.to_string().contains("fewer than two samples"), "{e}");
    }
}
