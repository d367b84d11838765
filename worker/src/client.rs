//! The user's side of the API (docs/service.md §2): `vbi-worker submit FILE [--wait]`,
//! `status ID`, `results ID`, `export ID`, `cancel ID`, `list`, with the client token from the
//! environment or a file. `submit --wait` shows a progress bar (runs, rate, ETA, as the server measures
//! them) until the study finishes, then prints its results in the chosen format.

use crate::connection::{Endpoint, Role};
use crate::format::{pretty, render, warnings, Format};
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::Value;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vbi_shared::api::{StudyList, StudyState, StudyStatus};

/// The client commands.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Submit a study file; with --wait, follow it to the end and print its results.
    Submit {
        /// Study definition (JSON).
        file: PathBuf,
        /// Wait until the study finishes, showing its progress, then print its results.
        #[arg(long)]
        wait: bool,
        /// How to print the results (with --wait).
        #[arg(long, value_enum, default_value_t = Format::Json)]
        format: Format,
        /// The Idempotency-Key of the submission: resubmitting with the same key returns the
        /// first study instead of queueing a second.
        #[arg(long)]
        idempotency_key: Option<String>,
    },
    /// Print a study's status (state, progress, convergence) as JSON.
    Status {
        /// The study's id.
        id: String,
    },
    /// Print a study's results (partial while it runs).
    Results {
        /// The study's id.
        id: String,
        /// How to print them.
        #[arg(long, value_enum, default_value_t = Format::Json)]
        format: Format,
    },
    /// Download a study's export in SALib's layout (every input, one column per group, or the
    /// outputs alone), streamed to a file or standard output; its size is said first.
    Export {
        /// The study's id.
        id: String,
        /// `json`: the SalibExport document; `csv`: one line per run.
        #[arg(long, value_enum, default_value_t = ExportFormat::Json)]
        format: ExportFormat,
        /// Which inputs: `all` (every run's every input: Table IV's are hundreds of MB),
        /// `groups` (one column per group) or `none` (the outputs alone, all SALib needs).
        #[arg(long, value_enum, default_value_t = ExportInputs::All)]
        inputs: ExportInputs,
        /// Write the export to this file instead of standard output.
        #[arg(long, short)]
        output: Option<PathBuf>,
        /// Only print the export's size (bytes before compression, estimated by the server
        /// from one phase set) and download nothing.
        #[arg(long)]
        size: bool,
    },
    /// Cancel a study.
    Cancel {
        /// The study's id.
        id: String,
    },
    /// List the studies, newest first: id, state, percent done, name.
    List,
}

/// Runs a client command against `remote`.
pub fn execute(command: Command, remote: &Endpoint) -> anyhow::Result<()> {
    let api = Api::new(remote)?;
    match command {
        Command::Submit {
            file,
            wait,
            format,
            idempotency_key,
            ..
        } => {
            let text = std::fs::read_to_string(&file)
                .with_context(|| format!("cannot read study file {}", file.display()))?;
            let answer = api.submit(&text, idempotency_key.as_deref())?;
            if !wait {
                return print(&pretty(&answer));
            }
            let status: Value = serde_json::from_str(&answer)?;
            let id = status["id"].as_str().unwrap_or_default().to_string();
            eprintln!("study {id} submitted");
            let last = follow(&api, &id)?;
            match last.state {
                StudyState::Succeeded => results(&api, &id, format),
                state => anyhow::bail!(
                    "study {id} {}: {}",
                    state.as_str(),
                    last.error.as_deref().unwrap_or("no results")
                ),
            }
        }
        Command::Status { id, .. } => print(&pretty(&api.status(&id)?)),
        Command::Results { id, format, .. } => results(&api, &id, format),
        Command::Export {
            id,
            format,
            inputs,
            output,
            size,
        } => {
            let query = format!("format={}&inputs={}", format.as_str(), inputs.as_str());
            let bytes = api.export_size(&id, &query)?;
            if size {
                return print(&format!("{bytes} bytes ({})", size_words(bytes)));
            }
            eprintln!(
                "export of study {id} ({query}): about {} before compression",
                size_words(bytes)
            );
            let mut body = api.export(&id, &query)?;
            let written = match output {
                Some(path) => {
                    let mut file = std::fs::File::create(&path)
                        .with_context(|| format!("cannot create {}", path.display()))?;
                    std::io::copy(&mut body, &mut file)
                        .with_context(|| format!("writing {}", path.display()))?
                }
                None => std::io::copy(&mut body, &mut std::io::stdout().lock())?,
            };
            eprintln!("{written} bytes written");
            Ok(())
        }
        Command::Cancel { id, .. } => print(&pretty(&api.cancel(&id)?)),
        Command::List => {
            let list: StudyList =
                serde_json::from_str(&api.list()?).context("the server's list of studies")?;
            let mut out = String::new();
            for s in &list.studies {
                out.push_str(&format!(
                    "{}  {:<10}  {:>5.1} %  {}\n",
                    s.id,
                    s.state.as_str(),
                    s.progress.percent,
                    s.name
                ));
            }
            print(&out)
        }
    }
}

