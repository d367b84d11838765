//! Pictures of a speed study (docs/physics.md §6.1): the paper's Fig. 5, an output over the
//! (omega_b, omega_s) plane as a heat map with its local maxima and the critical lines
//! `omega_s = FR_c omega_b` drawn and numbered, as SVG text. The opposite axes read the same
//! plane in engineering units (the first bridge frequency f_b in Hz, the speed v in m/s), and a
//! key under the chart gives each line's ratio and the critical speed it means,
//! `v_c = FR_c omega_b L / pi = 2 FR_c L f_b` (m/s).
//!
//! Drawn with `plotters`' SVG back end and its built-in text layout, so no font files are read:
//! the SVG names the `sans-serif` family and the viewer renders it.

mod colour;
mod convergence;
mod heat_map;
mod indices;
pub mod road;
pub mod simulation;

pub use convergence::{convergence_plot_names, convergence_svg};
pub use heat_map::{heat_map_names, heat_map_svg};
pub use indices::{index_plot_names, indices_svg};

use crate::sweep::results::{SweepOutput, SweepResults};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Size of the chart and its colour bar (px); the key of the lines goes under it.
const SIZE: (u32, u32) = (960, 680);
/// Width of the colour bar's column (px).
const BAR_WIDTH: u32 = 150;
/// Height of one line of the key (px); the key holds two lines per row.
const KEY_ROW: u32 = 20;
/// Least distance between two line numbers along the plot's edge (px).
const LABEL_GAP: f64 = 22.0;

/// An output's name with what it is and its unit, for the colour bar (docs/physics.md §5).
fn quantity(name: &str) -> String {
    match name {
        "dif_displacement" => "DIF_u = max u / max u_static (-)".to_string(),
        "dif_strain" => "DIF_e = max strain / max static strain (-)".to_string(),
        "normalized_acceleration" => "max |mid-span acceleration| / g (-)".to_string(),
        other => other.to_string(),
    }
}

