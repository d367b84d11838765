//! `vbi-worker eigen FILE`: the undamped modes of a scenario's vehicle, or of each vehicle of
//! its traffic (frequency and dominant DOF of each) and the bridge's natural frequencies, with a beam bridge's mode shapes at its
//! mesh nodes and at its output sections (docs/physics.md §1.1, §5.2), as JSON or as a table.

use anyhow::Context;
use std::fmt::Write as _;
use std::io::Write;
use std::path::PathBuf;
use vbi_shared::physics::eigen::{self, BridgeMode, EigenReport, VehicleEigen};
use vbi_shared::scenario::ScenarioDocument;

/// Flags of `vbi-worker eigen`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario file (JSON); only its `vehicle` (or `traffic`) and `bridge` matter.
    pub file: PathBuf,
    /// Print tables for a person (the vehicle's modes; the bridge's frequencies and, on a beam
    /// bridge, each mode's shape at the output sections) instead of the JSON document.
    #[arg(long)]
    pub table: bool,
}

/// A beam bridge's output section: its name, position (m) and mesh node.
struct SectionAt {
    name: String,
    x: f64,
    node: usize,
}

/// Runs `vbi-worker eigen`.
pub fn execute(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.file)
        .with_context(|| format!("cannot read scenario {}", args.file.display()))?;
    let doc = ScenarioDocument::from_json_str(&text)
        .map_err(|e| anyhow::anyhow!("invalid scenario {}:\n{e}", args.file.display()))?;
    let report = eigen::report(&doc.scenario);
    let modes = eigen::beam_modes(&doc.scenario);
    let sections: Vec<SectionAt> = doc.scenario.bridge().beam().map_or(Vec::new(), |b| {
        b.sections()
            .iter()
            .map(|s| SectionAt {
                name: s.name.clone(),
                x: s.x,
                node: s.node,
            })
            .collect()
    });
    let text = if args.table {
        table(&report, modes.as_deref(), &sections)
    } else {
        json(&report, modes.as_deref(), &sections)?
    };
    writeln!(std::io::stdout().lock(), "{text}")?;
    Ok(())
}

/// The report as JSON: a beam bridge's modes with their shapes beside its frequencies, each
/// mode's shape at the output sections too.
fn json(
    report: &EigenReport,
    modes: Option<&[BridgeMode]>,
    sections: &[SectionAt],
) -> anyhow::Result<String> {
    let Some(modes) = modes else {
        return Ok(serde_json::to_string_pretty(report)?);
    };
    let mut value = serde_json::to_value(report)?;
    value["bridge"]["modes"] = serde_json::to_value(modes)?;
    for (j, mode) in modes.iter().enumerate() {
        value["bridge"]["modes"][j]["sections"] = sections
            .iter()
            .map(|s| serde_json::json!({"name": s.name, "x": s.x, "shape": mode.shape[s.node]}))
            .collect();
    }
    Ok(serde_json::to_string_pretty(&value)?)
}

/// The report as tables: the vehicle's modes (each vehicle's, with a traffic), then the
/// bridge's.
fn table(report: &EigenReport, modes: Option<&[BridgeMode]>, sections: &[SectionAt]) -> String {
    let mut out = String::new();
    let vehicles: Vec<(String, &VehicleEigen)> = if report.traffic.is_empty() {
        vec![("vehicle".into(), &report.vehicle)]
    } else {
        let n = report.traffic.len();
        (report.traffic.iter().enumerate())
            .map(|(i, v)| (format!("traffic vehicle {} of {n}", i + 1), v))
            .collect()
    };
    for (k, (title, vehicle)) in vehicles.iter().enumerate() {
        if k > 0 {
            out.push('\n');
        }
        let _ = writeln!(out, "{title}\nmode  f (Hz)    dominant DOF");
        for (j, m) in vehicle.modes.iter().enumerate() {
            let _ = writeln!(
                out,
                "{:>4}  {:>8.4}  {}",
                j + 1,
                m.frequency_hz,
                m.dominant_dof
            );
        }
    }
    out.push_str("\nbridge\n");
    let Some(modes) = modes else {
        out.push_str("mode  f (Hz)    (shape sin(j pi x / L))\n");
        for (j, f) in report.bridge.frequencies_hz.iter().enumerate() {
            let _ = writeln!(out, "{:>4}  {f:>8.4}", j + 1);
        }
        return out.trim_end().to_string();
    };
    out.push_str("mode  f (Hz)  ");
    for s in sections {
        let _ = write!(out, "  {:>12}", s.name);
    }
    out.push_str("\n              ");
    for s in sections {
        let _ = write!(out, "  {:>12}", format!("x = {:.2} m", s.x));
    }
    out.push('\n');
    for (j, m) in modes.iter().enumerate() {
        let _ = write!(out, "{:>4}  {:>8.4}", j + 1, m.frequency_hz);
        for s in sections {
            let _ = write!(out, "  {:>12.4}", m.shape[s.node]);
        }
        out.push('\n');
    }
    out.push_str(
        "\nshapes: deflection, scaled to unit largest magnitude over the mesh nodes (--json lists \
         every node)",
    );
    out
}
