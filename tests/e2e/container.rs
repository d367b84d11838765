//! The container recipe without a container engine: `docker/Dockerfile` passes hadolint, its
//! cached dependency layer loads as a workspace with the lock file, `docker/compose.yaml`
//! validates with docker-compose, and the image's entry command, environment, user, volume and
//! health check, read from the Dockerfile, are run against the locally built binaries in a
//! network namespace of their own, with the worker service as the compose file starts it.

use crate::deploy_kit::{
    bin, bridge_study, http, prerequisites, reference, run, wait_for, workspace, Answer, Process,
};
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// One instruction of a Dockerfile: its keyword (upper case) and the rest of the line, with
/// continuation lines joined.
#[derive(Debug, Clone)]
pub struct Instruction {
    /// `FROM`, `RUN`, `ENV`, ...
    pub keyword: String,
    /// Everything after the keyword.
    pub args: String,
}

/// The instructions of `docker/Dockerfile`, split into stages at each `FROM`.
pub fn dockerfile_stages() -> Vec<Vec<Instruction>> {
    let text = std::fs::read_to_string(workspace().join("docker/Dockerfile")).expect("Dockerfile");
    let mut stages: Vec<Vec<Instruction>> = Vec::new();
    let mut pending = String::new();
    for line in text.lines() {
        let trimmed = line.trim();
        if pending.is_empty() && (trimmed.is_empty() || trimmed.starts_with('#')) {
            continue;
        }
        if trimmed.starts_with('#') {
            continue; // a comment inside a continued instruction
        }
        if let Some(head) = trimmed.strip_suffix('\\') {
            pending.push_str(head);
            pending.push(' ');
            continue;
        }
        pending.push_str(trimmed);
        let (keyword, args) = pending
            .split_once(char::is_whitespace)
            .expect("instruction");
        let instruction = Instruction {
            keyword: keyword.to_uppercase(),
            args: args.trim().to_string(),
        };
        if instruction.keyword == "FROM" {
            stages.push(Vec::new());
        }
        stages
            .last_mut()
            .expect("the Dockerfile starts with FROM")
            .push(instruction);
        pending.clear();
    }
    stages
}

/// What the final stage says about running the image.
#[derive(Debug)]
pub struct Image {
    /// `ENV` variables.
    pub env: BTreeMap<String, String>,
    /// `USER` as `uid:gid`.
    pub user: (u32, u32),
    /// `WORKDIR`.
    pub workdir: String,
    /// `VOLUME` paths.
    pub volumes: Vec<String>,
    /// `EXPOSE`d ports.
    pub expose: Vec<u16>,
    /// `ENTRYPOINT` followed by `CMD` (exec form).
    pub command: Vec<String>,
    /// The `HEALTHCHECK` command (exec form, after `CMD`).
    pub healthcheck: Vec<String>,
}

fn exec_form(text: &str, what: &str) -> Vec<String> {
    serde_json::from_str(text)
        .unwrap_or_else(|e| panic!("{what} must be in exec (JSON array) form ({e}): {text}"))
}

/// Reads the final stage of `docker/Dockerfile`.
pub fn image() -> Image {
    let stages = dockerfile_stages();
    let last = stages.last().expect("a stage");
    let mut image = Image {
        env: BTreeMap::new(),
        user: (0, 0),
        workdir: "/".into(),
        volumes: Vec::new(),
        expose: Vec::new(),
        command: Vec::new(),
        healthcheck: Vec::new(),
    };
    let mut cmd = Vec::new();
    for i in last {
        match i.keyword.as_str() {
            "ENV" => {
                for pair in i.args.split_whitespace() {
                    let (k, v) = pair.split_once('=').expect("ENV in KEY=VALUE form");
                    image.env.insert(k.into(), v.trim_matches('"').into());
                }
            }
            "USER" => {
                let (u, g) = i.args.split_once(':').unwrap_or((&i.args, &i.args));
                image.user = (
                    u.parse().expect("USER is a numeric uid"),
                    g.parse().expect("USER's group is a numeric gid"),
                );
            }
            "WORKDIR" => image.workdir = i.args.clone(),
            "VOLUME" => image.volumes = exec_form(&i.args, "VOLUME"),
            "EXPOSE" => {
                image.expose = i
                    .args
                    .split_whitespace()
                    .map(|p| p.parse().unwrap())
                    .collect()
            }
            "ENTRYPOINT" => image.command = exec_form(&i.args, "ENTRYPOINT"),
            "CMD" => cmd = exec_form(&i.args, "CMD"),
            "HEALTHCHECK" => {
                let (_, command) = i.args.split_once("CMD").expect("HEALTHCHECK ... CMD");
                image.healthcheck = exec_form(command.trim(), "HEALTHCHECK CMD");
            }
            _ => {}
        }
    }
    image.command.extend(cmd);
    image
}

