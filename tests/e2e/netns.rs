//! Workers on other hosts, with the network failing: the server and two workers each in their
//! own network namespace, joined by veth links to a bridge in a fourth. One worker's link is cut
//! in the middle of its batch (its lease expires and the batch is run again by the other), then
//! restored (its late result is refused by the fence); the other worker's link has delay and
//! loss. The study must still give the local run's results bit for bit, each batch counted once.

use crate::deploy_kit::{
    bridge_study, http, metric, prerequisites, reference, run, start_server, wait_for, Answer,
    Process,
};
use serde_json::Value;
use std::io::Write;
use std::os::fd::AsRawFd;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The test network: namespaces `<prefix>-{sw,srv,w1,w2}`, deleted when dropped.
struct Network {
    prefix: String,
    namespaces: Vec<String>,
}

impl Network {
    /// Subnet of the test hosts (their own addresses, inside the namespaces only).
    const SERVER: &'static str = "10.77.0.1";

    fn new() -> Network {
        let mut net = Network {
            prefix: format!("vbi{}", std::process::id()),
            namespaces: Vec::new(),
        };
        for role in ["sw", "srv", "w1", "w2"] {
            let ns = net.ns(role);
            run("ip", &["netns", "add", &ns]);
            net.namespaces.push(ns.clone());
            run("ip", &["-n", &ns, "link", "set", "lo", "up"]);
        }
        let sw = net.ns("sw");
        run("ip", &["-n", &sw, "link", "add", "br0", "type", "bridge"]);
        run("ip", &["-n", &sw, "link", "set", "br0", "up"]);
        for (role, host) in [("srv", 1), ("w1", 2), ("w2", 3)] {
            let ns = net.ns(role);
            // eth0 in the host's namespace, its peer (named after the host) on the bridge.
            run(
                "ip",
                &[
                    "link", "add", "eth0", "netns", &ns, "type", "veth", "peer", "name", role,
                    "netns", &sw,
                ],
            );
            run("ip", &["-n", &sw, "link", "set", role, "master", "br0"]);
            run("ip", &["-n", &sw, "link", "set", role, "up"]);
            let address = format!("10.77.0.{host}/24");
            run("ip", &["-n", &ns, "addr", "add", &address, "dev", "eth0"]);
            run("ip", &["-n", &ns, "link", "set", "eth0", "up"]);
        }
        net
    }

    fn ns(&self, role: &str) -> String {
        format!("{}-{role}", self.prefix)
    }

    /// A command run inside `role`'s namespace.
    fn exec(&self, role: &str, program: &std::path::Path) -> Command {
        let mut command = Command::new("ip");
        command.args(["netns", "exec", &self.ns(role)]).arg(program);
        command
    }

    /// Plugs (`up`) or unplugs (`down`) a host's cable at the bridge.
    fn link(&self, role: &str, state: &str) {
        run("ip", &["-n", &self.ns("sw"), "link", "set", role, state]);
    }

