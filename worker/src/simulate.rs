//! `vbi-worker simulate FILE`: one crossing described by a scenario file; prints its summary as
//! JSON, optionally writes the time histories (and the paper's Fig. 2 decomposition) as CSV and
//! their pictures as SVG.

use anyhow::{bail, Context};
use std::io::Write;
use std::path::PathBuf;
use vbi_shared::physics::recorder::TimeHistory;
use vbi_shared::physics::road::RoadPsd;
use vbi_shared::physics::{Decomposition, RoadInput, Simulator};
use vbi_shared::plot::{road, simulation};
use vbi_shared::scenario::{
    bounds::SPEED, Direction, Formulation, RoadSpec, ScenarioDocument, SimulationScenario, Speed,
};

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
    /// Use a measured road profile instead of the scenario's road surface: a CSV file of `x,r`
    /// rows (m from the bridge's left support, m upward), an optional header line. The
    /// scenario's road events (joints, steps, bumps) and its `envelope_length` stay, the
    /// events added to the measured profile (docs/physics.md §3).
    #[arg(long, value_name = "PROFILE.csv")]
    pub profile: Option<PathBuf>,
    /// Speed (m/s), overriding the scenario's `speed`.
    #[arg(long)]
    pub speed: Option<f64>,
    /// Draw the crossing into this directory (created if missing) as SVG: `deflection.svg`
    /// (with the quasi-static line), `strain.svg`, `acceleration.svg`, `tyre_forces.svg`,
    /// `decomposition.svg` (Fig. 2), on a beam bridge `sections_deflection.svg` and
    /// `sections_strain.svg` (every output section) and, on an uneven road, `road_profile.svg`
    /// and `road_periodogram.svg` (against the target PSD for a random road).
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
}

/// The target PSD of the road under the tyres at `speed` (m/s): a random road's, over the band
/// its harmonics cover (docs/physics.md §3); `None` for other roads.
fn road_target(spec: &RoadSpec, speed: f64) -> Option<road::RoadTarget> {
    let RoadSpec::Random(r) = spec else {
        return None;
    };
    let (lo, hi) = r.grid();
    let band = match r.formulation() {
        Formulation::Temporal => {
            let c = 2.0 * std::f64::consts::PI * speed;
            (lo / c, hi / c)
        }
        Formulation::Spatial => (lo, hi),
    };
    Some(road::RoadTarget {
        psd: RoadPsd {
            gd_n0: r.gd_n0(),
            waviness: r.waviness(),
        },
        band,
        envelope: r.envelope_length(),
    })
}