/// `docker-compose config` of `docker/compose.yaml` with the two tokens set, as JSON.
fn compose_config(client_token: &str, worker_token: &str) -> Value {
    let out = Command::new("docker-compose")
        .args(["-f", "docker/compose.yaml", "config"])
        .current_dir(workspace())
        .env("VBI_CLIENT_TOKEN", client_token)
        .env("VBI_WORKER_TOKEN", worker_token)
        .output()
        .expect("running docker-compose");
    assert!(
        out.status.success(),
        "docker-compose config failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    yaml_serde::from_slice(&out.stdout).expect("docker-compose config prints YAML")
}

/// A service's environment from `docker-compose config` (a mapping there).
fn service_env(config: &Value, service: &str) -> BTreeMap<String, String> {
    config["services"][service]["environment"]
        .as_object()
        .unwrap_or_else(|| panic!("{service} has an environment mapping"))
        .iter()
        .map(|(k, v)| (k.clone(), v.as_str().unwrap_or(&v.to_string()).to_string()))
        .collect()
}

fn strings(value: &Value) -> Vec<String> {
    value
        .as_array()
        .map(|a| a.iter().map(|s| s.as_str().unwrap().to_string()).collect())
        .unwrap_or_default()
}

#[test]
fn the_dockerfile_passes_hadolint() {
    if !prerequisites("hadolint", &["hadolint"], false, ".ci/install-deploy-tools") {
        return;
    }
    let out = Command::new("hadolint")
        .args(["--no-color", "docker/Dockerfile"])
        .current_dir(workspace())
        .output()
        .expect("running hadolint");
    assert!(
        out.status.success(),
        "hadolint:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn the_dependency_layer_is_a_workspace_that_builds_what_the_image_builds() {
    let stages = dockerfile_stages();
    let build = &stages[0];
    // The instructions before `COPY . .`: the manifests, then the stub-and-build RUN.
    let full_copy = build
        .iter()
        .position(|i| i.keyword == "COPY" && i.args == ". .")
        .expect("the build stage copies the workspace");
    let dir = tempfile::tempdir().expect("temporary directory");
    let mut layer_run = None;
    for i in &build[..full_copy] {
        match i.keyword.as_str() {
            "COPY" => {
                let parts: Vec<&str> = i.args.split_whitespace().collect();
                let (dest, sources) = parts.split_last().expect("COPY SRC... DEST");
                for source in sources {
                    let target = dir
                        .path()
                        .join(dest)
                        .join(Path::new(source).file_name().expect("COPY of a file"));
                    std::fs::create_dir_all(target.parent().unwrap()).unwrap();
                    std::fs::copy(workspace().join(source), &target)
                        .unwrap_or_else(|e| panic!("COPY {source}: {e}"));
                }
            }
            "RUN" => layer_run = Some(i.args.clone()),
            _ => {}
        }
    }
    let layer_run = layer_run.expect("a RUN builds the dependency layer");
    // Run the layer's shell command with `cargo` standing for `cargo tree` of the stub
    // workspace (it loads with the lock file unchanged); it records the build arguments.
    let shim = dir.path().join(".shim");
    std::fs::create_dir(&shim).unwrap();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let tree = |root: &Path, out: &Path| {
        format!(
            "\"{cargo}\" tree --locked --offline -p vbi-server -p vbi-worker -e normal \
             --prefix none --manifest-path \"{}\" > \"{}\"",
            root.join("Cargo.toml").display(),
            out.display()
        )
    };
    std::fs::write(
        shim.join("cargo"),
        format!(
            "#!/bin/sh\nset -e\necho \"$@\" > \"{log}\"\n\"{cargo}\" metadata --no-deps --offline \
             --format-version 1 > \"{metadata}\"\nfind \"$PWD\" -name '*.rs' > \"{files}\"\n\
             exec {tree}\n",
            log = shim.join("args").display(),
            metadata = shim.join("metadata").display(),
            files = shim.join("files").display(),
            tree = tree(dir.path(), &shim.join("layer-tree"))
        ),
    )
    .unwrap();
    std::fs::set_permissions(shim.join("cargo"), std::fs::Permissions::from_mode(0o755)).unwrap();
    let path = format!(
        "{}:{}",
        shim.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = Command::new("sh")
        .args(["-ec", &layer_run])
        .current_dir(dir.path())
        .env("PATH", path)
        .output()
        .expect("running the layer's RUN");
    assert!(
        out.status.success(),
        "the dependency layer does not load as a workspace:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Every target cargo must find had its stub when cargo ran: the lib and main of each
    // crate that has them, and the benches and tests its manifest declares.
    let files = std::fs::read_to_string(shim.join("files")).unwrap();
    let stubs: Vec<&str> = files.lines().collect();
    for member in [
        "shared",
        "shared/workspace-hack",
        "server",
        "worker",
        "tests",
    ] {
        for target in declared_targets(member) {
            let stub = dir.path().join(member).join(&target);
            assert!(
                stubs.contains(&stub.to_str().unwrap()),
                "the dependency layer has no stub for {member}/{target}"
            );
        }
    }
    // It resolves exactly the dependencies of the real workspace.
    let real_tree = dir.path().join(".shim/real-tree");
    let status = Command::new("sh")
        .args(["-ec", &tree(&workspace(), &real_tree)])
        .status()
        .expect("cargo tree");
    assert!(status.success());
    let packages = |file: &Path| {
        let text = std::fs::read_to_string(file).expect("cargo tree output");
        let mut lines: Vec<String> = text
            .lines()
            .map(|l| l.split(" (").next().unwrap().to_string())
            .collect();
        lines.sort();
        lines.dedup();
        lines
    };
    let layer_packages = packages(&shim.join("layer-tree"));
    assert!(layer_packages.len() > 50, "{layer_packages:?}");
    assert_eq!(layer_packages, packages(&real_tree));
    let layer_args = std::fs::read_to_string(shim.join("args")).expect("cargo was run");
    // The cached layer builds the packages and profile the final build does.
    let final_run = build[full_copy..]
        .iter()
        .find(|i| i.keyword == "RUN" && i.args.contains("cargo build"))
        .expect("the final cargo build");
    let final_args = final_run.args.split("cargo ").nth(1).unwrap();
    let final_args = final_args.split("&&").next().unwrap().trim();
    assert_eq!(layer_args.trim(), final_args);
    // The stubs are gone, so `COPY . .` brings only the real sources.
    for stub in [
        "shared/src",
        "shared/workspace-hack/src",
        "server/src",
        "worker/src",
        "tests/src",
    ] {
        assert!(!dir.path().join(stub).exists(), "{stub} left in the layer");
    }
}

/// The source files cargo needs to load `member`: `src/lib.rs` and `src/main.rs` where the
/// crate has them, and each `[[bench]]` and `[[test]]` of its manifest (by `path`, or at the
/// conventional place for its `name`).
fn declared_targets(member: &str) -> Vec<String> {
    let root = workspace().join(member);
    let mut targets: Vec<String> = ["src/lib.rs", "src/main.rs"]
        .into_iter()
        .filter(|f| root.join(f).is_file())
        .map(String::from)
        .collect();
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).expect("manifest");
    let mut section = String::new();
    let mut pending: Option<(String, Option<String>)> = None;
    let mut flush = |section: &str, pending: &mut Option<(String, Option<String>)>| {
        if let Some((name, path)) = pending.take() {
            let dir = if section == "[[bench]]" {
                "benches"
            } else {
                "tests"
            };
            targets.push(path.unwrap_or(format!("{dir}/{name}.rs")));
        }
    };
    for line in manifest.lines().map(str::trim) {
        if line.starts_with('[') {
            flush(&section, &mut pending);
            section = line.to_string();
            if section == "[[bench]]" || section == "[[test]]" {
                pending = Some((String::new(), None));
            }
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            continue;
        };
        let value = value.trim().trim_matches('"').to_string();
        if let Some((name, path)) = pending.as_mut() {
            match key.trim() {
                "name" => *name = value,
                "path" => *path = Some(value),
                _ => {}
            }
        }
    }
    flush(&section, &mut pending);
    targets
}

#[test]
fn the_compose_file_validates_and_requires_its_tokens() {
    if !prerequisites(
        "compose",
        &["docker-compose"],
        false,
        ".ci/install-deploy-tools",
    ) {
        return;
    }
    let config = compose_config("c", "w");
    let image = image();
    let server = &config["services"]["server"];
    let worker = &config["services"]["worker"];
    // The database lives on the named volume mounted at the image's VOLUME.
    let volume = image.volumes.first().expect("the image declares a volume");
    let mounts = strings(&server["volumes"]);
    assert!(
        mounts
            .iter()
            .any(|m| m.starts_with(&format!("vbi-data:{volume}"))),
        "{mounts:?}"
    );
    assert!(image.env["VBI_DATABASE"].starts_with(volume.as_str()));
    assert!(strings(&server["ports"])
        .iter()
        .any(|p| p.contains(&format!(":{}", image.expose[0]))));
    // The worker service serves no HTTP: the image's health check is switched off there.
    assert_eq!(strings(&worker["healthcheck"]["test"]), ["NONE"]);
    assert_eq!(
        worker["depends_on"]["server"]["condition"], "service_healthy",
        "workers wait for a healthy server"
    );
    // Without the tokens, compose refuses to start, naming the variable.
    let out = Command::new("docker-compose")
        .args(["-f", "docker/compose.yaml", "config"])
        .current_dir(workspace())
        .env_remove("VBI_CLIENT_TOKEN")
        .env_remove("VBI_WORKER_TOKEN")
        .output()
        .expect("running docker-compose");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("VBI_CLIENT_TOKEN"));
}

/// The image's filesystem for a run without an engine: a directory standing for `/`, with the
/// binaries on `PATH` and the volume and work directory owned by the image's user.
pub struct Rootfs {
    dir: tempfile::TempDir,
}

impl Rootfs {
    /// Lays out the image's binaries, volume and work directory.
    pub fn new(image: &Image) -> Rootfs {
        let dir = tempfile::tempdir().expect("temporary directory");
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
        let rootfs = Rootfs { dir };
        let bin_dir = rootfs.path("/usr/local/bin");
        std::fs::create_dir_all(&bin_dir).unwrap();
        for name in ["vbi-server", "vbi-worker"] {
            std::os::unix::fs::symlink(bin(name), bin_dir.join(name)).unwrap();
        }
        for owned in image.volumes.iter().chain([&image.workdir]) {
            let path = rootfs.path(owned);
            std::fs::create_dir_all(&path).unwrap();
            std::os::unix::fs::chown(&path, Some(image.user.0), Some(image.user.1)).unwrap();
        }
        rootfs
    }

    /// The server's log file (outside the image's paths).
    pub fn log(&self) -> PathBuf {
        self.dir.path().join("server.log")
    }

    /// Where an absolute path of the image lies here.
    pub fn path(&self, image_path: &str) -> PathBuf {
        self.dir.path().join(image_path.trim_start_matches('/'))
    }

    /// An environment value with the image's volume and work paths moved here.
    pub fn map(&self, image: &Image, value: &str) -> String {
        for prefix in image.volumes.iter().chain([&image.workdir]) {
            if let Some(rest) = value.strip_prefix(prefix.as_str()) {
                return format!("{}{rest}", self.path(prefix).display());
            }
        }
        value.to_string()
    }
}

/// A network namespace standing for the compose network or the pod network, with the service
/// names given resolving to the server's address (`/etc/netns/NAME/hosts`); removed when
/// dropped.
pub struct Sandbox {
    name: String,
}

impl Sandbox {
    /// A namespace `vbi<tag><pid>` where each of `services` resolves to 127.0.0.1.
    pub fn new(tag: &str, services: &[&str]) -> Sandbox {
        let name = format!("vbi{tag}{}", std::process::id());
        run("ip", &["netns", "add", &name]);
        let sandbox = Sandbox { name };
        run("ip", &["-n", &sandbox.name, "link", "set", "lo", "up"]);
        let etc = sandbox.etc();
        std::fs::create_dir_all(&etc).unwrap();
        std::fs::write(
            etc.join("hosts"),
            format!(
                "127.0.0.1 localhost {}\n::1 localhost\n",
                services.join(" ")
            ),
        )
        .unwrap();
        sandbox
    }

    fn etc(&self) -> PathBuf {
        PathBuf::from("/etc/netns").join(&self.name)
    }

    /// `argv` run as the image runs it: in this namespace, as `user`, with exactly `env`
    /// (plus the image's `PATH`), in `cwd`.
    pub fn command(
        &self,
        argv: &[String],
        env: &BTreeMap<String, String>,
        user: (u32, u32),
        rootfs: &Rootfs,
        cwd: &Path,
    ) -> Command {
        let path = format!("{}:/usr/bin:/bin", rootfs.path("/usr/local/bin").display());
        let mut command = Command::new("ip");
        command
            .args(["netns", "exec", &self.name, "setpriv"])
            .arg(format!("--reuid={}", user.0))
            .arg(format!("--regid={}", user.1))
            .args(["--clear-groups", "--"])
            .args(argv)
            .env_clear()
            .envs(env)
            .env("PATH", path)
            .current_dir(cwd)
            .stdin(Stdio::null());
        command
    }

    /// Submits `definition` to the server at `base` from inside the namespace, waits for it to
    /// succeed and returns its results.
    pub fn run_study(&self, base: &str, definition: &Value, client_token: &str) -> Value {
        let submitted = self.http(
            "POST",
            &format!("{base}/v1/studies"),
            Some(&definition.to_string()),
            Some(client_token),
        );
        assert_eq!(submitted.status, 201, "{}", submitted.body);
        let id = submitted.json()["id"].as_str().unwrap().to_string();
        let status_url = format!("{base}/v1/studies/{id}");
        wait_for("the study finishes", Duration::from_secs(60), || {
            self.http("GET", &status_url, None, Some(client_token))
                .json()["state"]
                == "succeeded"
        });
        self.http(
            "GET",
            &format!("{status_url}/results"),
            None,
            Some(client_token),
        )
        .json()
    }

    /// An HTTP request from inside the namespace.
    pub fn http(&self, method: &str, url: &str, body: Option<&str>, token: Option<&str>) -> Answer {
        let path = format!("/run/netns/{}", self.name);
        std::thread::scope(|scope| {
            scope
                .spawn(|| {
                    let file = std::fs::File::open(&path).expect("namespace file");
                    // SAFETY: setns(2) on an open namespace file; it only moves this thread.
                    let rc = unsafe { libc::setns(file.as_raw_fd(), libc::CLONE_NEWNET) };
                    assert_eq!(rc, 0, "setns: {}", std::io::Error::last_os_error());
                    http(method, url, body, token)
                })
                .join()
                .expect("thread in the namespace")
        })
    }
}

impl Drop for Sandbox {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(self.etc());
        let _ = Command::new("ip")
            .args(["netns", "del", &self.name])
            .status();
    }
}

#[test]
fn the_image_runs_as_its_dockerfile_and_compose_file_say() {
    if !prerequisites(
        "container",
        &["ip", "setpriv", "docker-compose", "curl"],
        true,
        ".ci/install-deploy-tools",
    ) {
        return;
    }
    let image = image();
    assert_ne!(image.user.0, 0, "the image runs as an unprivileged user");
    let (client_token, worker_token) = ("compose-client-token", "compose-worker-token");
    let config = compose_config(client_token, worker_token);
    let sandbox = Sandbox::new("ctr", &["server"]);
    let rootfs = Rootfs::new(&image);
    let workdir = rootfs.path(&image.workdir);

    // The server service: the image's entry command and ENV, the compose file's environment.
    let mut server_env: BTreeMap<String, String> = image
        .env
        .iter()
        .map(|(k, v)| (k.clone(), rootfs.map(&image, v)))
        .collect();
    server_env.extend(service_env(&config, "server"));
    let healthcheck = || {
        sandbox
            .command(
                &image.healthcheck,
                &server_env,
                image.user,
                &rootfs,
                &workdir,
            )
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .expect("running the health check")
    };
    assert!(!healthcheck().success(), "healthy before the server runs?");
    let log = std::fs::File::create(rootfs.log()).unwrap();
    let mut command = sandbox.command(&image.command, &server_env, image.user, &rootfs, &workdir);
    command.stdout(Stdio::piped()).stderr(log);
    let mut server = Process::spawn("vbi-server", &mut command);
    let stdout = server_stdout(&mut server);
    let listening = stdout
        .recv_timeout(Duration::from_secs(30))
        .unwrap_or_else(|_| {
            panic!(
                "the server did not start:\n{}",
                std::fs::read_to_string(rootfs.log()).unwrap_or_default()
            )
        });
    assert_eq!(listening, format!("http://0.0.0.0:{}", image.expose[0]));
    wait_for("the HEALTHCHECK passes", Duration::from_secs(10), || {
        healthcheck().success()
    });

    // The worker service, with the compose file's entrypoint, command and environment.
    let worker_service = &config["services"]["worker"];
    let mut worker_argv = strings(&worker_service["entrypoint"]);
    worker_argv.extend(strings(&worker_service["command"]));
    let mut worker_env: BTreeMap<String, String> = image
        .env
        .iter()
        .map(|(k, v)| (k.clone(), rootfs.map(&image, v)))
        .collect();
    worker_env.extend(service_env(&config, "worker"));
    worker_env.insert("VBI_WORKER_THREADS".into(), "2".into());
    let mut command = sandbox.command(&worker_argv, &worker_env, image.user, &rootfs, &workdir);
    command.stdout(Stdio::null()).stderr(Stdio::null());
    let _worker = Process::spawn("vbi-worker", &mut command);

    let base = format!("http://127.0.0.1:{}", image.expose[0]);
    let definition = bridge_study("compose", 16, 2);
    let results = sandbox.run_study(&base, &definition, client_token);
    assert_eq!(results, reference(&definition));
    // The database is on the volume, written by the image's user.
    let database = PathBuf::from(&server_env["VBI_DATABASE"]);
    assert!(database.starts_with(rootfs.path(&image.volumes[0])));
    let meta = std::fs::metadata(&database).expect("the database on the volume");
    assert_eq!((meta.uid(), meta.gid()), image.user);
}

/// A channel that receives the URL of the server's `listening on URL` line.
pub fn server_stdout(server: &mut Process) -> std::sync::mpsc::Receiver<String> {
    let stdout = server.take_stdout();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if let Some(url) = line.strip_prefix("listening on ") {
                let _ = tx.send(url.trim().to_string());
            }
        }
    });
    rx
}
