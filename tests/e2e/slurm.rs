//! The Slurm recipe on a real single-node cluster: `munged`, `slurmctld` and `slurmd` started
//! here with a minimal `slurm.conf`, `docker/slurm/vbi-workers.sbatch` submitted as a job array
//! of three workers against a server started here; the study completes with the local run's
//! results and every array task leaves by itself once the queue is empty.

use crate::deploy_kit::{
    bin, bridge_study, http, prerequisites, reference, run, start_server, wait_for, workspace,
    Process,
};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A one-node Slurm cluster in a temporary directory; its jobs cancelled and its daemons
/// stopped by PID when dropped.
struct Cluster {
    conf: PathBuf,
    jobs: Vec<String>,
    slurmd: Option<Process>,
    slurmctld: Option<Process>,
    munged: Option<Process>,
    dir: tempfile::TempDir,
}

impl Cluster {
    fn start() -> Cluster {
        let dir = tempfile::tempdir().expect("temporary directory");
        // munged wants its socket's directory searchable by everyone.
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755))
            .expect("chmod");
        let base = dir.path().to_path_buf();
        let path = |name: &str| base.join(name).to_string_lossy().into_owned();
        let mut cluster = Cluster {
            conf: dir.path().join("slurm.conf"),
            jobs: Vec::new(),
            slurmd: None,
            slurmctld: None,
            munged: None,
            dir,
        };
        run("mungekey", &["--create", "--keyfile", &path("munge.key")]);
        let socket = path("munge.socket");
        cluster.munged = Some(Process::spawn(
            "munged",
            Command::new("munged")
                .args(["--foreground", "--key-file", &path("munge.key")])
                .args(["--socket", &socket, "--pid-file", &path("munged.pid")])
                .args(["--log-file", &path("munged.log")])
                .args(["--seed-file", &path("munged.seed")])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null()),
        ));
        wait_for("munged's socket", Duration::from_secs(10), || {
            Path::new(&socket).exists()
        });
        let host = hostname();
        for sub in ["state", "spool"] {
            std::fs::create_dir(cluster.dir.path().join(sub)).expect("state directories");
        }
        let conf = format!(
            "ClusterName=vbitest\n\
             SlurmctldHost={host}(127.0.0.1)\n\
             SlurmctldPort={ctld_port}\n\
             SlurmdPort={slurmd_port}\n\
             SlurmUser=root\n\
             SlurmdUser=root\n\
             AuthType=auth/munge\n\
             CredType=cred/munge\n\
             AuthInfo=socket={socket}\n\
             StateSaveLocation={state}\n\
             SlurmdSpoolDir={spool}\n\
             SlurmctldPidFile={ctld_pid}\n\
             SlurmdPidFile={slurmd_pid}\n\
             SlurmctldLogFile={ctld_log}\n\
             SlurmdLogFile={slurmd_log}\n\
             ProctrackType=proctrack/linuxproc\n\
             TaskPlugin=task/none\n\
             JobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\n\
             MpiDefault=none\n\
             SchedulerType=sched/builtin\n\
             SelectType=select/cons_tres\n\
             SelectTypeParameters=CR_CPU\n\
             SlurmdParameters=config_overrides\n\
             ReturnToService=2\n\
             NodeName={host} NodeAddr=127.0.0.1 CPUs=3 State=UNKNOWN\n\
             PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n",
            ctld_port = free_port(),
            slurmd_port = free_port(),
            state = path("state"),
            spool = path("spool"),
            ctld_pid = path("slurmctld.pid"),
            slurmd_pid = path("slurmd.pid"),
            ctld_log = path("slurmctld.log"),
            slurmd_log = path("slurmd.log"),
        );
        std::fs::write(&cluster.conf, conf).expect("slurm.conf");
        let daemon = |name: &str, args: &[&str]| {
            let mut command = Command::new(name);
            command
                .args(args)
                .env("SLURM_CONF", &cluster.conf)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(path(&format!("{name}.out"))).unwrap());
            Process::spawn(name, &mut command)
        };
        cluster.slurmctld = Some(daemon("slurmctld", &["-D"]));
        cluster.slurmd = Some(daemon("slurmd", &["-D", "-N", &host]));
        let started = Instant::now();
        loop {
            let out = cluster.command("sinfo").args(["-h", "-o", "%t"]).output();
            let state = out
                .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
                .unwrap_or_default();
            if state == "idle" {
                break;
            }
            assert!(
                started.elapsed() < Duration::from_secs(30),
                "the node is not idle (state {state:?}); logs:\n{}",
                cluster.logs()
            );
            std::thread::sleep(Duration::from_millis(200));
        }
        cluster
    }

    /// A Slurm client command aimed at this cluster.
    fn command(&self, program: &str) -> Command {
        let mut command = Command::new(program);
        command.env("SLURM_CONF", &self.conf).stdin(Stdio::null());
        command
    }

    /// Runs a Slurm client command; panics unless it succeeds. Returns stdout.
    fn client(&self, program: &str, args: &[&str]) -> String {
        let out = self
            .command(program)
            .args(args)
            .output()
            .unwrap_or_else(|e| panic!("running {program}: {e}"));
        assert!(
            out.status.success(),
            "{program} {args:?} failed: {}\n{}",
            String::from_utf8_lossy(&out.stderr),
            self.logs()
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// The daemons' logs, for failure messages.
    fn logs(&self) -> String {
        ["munged.log", "slurmctld.log", "slurmd.log", "slurmd.out"]
            .iter()
            .map(|f| {
                let text = std::fs::read_to_string(self.dir.path().join(f)).unwrap_or_default();
                let tail: Vec<&str> = text.lines().rev().take(15).collect();
                let tail: Vec<&str> = tail.into_iter().rev().collect();
                format!("--- {f}\n{}", tail.join("\n"))
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// `(JobState, ExitCode)` of each task of an array job.
    fn tasks(&self, job: &str) -> Vec<(String, String)> {
        let out = self
            .command("scontrol")
            .args(["-o", "show", "job", job])
            .output()
            .expect("scontrol");
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(|line| {
                let field = |key: &str| {
                    line.split_whitespace()
                        .find_map(|w| w.strip_prefix(key))
                        .unwrap_or("")
                        .to_string()
                };
                (field("JobState="), field("ExitCode="))
            })
            .collect()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for job in &self.jobs {
            let _ = self.command("scancel").arg(job).status();
        }
        let end = Instant::now() + Duration::from_secs(15);
        while !self.jobs.is_empty() && Instant::now() < end {
            let out = self.command("squeue").args(["-h", "-o", "%i"]).output();
            if out.map(|o| o.stdout.is_empty()).unwrap_or(true) {
                break;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        // In order: the node daemon, the controller, then the authentication daemon.
        drop(self.slurmd.take());
        drop(self.slurmctld.take());
        drop(self.munged.take());
    }
}

/// Job states after which a job does not change (a job still `COMPLETING` has not finished).
const FINAL_STATES: [&str; 9] = [
    "COMPLETED",
    "FAILED",
    "CANCELLED",
    "TIMEOUT",
    "NODE_FAIL",
    "OUT_OF_MEMORY",
    "BOOT_FAIL",
    "DEADLINE",
    "PREEMPTED",
];

/// This machine's short host name, the one `slurmd` registers as.
fn hostname() -> String {
    let name = std::fs::read_to_string("/proc/sys/kernel/hostname").expect("hostname");
    name.trim()
        .split('.')
        .next()
        .unwrap_or("localhost")
        .to_string()
}

/// A free loopback port (bound and released).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

#[test]
fn a_slurm_job_array_of_workers_completes_a_study_and_leaves() {
    if !prerequisites(
        "slurm",
        &[
            "munged",
            "mungekey",
            "slurmctld",
            "slurmd",
            "sbatch",
            "scontrol",
            "sinfo",
        ],
        true,
        ".ci/install-slurm",
    ) {
        return;
    }
    let cluster = Cluster::start();
    let dir = tempfile::tempdir().expect("temporary directory");
    let token = |name: &str, value: &str| {
        let file = dir.path().join(name);
        std::fs::write(&file, format!("{value}\n")).expect("token file");
        file
    };
    let client_token = "slurm-client-token";
    let client_file = token("client-token", client_token);
    let worker_file = token("worker-token", "slurm-worker-token");
    let mut command = Command::new(bin("vbi-server"));
    command
        .args(["--listen", "127.0.0.1:0", "--local-workers", "0"])
        .arg("--database")
        .arg(dir.path().join("vbi.sqlite"))
        .args(["--rows-per-batch", "4"])
        .arg("--client-token-file")
        .arg(&client_file)
        .arg("--worker-token-file")
        .arg(&worker_file);
    let (_server, url) = start_server(command, &dir.path().join("server.log"));

    // 32 batches of 4 rows (24 bridge runs each): enough for every task to take some.
    let definition = bridge_study("slurm", 64, 2);
    let submitted = http(
        "POST",
        &format!("{url}/v1/studies"),
        Some(&definition.to_string()),
        Some(client_token),
    );
    assert_eq!(submitted.status, 201, "{}", submitted.body);
    let id = submitted.json()["id"].as_str().expect("id").to_string();

    let script = workspace().join("docker/slurm/vbi-workers.sbatch");
    let export = format!(
        "ALL,VBI_SERVER={url},VBI_WORKER_TOKEN_FILE={},VBI_WORKER={},\
         VBI_EXIT_WHEN_IDLE_SECONDS=2",
        worker_file.display(),
        bin("vbi-worker").display()
    );
    let output = format!("{}/worker-%A_%a.log", dir.path().display());
    let chdir = dir.path().to_string_lossy().into_owned();
    let started = Instant::now();
    let job = cluster
        .client(
            "sbatch",
            &[
                "--parsable",
                "--array=0-2",
                "--cpus-per-task=1",
                "--chdir",
                &chdir,
                "--output",
                &output,
                "--export",
                &export,
                &script.to_string_lossy(),
            ],
        )
        .trim()
        .to_string();
    let mut cluster = cluster;
    cluster.jobs.push(job.clone());

    let status_url = format!("{url}/v1/studies/{id}");
    wait_for("the study finishes", Duration::from_secs(90), || {
        let state = http("GET", &status_url, None, Some(client_token)).json()["state"].clone();
        assert!(state != "failed" && state != "cancelled", "{state}");
        state == "succeeded"
    });
    let finished = started.elapsed();
    wait_for(
        "every array task leaves once the queue is empty",
        Duration::from_secs(30),
        || {
            let tasks = cluster.tasks(&job);
            tasks.len() == 3
                && tasks
                    .iter()
                    .all(|(state, _)| FINAL_STATES.contains(&state.as_str()))
        },
    );
    let tasks = cluster.tasks(&job);
    let logs = || {
        (0..3)
            .map(|i| {
                let f = dir.path().join(format!("worker-{job}_{i}.log"));
                format!(
                    "--- task {i}\n{}",
                    std::fs::read_to_string(f).unwrap_or_default()
                )
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    for (state, exit) in &tasks {
        assert_eq!(
            (state.as_str(), exit.as_str()),
            ("COMPLETED", "0:0"),
            "{tasks:?}\n{}",
            logs()
        );
    }
    let results = http(
        "GET",
        &format!("{url}/v1/studies/{id}/results"),
        None,
        Some(client_token),
    );
    assert_eq!(results.status, 200, "{}", results.body);
    // serde_json compares numbers as f64 exactly: equality here is bit-for-bit.
    assert_eq!(results.json(), reference(&definition));
    let workers = http(
        "GET",
        &format!("{url}/v1/workers"),
        None,
        Some(client_token),
    )
    .json();
    let names: Vec<String> = workers["workers"]
        .as_array()
        .expect("workers")
        .iter()
        .filter(|w| w["batches_done"].as_u64().unwrap_or(0) > 0)
        .map(|w| w["worker"].as_str().unwrap_or("").to_string())
        .collect();
    assert!(
        !names.is_empty()
            && names
                .iter()
                .all(|n| n.starts_with(&format!("slurm-{job}-"))),
        "the batches were done by the array's tasks: {workers}"
    );
    eprintln!(
        "slurm: job {job}: study done {:.1} s after sbatch, by {names:?}; tasks {tasks:?}",
        finished.as_secs_f64()
    );
}