/// Prints a study's results in `format`: JSON as the server wrote it, a table with its warnings
/// under it, or CSV with its warnings on stderr (so that stdout stays one table).
fn results(api: &Api, id: &str, format: Format) -> anyhow::Result<()> {
    let text = api.results(id)?;
    if format == Format::Json {
        return print(&pretty(&text));
    }
    let results: Value = serde_json::from_str(&text).context("the server's results")?;
    if format == Format::Csv {
        for w in warnings(&results) {
            eprintln!("warning: {w}");
        }
    }
    print(&render(&results, format)?)
}

/// The layouts of `vbi-worker export` (the server's `format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// The SalibExport document.
    Json,
    /// One line per run.
    Csv,
}

impl ExportFormat {
    /// The query value.
    fn as_str(self) -> &'static str {
        match self {
            Self::Json => "json",
            Self::Csv => "csv",
        }
    }
}

/// The inputs `vbi-worker export` asks for (the server's `inputs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportInputs {
    /// Every input of every run.
    All,
    /// One column per group.
    Groups,
    /// None: the outputs alone.
    None,
}

impl ExportInputs {
    /// The query value.
    fn as_str(self) -> &'static str {
        match self {
            Self::All => "all",
            Self::Groups => "groups",
            Self::None => "none",
        }
    }
}

/// A size in bytes in words: `812 B`, `3.4 kB`, `846.2 MB`, `1.2 GB` (powers of 1000).
fn size_words(bytes: u64) -> String {
    let b = bytes as f64;
    match bytes {
        0..1_000 => format!("{bytes} B"),
        1_000..1_000_000 => format!("{:.1} kB", b / 1e3),
        1_000_000..1_000_000_000 => format!("{:.1} MB", b / 1e6),
        _ => format!("{:.1} GB", b / 1e9),
    }
}

/// How often `--wait` asks for the status.
const POLL: Duration = Duration::from_millis(500);

/// How often `--wait` writes a progress line when stderr is not a terminal (a log, a pipe).
const LOG_EVERY: Duration = Duration::from_secs(10);

/// Polls a study until it finishes; its progress on stderr, as a bar when stderr is a terminal
/// and as a line every [`LOG_EVERY`] otherwise. Its last status.
fn follow(api: &Api, id: &str) -> anyhow::Result<StudyStatus> {
    let terminal = std::io::stderr().is_terminal();
    let bar = if terminal {
        let bar = ProgressBar::new(0);
        if let Ok(style) = ProgressStyle::with_template("{wide_bar} {pos}/{len} runs  {msg}") {
            bar.set_style(style);
        }
        bar
    } else {
        ProgressBar::hidden()
    };
    let mut logged: Option<Instant> = None;
    loop {
        let status: StudyStatus =
            serde_json::from_str(&api.status(id)?).context("the server's study status")?;
        let progress = &status.progress;
        bar.set_length(progress.runs_total);
        bar.set_position(progress.runs_done);
        bar.set_message(progress_words(&status));
        let finished = status.state.is_finished();
        if !terminal && (finished || logged.is_none_or(|t| t.elapsed() >= LOG_EVERY)) {
            eprintln!(
                "study {id}: {}/{} runs ({:.1} %)  {}",
                progress.runs_done,
                progress.runs_total,
                progress.percent,
                progress_words(&status)
            );
            logged = Some(Instant::now());
        }
        if finished {
            bar.finish_and_clear();
            return Ok(status);
        }
        std::thread::sleep(POLL);
    }
}

