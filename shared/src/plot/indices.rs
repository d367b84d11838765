//! Pictures of a sensitivity study (docs/statistics.md §4, §5): per output, the first-order and
//! total indices of every group as bars (the mean over phase sets), their intervals over phase
//! sets as error bars (docs/statistics.md §4.1), the spread over roads as a box (quartiles) with
//! whiskers (range) beside each bar, and each phase set's own indices as points. A study of
//! variants puts its variants side by side in every group.

use super::{colour, PlotError};
use crate::study::{OutputResults, StudyResults};
use plotters::prelude::*;

/// Size of a picture (px).
const SIZE: (u32, u32) = (1100, 620);

/// The file name (without `.svg`) of the indices picture of each output with indices:
/// `indices_<output>`, e.g. `indices_dif_strain`.
pub fn index_plot_names(results: &StudyResults) -> Vec<String> {
    let outputs = match &results.variants {
        Some(variants) => variants
            .first()
            .map(|v| v.results.outputs.keys().cloned().collect())
            .unwrap_or_default(),
        None => results.outputs.keys().cloned().collect::<Vec<_>>(),
    };
    outputs
        .into_iter()
        .map(|o| format!("indices_{o}"))
        .collect()
}

/// The indices picture `name` (`indices_<output>`) of a study's results, as SVG text; `None`
/// when the results have no such output.
pub fn indices_svg(results: &StudyResults, name: &str) -> Option<Result<String, PlotError>> {
    let output = name.strip_prefix("indices_")?;
    let series: Vec<(String, &OutputResults)> = match &results.variants {
        Some(variants) => variants
            .iter()
            .map(|v| {
                let value = v.value.as_str().map_or(v.value.to_string(), str::to_string);
                v.results
                    .outputs
                    .get(output)
                    .map(|o| (format!("{} = {value}", v.field), o))
            })
            .collect::<Option<_>>()?,
        None => vec![(String::new(), results.outputs.get(output)?)],
    };
    if series.is_empty() {
        return None;
    }
    Some(draw(results, output, &series).map_err(|e| PlotError(e.to_string())))
}

/// One bar: its centre's offset within a group, width, colour.
struct Slot {
    offset: f64,
    width: f64,
    colour: RGBColor,
}

