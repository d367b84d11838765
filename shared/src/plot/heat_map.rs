//! The speed map as a picture (docs/statistics.md §1.4): per analysed output, the bands' total
//! indices ST (left panel) and first-order indices S1 (right panel) as cells over speed (m/s)
//! and road wavelength (m, on a log scale), with the lines `λ = v / f` of the vehicle's and the
//! bridge's modes that the bands excite (their `coverage.mode_speeds`), labelled by mode name.
//!
//! Written as SVG text by hand so that every cell carries its numbers: `data-output`,
//! `data-index` (`ST` or `S1`), `data-speed`, `data-band` and `data-value` (the results' value,
//! printed so that it reads back exactly), and a `<title>` that a viewer shows on hover.

use super::{colour, PlotError};
use crate::study::{GroupDescription, GroupKind, OutputResults, StudyResults};
use std::fmt::Write;

/// Size of the picture (px).
const SIZE: (f64, f64) = (1180.0, 600.0);
/// Each panel's plot area: left edges, top, width, height (px).
const PANELS: [f64; 2] = [80.0, 590.0];
const TOP: f64 = 70.0;
const WIDTH: f64 = 420.0;
const HEIGHT: f64 = 450.0;
/// The colour bar's left edge and width (px).
const BAR: (f64, f64) = (1100.0, 18.0);
/// The colour of the mode lines and their labels.
const LINE: &str = "#e8412c";

/// The file name (without `.svg`) of the heat map of each output of a study's speed map:
/// `speed_map_<output>`; none without a map.
pub fn heat_map_names(results: &StudyResults) -> Vec<String> {
    let Some(map) = &results.speed_map else {
        return Vec::new();
    };
    let mut outputs: Vec<&String> = map.speeds.iter().flat_map(|p| p.outputs.keys()).collect();
    outputs.sort();
    outputs.dedup();
    outputs
        .into_iter()
        .map(|o| format!("speed_map_{o}"))
        .collect()
}

/// The heat map `name` (`speed_map_<output>`) of a study's speed map, as SVG text; `None`
/// when the results have no such map or no speed has indices of that output yet.
pub fn heat_map_svg(results: &StudyResults, name: &str) -> Option<Result<String, PlotError>> {
    let output = name.strip_prefix("speed_map_")?;
    let map = results.speed_map.as_ref()?;
    let points: Vec<(f64, &OutputResults)> = map
        .speeds
        .iter()
        .filter_map(|p| p.outputs.get(output).map(|o| (p.speed, o)))
        .collect();
    if points.is_empty() {
        return None;
    }
    Some(Ok(draw(results, output, &points)))
}

/// The wavelengths `[lo, hi]` (m) band `g` covers at speed `v` (m/s): its own edges in metres
/// or cycles/m, or its temporal frequencies read as `v / f`; `None` for a group without edges.
fn wavelengths(g: &GroupDescription, v: f64) -> Option<(f64, f64)> {
    if let (Some(a), Some(b)) = (g.min_wavelength_m, g.max_wavelength_m) {
        return Some((a, b));
    }
    if let (Some(a), Some(b)) = (g.min_cycles_per_m, g.max_cycles_per_m) {
        return Some((1.0 / b, if a > 0.0 { 1.0 / a } else { 1e5 }));
    }
    match (g.min_hz, g.max_hz) {
        (Some(a), Some(b)) => Some((v / b, if a > 0.0 { v / a } else { 1e5 })),
        _ => None,
    }
}

