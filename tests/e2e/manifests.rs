//! The Kubernetes recipe: `docker/k8s/*.yaml` pass the Kubernetes schemas (kubernetes-validate,
//! strict, offline), agree with the image and the binaries (every variable is one the binaries
//! read, the probes reach `/healthz` on the listening port, the volume claim holds the
//! database, the user is the image's), and the pods' containers, run as the kubelet would run
//! them in a namespace of their own, complete a study with the local run's results.

use crate::container::{image, server_stdout, Rootfs, Sandbox};
use crate::deploy_kit::{
    bin, bridge_study, prerequisites, reference, wait_for, workspace, Process,
};
use serde::Deserialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::time::Duration;

const FILES: [&str; 2] = ["docker/k8s/server.yaml", "docker/k8s/worker.yaml"];

/// Every document of the manifests, by `kind/name`.
fn resources() -> BTreeMap<String, Value> {
    let mut all = BTreeMap::new();
    for file in FILES {
        let text = std::fs::read_to_string(workspace().join(file)).expect("manifest");
        for document in yaml_serde::Deserializer::from_str(&text) {
            let value = Value::deserialize(document).unwrap_or_else(|e| panic!("{file}: {e}"));
            let key = format!(
                "{}/{}",
                value["kind"].as_str().unwrap(),
                value["metadata"]["name"]
            );
            all.insert(key.replace('"', ""), value);
        }
    }
    all
}

/// The first container of a workload.
fn container(workload: &Value) -> &Value {
    &workload["spec"]["template"]["spec"]["containers"][0]
}

/// A container's environment, with `secretKeyRef`s read from `secrets` and
/// `resourceFieldRef`s from its resources.
fn env(
    container: &Value,
    secrets: &BTreeMap<(String, String), String>,
) -> BTreeMap<String, String> {
    let mut env = BTreeMap::new();
    for var in container["env"].as_array().expect("env list") {
        let name = var["name"].as_str().unwrap().to_string();
        let value = if let Some(v) = var["value"].as_str() {
            v.to_string()
        } else if let Some(secret) = var["valueFrom"].get("secretKeyRef") {
            let key = (
                secret["name"].as_str().unwrap().to_string(),
                secret["key"].as_str().unwrap().to_string(),
            );
            secrets
                .get(&key)
                .unwrap_or_else(|| panic!("{name} reads an unknown secret {key:?}"))
                .clone()
        } else if let Some(field) = var["valueFrom"].get("resourceFieldRef") {
            let resource = field["resource"].as_str().unwrap();
            let (kind, what) = resource.split_once('.').unwrap();
            container["resources"][kind][what]
                .as_str()
                .unwrap_or_else(|| panic!("{name} reads {resource}, which is not set"))
                .to_string()
        } else {
            panic!("{name}: unsupported env source {var}")
        };
        env.insert(name, value);
    }
    env
}

/// The environment variables a binary reads, from its `--help`.
fn variables(program: &str, args: &[&str]) -> Vec<String> {
    let out = Command::new(bin(program))
        .args(args)
        .arg("--help")
        .output()
        .expect("--help");
    let help = String::from_utf8_lossy(&out.stdout);
    // clap's `[env: NAME=…]`, and the `$NAME` a flag's help names where the variable it falls
    // back on depends on the command (the token of the client commands and of `run`).
    let clap = help
        .split("[env: ")
        .skip(1)
        .map(|rest| rest.split(['=', ']']).next().unwrap().to_string());
    let named = help.split('$').skip(1).map(|rest| {
        rest.chars()
            .take_while(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || *c == '_')
            .collect::<String>()
    });
    clap.chain(named).filter(|name| !name.is_empty()).collect()
}

/// The secret the README tells to create, with test values.
fn secrets() -> BTreeMap<(String, String), String> {
    [
        ("client-token", "k8s-client-token"),
        ("worker-token", "k8s-worker-token"),
    ]
    .into_iter()
    .map(|(k, v)| (("vbi-tokens".to_string(), k.to_string()), v.to_string()))
    .collect()
}

#[test]
fn the_manifests_pass_the_kubernetes_schemas() {
    if !prerequisites(
        "kubernetes-validate",
        &["kubernetes-validate"],
        false,
        ".ci/install-deploy-tools",
    ) {
        return;
    }
    let out = Command::new("kubernetes-validate")
        .arg("--strict")
        .args(FILES)
        .current_dir(workspace())
        .output()
        .expect("running kubernetes-validate");
    let report =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{report}");
    // Three resources, each checked against the schemas.
    assert_eq!(
        report.matches(" passed for resource ").count(),
        3,
        "{report}"
    );
}