fn draw(
    results: &StudyResults,
    output: &str,
    series: &[(String, &OutputResults)],
) -> Result<String, Box<dyn std::error::Error>> {
    let names: Vec<&str> = series[0]
        .1
        .mean_of_ratios
        .groups
        .iter()
        .map(|g| g.name.as_str())
        .collect();
    let groups = names.len();
    // Value range: every bar, interval and point, and at least [0, 1].
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for (_, o) in series {
        for g in &o.mean_of_ratios.groups {
            lo = lo.min(g.S1 - g.S1_conf).min(g.ST - g.ST_conf);
            hi = hi.max(g.S1 + g.S1_conf).max(g.ST + g.ST_conf);
        }
        for g in &o.mean_of_ratios.groups {
            for spread in [g.S1_spread, g.ST_spread].into_iter().flatten() {
                lo = lo.min(spread.min);
                hi = hi.max(spread.max);
            }
        }
        for p in &o.per_phase_set {
            for g in &p.indices.groups {
                lo = lo.min(g.S1).min(g.ST);
                hi = hi.max(g.S1).max(g.ST);
            }
        }
    }
    // Noisy estimates of small studies can reach far outside [0, 1]: the axis stops at
    // [-0.5, 1.5] and what lies beyond is drawn at its edge.
    let (lo, hi) = (lo.max(-0.5), hi.min(1.5));
    let clip = |v: f64| v.clamp(lo, hi);
    // Room below the bars for the group names.
    let label_room = 0.08 * (hi - lo);
    let (y0, y1) = (lo - 1.5 * label_room, hi + 0.05 * (hi - lo));
    // Per group: one S1 and one ST bar per series, in 80 % of the group's width.
    let bars = 2 * series.len();
    let width = 0.8 / bars as f64;
    let slot = |s: usize, total: bool| {
        let i = 2 * s + usize::from(total);
        let t = if series.len() == 1 {
            0.35
        } else {
            s as f64 / (series.len() - 1) as f64 * 0.8
        };
        let base = colour::viridis(t);
        Slot {
            offset: 0.1 + (i as f64 + 0.5) * width,
            width: 0.9 * width,
            colour: if total { base } else { lighten(base) },
        }
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let r = series[0].1.per_phase_set.len();
        let title = format!(
            "{output}: S1 (light), ST (dark), mean of {r} phase set{} with {} % intervals {}; \
             box: quartiles and range over roads; points: each set",
            if r == 1 { "" } else { "s" },
            (100.0 * results.conf_level).round(),
            if r == 1 {
                "within the set (no road interval)"
            } else {
                "over roads"
            }
        );
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 17))
            .margin(12)
            .x_label_area_size(10)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..groups as f64, y0..y1)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .disable_x_axis()
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .y_desc("Sobol' index")
            .draw()?;
        chart.draw_series(std::iter::once(PathElement::new(
            [(0.0, 0.0), (groups as f64, 0.0)],
            BLACK.stroke_width(1),
        )))?;
        for (g, name) in names.iter().enumerate() {
            chart.draw_series(std::iter::once(Text::new(
                (*name).to_string(),
                (g as f64 + 0.08, lo - 0.5 * label_room),
                ("sans-serif", if groups > 10 { 11 } else { 14 }),
            )))?;
        }
        for (s, (label, o)) in series.iter().enumerate() {
            for total in [false, true] {
                let sl = slot(s, total);
                let colour = sl.colour;
                let value = |i: &crate::sensitivity::report::GroupIndices| {
                    if total {
                        (i.ST, i.ST_conf)
                    } else {
                        (i.S1, i.S1_conf)
                    }
                };
                let what = if total { "ST" } else { "S1" };
                let legend = if label.is_empty() {
                    what.to_string()
                } else {
                    format!("{what}, {label}")
                };
                chart
                    .draw_series(o.mean_of_ratios.groups.iter().enumerate().map(|(g, i)| {
                        let x = g as f64 + sl.offset;
                        let v = clip(value(i).0);
                        Rectangle::new(
                            [(x - 0.5 * sl.width, 0.0), (x + 0.5 * sl.width, v)],
                            colour.filled(),
                        )
                    }))?
                    .label(legend)
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled())
                    });
                // Intervals: a line with caps.
                chart.draw_series(o.mean_of_ratios.groups.iter().enumerate().map(|(g, i)| {
                    let x = g as f64 + sl.offset;
                    let (v, c) = value(i);
                    let (a, b) = (clip(v - c), clip(v + c));
                    let cap = 0.3 * sl.width;
                    PathElement::new(
                        [
                            (x - cap, a),
                            (x + cap, a),
                            (x, a),
                            (x, b),
                            (x - cap, b),
                            (x + cap, b),
                        ],
                        BLACK.stroke_width(1),
                    )
                }))?;
                // The spread over roads: a box from q1 to q3 and whiskers to the range, at the
                // bar's right edge.
                let spread = |i: &crate::sensitivity::report::GroupIndices| {
                    if total {
                        i.ST_spread
                    } else {
                        i.S1_spread
                    }
                };
                let boxes = o.mean_of_ratios.groups.iter().enumerate();
                chart.draw_series(boxes.filter_map(|(g, i)| {
                    let s = spread(i)?;
                    let x = g as f64 + sl.offset + 0.5 * sl.width;
                    let half = 0.12 * sl.width;
                    Some(Rectangle::new(
                        [(x - half, clip(s.q1)), (x + half, clip(s.q3))],
                        BLACK.stroke_width(1),
                    ))
                }))?;
                let whiskers = o.mean_of_ratios.groups.iter().enumerate();
                chart.draw_series(whiskers.flat_map(|(g, i)| {
                    let x = g as f64 + sl.offset + 0.5 * sl.width;
                    spread(i).into_iter().flat_map(move |s| {
                        [(s.min, s.q1), (s.q3, s.max)].map(|(a, b)| {
                            PathElement::new([(x, clip(a)), (x, clip(b))], BLACK.stroke_width(1))
                        })
                    })
                }))?;
                // Each phase set's own value.
                chart.draw_series(o.per_phase_set.iter().flat_map(|p| {
                    p.indices.groups.iter().enumerate().map(move |(g, i)| {
                        let v = clip(value(i).0);
                        Circle::new((g as f64 + sl.offset, v), 3, BLACK.stroke_width(1))
                    })
                }))?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()?;
        root.present()?;
    }
    Ok(svg)
}

/// `c` mixed halfway to white: the first-order bar beside its total's.
fn lighten(c: RGBColor) -> RGBColor {
    let mix = |v: u8| ((u16::from(v) + 255) / 2) as u8;
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::Study;
    use std::ops::ControlFlow;

    fn results(def: serde_json::Value) -> StudyResults {
        let s = Study::from_value(&def).unwrap();
        let outputs: Vec<_> = s
            .plan(64)
            .iter()
            .map(|b| {
                s.evaluate(b, &mut |_| ControlFlow::Continue(()))
                    .unwrap()
                    .unwrap()
            })
            .collect();
        s.aggregate(&outputs).unwrap()
    }

    #[test]
    fn bars_intervals_and_one_point_per_phase_set_and_group() {
        let r = results(
            serde_json::json!({"name": "ishigami", "model": {"kind": "ishigami"},
            "samples": 64, "phase_sets": 3, "seed": 1, "resamples": 20}),
        );
        assert_eq!(index_plot_names(&r), ["indices_y"]);
        let svg = indices_svg(&r, "indices_y").unwrap().unwrap();
        assert!(svg.starts_with("<svg"));
        // 3 groups x (S1, ST) x 3 phase sets.
        assert_eq!(svg.matches("<circle").count(), 18);
        let texts: Vec<&str> = svg
            .split("<text")
            .skip(1)
            .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim()))
            .collect();
        for name in ["x1", "x2", "x3", "S1", "ST"] {
            assert!(texts.contains(&name), "{name} missing from {texts:?}");
        }
        // 6 bars + 6 boxes of the spread over roads + 2 legend keys, and the background.
        assert!(svg.matches("<rect").count() >= 6 + 6 + 2, "{svg}");
        assert!(svg.contains("over roads"), "{svg}");
        assert!(indices_svg(&r, "indices_z").is_none());
        assert!(indices_svg(&r, "y").is_none());
    }
}