/// The rate, ETA and state of a study in words: no rate nor ETA before the server knows them
/// (not `0 runs/s  ETA -`), and a pending study that has done runs already counts as running.
fn progress_words(status: &StudyStatus) -> String {
    let p = &status.progress;
    let state = match status.state {
        StudyState::Pending if p.runs_done > 0 => "running",
        StudyState::Pending => "pending: waiting for a worker",
        state => state.as_str(),
    };
    if status.state.is_finished() {
        return state.to_string();
    }
    let rate = if p.runs_per_second > 0.0 {
        format!("{:.0} runs/s", p.runs_per_second)
    } else if p.runs_done > 0 {
        "measuring the rate".to_string()
    } else {
        String::new()
    };
    let eta = p.eta_seconds.map(|s| format!("ETA {}", eta_words(s)));
    [rate, eta.unwrap_or_default(), state.to_string()]
        .into_iter()
        .filter(|w| !w.is_empty())
        .collect::<Vec<_>>()
        .join("  ")
}

/// A duration in seconds as `42 s`, `3 min 05 s` or `1 h 02 min`.
fn eta_words(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, s % 3600 / 60),
    }
}

/// Prints `text` on stdout, ending in exactly one line break.
fn print(text: &str) -> anyhow::Result<()> {
    crate::study::print_json(text.trim_end())
}

/// The client's connection: a blocking agent, the base URL and the token.
struct Api {
    agent: ureq::Agent,
    base: String,
    authorization: Option<String>,
}

impl Api {
    fn new(remote: &Endpoint) -> anyhow::Result<Api> {
        let token = remote.token(Role::Client)?;
        Ok(Api {
            agent: crate::connection::agent(),
            base: crate::connection::base_url(&remote.server)?,
            authorization: token.map(|t| format!("Bearer {t}")),
        })
    }

    fn request(&self, method: &str, path: &str) -> ureq::Request {
        let request = self.agent.request(method, &format!("{}{path}", self.base));
        match &self.authorization {
            Some(auth) => request.set("Authorization", auth),
            None => request,
        }
    }

    fn submit(&self, definition: &str, key: Option<&str>) -> anyhow::Result<String> {
        let mut request = self
            .request("POST", "/v1/studies")
            .set("Content-Type", "application/json");
        if let Some(key) = key {
            request = request.set("Idempotency-Key", key);
        }
        answer(request.send_string(definition))
    }

    fn status(&self, id: &str) -> anyhow::Result<String> {
        answer(self.request("GET", &format!("/v1/studies/{id}")).call())
    }

    fn results(&self, id: &str) -> anyhow::Result<String> {
        answer(
            self.request("GET", &format!("/v1/studies/{id}/results"))
                .call(),
        )
    }

    /// The export's size before compression, from the `Vbi-Export-Size-Estimate` of a `HEAD`.
    fn export_size(&self, id: &str, query: &str) -> anyhow::Result<u64> {
        let path = format!("/v1/studies/{id}/export?{query}");
        let response = match self.request("HEAD", &path).call() {
            Ok(r) => r,
            // A HEAD answer has no body: the refusal's problem comes with a GET's.
            Err(ureq::Error::Status(..)) => {
                return Err(match self.request("GET", &path).call() {
                    Ok(_) => anyhow::anyhow!("the server refused HEAD {path} but not GET"),
                    Err(e) => refusal(e),
                })
            }
            Err(e) => return Err(refusal(e)),
        };
        response
            .header("vbi-export-size-estimate")
            .and_then(|v| v.parse().ok())
            .with_context(|| format!("HEAD {path} gave no Vbi-Export-Size-Estimate"))
    }

