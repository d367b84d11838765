//! The user's side of the API (docs/service.md §2): `vbi-worker submit FILE [--wait]`,
//! `status ID`, `results ID`, `cancel ID`, `list`, with the client token from the environment
//! or a file. `submit --wait` shows a progress bar (runs, rate, ETA, as the server measures
//! them) until the study finishes, then prints its results in the chosen format.

use crate::format::{render, Format};
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::Value;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Duration;
use vbi_shared::api::{StudyList, StudyState, StudyStatus};

/// Where the server is and how to authenticate: the flags every client command takes.
#[derive(Debug, clap::Args)]
pub struct Connection {
    /// URL of the vbi-server (http or https).
    #[arg(long, env = "VBI_SERVER", default_value = "http://127.0.0.1:8080")]
    pub server: String,
    /// The server's client token (sent as `Authorization: Bearer ...`).
    #[arg(long, env = "VBI_CLIENT_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// File holding the client token (first line), instead of --token.
    #[arg(long, env = "VBI_CLIENT_TOKEN_FILE", conflicts_with = "token")]
    pub token_file: Option<PathBuf>,
}

/// The client commands.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Submit a study file; with --wait, follow it to the end and print its results.
    Submit {
        #[command(flatten)]
        connection: Connection,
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
        #[command(flatten)]
        connection: Connection,
        /// The study's id.
        id: String,
    },
    /// Print a study's results (partial while it runs).
    Results {
        #[command(flatten)]
        connection: Connection,
        /// The study's id.
        id: String,
        /// How to print them.
        #[arg(long, value_enum, default_value_t = Format::Json)]
        format: Format,
    },
    /// Cancel a study.
    Cancel {
        #[command(flatten)]
        connection: Connection,
        /// The study's id.
        id: String,
    },
    /// List the studies, newest first: id, state, percent done, name.
    List {
        #[command(flatten)]
        connection: Connection,
    },
}

impl Command {
    fn connection(&self) -> &Connection {
        match self {
            Command::Submit { connection, .. }
            | Command::Status { connection, .. }
            | Command::Results { connection, .. }
            | Command::Cancel { connection, .. }
            | Command::List { connection } => connection,
        }
    }
}

/// How often `--wait` asks for the status.
const POLL: Duration = Duration::from_millis(500);

/// Runs a client command.
pub fn execute(command: Command) -> anyhow::Result<()> {
    let api = Api::new(command.connection())?;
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
            let status = api.submit(&text, idempotency_key.as_deref())?;
            let id = status["id"].as_str().unwrap_or_default().to_string();
            if !wait {
                return print(&serde_json::to_string_pretty(&status)?);
            }
            eprintln!("study {id} submitted");
            let last = follow(&api, &id)?;
            match last.state {
                StudyState::Succeeded => print(&render(&api.results(&id)?, format)?),
                state => anyhow::bail!(
                    "study {id} {}: {}",
                    state.as_str(),
                    last.error.as_deref().unwrap_or("no results")
                ),
            }
        }
        Command::Status { id, .. } => print(&serde_json::to_string_pretty(&api.status(&id)?)?),
        Command::Results { id, format, .. } => print(&render(&api.results(&id)?, format)?),
        Command::Cancel { id, .. } => print(&serde_json::to_string_pretty(&api.cancel(&id)?)?),
        Command::List { .. } => {
            let list: StudyList =
                serde_json::from_value(api.list()?).context("the server's list of studies")?;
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

/// Polls a study until it finishes, with a bar on stderr when it is a terminal; its last status.
fn follow(api: &Api, id: &str) -> anyhow::Result<StudyStatus> {
    let bar = if std::io::stderr().is_terminal() {
        let bar = ProgressBar::new(0);
        if let Ok(style) = ProgressStyle::with_template("{wide_bar} {pos}/{len} runs  {msg}") {
            bar.set_style(style);
        }
        bar
    } else {
        ProgressBar::hidden()
    };
    loop {
        let status: StudyStatus =
            serde_json::from_value(api.status(id)?).context("the server's study status")?;
        let progress = &status.progress;
        bar.set_length(progress.runs_total);
        bar.set_position(progress.runs_done);
        let eta = progress
            .eta_seconds
            .map_or("ETA -".to_string(), |s| format!("ETA {s:.0} s"));
        bar.set_message(format!(
            "{:.0} runs/s  {eta}  {}",
            progress.runs_per_second,
            status.state.as_str()
        ));
        if status.state.is_finished() {
            bar.finish_and_clear();
            return Ok(status);
        }
        std::thread::sleep(POLL);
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
    fn new(c: &Connection) -> anyhow::Result<Api> {
        let token = crate::connection::token(c.token.as_deref(), c.token_file.as_deref())?;
        Ok(Api {
            agent: crate::connection::agent(),
            base: crate::connection::base_url(&c.server)?,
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

    fn submit(&self, definition: &str, key: Option<&str>) -> anyhow::Result<Value> {
        let mut request = self
            .request("POST", "/v1/studies")
            .set("Content-Type", "application/json");
        if let Some(key) = key {
            request = request.set("Idempotency-Key", key);
        }
        answer(request.send_string(definition))
    }

    fn status(&self, id: &str) -> anyhow::Result<Value> {
        answer(self.request("GET", &format!("/v1/studies/{id}")).call())
    }

    fn results(&self, id: &str) -> anyhow::Result<Value> {
        answer(
            self.request("GET", &format!("/v1/studies/{id}/results"))
                .call(),
        )
    }

    fn cancel(&self, id: &str) -> anyhow::Result<Value> {
        answer(
            self.request("POST", &format!("/v1/studies/{id}/cancel"))
                .send_string(""),
        )
    }

    fn list(&self) -> anyhow::Result<Value> {
        answer(self.request("GET", "/v1/studies?page_size=100").call())
    }
}

/// The JSON of a successful answer; for a refusal, its problem's title, detail and every
/// field error, as an error a person can act on.
fn answer(response: Result<ureq::Response, ureq::Error>) -> anyhow::Result<Value> {
    match response {
        Ok(r) => Ok(serde_json::from_str(&r.into_string()?)?),
        Err(ureq::Error::Status(code, r)) => {
            let text = r.into_string().unwrap_or_default();
            let Ok(problem) = serde_json::from_str::<Value>(&text) else {
                anyhow::bail!("the server answered {code}: {text}");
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
            anyhow::bail!(message)
        }
        Err(ureq::Error::Transport(t)) => anyhow::bail!("cannot reach the server: {t}"),
    }
}