#[test]
fn the_manifests_agree_with_the_image_and_the_binaries() {
    let all = resources();
    let image = image();
    let server = &all["StatefulSet/vbi-server"];
    let service = &all["Service/vbi-server"];
    let worker = &all["Deployment/vbi-worker"];
    let secrets = secrets();
    let server_env = env(container(server), &secrets);
    let worker_env = env(container(worker), &secrets);
    let server_vars = variables("vbi-server", &[]);
    let worker_vars = variables("vbi-worker", &["run"]);
    for name in server_env.keys() {
        assert!(server_vars.contains(name), "vbi-server reads no {name}");
    }
    for name in worker_env.keys() {
        assert!(worker_vars.contains(name), "vbi-worker run reads no {name}");
    }
    // The server: one writer, listening on the port the probes and the Service use.
    assert_eq!(server["spec"]["replicas"], 1);
    let port: u16 = server_env["VBI_LISTEN"]
        .rsplit(':')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(port, image.expose[0]);
    let ports = container(server)["ports"].as_array().unwrap();
    let named = |name: &str| {
        ports
            .iter()
            .find(|p| p["name"] == name)
            .map(|p| p["containerPort"].as_u64().unwrap() as u16)
    };
    for probe in ["readinessProbe", "livenessProbe"] {
        let get = &container(server)[probe]["httpGet"];
        assert_eq!(get["path"], "/healthz", "{probe}");
        let probe_port = get["port"]
            .as_str()
            .and_then(named)
            .or(get["port"].as_u64().map(|p| p as u16));
        assert_eq!(probe_port, Some(port), "{probe}");
    }
    assert_eq!(
        service["spec"]["ports"][0]["targetPort"]
            .as_str()
            .and_then(named),
        Some(port)
    );
    // The database lives on the volume claim, mounted where the image keeps its volume.
    let mount = &container(server)["volumeMounts"][0];
    assert_eq!(mount["mountPath"], image.volumes[0].as_str());
    assert!(server_env["VBI_DATABASE"].starts_with(&image.volumes[0]));
    assert_eq!(
        server["spec"]["volumeClaimTemplates"][0]["metadata"]["name"],
        mount["name"]
    );
    // Both run as the image's user, and the worker reaches the Service with the server's token.
    for workload in [server, worker] {
        let security = &workload["spec"]["template"]["spec"]["securityContext"];
        assert_eq!(security["runAsNonRoot"], true);
        assert_eq!(security["runAsUser"], image.user.0);
    }
    let service_url = format!(
        "http://{}:{}",
        service["metadata"]["name"].as_str().unwrap(),
        service["spec"]["ports"][0]["port"]
    );
    assert_eq!(worker_env["VBI_SERVER"], service_url);
    assert_eq!(
        worker_env["VBI_WORKER_TOKEN"],
        server_env["VBI_WORKER_TOKEN"]
    );
}

#[test]
fn the_pods_run_a_study_as_the_kubelet_would_start_them() {
    if !prerequisites(
        "k8s pods",
        &["ip", "setpriv"],
        true,
        ".ci/install-deploy-tools",
    ) {
        return;
    }
    let all = resources();
    let image = image();
    let secrets = secrets();
    let server = container(&all["StatefulSet/vbi-server"]);
    let worker = container(&all["Deployment/vbi-worker"]);
    let user = |workload: &Value| {
        let s = &workload["spec"]["template"]["spec"]["securityContext"];
        (
            s["runAsUser"].as_u64().unwrap() as u32,
            s["runAsGroup"].as_u64().unwrap() as u32,
        )
    };
    let sandbox = Sandbox::new("pod", &["vbi-server"]);
    let rootfs = Rootfs::new(&image);
    let workdir = rootfs.path(&image.workdir);
    // The kubelet's rule: `command` replaces ENTRYPOINT, `args` replaces CMD; env adds to ENV.
    let argv = |c: &Value| -> Vec<String> {
        let list = |v: &Value| -> Option<Vec<String>> {
            v.as_array()
                .map(|a| a.iter().map(|s| s.as_str().unwrap().to_string()).collect())
        };
        match (list(&c["command"]), list(&c["args"])) {
            (Some(command), args) => [command, args.unwrap_or_default()].concat(),
            (None, Some(args)) => [vec![image.command[0].clone()], args].concat(),
            (None, None) => image.command.clone(),
        }
    };
    let environment = |c: &Value| {
        let mut e: BTreeMap<String, String> = image.env.clone();
        e.extend(env(c, &secrets));
        e.into_iter()
            .map(|(k, v)| (k, rootfs.map(&image, &v)))
            .collect::<BTreeMap<_, _>>()
    };

    let server_env = environment(server);
    let log = std::fs::File::create(rootfs.log()).unwrap();
    let mut command = sandbox.command(
        &argv(server),
        &server_env,
        user(&all["StatefulSet/vbi-server"]),
        &rootfs,
        &workdir,
    );
    command.stdout(Stdio::piped()).stderr(log);
    let mut server_process = Process::spawn("vbi-server pod", &mut command);
    server_stdout(&mut server_process)
        .recv_timeout(Duration::from_secs(30))
        .expect("the server pod starts");
    let probe = &server["readinessProbe"]["httpGet"];
    let base = format!("http://127.0.0.1:{}", image.expose[0]);
    let probe_url = format!("{base}{}", probe["path"].as_str().unwrap());
    wait_for(
        "the readiness probe passes",
        Duration::from_secs(10),
        || sandbox.http("GET", &probe_url, None, None).status == 200,
    );

    let mut command = sandbox.command(
        &argv(worker),
        &environment(worker),
        user(&all["Deployment/vbi-worker"]),
        &rootfs,
        &workdir,
    );
    command.stdout(Stdio::null()).stderr(Stdio::null());
    let _worker_process = Process::spawn("vbi-worker pod", &mut command);

    let client_token = &server_env["VBI_CLIENT_TOKEN"];
    let definition = bridge_study("k8s", 16, 2);
    let results = sandbox.run_study(&base, &definition, client_token);
    assert_eq!(results, reference(&definition));
}
