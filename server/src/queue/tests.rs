//! Unit tests of the queue's SQL on an in-memory database.

use super::codec::{decode_values, encode_values, BatchState};
use super::secrets::new_secret;
use super::studies::study_state;
use super::*;
use crate::settings::Leasing;
use crate::store::memory;
use rusqlite::Connection;
use uuid::Uuid;
use vbi_shared::api::StudyState;
use vbi_shared::batch::{BatchOutput, BatchSpec};

const LEASING: Leasing = Leasing::with(1_000, 3);

fn study(batches: u32, key: Option<&str>) -> NewStudy {
    NewStudy {
        id: Uuid::now_v7(),
        name: "t".into(),
        definition: r#"{"name":"t"}"#.into(),
        runs_per_row: 5,
        values_per_row: 5,
        runs_total: u64::from(batches) * 2 * 5,
        idempotency_key: key.map(str::to_string),
        batches: (0..batches)
            .map(|i| BatchSpec {
                phase_set: i / 2,
                row_start: (i % 2) * 2,
                row_end: (i % 2) * 2 + 2,
            })
            .collect(),
    }
}

fn output(spec: BatchSpec, x: f64) -> BatchOutput {
    BatchOutput {
        batch: spec,
        values: vec![x; 10],
    }
}

fn state(conn: &Connection, id: Uuid) -> StudyState {
    study_state(conn, &id.to_string()).unwrap()
}

#[test]
fn claims_alternate_between_studies_and_go_in_order_within_one() {
    let conn = memory();
    let a = study(3, None);
    let b = study(3, None);
    submit(&conn, &a, 0).unwrap();
    submit(&conn, &b, 0).unwrap();
    // One worker name per claim: a name holds at most `max_leases_per_worker` at once.
    let claims: Vec<Claimed> = (0..6)
        .map(|i| claim(&conn, &format!("w{i}"), 0, LEASING).unwrap().unwrap())
        .collect();
    let order: Vec<(Uuid, BatchSpec)> = claims.iter().map(|c| (c.study_id, c.spec)).collect();
    let expect = [
        (a.id, a.batches[0]),
        (b.id, b.batches[0]),
        (a.id, a.batches[1]),
        (b.id, b.batches[1]),
        (a.id, a.batches[2]),
        (b.id, b.batches[2]),
    ];
    assert_eq!(order, expect);
    assert!(claim(&conn, "w", 0, LEASING).unwrap().is_none());
    assert_eq!(state(&conn, a.id), StudyState::Running);
}

#[test]
fn results_are_fenced_by_attempt_and_expiry() {
    let conn = memory();
    let s = study(1, None);
    submit(&conn, &s, 0).unwrap();
    let first = claim(&conn, "w1", 0, LEASING).unwrap().unwrap();
    // Expired: refused even before the reaper runs.
    let late = commit_result(
        &conn,
        first.batch_id,
        1,
        first.secret.as_str(),
        &output(first.spec, 1.0),
        1_001,
    );
    assert!(matches!(late, Err(QueueError::Expired { .. })), "{late:?}");
    assert_eq!(reap(&conn, 1_001, LEASING).unwrap(), vec![first.batch_id]);
    let second = claim(&conn, "w2", 1_001, LEASING).unwrap().unwrap();
    assert_eq!(second.attempt, 2);
    // The first worker's result is for a stale attempt.
    let stale = commit_result(
        &conn,
        first.batch_id,
        1,
        first.secret.as_str(),
        &output(first.spec, 1.0),
        1_002,
    );
    assert!(
        matches!(stale, Err(QueueError::StaleAttempt { .. })),
        "{stale:?}"
    );
    let hb = heartbeat(
        &conn,
        first.batch_id,
        1,
        first.secret.as_str(),
        0,
        1_002,
        LEASING,
    );
    assert!(matches!(hb, Err(QueueError::StaleAttempt { .. })));
    // Current attempt: committed, then a repeat is a duplicate, another result refused.
    let ok = commit_result(
        &conn,
        second.batch_id,
        2,
        second.secret.as_str(),
        &output(second.spec, 1.0),
        1_003,
    );
    assert_eq!(
        ok.unwrap(),
        Committed {
            duplicate: false,
            study_complete: true
        }
    );
    let again = commit_result(
        &conn,
        second.batch_id,
        2,
        second.secret.as_str(),
        &output(second.spec, 1.0),
        1_004,
    );
    assert!(again.unwrap().duplicate);
    let other = commit_result(
        &conn,
        second.batch_id,
        2,
        second.secret.as_str(),
        &output(second.spec, 2.0),
        1_004,
    );
    assert!(
        matches!(other, Err(QueueError::DifferentResult { .. })),
        "{other:?}"
    );
    assert_eq!(awaiting_aggregation(&conn).unwrap(), vec![s.id]);
    finish(&conn, s.id, Ok(StoredResults("{}".into())), 1_005).unwrap();
    assert_eq!(state(&conn, s.id), StudyState::Succeeded);
    assert!(awaiting_aggregation(&conn).unwrap().is_empty());
}

