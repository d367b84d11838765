//! Pictures of a speed study (docs/physics.md §6.1): the paper's Fig. 5, an output over the
//! (omega_b, omega_s) plane as a heat map with its local maxima and the critical lines
//! `omega_s = FR_c omega_b` drawn and labelled, as SVG text.
//!
//! Drawn with `plotters`' SVG back end and its built-in text layout, so no font files are read:
//! the SVG names the `sans-serif` family and the viewer renders it.

mod colour;
mod convergence;
mod indices;
pub mod road;
pub mod simulation;

pub use convergence::{convergence_plot_names, convergence_svg};
pub use indices::{index_plot_names, indices_svg};

use crate::sweep::results::{SweepOutput, SweepResults};
use plotters::prelude::*;

/// Size of a picture (px).
const SIZE: (u32, u32) = (960, 680);
/// Width of the colour bar's column (px).
const BAR_WIDTH: u32 = 130;

/// A picture that could not be drawn.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("cannot draw the plot: {0}")]
pub struct PlotError(String);

/// The file name (without `.svg`) of the picture of each output that has a grid: the output's
/// name, e.g. `dif_displacement`.
pub fn names(results: &SweepResults) -> Vec<String> {
    results
        .outputs
        .iter()
        .filter(|(_, o)| !o.grid.is_empty())
        .map(|(name, _)| name.clone())
        .collect()
}

/// The Fig. 5 picture of output `name` of a finished sweep, as SVG text; `None` when the
/// results have no such output.
pub fn fig5_svg(results: &SweepResults, name: &str) -> Option<Result<String, PlotError>> {
    let output = results.outputs.get(name)?;
    Some(draw(results, name, output).map_err(|e| PlotError(e.to_string())))
}

/// Edges of the cells around evenly spaced centres (half a step beyond each end; a single
/// centre gets a cell of `fallback` width).
fn edges(centres: &[f64], fallback: f64) -> Vec<f64> {
    let h = if centres.len() > 1 {
        centres[1] - centres[0]
    } else {
        fallback
    };
    let mut e: Vec<f64> = centres.iter().map(|c| c - 0.5 * h).collect();
    e.push(centres[centres.len() - 1] + 0.5 * h);
    e
}

