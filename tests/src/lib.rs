//! Harness of the end-to-end tests: starts the real `vbi-server` and `vbi-worker` binaries (as
//! cargo built them, beside the test executable) on random loopback ports with a temporary
//! database, talks HTTP to them, and kills them when dropped. [`Api`] is the client side, shared
//! with the in-process tests of the server's routes.

pub mod load;

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Paths of the two binaries under test.
pub struct Binaries {
    /// `vbi-server`.
    pub server: PathBuf,
    /// `vbi-worker`.
    pub worker: PathBuf,
}

/// The binaries cargo built for this test run, found beside the test executable (in
/// `<target>/<profile>/`, the test itself being in `<target>/<profile>/deps/`).
///
/// `cargo test --workspace` builds (or rebuilds) both before it runs any test: the package of
/// each binary has integration tests, and cargo builds a package's binaries for those.
pub fn binaries() -> &'static Binaries {
    static BINARIES: OnceLock<Binaries> = OnceLock::new();
    BINARIES.get_or_init(|| {
        let exe = std::env::current_exe().expect("test executable path");
        let profile_dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("target/<profile> directory")
            .to_path_buf();
        let binaries = Binaries {
            server: profile_dir.join(format!("vbi-server{}", std::env::consts::EXE_SUFFIX)),
            worker: profile_dir.join(format!("vbi-worker{}", std::env::consts::EXE_SUFFIX)),
        };
        for bin in [&binaries.server, &binaries.worker] {
            assert!(
                bin.is_file(),
                "{} is missing: run `cargo test --workspace` (or `cargo build --bins` first)",
                bin.display()
            );
        }
        binaries
    })
}

/// A free loopback port (bound and released; a later bind may race, which is rare).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// A running `vbi-server` with its own temporary directory and database.
pub struct Server {
    child: Option<Child>,
    /// `http://127.0.0.1:PORT`.
    pub url: String,
    dir: tempfile::TempDir,
    listen: String,
    args: Vec<String>,
}

impl Server {
    /// Starts a server on a random port with a fresh database and `args` appended; no
    /// embedded workers unless `args` has `--local-workers`.
    pub fn start(args: &[&str]) -> Server {
        Self::start_on("127.0.0.1:0", args)
    }

    /// Starts a server listening on `listen`.
    pub fn start_on(listen: &str, args: &[&str]) -> Server {
        let dir = tempfile::tempdir().expect("temporary directory");
        let mut server = Server {
            child: None,
            url: String::new(),
            dir,
            listen: listen.to_string(),
            args: args.iter().map(|a| a.to_string()).collect(),
        };
        server.launch();
        server
    }

    /// The server's database file.
    pub fn database(&self) -> PathBuf {
        self.dir.path().join("vbi.sqlite")
    }

    fn launch(&mut self) {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.dir.path().join("server.log"))
            .expect("server log file");
        let mut command = Command::new(&binaries().server);
        if !self.args.iter().any(|a| a == "--local-workers") {
            command.args(["--local-workers", "0"]);
        }
        command
            .args(["--listen", &self.listen, "--database"])
            .arg(self.database())
            .args(&self.args)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(log);
        let mut child = command.spawn().expect("spawning vbi-server");
        let stdout = child.stdout.take().expect("server stdout");
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if let Some(url) = line.strip_prefix("listening on ") {
                    let _ = tx.send(url.to_string());
                }
            }
        });
        self.url = match rx.recv_timeout(Duration::from_secs(30)) {
            Ok(url) => url,
            Err(_) => {
                let _ = child.kill();
                panic!("vbi-server did not start; its log:\n{}", self.log());
            }
        };
        self.child = Some(child);
        wait_until(Duration::from_secs(10), || {
            get(&format!("{}/healthz", self.url)).status == 200
        });
    }

    /// The server's log so far (stderr).
    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.path().join("server.log")).unwrap_or_default()
    }

    /// Kills the server with SIGKILL (no shutdown of any kind) and waits for it.
    pub fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    /// Starts the server again on the same database and address.
    pub fn restart(&mut self) {
        self.kill();
        self.launch();
    }
}

impl Api for Server {
    fn url(&self) -> &str {
        &self.url
    }

    fn log(&self) -> String {
        Server::log(self)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.kill();
    }
}

/// The client side of the API, for a server in a process of its own or in this one.
pub trait Api {
    /// The server's base URL, `http://127.0.0.1:PORT`.
    fn url(&self) -> &str;

    /// The server's log so far, shown when a test fails (empty if not captured).
    fn log(&self) -> String {
        String::new()
    }

