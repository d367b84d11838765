//! Kills: a worker killed mid-batch, and the server killed mid-study, change nothing in the
//! results.

use std::time::Duration;
use vbi_tests::{free_port, ishigami, reference_results, Api, Server, Worker};

#[test]
fn a_worker_killed_mid_batch_changes_nothing() {
    let server = Server::start(&["--lease-seconds", "0.5", "--rows-per-batch", "512"]);
    let definition = ishigami("worker kill", 8192, 2);
    let id = server.submit(&definition);
    let victim = Worker::start(&server.url, &["--threads", "1", "--name", "victim"]);
    // Freeze the victim; kill it once it is frozen holding a lease (mid-batch).
    let mut killed = false;
    for _ in 0..2_000 {
        victim.signal(libc::SIGSTOP);
        std::thread::sleep(Duration::from_millis(5));
        let status = server.study(&id);
        if status["progress"]["batches"]["leased"] == 1 {
            victim.signal(libc::SIGKILL);
            killed = true;
            break;
        }
        assert_ne!(
            status["state"], "succeeded",
            "the victim finished before being caught"
        );
        victim.signal(libc::SIGCONT);
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(killed, "never caught the victim holding a lease");
    let _rescuer = Worker::start(&server.url, &["--threads", "2", "--name", "rescuer"]);
    let status = server.wait_finished(&id, Duration::from_secs(60));
    assert_eq!(status["state"], "succeeded", "{status}");
    assert!(
        server.metric("vbi_leases_expired_total") >= 1.0,
        "the lease had to expire"
    );
    assert_eq!(server.results(&id), reference_results(&definition));
}

#[test]
fn the_server_killed_mid_study_loses_nothing_acknowledged() {
    let port = free_port();
    let mut server = Server::start_on(
        &format!("127.0.0.1:{port}"),
        &["--rows-per-batch", "16", "--lease-seconds", "1"],
    );
    let definition = ishigami("server kill", 128, 2);
    let id = server.submit(&definition);
    // Hand in three batches by hand; each 200 means "committed".
    let study = vbi_shared::study::Study::from_value(&definition).unwrap();
    let mut acknowledged = Vec::new();
    for _ in 0..3 {
        let lease = server
            .post("/v1/leases", r#"{"worker":"hand"}"#, None)
            .json();
        let spec = serde_json::from_value(lease["spec"].clone()).unwrap();
        let output = study
            .evaluate(&spec, &mut |_| std::ops::ControlFlow::Continue(()))
            .unwrap()
            .unwrap();
        let body = serde_json::json!({"attempt": lease["attempt"], "output": output}).to_string();
        let path = format!("/v1/batches/{}/result", lease["batch_id"]);
        assert_eq!(server.post_held(&path, &body, &lease).status, 200);
        acknowledged.push((path, body, lease));
    }
    // A worker is running when the server dies; it must ride out the outage.
    let _worker = Worker::start(&server.url, &["--threads", "1"]);
    std::thread::sleep(Duration::from_millis(100));
    server.kill();
    std::thread::sleep(Duration::from_millis(300));
    server.restart();
    // Every acknowledged result survived, byte for byte: resubmitting it is a duplicate.
    for (path, body, lease) in &acknowledged {
        let reply = server.post_held(path, body, lease);
        assert_eq!(reply.status, 200, "{}", reply.body);
        assert_eq!(reply.json()["duplicate"], true, "{path} was lost");
    }
    let status = server.wait_finished(&id, Duration::from_secs(60));
    assert_eq!(status["state"], "succeeded", "{status}");
    assert_eq!(server.results(&id), reference_results(&definition));
}

#[test]
fn sigterm_releases_the_batch_and_exits_cleanly() {
    let server = Server::start(&["--rows-per-batch", "65536", "--lease-seconds", "60"]);
    // One big batch per phase set, so the worker is surely mid-batch when told to stop.
    let id = server.submit(&ishigami("sigterm", 1 << 19, 1));
    let mut worker = Worker::start(&server.url, &["--threads", "1"]);
    vbi_tests::wait_until(Duration::from_secs(20), || {
        server.study(&id)["progress"]["batches"]["leased"] == 1
    });
    worker.signal(libc::SIGTERM);
    let exit = worker
        .wait_exit(Duration::from_secs(20))
        .expect("worker exits");
    assert!(exit.success(), "{exit:?}");
    let status = server.study(&id);
    // Released at once (no 60 s lease to wait out) unless it had just finished the batch.
    let batches = &status["progress"]["batches"];
    assert_eq!(batches["leased"], 0, "{status}");
    assert_eq!(server.metric("vbi_leases_expired_total"), 0.0);
}
