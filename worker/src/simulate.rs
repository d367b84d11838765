//! `vbi-worker simulate FILE`: one crossing described by a scenario file; prints its summary as
//! JSON, optionally writes the time histories (and the paper's Fig. 2 decomposition) as CSV.

use anyhow::{bail, Context};
use std::io::Write;
use std::path::PathBuf;
use vbi_shared::physics::{RoadInput, Simulator};
use vbi_shared::scenario::{bounds::SPEED, ScenarioDocument, SimulationScenario, Speed};

/// Flags of `vbi-worker simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario file (JSON; see examples/scenario-pirton-lane.json).
    pub file: PathBuf,
    /// Write the time histories (deflection, static deflection, strain, acceleration, axle forces,
    /// road under each tyre) to this CSV file.
    #[arg(long, value_name = "OUT.csv")]
    pub history: Option<PathBuf>,
    /// Write the Fig. 2 decomposition of the mid-span deflection (total, moving weight, deck
    /// source, road source) to this CSV file.
    #[arg(long, value_name = "OUT.csv")]
    pub decomposition: Option<PathBuf>,
    /// Use a measured road profile instead of the scenario's road: a CSV file of `x,r` rows
    /// (m from the bridge's left support, m upward), an optional header line.
    #[arg(long, value_name = "PROFILE.csv")]
    pub profile: Option<PathBuf>,
    /// Speed (m/s), overriding the scenario's `speed`.
    #[arg(long)]
    pub speed: Option<f64>,
}

/// Reads `x,r` rows of a measured profile.
fn read_profile(path: &PathBuf) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read profile {}", path.display()))?;
    let (mut x, mut r) = (Vec::new(), Vec::new());
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut cols = line.split([',', ';', '\t', ' ']).filter(|c| !c.is_empty());
        let (Some(a), Some(b)) = (cols.next(), cols.next()) else {
            bail!("{}:{}: expected two columns x,r", path.display(), n + 1);
        };
        match (a.parse::<f64>(), b.parse::<f64>()) {
            (Ok(a), Ok(b)) => {
                x.push(a);
                r.push(b);
            }
            _ if x.is_empty() => continue, // a header line
            _ => bail!(
                "{}:{}: `{line}` is not two numbers x,r",
                path.display(),
                n + 1
            ),
        }
    }
    Ok((x, r))
}

/// Runs `vbi-worker simulate`.
pub fn execute(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.file)
        .with_context(|| format!("cannot read scenario {}", args.file.display()))?;
    let mut value: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not valid JSON", args.file.display()))?;
    // Refuses duplicate keys, which serde_json resolves silently to the last.
    vbi_shared::validation::parse_json(&text)
        .map_err(|e| anyhow::anyhow!("invalid scenario {}:\n{e}", args.file.display()))?;
    if let Some(path) = &args.profile {
        let (x, r) = read_profile(path)?;
        let Some(obj) = value.as_object_mut() else {
            bail!("{}: a scenario must be a JSON object", args.file.display());
        };
        obj.insert(
            "road".into(),
            serde_json::json!({"profile": {"x": x, "r": r}}),
        );
    }
    let invalid = |e| anyhow::anyhow!("invalid scenario {}:\n{e}", args.file.display());
    let doc = ScenarioDocument::from_value(&value, "").map_err(invalid)?;
    let speed = match args.speed {
        Some(v) => Speed::new(v, "speed").map_err(invalid)?,
        None => match doc.speed {
            Some(v) => v,
            None => bail!(
                "{}: speed: required for a single simulation ({}); give it in the file or with \
                 --speed",
                args.file.display(),
                SPEED.describe()
            ),
        },
    };
    let scenario = SimulationScenario::new(doc.scenario, speed);
    let speed = speed.get();
    let sim = Simulator::new(&scenario)?;
    let summary = if let Some(path) = &args.history {
        let (summary, history) = sim.simulate_with_history(speed, RoadInput::Scenario)?;
        std::fs::write(path, history.to_csv())
            .with_context(|| format!("cannot write {}", path.display()))?;
        summary
    } else {
        sim.simulate(speed, RoadInput::Scenario)?
    };
    if let Some(path) = &args.decomposition {
        let d = sim.decompose(speed, RoadInput::Scenario)?;
        let mut csv = String::from("time_s,total_m,moving_weight_m,deck_source_m,road_source_m\n");
        for i in 0..d.time.len() {
            csv.push_str(&format!(
                "{},{},{},{},{}\n",
                d.time[i], d.total[i], d.moving_weight[i], d.deck_source[i], d.road_source[i]
            ));
        }
        std::fs::write(path, csv).with_context(|| format!("cannot write {}", path.display()))?;
    }
    let mut out = serde_json::to_value(&summary)?;
    if let (Some(obj), Some(note)) = (out.as_object_mut(), scenario.scenario().vehicle().note()) {
        obj.insert("note".into(), note.into());
    }
    // An error (e.g. a closed pipe), not a panic, when stdout goes away.
    writeln!(
        std::io::stdout().lock(),
        "{}",
        serde_json::to_string_pretty(&out)?
    )?;
    Ok(())
}
