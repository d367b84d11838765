//! An exchange (docs/service.md §3.11): the heartbeats, hand-ins and lease requests of a worker
//! process's threads in one request. Each item is fenced and answered as its own route would
//! answer it; the exchange reads the store once for all its hand-ins' checks and writes it
//! once (every item in one request of the writer's group commit, without a savepoint of its
//! own: `queue::item`), which is what brings the server's cost per batch down with the number
//! of threads behind it.

use super::{write_hand_in, LeaseError, Leases, Verdict};
use crate::queue::{
    self, Beat, Claimed, Claims, Committed, OpenStudy, QueueError, Recorded, Refusal,
};
use crate::time::now_ms;
use futures_util::future::join_all;
use rusqlite::Connection;
use std::sync::Arc;
use vbi_shared::api::{ExchangeHeartbeat, HandIn, LeaseSecret};
use vbi_shared::batch::BatchOutput;

/// What became of each item of an exchange, in the order given.
#[derive(Debug)]
pub struct Traded {
    /// Each heartbeat's batch, and its answer or refusal.
    pub heartbeats: Vec<(i64, Result<Beat, QueueError>)>,
    /// Each hand-in's batch, and its acknowledgement or refusal.
    pub results: Vec<(i64, Result<Committed, LeaseError>)>,
    /// Each worker name asked for, and its lease (`None`: no work now) or refusal.
    pub leases: Vec<(String, Result<Option<Claimed>, LeaseError>)>,
}

impl Traded {
    /// Whether a long poll would wait for this exchange's names: none was given a batch, and
    /// one at least was not refused (there was just no work for it).
    pub fn waits(&self) -> bool {
        !self.leases.iter().any(|(_, l)| matches!(l, Ok(Some(_))))
            && self.leases.iter().any(|(_, l)| matches!(l, Ok(None)))
    }
}

/// One hand-in of an exchange, its output shared by its checks and its write.
struct Handed {
    batch: i64,
    attempt: u32,
    secret: LeaseSecret,
    output: Arc<BatchOutput>,
}

/// What the write did with a checked hand-in: its verdict and the queue's answer.
type Written = (Verdict, Result<Committed, QueueError>);

impl Leases {
    /// Runs an exchange: the heartbeats, then the hand-ins (each spot-checked and put to the
    /// quorum when `verify`, as [`Leases::hand_in`] does), then one claim per worker name
    /// (refused for a quarantined one). Fails whole only when the store does.
    pub async fn exchange(
        &self,
        heartbeats: Vec<ExchangeHeartbeat>,
        results: Vec<HandIn>,
        names: Vec<String>,
        verify: bool,
    ) -> Result<Traded, QueueError> {
        let handed: Arc<Vec<Handed>> = Arc::new(
            results
                .into_iter()
                .map(|h| Handed {
                    batch: h.batch_id,
                    attempt: h.attempt,
                    secret: h.secret,
                    output: Arc::new(h.output),
                })
                .collect(),
        );
        // The hand-ins' verdicts run together: their spot checks' heartbeats reach the writer
        // at once and share one commit, rather than one commit and one check after another
        // (docs/service.md §6).
        let read = self.read_all(handed.clone()).await?;
        let checked: Vec<Result<Verdict, LeaseError>> =
            join_all(handed.iter().zip(read).map(|(h, checks)| async move {
                match checks {
                    Ok(checks) => {
                        self.verdict(h.batch, h.attempt, &h.secret, &h.output, verify, checks)
                            .await
                    }
                    Err(e) => Err(e.into()),
                }
            }))
            .await;
        let (leasing, to_write) = (self.leasing, handed.clone());
        let (beats, written, claims) = self
            .store
            .writer
            .write(move |c| {
                let now = now_ms();
                // Each item without a savepoint of its own (`queue::item`): a refused item has
                // written nothing, and anything worse fails the whole exchange.
                let mut beats = Vec::with_capacity(heartbeats.len());
                for h in &heartbeats {
                    let (batch, secret) = (h.batch_id, h.secret.as_str());
                    let beat = queue::item(c, |c| {
                        queue::heartbeat(c, batch, h.attempt, secret, h.runs_done, now, leasing)
                    })?;
                    beats.push((batch, beat));
                }
                let written = write_hand_ins(c, &to_write, checked, now)?;
                let claims = queue::claim_many(c, names, now, leasing)?;
                Ok::<_, QueueError>((beats, written, claims))
            })
            .await?;
        let m = &self.shared.metrics;
        m.inc(&m.exchanges);
        m.add(
            &m.heartbeats,
            beats.iter().filter(|(_, b)| b.is_ok()).count() as u64,
        );
        let results = written
            .into_iter()
            .zip(handed.iter())
            .map(|(written, h)| {
                let outcome = written
                    .and_then(|(verdict, written)| self.count_hand_in(h.batch, verdict, written));
                (h.batch, outcome)
            })
            .collect();
        Ok(Traded {
            heartbeats: beats,
            results,
            leases: self.count_claims(claims),
        })
    }