#[test]
fn an_aggregation_failure_fails_the_study_with_its_message() {
    let conn = memory();
    let s = study(1, None);
    submit(&conn, &s, 0).unwrap();
    let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
    let secret = c.secret.as_str();
    commit_result(&conn, c.batch_id, 1, secret, &output(c.spec, 1.0), 1).unwrap();
    let failure = AggregationFailure::Panicked("index out of bounds".into());
    finish(&conn, s.id, Err(failure), 2).unwrap();
    assert_eq!(state(&conn, s.id), StudyState::Failed);
    let error: String = conn
        .query_row("SELECT error FROM studies", [], |r| r.get(0))
        .unwrap();
    assert_eq!(error, "aggregation panicked: index out of bounds");
}

#[test]
fn results_of_the_wrong_shape_are_refused() {
    let conn = memory();
    let s = study(1, None);
    submit(&conn, &s, 0).unwrap();
    let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
    let mut short = output(c.spec, 1.0);
    short.values.pop();
    assert!(matches!(
        commit_result(&conn, c.batch_id, 1, c.secret.as_str(), &short, 1),
        Err(QueueError::WrongLength { .. })
    ));
    let mut other_rows = output(c.spec, 1.0);
    other_rows.batch.row_end += 1;
    assert!(matches!(
        commit_result(&conn, c.batch_id, 1, c.secret.as_str(), &other_rows, 1),
        Err(QueueError::OtherRows { .. })
    ));
    let mut nan = output(c.spec, 1.0);
    nan.values[3] = f64::NAN;
    assert!(matches!(
        commit_result(&conn, c.batch_id, 1, c.secret.as_str(), &nan, 1),
        Err(QueueError::NotFinite { .. })
    ));
    assert!(commit_result(
        &conn,
        c.batch_id,
        1,
        c.secret.as_str(),
        &output(c.spec, 1.0),
        1
    )
    .is_ok());
}

