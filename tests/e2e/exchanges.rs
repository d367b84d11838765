//! `vbi-worker run` speaks `POST /v1/exchanges`: the leases, heartbeats and hand-ins of its
//! threads share round trips (docs/service.md §3.11), and the results are those of
//! `vbi-worker study` bit for bit; against a server without the route it uses the single routes.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Command, Stdio};
use std::time::Duration;
use vbi_tests::{binaries, ishigami, reference_results, Api, Server, Worker};

#[test]
fn one_worker_of_four_threads_shares_its_round_trips_and_reproduces_the_local_study() {
    let server = Server::start(&["--rows-per-batch", "4"]);
    let definition = ishigami("exchanges", 128, 2);
    let id = server.submit(&definition);
    let _worker = Worker::start(&server.url, &["--threads", "4", "--name", "x"]);
    let status = server.wait_finished(&id, Duration::from_secs(120));
    assert_eq!(status["state"], "succeeded", "{status}");
    // serde_json compares numbers as f64 exactly: equality here is bit-for-bit.
    assert_eq!(server.results(&id), reference_results(&definition));
    let exchanges = server.metric("vbi_exchanges_total");
    let leases = server.metric("vbi_leases_total");
    let results = server.metric("vbi_results_total");
    assert_eq!(
        results,
        2.0 * 32.0,
        "every batch handed in once (128 rows / 4, 2 sets)"
    );
    assert!(exchanges > 0.0, "the worker used exchanges");
    // Two single-route requests a batch (lease, hand-in) would give 1 item a request; each
    // hand-in carries its thread's next lease request, and the threads share exchanges.
    let per_exchange = (leases + results) / exchanges;
    assert!(
        per_exchange > 1.0,
        "{leases} leases + {results} hand-ins in {exchanges} exchanges: {per_exchange} each"
    );
}

#[test]
fn a_server_without_exchanges_is_served_through_the_single_routes() {
    let server = Server::start(&["--rows-per-batch", "8"]);
    let proxy = without_exchanges(&server.url);
    let definition = ishigami("older server", 64, 2);
    let id = server.submit(&definition);
    let log = tempfile::NamedTempFile::new().unwrap();
    let mut worker = Command::new(&binaries().worker)
        .args(["run", "--server", &proxy, "--threads", "3"])
        .args(["--idle-poll-seconds", "0.05", "--lease-wait-seconds", "1"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(log.reopen().unwrap())
        .spawn()
        .expect("spawning vbi-worker");
    let status = server.wait_finished(&id, Duration::from_secs(120));
    // SAFETY: kill(2) on our own child's pid, with a valid signal number.
    unsafe { libc::kill(worker.id() as i32, libc::SIGTERM) };
    let exit = worker.wait().unwrap();
    assert_eq!(status["state"], "succeeded", "{status}");
    assert_eq!(server.results(&id), reference_results(&definition));
    assert!(exit.success(), "{exit}");
    let stderr = std::fs::read_to_string(log.path()).unwrap();
    let said = stderr.matches("has no POST /v1/exchanges").count();
    assert_eq!(said, 1, "said once on stderr:\n{stderr}");
    assert_eq!(server.metric("vbi_exchanges_total"), 0.0);
}

/// A proxy in front of `upstream` that answers `404` to `/v1/exchanges`, as a server older
/// than the route does, and passes every other connection through.
fn without_exchanges(upstream: &str) -> String {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let upstream = upstream.trim_start_matches("http://").to_string();
    std::thread::spawn(move || {
        for client in listener.incoming().map_while(Result::ok) {
            let upstream = upstream.clone();
            std::thread::spawn(move || pass(client, &upstream));
        }
    });
    url
}

/// Reads the head of the connection's first request and answers `404` to an exchange, or
/// joins the connection to `upstream` (so later requests on it go there as well).
fn pass(client: TcpStream, upstream: &str) {
    let mut reader = BufReader::new(client.try_clone().unwrap());
    let mut head = String::new();
    loop {
        let mut line = String::new();
        if reader.read_line(&mut line).unwrap_or(0) == 0 {
            return;
        }
        head.push_str(&line);
        if line == "\r\n" {
            break;
        }
    }
    if head.starts_with("POST /v1/exchanges") {
        let length = (head.lines())
            .find_map(|l| {
                l.to_ascii_lowercase()
                    .strip_prefix("content-length:")?
                    .trim()
                    .parse()
                    .ok()
            })
            .unwrap_or(0);
        let mut body = vec![0; length];
        let _ = reader.read_exact(&mut body);
        let problem =
            r#"{"type":"about:blank","title":"Not Found","status":404,"detail":"no such route"}"#;
        let answer = format!(
            "HTTP/1.1 404 Not Found\r\nContent-Type: application/problem+json\r\n\
             Content-Length: {}\r\nConnection: close\r\n\r\n{problem}",
            problem.len()
        );
        let _ = (&client).write_all(answer.as_bytes());
        return;
    }
    let mut server = TcpStream::connect(upstream).unwrap();
    server.write_all(head.as_bytes()).unwrap();
    // What the reader buffered past the head goes first, then the rest of the connection.
    server.write_all(reader.buffer()).unwrap();
    let mut back = server.try_clone().unwrap();
    let mut to_client = client.try_clone().unwrap();
    std::thread::spawn(move || {
        let _ = std::io::copy(&mut back, &mut to_client);
        let _ = to_client.shutdown(std::net::Shutdown::Both);
    });
    let mut from_client = client;
    let _ = std::io::copy(&mut from_client, &mut server);
    let _ = server.shutdown(std::net::Shutdown::Write);
}
