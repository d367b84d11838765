//! Connections that never finish their request: closed after the header or body deadline, at
//! most a bounded number open, the server reachable meanwhile, a shutdown that does not wait
//! on them for ever, and a descriptor limit raised at start (docs/service.md §4, §5).

use crate::helpers::{raw_answer, raw_send, spawn_app, TestApp};
use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

/// A request cut off in the middle of a header, as a slow-request flood sends.
const HALF_SENT: &[u8] = b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX: ";

fn half_sent(app: &TestApp) -> TcpStream {
    let mut stream = TcpStream::connect(app.url.trim_start_matches("http://")).unwrap();
    stream.write_all(HALF_SENT).unwrap();
    stream
}

/// Whether the server closes `stream` within `within` (an answer before the close is fine).
fn closed_within(stream: &mut TcpStream, within: Duration) -> bool {
    let until = Instant::now() + within;
    let mut buffer = [0u8; 1024];
    loop {
        let left = until.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return false;
        }
        stream.set_read_timeout(Some(left)).unwrap();
        match stream.read(&mut buffer) {
            Ok(0) => return true,
            Ok(_) => continue,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                return false
            }
            Err(_) => return true,
        }
    }
}

fn healthz(app: &TestApp) -> u16 {
    raw_answer(raw_send(app, "GET", "/healthz", &[], "")).status
}

#[test]
fn half_sent_requests_are_closed_at_the_header_deadline_and_the_server_answers_meanwhile() {
    let app = spawn_app(&["--header-read-seconds", "1"]);
    let started = Instant::now();
    let mut flood: Vec<TcpStream> = (0..64).map(|_| half_sent(&app)).collect();
    assert_eq!(healthz(&app), 200, "reachable during the flood");
    for stream in &mut flood {
        assert!(
            closed_within(stream, Duration::from_secs(10)),
            "a half-sent request still open after {:?}",
            started.elapsed()
        );
    }
    assert!(
        started.elapsed() >= Duration::from_millis(900),
        "closed before the deadline: {:?}",
        started.elapsed()
    );
    assert_eq!(healthz(&app), 200);
}

#[test]
fn a_body_that_stops_arriving_fails_and_frees_its_connection() {
    let app = spawn_app(&["--body-idle-seconds", "0.5"]);
    let address = app.url.trim_start_matches("http://");
    let mut stream = TcpStream::connect(address).unwrap();
    let head = format!(
        "POST /v1/studies HTTP/1.1\r\nHost: {address}\r\nContent-Type: application/json\r\n\
         Content-Length: 1000\r\n\r\n{{\"name\": "
    );
    stream.write_all(head.as_bytes()).unwrap();
    let started = Instant::now();
    let mut answer = Vec::new();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let read = stream.read_to_end(&mut answer);
    assert!(read.is_ok() || !answer.is_empty(), "no answer: {read:?}");
    let text = String::from_utf8_lossy(&answer);
    assert!(text.starts_with("HTTP/1.1 4"), "{text}");
    let waited = started.elapsed();
    assert!(
        (Duration::from_millis(400)..Duration::from_secs(5)).contains(&waited),
        "answered after {waited:?}"
    );
}

#[test]
fn connections_beyond_the_bound_wait_until_one_closes() {
    let app = spawn_app(&["--max-connections", "3", "--header-read-seconds", "60"]);
    let mut flood: Vec<TcpStream> = (0..3).map(|_| half_sent(&app)).collect();
    // Let the server accept the three first.
    std::thread::sleep(Duration::from_millis(200));
    let mut waiting = raw_send(&app, "GET", "/healthz", &[], "");
    waiting
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let mut byte = [0u8; 1];
    let early = waiting.read(&mut byte);
    assert!(
        matches!(&early, Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut)),
        "a fourth connection was served beside three open ones: {early:?}"
    );
    drop(flood.pop());
    waiting
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut rest = Vec::new();
    let _ = waiting.read_to_end(&mut rest);
    let text = String::from_utf8_lossy(&rest);
    assert!(text.starts_with("HTTP/1.1 200"), "{text:?}");
}

#[test]
fn a_shutdown_closes_a_half_sent_request_after_its_grace() {
    let app = spawn_app(&[
        "--header-read-seconds",
        "60",
        "--shutdown-grace-seconds",
        "0.5",
    ]);
    let mut stuck = half_sent(&app);
    std::thread::sleep(Duration::from_millis(100));
    let (done, finished) = std::sync::mpsc::channel();
    let started = Instant::now();
    std::thread::spawn(move || {
        let _ = done.send(app.stop().map_err(|e| e.to_string()));
    });
    let stopped = finished
        .recv_timeout(Duration::from_secs(20))
        .expect("the shutdown waited on a half-sent request");
    assert_eq!(stopped, Ok(()));
    assert!(
        started.elapsed() >= Duration::from_millis(400),
        "closed before its grace: {:?}",
        started.elapsed()
    );
    assert!(closed_within(&mut stuck, Duration::from_secs(1)));
}

#[cfg(unix)]
#[test]
fn the_server_raises_its_descriptor_limit_to_the_hard_limit() {
    let read = || {
        let mut limit = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit only writes the struct passed.
        assert_eq!(
            unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) },
            0
        );
        limit
    };
    let before = read();
    // Lowered (not below what the other tests running beside this one need), then raised.
    let lowered = libc::rlimit {
        rlim_cur: (before.rlim_max / 2).max(before.rlim_cur.min(before.rlim_max)),
        rlim_max: before.rlim_max,
    };
    let lowered = if lowered.rlim_cur == before.rlim_max && before.rlim_max > 4096 {
        libc::rlimit {
            rlim_cur: before.rlim_max / 2,
            ..lowered
        }
    } else {
        lowered
    };
    // SAFETY: setrlimit only reads the struct passed.
    assert_eq!(unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &lowered) }, 0);
    let app = spawn_app(&[]);
    let after = read();
    assert_eq!(
        after.rlim_cur, after.rlim_max,
        "soft limit at the hard limit"
    );
    assert_eq!(healthz(&app), 200);
}