    /// Adds delay and loss to a host's link, both ways. With `tc netem` when the kernel has
    /// it; otherwise a token-bucket rate limit (queueing delay) and random drops by nftables.
    /// Returns what was applied.
    fn impair(&self, role: &str) -> String {
        let (ns, sw) = (self.ns(role), self.ns("sw"));
        let netem = |namespace: &str, dev: &str| {
            Command::new("tc")
                .args(["-n", namespace, "qdisc", "add", "dev", dev, "root", "netem"])
                .args(["delay", "40ms", "10ms", "loss", "3%"])
                .output()
                .map(|o| o.status.success())
                .unwrap_or(false)
        };
        if netem(&ns, "eth0") && netem(&sw, role) {
            return "tc netem: 40 ms ± 10 ms delay and 3 % loss each way".into();
        }
        let _ = writeln!(
            std::io::stderr(),
            "NOTE netns: this kernel has no tc netem (sch_netem); impairing the link with a \
             tbf rate limit and nftables random drops instead"
        );
        for (namespace, dev) in [(ns.as_str(), "eth0"), (sw.as_str(), role)] {
            run(
                "tc",
                &[
                    "-n", namespace, "qdisc", "add", "dev", dev, "root", "tbf", "rate", "2mbit",
                    "burst", "8kb", "latency", "200ms",
                ],
            );
        }
        let rules = "table inet vbi_impair {
            chain input { type filter hook input priority 0; policy accept;
                          numgen random mod 100 < 3 drop; }
            chain output { type filter hook output priority 0; policy accept;
                           numgen random mod 100 < 3 drop; }
        }";
        let mut nft = Command::new("ip")
            .args(["netns", "exec", &ns, "nft", "-f", "-"])
            .stdin(Stdio::piped())
            .spawn()
            .expect("running nft");
        std::io::Write::write_all(nft.stdin.as_mut().expect("nft stdin"), rules.as_bytes())
            .expect("writing the nft rules");
        drop(nft.stdin.take());
        assert!(nft.wait().expect("nft").success(), "nft refused the rules");
        "tbf 2 mbit/s (up to 200 ms queueing delay) and 3 % random loss each way".into()
    }

    /// Runs `f` on a thread that has joined `role`'s network namespace.
    fn within<T: Send>(&self, role: &str, f: impl FnOnce() -> T + Send) -> T {
        let path = format!("/run/netns/{}", self.ns(role));
        std::thread::scope(|scope| {
            scope
                .spawn(|| {
                    let file = std::fs::File::open(&path).expect("namespace file");
                    // SAFETY: setns(2) on an open namespace file; it only moves this thread,
                    // which the scope ends before returning.
                    let rc = unsafe { libc::setns(file.as_raw_fd(), libc::CLONE_NEWNET) };
                    assert_eq!(
                        rc,
                        0,
                        "setns into {path}: {}",
                        std::io::Error::last_os_error()
                    );
                    f()
                })
                .join()
                .expect("thread in the namespace")
        })
    }
}