#[test]
fn only_the_holder_of_the_lease_secret_can_act_on_the_batch() {
    let conn = memory();
    let s = study(1, None);
    submit(&conn, &s, 0).unwrap();
    let c = claim(&conn, "holder", 0, LEASING).unwrap().unwrap();
    assert_eq!(c.secret.as_str().len(), 32);
    let other = new_secret();
    assert_ne!(other, c.secret, "secrets are drawn afresh");
    let wrong = other.as_str();
    let foreign = |r: Result<(), QueueError>| {
        assert!(matches!(r, Err(QueueError::NotHolder(_))), "{r:?}");
    };
    foreign(check_holder(&conn, c.batch_id, wrong).map(drop));
    foreign(heartbeat(&conn, c.batch_id, c.attempt, wrong, 0, 1, LEASING).map(drop));
    foreign(report_failure(
        &conn, c.batch_id, c.attempt, wrong, "x", 1, LEASING,
    ));
    foreign(release(&conn, c.batch_id, c.attempt, wrong, 1));
    foreign(commit_result(&conn, c.batch_id, c.attempt, wrong, &output(c.spec, 1.0), 1).map(drop));
    assert!(matches!(
        check_holder(&conn, c.batch_id + 1, wrong),
        Err(QueueError::NoBatch(_))
    ));
    let (failures, state): (u32, BatchState) = conn
        .query_row("SELECT failures, state FROM batches", [], |r| {
            Ok((r.get(0)?, r.get(1)?))
        })
        .unwrap();
    assert_eq!(
        (failures, state),
        (0, BatchState::Leased),
        "nothing changed"
    );
    let right = c.secret.as_str();
    let values = check_holder(&conn, c.batch_id, right).unwrap();
    assert_eq!(
        values as usize,
        output(c.spec, 1.0).values.len(),
        "the holder learns the size of the result it owes"
    );
    commit_result(&conn, c.batch_id, c.attempt, right, &output(c.spec, 1.0), 1).unwrap();
    // A retried hand-in is acknowledged only with the same secret.
    let again = commit_result(&conn, c.batch_id, c.attempt, wrong, &output(c.spec, 1.0), 2);
    assert!(matches!(again, Err(QueueError::NotHolder(_))), "{again:?}");
    assert!(
        commit_result(&conn, c.batch_id, c.attempt, right, &output(c.spec, 1.0), 2)
            .unwrap()
            .duplicate
    );
}

#[test]
fn heartbeats_bound_runs_done_by_the_batch() {
    let conn = memory();
    let s = study(1, None);
    submit(&conn, &s, 0).unwrap();
    let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
    // 2 rows x 5 runs per row.
    assert!(heartbeat(
        &conn,
        c.batch_id,
        c.attempt,
        c.secret.as_str(),
        10,
        1,
        LEASING
    )
    .is_ok());
    for runs_done in [11, 1_000_000_000, i64::MAX as u64, u64::MAX] {
        let e = heartbeat(
            &conn,
            c.batch_id,
            c.attempt,
            c.secret.as_str(),
            runs_done,
            1,
            LEASING,
        );
        match e {
            Err(e @ QueueError::RunsDone { .. }) => {
                let d = e.to_string();
                assert!(d.starts_with("runs_done"), "{d}");
            }
            other => panic!("{runs_done}: {other:?}"),
        }
    }
    let stored: i64 = conn
        .query_row("SELECT runs_done FROM batches", [], |r| r.get(0))
        .unwrap();
    assert_eq!(stored, 10, "a refused heartbeat changes nothing");
}

#[test]
fn a_batch_that_keeps_failing_fails_its_study_with_the_message() {
    let conn = memory();
    let s = study(2, None);
    submit(&conn, &s, 0).unwrap();
    for attempt in 1..=3 {
        let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
        assert_eq!((c.spec, c.attempt), (s.batches[0], attempt));
        report_failure(
            &conn,
            c.batch_id,
            attempt,
            c.secret.as_str(),
            "model diverged",
            0,
            LEASING,
        )
        .unwrap();
    }
    assert_eq!(state(&conn, s.id), StudyState::Failed);
    let error: String = conn
        .query_row("SELECT error FROM studies", [], |r| r.get(0))
        .unwrap();
    assert!(
        error.contains("model diverged") && error.contains("3 times"),
        "{error}"
    );
    assert!(
        claim(&conn, "w", 0, LEASING).unwrap().is_none(),
        "the rest is dropped"
    );
}

#[test]
fn expiries_count_as_failures() {
    let conn = memory();
    let s = study(1, None);
    submit(&conn, &s, 0).unwrap();
    for i in 0..3 {
        claim(&conn, "w", i * 2_000, LEASING).unwrap().unwrap();
        reap(&conn, i * 2_000 + 1_001, LEASING).unwrap();
    }
    assert_eq!(state(&conn, s.id), StudyState::Failed);
}