    /// Claims one batch for each worker name (refused for a quarantined one) in one request of
    /// the writer: a long-polled exchange's claims once work appears.
    pub async fn claim_names(
        &self,
        names: Vec<String>,
    ) -> Result<Vec<(String, Result<Option<Claimed>, LeaseError>)>, QueueError> {
        let leasing = self.leasing;
        let claims = self
            .store
            .writer
            .write(move |c| queue::claim_many(c, names, now_ms(), leasing))
            .await?;
        Ok(self.count_claims(claims))
    }

    /// Counts each claim, its refusal made the lease error.
    fn count_claims(&self, claims: Claims) -> Vec<(String, Result<Option<Claimed>, LeaseError>)> {
        claims
            .into_iter()
            .map(|(worker, claim)| {
                let outcome = match claim {
                    Ok(claimed) => self.count_claim_for(worker.clone(), claimed),
                    Err(e) => Err(e.into()),
                };
                (worker, outcome)
            })
            .collect()
    }

    /// Reads every hand-in's checks in one request of the writer (whose page cache is warm;
    /// a reader's starts cold after every commit): its secret against the batch's lease first
    /// (a sender that does not hold it gets nothing recomputed, and its refusal counts as a
    /// refused result), then the holder and the quorum's first hand-in.
    async fn read_all(
        &self,
        handed: Arc<Vec<Handed>>,
    ) -> Result<Vec<Result<queue::HandInRead, QueueError>>, QueueError> {
        if handed.is_empty() {
            return Ok(Vec::new());
        }
        let now = now_ms();
        let asked = handed.clone();
        let read = self
            .store
            .writer
            .write(move |c| {
                asked
                    .iter()
                    .map(|h| {
                        let secret = Some(h.secret.as_str());
                        match queue::hand_in_read(c, h.batch, h.attempt, secret, now) {
                            Err(e) if e.refusal().is_none() => Err(e),
                            checked => Ok(checked),
                        }
                    })
                    .collect::<Result<Vec<_>, QueueError>>()
            })
            .await?;
        for (checks, h) in read.iter().zip(handed.iter()) {
            if let Err(e) = checks {
                if e.refusal() == Some(Refusal::NotHolder) {
                    let m = &self.shared.metrics;
                    m.inc(&m.results_refused);
                    tracing::warn!(batch = h.batch, "result refused: not the lease's secret");
                }
            }
        }
        Ok(read)
    }
}

/// Writes each checked hand-in (a refused one passes through as it is), each an item of the
/// request; a study's completion is looked at once, after all its hand-ins here, and credited
/// to the last of them.
fn write_hand_ins(
    c: &Connection,
    handed: &[Handed],
    checked: Vec<Result<Verdict, LeaseError>>,
    now: i64,
) -> Result<Vec<Result<Written, LeaseError>>, QueueError> {
    let mut studies: Vec<(OpenStudy, usize)> = Vec::new();
    let mut written = Vec::with_capacity(handed.len());
    for (i, (h, checked)) in handed.iter().zip(checked).enumerate() {
        let verdict = match checked {
            Ok(verdict) => verdict,
            Err(refused) => {
                written.push(Err(refused));
                continue;
            }
        };
        let (batch, secret) = (h.batch, h.secret.as_str());
        let outcome = queue::item(c, |c| match verdict {
            Verdict::Commit => {
                let recorded = queue::record_result(c, batch, h.attempt, secret, &h.output, now)?;
                if let Recorded::New(study) = &recorded {
                    match studies.iter_mut().find(|(s, _)| s == study) {
                        Some(last) => last.1 = i,
                        None => studies.push((study.clone(), i)),
                    }
                }
                Ok(Committed {
                    duplicate: recorded == Recorded::Repeated,
                    study_complete: false,
                })
            }
            Verdict::Hold { .. } => write_hand_in(c, batch, h.attempt, secret, &h.output, verdict),
        })?;
        written.push(Ok((verdict, outcome)));
    }
    for (study, last) in studies {
        if queue::settle_study(c, &study, now)? {
            if let Ok((_, Ok(committed))) = &mut written[last] {
                committed.study_complete = true;
            }
        }
    }
    Ok(written)
}