impl Drop for Network {
    fn drop(&mut self) {
        for ns in self.namespaces.iter().rev() {
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

/// The server as seen from inside its own namespace, with the client token.
struct Api<'a> {
    net: &'a Network,
    url: String,
    token: &'a str,
}

impl Api<'_> {
    fn call(&self, method: &str, path: &str, body: Option<&str>) -> Answer {
        let url = format!("{}{path}", self.url);
        self.net
            .within("srv", || http(method, &url, body, Some(self.token)))
    }

    fn status(&self, id: &str) -> Value {
        let answer = self.call("GET", &format!("/v1/studies/{id}"), None);
        assert_eq!(answer.status, 200, "{}", answer.body);
        answer.json()
    }

    fn metric(&self, name: &str) -> f64 {
        metric(&self.call("GET", "/metrics", None).body, name)
    }
}

#[test]
fn a_cut_link_and_a_lossy_link_still_give_the_local_results() {
    if !prerequisites(
        "netns",
        &["ip", "tc", "nft"],
        true,
        ".ci/install-deploy-tools",
    ) {
        return;
    }
    // Declared first so it is dropped last, after every process in its namespaces.
    let net = Network::new();
    let dir = tempfile::tempdir().expect("temporary directory");
    let (client_token, worker_token) = ("netns-client-token", "netns-worker-token");
    let token_file = dir.path().join("worker-token");
    std::fs::write(&token_file, format!("{worker_token}\n")).expect("token file");
    let server_bin = crate::deploy_kit::bin("vbi-server");
    let worker_bin = crate::deploy_kit::bin("vbi-worker");

    // Heartbeats come every lease/3 = 2 s; a batch (32 rows, 192 bridge runs) takes well under
    // that, so the cut worker sends none during the cut and ends with a result to hand in.
    let lease_seconds = 6.0;
    let mut command = net.exec("srv", &server_bin);
    command
        .args(["--listen", &format!("{}:8080", Network::SERVER)])
        .arg("--database")
        .arg(dir.path().join("vbi.sqlite"))
        .args(["--local-workers", "0", "--rows-per-batch", "32"])
        .args(["--lease-seconds", &lease_seconds.to_string()])
        .args([
            "--client-token",
            client_token,
            "--worker-token",
            worker_token,
        ]);
    let (_server, url) = start_server(command, &dir.path().join("server.log"));
    assert_eq!(url, format!("http://{}:8080", Network::SERVER));
    let api = Api {
        net: &net,
        url: url.clone(),
        token: client_token,
    };
    // Beyond loopback the server insists on its tokens.
    let anonymous = net.within("srv", || {
        http("POST", &format!("{url}/v1/leases"), Some("{}"), None)
    });
    assert_eq!(anonymous.status, 401, "{}", anonymous.body);

    let definition = bridge_study("netns", 64, 2);
    let submitted = api.call("POST", "/v1/studies", Some(&definition.to_string()));
    assert_eq!(submitted.status, 201, "{}", submitted.body);
    let id = submitted.json()["id"]
        .as_str()
        .expect("study id")
        .to_string();
    let batches = 2 * 2; // 64 rows in batches of 32, per phase set

    let worker = |role: &str| {
        let mut command = net.exec(role, &worker_bin);
        command
            .args(["run", "--server", &url, "--token-file"])
            .arg(&token_file)
            .args(["--threads", "1", "--name", role])
            .args([
                "--idle-poll-seconds",
                "0.05",
                "--max-backoff-seconds",
                "0.5",
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.path().join(format!("{role}.log"))).unwrap());
        Process::spawn(role, &mut command)
    };

    // Worker 1 alone takes the first batch; its cable is pulled while it computes.
    let _w1 = worker("w1");
    wait_for("worker 1 leases a batch", Duration::from_secs(20), || {
        api.status(&id)["progress"]["batches"]["leased"] == 1
    });
    net.link("w1", "down");
    let cut = Instant::now();
    let status = api.status(&id);
    assert_eq!(
        status["progress"]["batches"]["done"], 0,
        "worker 1 finished its batch before the cut; the test needs longer batches: {status}"
    );

    // Worker 2 on a slow, lossy link does the rest, and the cut batch once its lease expires.
    let impairment = net.impair("w2");
    let _w2 = worker("w2");
    wait_for("the study finishes", Duration::from_secs(60), || {
        let state = api.status(&id)["state"].clone();
        assert!(state != "failed" && state != "cancelled", "{state}");
        state == "succeeded"
    });
    let partitioned = cut.elapsed();
    assert!(api.metric("vbi_leases_expired_total") >= 1.0);

    // Back on the network, worker 1 hands in its result for the expired attempt: refused.
    net.link("w1", "up");
    let w1_log = || std::fs::read_to_string(dir.path().join("w1.log")).unwrap_or_default();
    let back = Instant::now();
    while api.metric("vbi_results_refused_total") < 1.0 {
        assert!(
            back.elapsed() < Duration::from_secs(45),
            "worker 1's late result did not reach the server within 45 s; its log:\n{}",
            w1_log()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let w1_log = w1_log();
    assert!(
        // Refused by the lease secret (the batch was leased again), before its body was read.
        w1_log.contains("not handed back") && w1_log.contains("Lease-Secret"),
        "worker 1's log:\n{w1_log}"
    );

    // Each batch counted once, and the results are the local run's, bit for bit.
    assert_eq!(api.metric("vbi_results_total"), batches as f64);
    let status = api.status(&id);
    assert_eq!(status["progress"]["batches"]["done"], batches);
    assert_eq!(
        status["progress"]["runs_done"],
        status["progress"]["runs_total"]
    );
    let results = api.call("GET", &format!("/v1/studies/{id}/results"), None);
    assert_eq!(results.status, 200, "{}", results.body);
    // serde_json compares numbers as f64 exactly: equality here is bit-for-bit.
    assert_eq!(results.json(), reference(&definition));
    let workers = api.call("GET", "/v1/workers", None).json();
    eprintln!(
        "netns: link of w1 cut for {:.1} s; w2 under {impairment}; workers {}",
        partitioned.as_secs_f64(),
        workers["workers"]
    );
}