#[test]
fn cancel_drops_queued_batches_and_tells_leased_ones() {
    let conn = memory();
    let s = study(3, None);
    submit(&conn, &s, 0).unwrap();
    let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
    assert_eq!(cancel(&conn, s.id, 1).unwrap(), StudyState::Cancelling);
    assert!(claim(&conn, "w", 1, LEASING).unwrap().is_none());
    let beat = heartbeat(
        &conn,
        c.batch_id,
        c.attempt,
        c.secret.as_str(),
        0,
        2,
        LEASING,
    )
    .unwrap();
    assert!(beat.cancel_requested);
    release(&conn, c.batch_id, c.attempt, c.secret.as_str(), 3).unwrap();
    assert_eq!(state(&conn, s.id), StudyState::Cancelled);
    assert!(matches!(
        cancel(&conn, Uuid::now_v7(), 4),
        Err(QueueError::NoStudy(_))
    ));
    delete(&conn, s.id).unwrap();
    let n: i64 = conn
        .query_row("SELECT COUNT(*) FROM batches", [], |r| r.get(0))
        .unwrap();
    assert_eq!(n, 0, "batches are deleted with their study");
}

#[test]
fn release_requeues_without_counting_a_failure() {
    let conn = memory();
    let s = study(1, None);
    submit(&conn, &s, 0).unwrap();
    for attempt in 1..=5 {
        let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
        assert_eq!(c.attempt, attempt);
        release(&conn, c.batch_id, attempt, c.secret.as_str(), 0).unwrap();
    }
    assert_eq!(state(&conn, s.id), StudyState::Running);
}

#[test]
fn idempotency_keys_replay_or_refuse() {
    let conn = memory();
    let s = study(1, Some("k"));
    assert_eq!(submit(&conn, &s, 0).unwrap(), Submitted::Created(s.id));
    let mut again = study(1, Some("k"));
    again.definition = r#"{ "name" : "t" }"#.into(); // same JSON, other spacing
    assert_eq!(submit(&conn, &again, 0).unwrap(), Submitted::Replayed(s.id));
    again.definition = r#"{"name":"u"}"#.into();
    assert!(matches!(
        submit(&conn, &again, 0),
        Err(QueueError::KeyReused { .. })
    ));
    let n: i64 = conn
        .query_row("SELECT COUNT(*) FROM studies", [], |r| r.get(0))
        .unwrap();
    assert_eq!(n, 1);
}

#[test]
fn a_worker_is_recorded_only_with_a_lease_holds_a_bounded_number_and_is_forgotten() {
    let conn = memory();
    let workers = |conn: &Connection| -> i64 {
        conn.query_row("SELECT COUNT(*) FROM workers", [], |r| r.get(0))
            .unwrap()
    };
    for i in 0..20 {
        assert!(claim(&conn, &format!("idle-{i}"), 0, LEASING)
            .unwrap()
            .is_none());
    }
    assert_eq!(
        workers(&conn),
        0,
        "asking for work with no work records nobody"
    );
    let s = study(6, None);
    submit(&conn, &s, 0).unwrap();
    for _ in 0..LEASING.max_leases_per_worker {
        claim(&conn, "greedy", 0, LEASING).unwrap().unwrap();
    }
    assert!(matches!(
        claim(&conn, "greedy", 0, LEASING),
        Err(QueueError::TooManyLeases { .. })
    ));
    assert!(claim(&conn, "other", 0, LEASING).unwrap().is_some());
    assert_eq!(workers(&conn), 2);
    let late = LEASING.worker_retention_ms + 1;
    // Holding leases, neither is forgotten; once they hold none, both are.
    assert_eq!(
        expire_workers(&conn, late, LEASING.worker_retention_ms).unwrap(),
        0
    );
    reap(&conn, LEASING.max_lifetime_ms + 1, LEASING).unwrap();
    assert_eq!(
        expire_workers(&conn, late, LEASING.worker_retention_ms).unwrap(),
        2
    );
    assert_eq!(workers(&conn), 0);
}