/// Writes the pictures of a crossing into `dir`; returns the files written.
fn write_plots(
    dir: &std::path::Path,
    scenario: &SimulationScenario,
    speed: f64,
    history: &TimeHistory,
    decomposition: Option<&Decomposition>,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut pictures = simulation::history_svgs(history)?;
    if let Some(d) = decomposition {
        pictures.push(("decomposition".into(), simulation::decomposition_svg(d)?));
    }
    let spec = scenario.scenario().road();
    // The road under the front tyre of the first vehicle, when it drives forward
    // (docs/physics.md §9).
    let first = scenario.scenario().traffic().first();
    let forward = first.is_none_or(|t| t.direction == Direction::Forward);
    let speed = first.map_or(speed, |t| t.speed.at(speed));
    if !matches!(spec, RoadSpec::Smooth) && forward {
        // The front axle starts `approach` before the left support (docs/physics.md §4).
        let start = -scenario.scenario().approach();
        let x: Vec<f64> = history.time.iter().map(|t| start + speed * t).collect();
        let r = &history.road[0];
        pictures.push(("road_profile".into(), road::profile_svg(&x, r)?));
        pictures.push((
            "road_periodogram".into(),
            road::periodogram_svg(&x, r, road_target(spec, speed).as_ref())?,
        ));
    }
    pictures
        .into_iter()
        .map(|(name, svg)| {
            let path = dir.join(format!("{name}.svg"));
            std::fs::write(&path, svg)
                .with_context(|| format!("cannot write {}", path.display()))?;
            Ok(path)
        })
        .collect()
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
        // The events belong to the bridge's approach and joints, not to the surface measured;
        // they keep the tyre window the scenario gives them (a step needs one).
        let mut road = serde_json::json!({"profile": {"x": x, "r": r}});
        for key in ["events", "envelope_length"] {
            if let Some(v) = obj.get("road").and_then(|old| old.get(key)) {
                road[key] = v.clone();
            }
        }
        obj.insert("road".into(), road);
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
    // The Fig. 2 decomposition is of one vehicle: a traffic's plots go without it.
    let one_vehicle = scenario.scenario().traffic().is_empty();
    let decomposition = match (args.plot.is_some() && one_vehicle) || args.decomposition.is_some() {
        true => Some(sim.decompose(speed, RoadInput::Scenario)?),
        false => None,
    };
    let summary = if args.history.is_some() || args.plot.is_some() {
        let (summary, history) = sim.simulate_with_history(speed, RoadInput::Scenario)?;
        if let Some(path) = &args.history {
            std::fs::write(path, history.to_csv())
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        if let Some(dir) = &args.plot {
            for path in write_plots(dir, &scenario, speed, &history, decomposition.as_ref())? {
                eprintln!("wrote {}", path.display());
            }
        }
        summary
    } else {
        sim.simulate(speed, RoadInput::Scenario)?
    };
    if let (Some(path), Some(d)) = (&args.decomposition, &decomposition) {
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

#[cfg(test)]
mod tests {
    use super::*;

    const SCENARIO: &str = include_str!("../../examples/scenario-pirton-lane.json");

    /// The scenario `value` at its own speed, prepared.
    fn prepared(value: &serde_json::Value) -> (SimulationScenario, f64, Simulator) {
        let doc = ScenarioDocument::from_value(value, "").unwrap();
        let speed = doc.speed.unwrap();
        let scenario = SimulationScenario::new(doc.scenario, speed);
        let sim = Simulator::new(&scenario).unwrap();
        (scenario, speed.get(), sim)
    }

    fn plot_names(dir: &std::path::Path, value: &serde_json::Value) -> (Vec<String>, usize) {
        let (scenario, speed, sim) = prepared(value);
        let (_, history) = sim
            .simulate_with_history(speed, RoadInput::Scenario)
            .unwrap();
        let d = sim.decompose(speed, RoadInput::Scenario).unwrap();
        let written = write_plots(dir, &scenario, speed, &history, Some(&d)).unwrap();
        let names = written
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        (names, history.time.len())
    }

    #[test]
    fn a_random_road_s_target_band_is_its_temporal_grid_seen_at_the_speed() {
        let (scenario, speed, _) = prepared(&serde_json::from_str(SCENARIO).unwrap());
        let t = road_target(scenario.scenario().road(), speed).unwrap();
        let c = 2.0 * std::f64::consts::PI * 25.0;
        assert!((t.band.0 - 1.74 / c).abs() < 1e-15 && (t.band.1 - 75.54 / c).abs() < 1e-15);
        assert_eq!(t.envelope, 0.24);
        // Class A: G_d(n_0) = 16e-6 m³ (ISO 8608), waviness 2.
        assert_eq!((t.psd.gd_n0, t.psd.waviness), (16e-6, 2.0));
    }

    #[test]
    fn plot_writes_every_picture_of_the_crossing_and_the_road_s_only_when_uneven() {
        let dir = tempfile::tempdir().unwrap();
        let mut value: serde_json::Value = serde_json::from_str(SCENARIO).unwrap();
        let (names, samples) = plot_names(&dir.path().join("rough"), &value);
        assert_eq!(
            names,
            [
                "deflection.svg",
                "strain.svg",
                "acceleration.svg",
                "tyre_forces.svg",
                "decomposition.svg",
                "road_profile.svg",
                "road_periodogram.svg"
            ]
        );
        // Each sample of the history is a point of the deflection's curve in the file.
        let svg = std::fs::read_to_string(dir.path().join("rough/deflection.svg")).unwrap();
        let longest = svg
            .split("points=\"")
            .skip(1)
            .map(|p| p[..p.find('"').unwrap()].split_whitespace().count())
            .max()
            .unwrap();
        assert_eq!(longest, samples);
        value.as_object_mut().unwrap().remove("road");
        let (names, _) = plot_names(&dir.path().join("smooth"), &value);
        assert_eq!(names.len(), 5, "{names:?}");
        assert!(!dir.path().join("smooth/road_profile.svg").exists());
    }
}