    /// The export's body as it streams (not compressed: read as it comes).
    fn export(&self, id: &str, query: &str) -> anyhow::Result<impl std::io::Read + Send> {
        let path = format!("/v1/studies/{id}/export?{query}");
        self.request("GET", &path)
            .call()
            .map(ureq::Response::into_reader)
            .map_err(refusal)
    }

    fn cancel(&self, id: &str) -> anyhow::Result<String> {
        answer(
            self.request("POST", &format!("/v1/studies/{id}/cancel"))
                .send_string(""),
        )
    }

    fn list(&self) -> anyhow::Result<String> {
        answer(self.request("GET", "/v1/studies?page_size=100").call())
    }
}

/// The JSON text of a successful answer, as the server wrote it; for a refusal, its problem as
/// [`refusal`] says it.
fn answer(response: Result<ureq::Response, ureq::Error>) -> anyhow::Result<String> {
    match response {
        Ok(r) => Ok(r.into_string()?),
        Err(e) => Err(refusal(e)),
    }
}

/// A refusal's problem (title, detail and every field error) or why the server could not be
/// reached, as an error a person can act on.
fn refusal(error: ureq::Error) -> anyhow::Error {
    match error {
        ureq::Error::Status(code, r) => {
            let text = r.into_string().unwrap_or_default();
            let Ok(problem) = serde_json::from_str::<Value>(&text) else {
                return anyhow::anyhow!("the server answered {code}: {text}");
            };
            let mut message = format!(
                "the server answered {code} {}: {}",
                problem["title"].as_str().unwrap_or_default(),
                problem["detail"].as_str().unwrap_or_default()
            );
            for e in problem["errors"].as_array().into_iter().flatten() {
                message.push_str(&format!(
                    "\n  {}: {}",
                    e["field"].as_str().unwrap_or_default(),
                    e["message"].as_str().unwrap_or_default()
                ));
            }
            anyhow::anyhow!(message)
        }
        ureq::Error::Transport(t) => anyhow::anyhow!("cannot reach the server: {t}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(state: &str, done: u64, rate: f64, eta: Option<f64>) -> StudyStatus {
        serde_json::from_value(
            serde_json::json!({"id": "0190e2a4-8f43-7cc2-a0a5-5d2c1b7f8e11",
            "name": "t", "state": state, "created_at": "2026-12-20T18:00:00Z",
            "convergence": {"status": "pending"}, "definition": {},
            "progress": {"batches": {"queued": 1, "leased": 0, "done": 0, "failed": 0,
                "cancelled": 0}, "runs_done": done, "runs_cancelled": 0, "runs_total": 100,
                "percent": done as f64, "runs_per_second": rate, "eta_seconds": eta,
                "active_workers": 1}}),
        )
        .unwrap()
    }

    #[test]
    fn progress_says_what_is_known_and_never_zero_runs_per_second() {
        assert_eq!(
            progress_words(&status("pending", 0, 0.0, None)),
            "pending: waiting for a worker"
        );
        assert_eq!(
            progress_words(&status("pending", 12, 0.0, None)),
            "measuring the rate  running"
        );
        assert_eq!(
            progress_words(&status("running", 40, 52.4, Some(185.0))),
            "52 runs/s  ETA 3 min 05 s  running"
        );
        assert_eq!(
            progress_words(&status("succeeded", 100, 50.0, None)),
            "succeeded"
        );
        assert_eq!(eta_words(7300.0), "2 h 01 min");
    }

    #[test]
    fn sizes_are_said_in_powers_of_a_thousand() {
        assert_eq!(size_words(812), "812 B");
        assert_eq!(size_words(3_449), "3.4 kB");
        assert_eq!(size_words(846_204_000), "846.2 MB");
        assert_eq!(size_words(1_240_000_000), "1.2 GB");
    }
}