#[test]
fn a_lease_lives_no_longer_than_its_lifetime_and_progress_never_goes_back() {
    let conn = memory();
    let s = study(1, None);
    submit(&conn, &s, 0).unwrap();
    let c = claim(&conn, "w", 0, LEASING).unwrap().unwrap();
    let secret = c.secret.as_str().to_string();
    let runs = |conn: &Connection| -> i64 {
        conn.query_row("SELECT runs_done FROM batches", [], |r| r.get(0))
            .unwrap()
    };
    // Beats every half lease keep it until its lifetime, and no further.
    let mut t = 0;
    let mut done = 0;
    while t + LEASING.lease_ms / 2 < LEASING.max_lifetime_ms {
        t += LEASING.lease_ms / 2;
        done = (done + 1).min(10);
        heartbeat(&conn, c.batch_id, c.attempt, &secret, done, t, LEASING).unwrap();
    }
    heartbeat(&conn, c.batch_id, c.attempt, &secret, 0, t, LEASING).unwrap();
    assert_eq!(runs(&conn), 10, "a lower count keeps the higher one");
    let past = LEASING.max_lifetime_ms + 1;
    assert!(matches!(
        heartbeat(&conn, c.batch_id, c.attempt, &secret, 10, past, LEASING),
        Err(QueueError::Expired { .. })
    ));
    assert_eq!(reap(&conn, past, LEASING).unwrap(), vec![c.batch_id]);
    let error: String = conn
        .query_row("SELECT last_error FROM batches", [], |r| r.get(0))
        .unwrap();
    assert!(error.contains("--max-lease-lifetime-seconds"), "{error}");
}

#[test]
fn an_idempotency_key_compares_numbers_by_value_and_keys_in_any_order() {
    let conn = memory();
    let mut s = study(1, Some("k"));
    s.definition = r#"{"name":"t","samples":7,"seed":1}"#.into();
    submit(&conn, &s, 0).unwrap();
    let mut again = study(1, Some("k"));
    for same in [
        r#"{"seed":1,"name":"t","samples":7.0}"#,
        r#"{"name":"t","samples":7e0,"seed":1.0}"#,
    ] {
        again.definition = same.into();
        assert_eq!(
            submit(&conn, &again, 0).unwrap(),
            Submitted::Replayed(s.id),
            "{same}"
        );
    }
    for other in [
        r#"{"name":"t","samples":7.5,"seed":1}"#,
        r#"{"name":"t","samples":7,"seed":2}"#,
        // 2^53 + 1 is no float: as integers the two differ.
        r#"{"name":"t","samples":7,"seed":9007199254740993}"#,
    ] {
        again.definition = other.into();
        assert!(
            matches!(submit(&conn, &again, 0), Err(QueueError::KeyReused { .. })),
            "{other}"
        );
    }
}

#[test]
fn values_round_trip_bit_for_bit() {
    let v = vec![0.1, -0.0, f64::MIN_POSITIVE, 1e308, 1.0 / 3.0];
    let back = decode_values(&encode_values(&v));
    assert!(v.iter().zip(&back).all(|(a, b)| a.to_bits() == b.to_bits()));
}

/// What a claim gave, without its secret (drawn at random): the batch, study, attempt and rows,
/// or nothing, or the quarantine's reason, or the refusal.
fn given(claim: &Result<Result<Option<Claimed>, String>, QueueError>) -> String {
    match claim {
        Ok(Ok(Some(c))) => format!(
            "batch {} of {} attempt {} rows {:?}",
            c.batch_id, c.study_id, c.attempt, c.spec
        ),
        Ok(Ok(None)) => "no work".into(),
        Ok(Err(reason)) => format!("quarantined: {reason}"),
        Err(e) => format!("refused: {e}"),
    }
}