    /// `GET {url}{path}`.
    fn get(&self, path: &str) -> Reply {
        get(&format!("{}{path}", self.url()))
    }

    /// `POST {url}{path}` with a JSON (or any) body and optional bearer token.
    fn post(&self, path: &str, body: &str, token: Option<&str>) -> Reply {
        request(
            "POST",
            &format!("{}{path}", self.url()),
            Some(body),
            token,
            &[],
        )
    }

    /// `POST {url}{path}` about a batch of `lease` (a lease answer): with its `Lease-Secret`.
    fn post_held(&self, path: &str, body: &str, lease: &Value) -> Reply {
        let secret = lease["secret"].as_str().expect("the lease has a secret");
        request(
            "POST",
            &format!("{}{path}", self.url()),
            Some(body),
            None,
            &[("Lease-Secret", secret)],
        )
    }

    /// Submits a study definition; panics unless it is accepted. Returns the study's id.
    fn submit(&self, definition: &Value) -> String {
        let reply = self.post("/v1/studies", &definition.to_string(), None);
        assert_eq!(reply.status, 201, "submission refused: {}", reply.body);
        reply.json()["id"].as_str().expect("study id").to_string()
    }

    /// The study's status document.
    fn study(&self, id: &str) -> Value {
        let reply = self.get(&format!("/v1/studies/{id}"));
        assert_eq!(reply.status, 200, "{}", reply.body);
        reply.json()
    }