/// Where the number of each critical line goes: at the edge where the line leaves the plot,
/// pushed apart along that edge so that no two are nearer than `gap` (data units of the
/// edge's axis), and none on the right edge under `floor`. `exits[i]` is `(x, y, right)`: the
/// exit point and whether it is on the right edge (else the top); the answer keeps the order of
/// `exits`.
fn label_positions(
    exits: &[(f64, f64, bool)],
    gap_y: f64,
    gap_x: f64,
    floor: f64,
) -> Vec<(f64, f64)> {
    let mut at: Vec<(f64, f64)> = exits.iter().map(|&(x, y, _)| (x, y)).collect();
    // The right edge, top down: each at least gap_y under the one above.
    let mut right: Vec<usize> = (0..exits.len()).filter(|&i| exits[i].2).collect();
    right.sort_by(|&a, &b| exits[b].1.total_cmp(&exits[a].1));
    for w in 1..right.len() {
        let (above, i) = (at[right[w - 1]].1, right[w]);
        at[i].1 = at[i].1.min(above - gap_y);
    }
    // Then bottom up: none under the floor, each at least gap_y over the one below.
    let mut least = floor;
    for &i in right.iter().rev() {
        at[i].1 = at[i].1.max(least);
        least = at[i].1 + gap_y;
    }
    // The top edge, right to left: each at least gap_x left of the one beside it.
    let mut top: Vec<usize> = (0..exits.len()).filter(|&i| !exits[i].2).collect();
    top.sort_by(|&a, &b| exits[b].0.total_cmp(&exits[a].0));
    for w in 1..top.len() {
        let (beside, i) = (at[top[w - 1]].0, top[w]);
        at[i].0 = at[i].0.min(beside - gap_x);
    }
    at
}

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
    let ratios: Vec<_> = output.critical_ratios.iter().flatten().collect();
    let key_rows = ratios.len().div_ceil(2) as u32;
    let height = SIZE.1
        + if key_rows > 0 {
            KEY_ROW * key_rows + 16
        } else {
            0
        };
    // The same plane in engineering units: f_b = omega_b / 2 pi (Hz), v = omega_s L / pi (m/s).
    let hz = |w: f64| w / std::f64::consts::TAU;
    let speed = |w: f64| w * results.span / std::f64::consts::PI;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (SIZE.0, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let (upper, key_area) = root.split_vertically(SIZE.1);
        let (main, bar) = upper.split_horizontally(SIZE.0 - BAR_WIDTH);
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
            .top_x_label_area_size(45)
            .right_y_label_area_size(55)
            .build_cartesian_2d(x0..x1, y0..y1)?
            .set_secondary_coord(hz(x0)..hz(x1), speed(y0)..speed(y1));
        chart
            .configure_mesh()
            .disable_mesh()
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_desc("omega_b = 2 pi f_b (rad/s)")
            .y_desc("omega_s = pi v / L (rad/s)")
            .draw()?;
        chart
            .configure_secondary_axes()
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_desc("f_b, first bridge frequency (Hz)")
            .y_desc("v, speed (m/s)")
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
        // Each line from the origin's side of the plot to where it leaves it, numbered there as
        // the CLI's `ridge` column numbers it; the numbers kept apart along the edge.
        let (px, py) = chart.plotting_area().get_pixel_range();
        let per_px_x = (x1 - x0) / f64::from((px.end - px.start).max(1));
        let per_px_y = (y1 - y0) / f64::from((py.end - py.start).max(1));
        let mut lines = Vec::new();
        for (i, c) in ratios.iter().enumerate() {
            let xa = x0.max(y0 / c.slope);
            let xb = x1.min(y1 / c.slope);
            if xa >= xb {
                continue;
            }
            chart.draw_series(LineSeries::new(
                [(xa, c.slope * xa), (xb, c.slope * xb)],
                RED.stroke_width(2),
            ))?;
            lines.push((i, (xb, c.slope * xb, xb >= x1)));
        }
        let exits: Vec<_> = lines.iter().map(|(_, e)| *e).collect();
        let at = label_positions(&exits, LABEL_GAP * per_px_y, 2.0 * LABEL_GAP * per_px_x, y0);
        for ((i, (_, _, right)), (x, y)) in lines.iter().zip(at) {
            // Inside the plot, just before the edge the line leaves by, above the line (or left
            // of it at the top), so that the number stands on the picture, not on its line.
            let (x, y, pos) = if *right {
                (
                    x - 4.0 * per_px_x,
                    y + 2.0 * per_px_y,
                    Pos::new(HPos::Right, VPos::Bottom),
                )
            } else {
                (
                    x - 6.0 * per_px_x,
                    y - 2.0 * per_px_y,
                    Pos::new(HPos::Right, VPos::Top),
                )
            };
            if y < y0 || x < x0 {
                continue;
            }
            chart.draw_series(std::iter::once(Text::new(
                format!("{}", i + 1),
                (x, y),
                ("sans-serif", 15)
                    .into_font()
                    .style(FontStyle::Bold)
                    .color(&RED)
                    .pos(pos),
            )))?;
        }
        // The key: each line's ratio and the critical speed it means per Hz of f_b.
        for (i, c) in ratios.iter().enumerate() {
            let (column, row) = ((i as u32) % 2, (i as u32) / 2);
            let [lo, hi] = c.omega_b_range;
            key_area.draw(&Text::new(
                format!(
                    "{}: FR_c = {:.4}, v_c = {:.2} m/s x f_b/Hz ({:.1}-{:.1} m/s here), {} maxima",
                    i + 1,
                    c.slope,
                    2.0 * c.slope * results.span,
                    speed(c.slope * lo),
                    speed(c.slope * hi),
                    c.maxima
                ),
                (
                    72 + (column * (SIZE.0 - 72) / 2) as i32,
                    (8 + row * KEY_ROW) as i32,
                ),
                ("sans-serif", 13).into_font().color(&RED),
            ))?;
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
            .y_desc(quantity(name))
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
        // The line numbered, its key with the critical speed per Hz: 2 FR_c L = 8 m/s.
        assert!(
            svg.contains("1: FR_c = 0.1000, v_c = 8.00 m/s x f_b/Hz"),
            "key missing"
        );
        assert!(svg.contains("v, speed (m/s)") && svg.contains("(Hz)"));
        assert!(svg.contains("DIF_u = max u / max u_static (-)"));
        assert!(svg.contains("<polyline") || svg.contains("<line"));
        assert!(fig5_svg(&results, "dif_strain").is_none());
    }

    #[test]
    fn line_numbers_are_pushed_apart_along_their_edge_and_keep_their_order() {
        // Three lines leave by the right edge 0.05 apart, two by the top 1 apart.
        let exits = [
            (40.0, 2.0, true),
            (40.0, 1.95, true),
            (40.0, 1.9, true),
            (30.0, 3.0, false),
            (29.0, 3.0, false),
        ];
        let at = label_positions(&exits, 0.1, 2.0, 0.0);
        assert_eq!(at[0], (40.0, 2.0));
        assert!(
            (at[1].1 - 1.9).abs() < 1e-12 && (at[2].1 - 1.8).abs() < 1e-12,
            "{at:?}"
        );
        assert_eq!((at[3], at[4]), ((30.0, 3.0), (28.0, 3.0)));
        // Near the floor the stack moves up instead: 1.85 at least, then 1.95, then 2.05.
        let at = label_positions(&exits[..3], 0.1, 2.0, 1.85);
        let ys: Vec<f64> = at.iter().map(|p| p.1).collect();
        for (y, want) in ys.iter().zip([2.05, 1.95, 1.85]) {
            assert!((y - want).abs() < 1e-12, "{ys:?}");
        }
    }
}