/// The queue's rows that claims change, in order.
fn queue_rows(conn: &Connection) -> Vec<String> {
    let mut rows: Vec<String> = conn
        .prepare("SELECT id, state, worker, attempt, leased_at FROM batches ORDER BY id")
        .unwrap()
        .query_map([], |r| {
            Ok(format!(
                "batch {} {} {:?} {} {:?}",
                r.get::<_, i64>(0)?,
                r.get::<_, String>(1)?,
                r.get::<_, Option<String>>(2)?,
                r.get::<_, i64>(3)?,
                r.get::<_, Option<i64>>(4)?
            ))
        })
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    let studies = conn
        .prepare("SELECT id, state, claim_order, started_at FROM studies ORDER BY id")
        .unwrap()
        .query_map([], |r| {
            Ok(format!(
                "study {} {} {} {:?}",
                r.get::<_, String>(0)?,
                r.get::<_, String>(1)?,
                r.get::<_, i64>(2)?,
                r.get::<_, Option<i64>>(3)?
            ))
        })
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap();
    rows.extend(studies);
    let workers = conn
        .prepare("SELECT id, last_seen FROM workers ORDER BY id")
        .unwrap()
        .query_map([], |r| {
            Ok(format!(
                "worker {} {}",
                r.get::<_, String>(0)?,
                r.get::<_, i64>(1)?
            ))
        })
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap();
    rows.extend(workers);
    rows
}

/// "q" claims the next batch at `now` and hands it in for the quorum: it is queued again, for
/// anyone but "q".
fn hold_for_q(c: &Connection, now: i64) {
    let held = claim(c, "q", now, LEASING).unwrap().unwrap();
    let out = output(held.spec, 1.0);
    hold_for_quorum(
        c,
        held.batch_id,
        held.attempt,
        held.secret.as_str(),
        &out,
        now + 1,
    )
    .unwrap();
}