/// Cell edges around increasing centres: midpoints, and half a neighbouring gap beyond each end
/// (a single centre: 5 % either side).
fn edges(centres: &[f64]) -> Vec<f64> {
    let n = centres.len();
    if n == 1 {
        return vec![0.95 * centres[0], 1.05 * centres[0]];
    }
    let mut e = vec![centres[0] - 0.5 * (centres[1] - centres[0])];
    e.extend(centres.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    e.push(centres[n - 1] + 0.5 * (centres[n - 1] - centres[n - 2]));
    e
}

/// Text safe inside an SVG element or attribute.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A number for an axis label: up to two decimals, trailing zeros dropped.
fn label(x: f64) -> String {
    let text = format!("{x:.2}");
    text.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A mode line: its label and frequency (Hz); modes within 1 % of each other share a line.
struct ModeLine {
    names: Vec<String>,
    frequency_hz: f64,
}

/// The distinct modes the study's bands excite somewhere in its speed range, lowest first.
fn mode_lines(results: &StudyResults) -> Vec<ModeLine> {
    let mut named: Vec<(String, f64)> = results
        .groups
        .iter()
        .filter_map(|g| g.coverage.as_ref())
        .flat_map(|c| c.mode_speeds.iter())
        .map(|m| (m.name.clone(), m.frequency_hz))
        .collect();
    named.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    named.dedup();
    let mut lines: Vec<ModeLine> = Vec::new();
    for (name, f) in named {
        match lines.last_mut() {
            Some(l) if (f - l.frequency_hz).abs() <= 0.01 * l.frequency_hz => {
                if !l.names.contains(&name) {
                    l.names.push(name);
                }
            }
            _ => lines.push(ModeLine {
                names: vec![name],
                frequency_hz: f,
            }),
        }
    }
    lines
}

fn draw(results: &StudyResults, output: &str, points: &[(f64, &OutputResults)]) -> String {
    let speeds: Vec<f64> = points.iter().map(|p| p.0).collect();
    let xe = edges(&speeds);
    let (x0, x1) = (xe[0], xe[xe.len() - 1]);
    let bands: Vec<&GroupDescription> = results
        .groups
        .iter()
        .filter(|g| g.kind == GroupKind::Band)
        .collect();
    // The wavelength axis: every band at every speed, on log2.
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for g in &bands {
        for &v in &speeds {
            if let Some((a, b)) = wavelengths(g, v) {
                lo = lo.min(a);
                hi = hi.max(b);
            }
        }
    }
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) {
        (lo, hi) = (1.0, 2.0);
    }
    let (y0, y1) = (lo.log2(), hi.log2());
    let px = |left: f64, v: f64| left + (v - x0) / (x1 - x0) * WIDTH;
    let py = |lambda: f64| TOP + HEIGHT - (lambda.log2() - y0) / (y1 - y0) * HEIGHT;
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" viewBox="0 0 {} {}" font-family="sans-serif">"#,
        SIZE.0, SIZE.1, SIZE.0, SIZE.1
    );
    s.push_str(r#"<rect width="100%" height="100%" fill="white"/>"#);
    let r = points[0].1.per_phase_set.len();
    let _ = write!(
        s,
        r#"<text x="{}" y="28" font-size="19" text-anchor="middle">{}: ST and S1 of each band at each speed (mean of {r} phase set{}); lines: lambda = v / f of the modes</text>"#,
        SIZE.0 / 2.0,
        escape(output),
        if r == 1 { "" } else { "s" }
    );
    let lines = mode_lines(results);
    for (panel, (&left, index)) in PANELS.iter().zip(["ST", "S1"]).enumerate() {
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" font-size="16" text-anchor="middle">{index}</text>"#,
            left + WIDTH / 2.0,
            TOP - 8.0
        );
        // Cells.
        for (k, (v, o)) in points.iter().enumerate() {
            for g in &bands {
                let Some((a, b)) = wavelengths(g, *v) else {
                    continue;
                };
                let Some(cell) = o.mean_of_ratios.groups.iter().find(|c| c.name == g.name) else {
                    continue;
                };
                let (value, conf) = match index {
                    "ST" => (cell.ST, cell.ST_conf),
                    _ => (cell.S1, cell.S1_conf),
                };
                let (xa, xb) = (px(left, xe[k]), px(left, xe[k + 1]));
                let (ya, yb) = (py(b), py(a));
                let c = colour::viridis(value);
                let _ = write!(
                    s,
                    r#"<rect class="cell" x="{xa:.2}" y="{ya:.2}" width="{:.2}" height="{:.2}" fill="rgb({},{},{})" data-output="{}" data-index="{index}" data-speed="{v}" data-band="{}" data-value="{value}"><title>{} at {} m/s: {index} = {value:.3} ± {conf:.3}</title></rect>"#,
                    xb - xa,
                    yb - ya,
                    c.0,
                    c.1,
                    c.2,
                    escape(output),
                    escape(&g.name),
                    escape(&g.name),
                    label(*v)
                );
            }
        }
        // Frame and axes.
        let _ = write!(
            s,
            r#"<rect x="{left}" y="{TOP}" width="{WIDTH}" height="{HEIGHT}" fill="none" stroke="black"/>"#
        );
        for &v in &speeds {
            let x = px(left, v);
            let _ = write!(
                s,
                r#"<line x1="{x:.2}" y1="{b}" x2="{x:.2}" y2="{:.2}" stroke="black"/><text x="{x:.2}" y="{:.2}" font-size="13" text-anchor="middle">{}</text>"#,
                TOP + HEIGHT + 5.0,
                TOP + HEIGHT + 20.0,
                label(v),
                b = TOP + HEIGHT
            );
        }
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" font-size="15" text-anchor="middle">speed v (m/s)</text>"#,
            left + WIDTH / 2.0,
            TOP + HEIGHT + 42.0
        );
        for e in (y0.floor() as i32)..=(y1.ceil() as i32) {
            let lambda = f64::from(e).exp2();
            if lambda < lo * 0.999 || lambda > hi * 1.001 {
                continue;
            }
            let y = py(lambda);
            let _ = write!(
                s,
                r#"<line x1="{:.2}" y1="{y:.2}" x2="{left}" y2="{y:.2}" stroke="black"/><text x="{:.2}" y="{:.2}" font-size="13" text-anchor="end">{}</text>"#,
                left - 5.0,
                left - 8.0,
                y + 4.0,
                label(lambda)
            );
        }
        let _ = write!(
            s,
            r#"<text transform="translate({:.2} {:.2}) rotate(-90)" font-size="15" text-anchor="middle">road wavelength (m)</text>"#,
            left - 50.0,
            TOP + HEIGHT / 2.0
        );
        // Mode lines lambda = v / f, where they cross the plot, labelled at their right end.
        for line in &lines {
            let f = line.frequency_hz;
            let path: Vec<(f64, f64)> = (0..=60)
                .map(|i| x0 + (x1 - x0) * f64::from(i) / 60.0)
                .filter(|v| (lo..=hi).contains(&(v / f)))
                .map(|v| (px(left, v), py(v / f)))
                .collect();
            let Some(&(xl, yl)) = path.last() else {
                continue;
            };
            let pts: Vec<String> = path.iter().map(|(x, y)| format!("{x:.2},{y:.2}")).collect();
            let text = format!("{} {} Hz", line.names.join(", "), label(f));
            let _ = write!(
                s,
                r#"<polyline class="mode" points="{}" fill="none" stroke="{LINE}" stroke-width="1.6" data-frequency-hz="{f}"><title>{}</title></polyline>"#,
                pts.join(" "),
                escape(&text)
            );
            // The label of the right panel only, to keep the left one readable.
            if panel == 1 {
                let _ = write!(
                    s,
                    r#"<text x="{:.2}" y="{:.2}" font-size="12" fill="{LINE}" text-anchor="end" stroke="white" stroke-width="3" paint-order="stroke">{}</text>"#,
                    xl - 2.0,
                    yl - 4.0,
                    escape(&text)
                );
            }
        }
    }
    // The colour bar, 0 to 1.
    let (bx, bw) = BAR;
    for i in 0..100 {
        let t = (f64::from(i) + 0.5) / 100.0;
        let c = colour::viridis(t);
        let _ = write!(
            s,
            r#"<rect x="{bx}" y="{:.2}" width="{bw}" height="{:.2}" fill="rgb({},{},{})"/>"#,
            TOP + HEIGHT * (1.0 - f64::from(i + 1) / 100.0),
            HEIGHT / 100.0 + 0.3,
            c.0,
            c.1,
            c.2
        );
    }
    for t in [0.0, 0.25, 0.5, 0.75, 1.0] {
        let _ = write!(
            s,
            r#"<text x="{:.2}" y="{:.2}" font-size="13">{}</text>"#,
            bx + bw + 5.0,
            TOP + HEIGHT * (1.0 - t) + 4.0,
            label(t)
        );
    }
    let _ = write!(
        s,
        r#"<text x="{:.2}" y="{}" font-size="13" text-anchor="middle">index</text>"#,
        bx + bw / 2.0,
        TOP - 8.0
    );
    s.push_str("</svg>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_edges_sit_between_the_speeds() {
        assert_eq!(edges(&[10.0, 20.0, 40.0]), [5.0, 15.0, 30.0, 50.0]);
        assert_eq!(edges(&[20.0]), [19.0, 21.0]);
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
        assert_eq!(
            (label(0.5), label(36.0), label(1.4104)),
            ("0.5".into(), "36".into(), "1.41".into())
        );
    }
}
