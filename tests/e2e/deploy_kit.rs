//! What the deployment tests share: the binaries next to the test executable, external tools
//! that may be missing (skipped loudly on a laptop, required under `CI=true`), child processes
//! stopped by PID when dropped, plain HTTP, and the local reference run of a study.

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The workspace root (holds `docker/`, `examples/`).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the tests crate sits in the workspace")
        .to_path_buf()
}

/// A binary of the workspace (`vbi-server`, `vbi-worker`): the one in `target/<profile>/`, the
/// directory above the test executable's `deps/`.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let profile = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile> directory");
    let path = profile.join(name);
    if path.is_file() {
        return path;
    }
    let built = vbi_tests::binaries();
    match name {
        "vbi-server" => built.server.clone(),
        "vbi-worker" => built.worker.clone(),
        other => panic!("{other} is not a binary of this workspace"),
    }
}

/// Finds `tool` on `PATH` (and in the sbin directories root's tools live in).
pub fn which(tool: &str) -> Option<PathBuf> {
    let path = std::env::var("PATH").unwrap_or_default();
    let found = path
        .split(':')
        .chain(["/usr/local/sbin", "/usr/sbin", "/sbin"])
        .map(|dir| Path::new(dir).join(tool))
        .find(|p| p.is_file());
    found
}

/// Checks that every tool is installed and that we are root when `root` is asked. Returns
/// false (after printing a `SKIP` line naming what is missing and the installer to run) when
/// something is missing outside CI; panics under `CI=true`.
pub fn prerequisites(test: &str, tools: &[&str], root: bool, installer: &str) -> bool {
    let mut missing: Vec<String> = tools
        .iter()
        .filter(|t| which(t).is_none())
        .map(|t| t.to_string())
        .collect();
    // SAFETY: geteuid(2) has no preconditions and cannot fail.
    if root && unsafe { libc::geteuid() } != 0 {
        missing.push("root privileges".into());
    }
    if missing.is_empty() {
        return true;
    }
    vbi_tests::skip(
        test,
        &format!("missing {} (run `sudo {installer}`)", missing.join(", ")),
    );
    false
}

/// Runs a command to completion; panics with its output unless it succeeds. Returns stdout.
pub fn run(program: &str, args: &[&str]) -> String {
    let out = Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|e| panic!("running {program}: {e}"));
    assert!(
        out.status.success(),
        "{program} {} failed ({}):\n{}{}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A child process stopped by its PID when dropped: SIGTERM, then SIGKILL after 5 s.
pub struct Process {
    child: Child,
}

impl Process {
    /// Spawns `command` (its stdio as the caller set it).
    pub fn spawn(name: &str, command: &mut Command) -> Process {
        let child = command
            .spawn()
            .unwrap_or_else(|e| panic!("spawning {name}: {e}"));
        Process { child }
    }

    /// Its standard output (the caller must have piped it).
    pub fn take_stdout(&mut self) -> std::process::ChildStdout {
        self.child.stdout.take().expect("stdout piped")
    }

    /// Whether it has exited, and how.
    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.child.try_wait().ok().flatten()
    }

    /// Stops it: SIGTERM, up to 5 s to exit, then SIGKILL.
    pub fn stop(&mut self) {
        if self.exited().is_some() {
            return;
        }
        // SAFETY: kill(2) on our own child's pid, which has not been reaped yet.
        unsafe {
            libc::kill(self.child.id() as i32, libc::SIGTERM);
        }
        let end = Instant::now() + Duration::from_secs(5);
        while Instant::now() < end {
            if self.exited().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Spawns a `vbi-server` command (stdout piped, stderr to `log`) and waits for its
/// `listening on URL` line. Returns the process and the URL.
pub fn start_server(mut command: Command, log: &Path) -> (Process, String) {
    let log_file = std::fs::File::create(log).expect("server log file");
    command
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(log_file);
    let mut server = Process::spawn("vbi-server", &mut command);
    let stdout = server.take_stdout();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if let Some(url) = line.strip_prefix("listening on ") {
                let _ = tx.send(url.trim().to_string());
            }
        }
    });
    match rx.recv_timeout(Duration::from_secs(30)) {
        Ok(url) => (server, url),
        Err(_) => {
            server.stop();
            panic!(
                "vbi-server did not start; its log:\n{}",
                std::fs::read_to_string(log).unwrap_or_default()
            )
        }
    }
}

/// An HTTP answer: status (0 when the request did not get through) and body.
#[derive(Debug)]
pub struct Answer {
    /// Status code, 0 for a transport error.
    pub status: u16,
    /// Body text, or the transport error.
    pub body: String,
}

impl Answer {
    /// The body as JSON (panics when it is not).
    pub fn json(&self) -> Value {
        serde_json::from_str(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}), status {}: {}", self.status, self.body))
    }
}

/// One request on a fresh connection, with an optional bearer token and JSON body.
pub fn http(method: &str, url: &str, body: Option<&str>, token: Option<&str>) -> Answer {
    let agent = ureq::AgentBuilder::new()
        .timeout(Duration::from_secs(10))
        .build();
    let mut request = agent.request(method, url);
    if let Some(t) = token {
        request = request.set("Authorization", &format!("Bearer {t}"));
    }
    let outcome = match body {
        Some(b) => request
            .set("Content-Type", "application/json")
            .send_string(b),
        None => request.call(),
    };
    match outcome {
        Ok(r) | Err(ureq::Error::Status(_, r)) => Answer {
            status: r.status(),
            body: r.into_string().unwrap_or_default(),
        },
        Err(e) => Answer {
            status: 0,
            body: e.to_string(),
        },
    }
}

/// A counter of a Prometheus text page (0 when absent).
pub fn metric(page: &str, name: &str) -> f64 {
    page.lines()
        .filter_map(|l| l.strip_prefix(name)?.strip_prefix(' '))
        .filter_map(|v| v.trim().parse().ok())
        .next()
        .unwrap_or(0.0)
}

/// Polls `condition` every 50 ms; panics with `what` after `timeout`.
pub fn wait_for(what: &str, timeout: Duration, mut condition: impl FnMut() -> bool) {
    let start = Instant::now();
    while !condition() {
        assert!(start.elapsed() < timeout, "{what}: not within {timeout:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The results `vbi-worker study` prints for `definition` on one thread: the reference a
/// distributed run must reproduce bit for bit.
pub fn reference(definition: &Value) -> Value {
    vbi_tests::reference_results(definition)
}

/// A small bridge study: the paper's Table IV scenario (`examples/paper-table-iv.json`) with
/// `samples` base rows and `phase_sets` replicates.
pub fn bridge_study(name: &str, samples: u32, phase_sets: u32) -> Value {
    let text = std::fs::read_to_string(workspace().join("examples/paper-table-iv.json"))
        .expect("examples/paper-table-iv.json");
    let mut definition: Value = serde_json::from_str(&text).expect("example is JSON");
    definition["name"] = name.into();
    definition["samples"] = samples.into();
    definition["phase_sets"] = phase_sets.into();
    definition
}