#[test]
fn claims_for_many_names_are_each_what_one_claim_at_a_time_gives() {
    // Each scenario is set up twice from the same studies: once claimed for all its names in
    // one request, once by one claim a name at a time (the reference). Both must give every
    // name the same batch (or the same refusal) and leave the same queue.
    let a = study(12, None);
    let b = study(4, None);
    let b_one = study(1, None);
    let names = |prefix: &str, n: usize| -> Vec<String> {
        (0..n).map(|i| format!("{prefix}{i}")).collect()
    };
    type Setup<'s> = Box<dyn Fn(&Connection) + 's>;
    let scenarios: Vec<(&str, Setup, Vec<String>)> = vec![
        (
            "a crowd on one study in place",
            Box::new(|c: &Connection| {
                submit(c, &a, 0).unwrap();
                claim(c, "first", 1, LEASING).unwrap().unwrap();
            }),
            names("w", 8),
        ),
        (
            "a crowd on one study, more names than batches",
            Box::new(|c: &Connection| {
                submit(c, &a, 0).unwrap();
                claim(c, "first", 1, LEASING).unwrap().unwrap();
            }),
            names("w", 16),
        ),
        (
            "a new study: the first claim starts it",
            Box::new(|c: &Connection| {
                submit(c, &a, 0).unwrap();
            }),
            names("w", 5),
        ),
        (
            "two studies in the round robin",
            Box::new(|c: &Connection| {
                submit(c, &a, 0).unwrap();
                submit(c, &b, 0).unwrap();
                claim(c, "first", 1, LEASING).unwrap().unwrap();
            }),
            names("w", 10),
        ),
        (
            "held for the quorum, a full name and a quarantined one among the crowd",
            Box::new(|c: &Connection| {
                submit(c, &a, 0).unwrap();
                // "q" hands its batch in for the quorum: it is queued again, not for "q".
                hold_for_q(c, 1);
                for _ in 0..LEASING.max_leases_per_worker {
                    claim(c, "full", 3, LEASING).unwrap().unwrap();
                }
                quarantine(c, "bad", "lied", 4).unwrap();
            }),
            ["w0", "q", "w1", "full", "bad", "w2", "q2", "w3"]
                .map(String::from)
                .to_vec(),
        ),
        (
            "the quorum's holder first",
            Box::new(|c: &Connection| {
                submit(c, &a, 0).unwrap();
                hold_for_q(c, 1);
            }),
            ["q", "w0", "w1", "q", "w2"].map(String::from).to_vec(),
        ),
        (
            "a name's held batch behind the crowd's first",
            Box::new(|c: &Connection| {
                // Queued in order: the first batch (released by "x"), then the one "q" holds
                // for the quorum, then the rest.
                submit(c, &a, 0).unwrap();
                let first = claim(c, "x", 1, LEASING).unwrap().unwrap();
                hold_for_q(c, 1);
                release(c, first.batch_id, first.attempt, first.secret.as_str(), 3).unwrap();
            }),
            ["w0", "q", "w1", "w2"].map(String::from).to_vec(),
        ),
        (
            "a name's held batch in the middle of what the crowd read",
            Box::new(|c: &Connection| {
                // Queued in order: two released batches, the one "q" holds, the rest; "q"
                // then takes a batch from the middle of what the crowd read.
                submit(c, &a, 0).unwrap();
                let x = claim(c, "x", 1, LEASING).unwrap().unwrap();
                let y = claim(c, "y", 1, LEASING).unwrap().unwrap();
                hold_for_q(c, 1);
                release(c, x.batch_id, x.attempt, x.secret.as_str(), 3).unwrap();
                release(c, y.batch_id, y.attempt, y.secret.as_str(), 3).unwrap();
            }),
            ["w0", "w1", "q", "w2", "w3", "w4"]
                .map(String::from)
                .to_vec(),
        ),
        (
            "an earlier study whose only queued batch is held for the first name",
            Box::new(|c: &Connection| {
                // b's one batch is held for the quorum by "q"; a, submitted after, is then
                // claimed by "q" (b has nothing for it) and so is last alone, in place. b still
                // has work, for anyone but "q", and comes first in the round robin.
                submit(c, &b_one, 0).unwrap();
                hold_for_q(c, 1);
                submit(c, &a, 3).unwrap();
                claim(c, "q", 4, LEASING).unwrap().unwrap();
            }),
            ["q", "w0", "w1"].map(String::from).to_vec(),
        ),
        (
            "the only queued batch held for the first name, then a dry queue",
            Box::new(|c: &Connection| {
                // b_one's one batch is held for the quorum by "q": "q" finds nothing, "w0"
                // takes it, and the queue is then dry for everyone after (a quarantined name
                // among them is still refused as such).
                submit(c, &b_one, 0).unwrap();
                hold_for_q(c, 1);
                quarantine(c, "bad", "lied", 2).unwrap();
            }),
            ["q", "w0", "w1", "bad", "q", "w2"]
                .map(String::from)
                .to_vec(),
        ),
    ];
    for (what, setup, names) in scenarios {
        let (many, one) = (memory(), memory());
        setup(&many);
        setup(&one);
        let now = 10;
        let together = claim_many(&many, names.clone(), now, LEASING).unwrap();
        let in_turn: Vec<_> = names
            .iter()
            .map(|n| item(&one, |c| claim_unless_quarantined(c, n, now, LEASING)).unwrap())
            .collect();
        let together: Vec<(String, String)> = together
            .iter()
            .map(|(n, c)| (n.clone(), given(c)))
            .collect();
        let in_turn: Vec<(String, String)> = names
            .iter()
            .zip(&in_turn)
            .map(|(n, c)| (n.clone(), given(c)))
            .collect();
        assert_eq!(together, in_turn, "{what}");
        assert_eq!(queue_rows(&many), queue_rows(&one), "{what}");
        // Each scenario gives some names work and (past its batches) some none.
        assert!(
            together.iter().any(|(_, g)| g.starts_with("batch")),
            "{what}"
        );
    }
}
