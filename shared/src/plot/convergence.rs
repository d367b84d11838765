//! The convergence picture of a sensitivity study (docs/statistics.md §4.1): per output, each
//! group's S1 (left) and ST (right) averaged over the first r phase sets, against r, with its
//! interval over those r sets (Student's t, from r = 2 on), so a reader sees whether more phase
//! sets would still move the answer.

use super::{colour, PlotError};
use crate::sensitivity::over_sets::t_quantile;
use crate::study::{OutputResults, StudyResults};
use plotters::prelude::*;

/// Size of a picture (px).
const SIZE: (u32, u32) = (1100, 520);

/// The file name (without `.svg`) of the convergence picture of each output with indices:
/// `convergence_<output>`; none for a study of variants (each variant has its own).
pub fn convergence_plot_names(results: &StudyResults) -> Vec<String> {
    if results.variants.is_some() {
        return Vec::new();
    }
    results
        .outputs
        .keys()
        .map(|o| format!("convergence_{o}"))
        .collect()
}

/// The convergence picture `name` (`convergence_<output>`) as SVG text; `None` when the
/// results have no such output.
pub fn convergence_svg(results: &StudyResults, name: &str) -> Option<Result<String, PlotError>> {
    let output = results.outputs.get(name.strip_prefix("convergence_")?)?;
    Some(draw(results, name, output).map_err(|e| PlotError(e.to_string())))
}

/// Running mean of `values` after 1, 2, … sets, with its half-width (0 for one set).
pub(crate) fn running(values: &[f64], conf: f64) -> Vec<(f64, f64)> {
    (1..=values.len())
        .map(|r| {
            let head = &values[..r];
            let mean = head.iter().sum::<f64>() / r as f64;
            let half = t_quantile(r, conf).map_or(0.0, |t| {
                let var = head.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (r - 1) as f64;
                t * (var / r as f64).sqrt()
            });
            (mean, half)
        })
        .collect()
}

fn draw(
    results: &StudyResults,
    name: &str,
    output: &OutputResults,
) -> Result<String, Box<dyn std::error::Error>> {
    let sets = output.per_phase_set.len();
    let groups: Vec<&str> = output
        .mean_of_ratios
        .groups
        .iter()
        .map(|g| g.name.as_str())
        .collect();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!(
                "{name}: mean over the first r phase sets with {} % intervals over them",
                (100.0 * results.conf_level).round()
            ),
            ("sans-serif", 17),
        )?;
        let panels = root.split_evenly((1, 2));
        for (panel, total) in panels.iter().zip([false, true]) {
            let curves: Vec<Vec<(f64, f64)>> = (0..groups.len())
                .map(|g| {
                    let values: Vec<f64> = output
                        .per_phase_set
                        .iter()
                        .map(|p| {
                            let i = &p.indices.groups[g];
                            if total {
                                i.ST
                            } else {
                                i.S1
                            }
                        })
                        .collect();
                    running(&values, results.conf_level)
                })
                .collect();
            let (mut lo, mut hi) = (0.0f64, 1.0f64);
            for (m, h) in curves.iter().flatten() {
                lo = lo.min(m - h);
                hi = hi.max(m + h);
            }
            let (lo, hi) = (lo.max(-0.5), hi.min(1.5));
            let mut chart = ChartBuilder::on(panel)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(55)
                .build_cartesian_2d(0.5..sets as f64 + 0.5, lo..hi)?;
            chart
                .configure_mesh()
                .label_style(("sans-serif", 13))
                .x_desc("phase sets r")
                .y_desc(if total { "ST" } else { "S1" })
                .draw()?;
            for (g, curve) in curves.iter().enumerate() {
                let c = colour::viridis(g as f64 / groups.len().max(2).saturating_sub(1) as f64);
                let points: Vec<(f64, f64)> = curve
                    .iter()
                    .enumerate()
                    .map(|(r, (m, _))| ((r + 1) as f64, m.clamp(lo, hi)))
                    .collect();
                chart
                    .draw_series(LineSeries::new(points, c.stroke_width(2)))?
                    .label(groups[g])
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 14, y)], c.stroke_width(2))
                    });
                chart.draw_series(curve.iter().enumerate().skip(1).map(|(r, (m, h))| {
                    let x = (r + 1) as f64;
                    PathElement::new(
                        [(x, (m - h).clamp(lo, hi)), (x, (m + h).clamp(lo, hi))],
                        c.stroke_width(1),
                    )
                }))?;
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()?;
        }
        root.present()?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::Study;
    use std::ops::ControlFlow;

    #[test]
    fn the_running_interval_is_students_on_the_sets_so_far() {
        // After 3 sets of 1, 2, 6: mean 3, sd sqrt(7), t(0.975, 2) = 4.302652729749462 (SciPy).
        let r = running(&[1.0, 2.0, 6.0], 0.95);
        assert_eq!(r[0], (1.0, 0.0));
        assert!((r[2].0 - 3.0).abs() < 1e-15);
        let want = 4.302_652_729_749_462 * (7.0f64 / 3.0).sqrt();
        assert!((r[2].1 - want).abs() < 1e-12);
    }

    #[test]
    fn one_curve_per_group_and_index_and_one_interval_per_later_set() {
        let s = Study::from_value(
            &serde_json::json!({"name": "c", "model": {"kind": "ishigami"},
            "samples": 32, "phase_sets": 4, "resamples": 10}),
        )
        .unwrap();
        let outputs: Vec<_> = s
            .plan(64)
            .iter()
            .map(|b| {
                s.evaluate(b, &mut |_| ControlFlow::Continue(()))
                    .unwrap()
                    .unwrap()
            })
            .collect();
        let r = s.aggregate(&outputs).unwrap();
        assert_eq!(convergence_plot_names(&r), ["convergence_y"]);
        let svg = convergence_svg(&r, "convergence_y").unwrap().unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("phase sets r"));
        // 2 panels x 3 groups: a running-mean line and legend key each, and 3 intervals each.
        assert!(svg.matches("<polyline").count() >= 2 * 3, "{svg}");
        assert!(convergence_svg(&r, "convergence_z").is_none());
    }
}