fn draw(
    results: &SweepResults,
    name: &str,
    output: &SweepOutput,
) -> Result<String, Box<dyn std::error::Error>> {
    let omega_b: Vec<f64> = results.bridges.iter().map(|b| b.omega_b).collect();
    let (xe, ye) = (
        edges(&omega_b, 0.1 * omega_b[0]),
        edges(&results.omega_s, 0.1 * results.omega_s[0]),
    );
    let (x0, x1) = (xe[0], xe[xe.len() - 1]);
    let (y0, y1) = (ye[0], ye[ye.len() - 1]);
    let (lo, hi) = output
        .grid
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), g| {
            (lo.min(g.value), hi.max(g.value))
        });
    let span = if hi > lo { hi - lo } else { 1.0 };
    let shade = |v: f64| colour::viridis((v - lo) / span);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let (main, bar) = root.split_horizontally(SIZE.0 - BAR_WIDTH);
        let title = format!(
            "{name} over (omega_b, omega_s), L = {} m{}",
            results.span,
            if results.realisations > 0 {
                format!(", mean of {} roads", results.realisations)
            } else {
                String::new()
            }
        );
        let mut chart = ChartBuilder::on(&main)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_desc("omega_b = 2 pi f_b (rad/s)")
            .y_desc("omega_s = pi v / L (rad/s)")
            .draw()?;
        let n = results.speeds.len();
        chart.draw_series(output.grid.iter().enumerate().map(|(i, g)| {
            let (b, s) = (i / n, i % n);
            Rectangle::new(
                [(xe[b], ye[s]), (xe[b + 1], ye[s + 1])],
                shade(g.value).filled(),
            )
        }))?;
        chart.draw_series(
            output
                .maxima
                .iter()
                .map(|m| Circle::new((m.omega_b, m.omega_s), 3, WHITE.filled())),
        )?;
        for c in output.critical_ratios.iter().flatten() {
            // The line from the origin's side of the plot to where it leaves it.
            let xa = x0.max(y0 / c.slope);
            let xb = x1.min(y1 / c.slope);
            if xa >= xb {
                continue;
            }
            chart.draw_series(LineSeries::new(
                [(xa, c.slope * xa), (xb, c.slope * xb)],
                RED.stroke_width(2),
            ))?;
            let at = xa + 0.55 * (xb - xa);
            chart.draw_series(std::iter::once(Text::new(
                format!("FR_c = {:.4} ({} maxima)", c.slope, c.maxima),
                (at, c.slope * at),
                ("sans-serif", 15).into_font().color(&RED),
            )))?;
        }
        // The colour bar.
        let mut key = ChartBuilder::on(&bar)
            .margin_top(50)
            .margin_bottom(57)
            .margin_right(10)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, lo..(lo + span))?;
        key.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .y_desc(name)
            .draw()?;
        let steps = 100;
        key.draw_series((0..steps).map(|i| {
            let (a, b) = (
                lo + span * f64::from(i) / f64::from(steps),
                lo + span * f64::from(i + 1) / f64::from(steps),
            );
            Rectangle::new([(0.0, a), (1.0, b)], shade(0.5 * (a + b)).filled())
        }))?;
        root.present()?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::grid::BridgePoint;
    use crate::sweep::results::GridValue;
    use crate::sweep::ridges::{critical_ratios, maxima_along_speed};

    #[test]
    fn draws_cells_maxima_and_labelled_lines() {
        let speeds: Vec<f64> = (0..40).map(|i| 10.0 + f64::from(i) * 0.5).collect();
        let omega_s: Vec<f64> = speeds
            .iter()
            .map(|v| std::f64::consts::PI * v / 40.0)
            .collect();
        let bridges: Vec<BridgePoint> = (0..6)
            .map(|i| BridgePoint::new(1.6 + 0.2 * f64::from(i), 40.0, 12_000.0))
            .collect();
        let mut grid = Vec::new();
        let mut maxima = Vec::new();
        for b in &bridges {
            let y: Vec<f64> = omega_s
                .iter()
                .map(|w| 1.0 + (-((w / b.omega_b - 0.1) / 0.01).powi(2)).exp())
                .collect();
            maxima.extend(maxima_along_speed(&speeds, &omega_s, &y, b.f_b, b.omega_b));
            grid.extend(
                speeds
                    .iter()
                    .zip(&omega_s)
                    .zip(&y)
                    .map(|((&v, &w), &value)| GridValue {
                        speed: v,
                        omega_s: w,
                        f_b: b.f_b,
                        omega_b: b.omega_b,
                        value,
                        mean: None,
                        std: None,
                        p95: None,
                    }),
            );
        }
        let ratios = critical_ratios(&maxima);
        assert_eq!(ratios.len(), 1);
        let results = SweepResults {
            name: "t".into(),
            kind: "speed_sweep".into(),
            partial: false,
            points: 240,
            realisations: 0,
            runs_completed: 240,
            total_runs: 240,
            span: 40.0,
            mass_per_length: 12_000.0,
            speeds,
            omega_s,
            bridges,
            notes: vec![],
            outputs: [(
                "dif_displacement".to_string(),
                SweepOutput {
                    grid,
                    maxima,
                    critical_ratios: Some(ratios),
                    paper_table_iii: None,
                },
            )]
            .into(),
            definition: serde_json::Value::Null,
        };
        assert_eq!(names(&results), vec!["dif_displacement".to_string()]);
        let svg = fig5_svg(&results, "dif_displacement").unwrap().unwrap();
        assert!(svg.starts_with("<svg"));
        // 240 cells + 100 colour-bar steps + the two backgrounds, at least.
        assert!(
            svg.matches("<rect").count() >= 240 + 100,
            "{}",
            svg.matches("<rect").count()
        );
        assert_eq!(svg.matches("<circle").count(), 6);
        assert!(svg.contains("FR_c = 0.1000 (6 maxima)"), "label missing");
        assert!(svg.contains("<polyline") || svg.contains("<line"));
        assert!(fig5_svg(&results, "dif_strain").is_none());
    }
}