    /// Waits until the study has finished and returns its status.
    fn wait_finished(&self, id: &str, timeout: Duration) -> Value {
        let start = Instant::now();
        loop {
            let status = self.study(id);
            let state = status["state"].as_str().unwrap_or("").to_string();
            if ["succeeded", "failed", "cancelled"].contains(&state.as_str()) {
                return status;
            }
            assert!(
                start.elapsed() < timeout,
                "study {id} still {state} after {timeout:?}: {status}\nserver log:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// The study's results document.
    fn results(&self, id: &str) -> Value {
        let reply = self.get(&format!("/v1/studies/{id}/results"));
        assert_eq!(reply.status, 200, "{}", reply.body);
        reply.json()
    }

    /// A counter or gauge of `/metrics` (0 when absent).
    fn metric(&self, name: &str) -> f64 {
        let text = self.get("/metrics").body;
        text.lines()
            .filter_map(|l| l.strip_prefix(name)?.strip_prefix(' '))
            .filter_map(|v| v.trim().parse().ok())
            .next()
            .unwrap_or(0.0)
    }
}

/// A running `vbi-worker run`.
pub struct Worker {
    child: Child,
}

impl Worker {
    /// Starts `vbi-worker --server URL` with `args` appended.
    pub fn start(url: &str, args: &[&str]) -> Worker {
        let child = Command::new(&binaries().worker)
            .args(["--server", url, "--idle-poll-seconds", "0.05"])
            .args(["--max-backoff-seconds", "0.5"])
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawning vbi-worker");
        Worker { child }
    }

    /// The process id.
    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// Sends a signal (`libc::SIGTERM`, `SIGSTOP`, `SIGCONT`, `SIGKILL`).
    pub fn signal(&self, signal: i32) {
        // SAFETY: kill(2) on our own child's pid, with a valid signal number.
        unsafe {
            libc::kill(self.pid(), signal);
        }
    }

    /// Waits up to `timeout` for the process to exit.
    pub fn wait_exit(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// An HTTP answer.
#[derive(Debug)]
pub struct Reply {
    /// Status code.
    pub status: u16,
    /// `Content-Type` header.
    pub content_type: String,
    /// Body text.
    pub body: String,
}

impl Reply {
    /// The body parsed as JSON (panics when it is not).
    pub fn json(&self) -> Value {
        serde_json::from_str(&self.body).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.body))
    }
}

/// `GET url`.
pub fn get(url: &str) -> Reply {
    request("GET", url, None, None, &[])
}

/// Any request; HTTP error statuses are answers, not failures.
pub fn request(
    method: &str,
    url: &str,
    body: Option<&str>,
    token: Option<&str>,
    headers: &[(&str, &str)],
) -> Reply {
    let mut r = ureq::request(method, url).timeout(Duration::from_secs(30));
    if let Some(t) = token {
        r = r.set("Authorization", &format!("Bearer {t}"));
    }
    for (k, v) in headers {
        r = r.set(k, v);
    }
    let outcome = match body {
        Some(b) => r.set("Content-Type", "application/json").send_string(b),
        None => r.call(),
    };
    let response = match outcome {
        Ok(r) => r,
        Err(ureq::Error::Status(_, r)) => r,
        Err(e) => {
            return Reply {
                status: 0,
                content_type: String::new(),
                body: e.to_string(),
            }
        }
    };
    Reply {
        status: response.status(),
        content_type: response.content_type().to_string(),
        body: response.into_string().unwrap_or_default(),
    }
}

/// Polls `condition` every 20 ms until it holds; panics after `timeout`.
pub fn wait_until(timeout: Duration, mut condition: impl FnMut() -> bool) {
    let start = Instant::now();
    while !condition() {
        assert!(
            start.elapsed() < timeout,
            "condition not met within {timeout:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The results `vbi-worker study` prints for `definition`: the reference the service must
/// reproduce bit for bit.
pub fn reference_results(definition: &Value) -> Value {
    let dir = tempfile::tempdir().expect("temporary directory");
    let file = dir.path().join("study.json");
    std::fs::write(&file, definition.to_string()).expect("writing the study file");
    let out = Command::new(&binaries().worker)
        .arg("study")
        .arg(&file)
        .args(["--threads", "1"])
        .stdin(Stdio::null())
        .output()
        .expect("running vbi-worker study");
    assert!(
        out.status.success(),
        "vbi-worker study failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("vbi-worker study prints JSON")
}

/// Asserts that `csv`, the indices table of `--format csv` (`output,group,S1,S1_conf,ST,ST_conf`
/// after a header), holds exactly the indices of output `y` of the served `results`.
pub fn assert_csv_is_the_indices(csv: &str, results: &Value) {
    let groups = results["outputs"]["y"]["groups"]
        .as_array()
        .expect("indices of output y");
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), groups.len(), "{csv}");
    for (row, g) in rows.iter().zip(groups) {
        let f: Vec<&str> = row.split(',').collect();
        assert_eq!((f[0], f[1]), ("y", g["name"].as_str().unwrap()), "{row}");
        for (i, key) in ["S1", "S1_conf", "ST", "ST_conf"].iter().enumerate() {
            assert_eq!(f[2 + i].parse::<f64>().unwrap(), g[*key].as_f64().unwrap());
        }
    }
}

/// An Ishigami study definition: `samples` base rows, `phase_sets` replicates.
pub fn ishigami(name: &str, samples: u32, phase_sets: u32) -> Value {
    serde_json::json!({
        "name": name,
        "model": {"kind": "ishigami"},
        "samples": samples,
        "phase_sets": phase_sets,
        "sampler": "sobol",
        "seed": 1,
    })
}

/// True when running under CI (`CI=true` or `CI=1`), where a missing tool fails a test instead
/// of skipping it.
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

/// The tests skipped so far in this run, with why.
static SKIPPED: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

/// Skips the running test `test` because `why` (a missing tool, and how to install it): under
/// CI it panics instead, so CI never passes a test it did not run. Otherwise it writes
/// `SKIP test: why` straight to the process's stderr, past the harness's capture of a passing
/// test's output, and lists every skip again after the harness's summary, when the test
/// binary exits. The caller returns after it.
pub fn skip(test: &str, why: &str) {
    let line = format!("{test}: {why}");
    assert!(!in_ci(), "{line}; required under CI=true");
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "SKIP {line}");
    let mut skipped = SKIPPED.lock().unwrap_or_else(|e| e.into_inner());
    if skipped.is_empty() {
        // SAFETY: atexit(3) takes a function without arguments; `summary_at_exit` neither
        // unwinds nor needs anything that exit tears down before the handlers run.
        unsafe { libc::atexit(summary_at_exit) };
    }
    skipped.push(line);
}

/// The lines that close a run with skips: how many tests passed without running, and each.
pub fn skip_summary(skipped: &[String]) -> String {
    let mut out = format!(
        "\nSKIPPED {} test(s): counted as passed above, but they did not run:\n",
        skipped.len()
    );
    for line in skipped {
        out.push_str(&format!("  SKIP {line}\n"));
    }
    out
}

/// Writes [`skip_summary`] of this run to stderr, after the harness's own summary.
extern "C" fn summary_at_exit() {
    use std::io::Write;
    if let Ok(skipped) = SKIPPED.try_lock() {
        let _ = std::io::stderr().write_all(skip_summary(&skipped).as_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_summary_counts_and_names_every_skip() {
        let text = skip_summary(&["fuzz: schemathesis is missing".into(), "b: c".into()]);
        assert_eq!(
            text,
            "\nSKIPPED 2 test(s): counted as passed above, but they did not run:\n  \
             SKIP fuzz: schemathesis is missing\n  SKIP b: c\n"
        );
    }
}
