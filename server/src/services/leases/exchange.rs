//! An exchange (docs/service.md §3.10): the heartbeats, hand-ins and lease requests of a worker
//! process's threads in one request. Each item is fenced and answered as its own route would
//! answer it; the exchange reads the store once for all its hand-ins' checks and writes it
//! once (one savepoint per item, inside one request of the writer's group commit), which is
//! what brings the server's cost per batch down with the number of threads behind it.

use super::{read_checks, write_hand_in, HandInChecks, LeaseError, Leases, Verdict};
use crate::queue::{self, Beat, Claimed, Committed, QueueError, Refusal};
use crate::store::apart;
use crate::time::now_ms;
use std::sync::Arc;
use vbi_shared::api::{ExchangeHeartbeat, HandIn};

/// What became of each item of an exchange, in the order given.
#[derive(Debug)]
pub struct Traded {
    /// Each heartbeat's batch, and its answer or refusal.
    pub heartbeats: Vec<(i64, Result<Beat, QueueError>)>,
    /// Each hand-in's batch, and its acknowledgement or refusal.
    pub results: Vec<(i64, Result<Committed, LeaseError>)>,
    /// Each worker name's lease (`None`: no work now) or refusal.
    pub leases: Vec<Result<Option<Claimed>, LeaseError>>,
}

impl Traded {
    /// Whether a long poll would wait for this exchange's names: none was given a batch, and
    /// one at least was not refused (there was just no work for it).
    pub fn waits(&self) -> bool {
        !self.leases.iter().any(|l| matches!(l, Ok(Some(_))))
            && self.leases.iter().any(|l| matches!(l, Ok(None)))
    }
}

/// A hand-in on its way to the write: checked (its verdict) or already refused.
type Checked = Result<Verdict, LeaseError>;

/// One hand-in of an exchange, its output shared by its checks and its write.
struct Handed {
    batch: i64,
    attempt: u32,
    secret: vbi_shared::api::LeaseSecret,
    output: Arc<vbi_shared::batch::BatchOutput>,
}

impl Leases {
    /// Runs an exchange: the heartbeats, then the hand-ins (each spot-checked and put to the
    /// quorum when `verify`, as [`Leases::hand_in`] does), then one claim per worker name
    /// (refused for a quarantined one). Fails whole only when the store does.
    pub async fn exchange(
        &self,
        heartbeats: Vec<ExchangeHeartbeat>,
        results: Vec<HandIn>,
        leases: Vec<String>,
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
        let mut checked: Vec<Checked> = Vec::with_capacity(handed.len());
        for (h, checks) in handed.iter().zip(self.read_all(&handed).await?) {
            checked.push(match checks {
                Ok(checks) => {
                    self.verdict(h.batch, h.attempt, &h.secret, &h.output, verify, checks)
                        .await
                }
                Err(e) => Err(e.into()),
            });
        }
        let verdicts: Vec<Option<Verdict>> =
            checked.iter().map(|c| c.as_ref().ok().copied()).collect();
        let leasing = self.leasing;
        let names = leases.clone();
        let (to_write, written_verdicts) = (handed.clone(), verdicts.clone());
        let (beats, written, claims) = self
            .store
            .writer
            .write(move |c| {
                let now = now_ms();
                let beats: Vec<_> = heartbeats
                    .iter()
                    .map(|h| {
                        let beat = apart(c, |c| {
                            queue::heartbeat(
                                c,
                                h.batch_id,
                                h.attempt,
                                h.secret.as_str(),
                                h.runs_done,
                                now,
                                leasing,
                            )
                        });
                        (h.batch_id, beat)
                    })
                    .collect();
                let written: Vec<Option<Result<Committed, QueueError>>> = to_write
                    .iter()
                    .zip(&written_verdicts)
                    .map(|(h, verdict)| {
                        verdict.map(|verdict| {
                            apart(c, |c| {
                                write_hand_in(
                                    c,
                                    h.batch,
                                    h.attempt,
                                    h.secret.as_str(),
                                    &h.output,
                                    verdict,
                                )
                            })
                        })
                    })
                    .collect();
                let claims: Vec<Result<Result<Option<Claimed>, String>, QueueError>> = names
                    .iter()
                    .map(|name| {
                        apart(c, |c| match queue::quarantine_reason(c, name)? {
                            Some(reason) => Ok(Err(reason)),
                            None => queue::claim(c, name, now, leasing).map(Ok),
                        })
                    })
                    .collect();
                Ok::<_, QueueError>((beats, written, claims))
            })
            .await?;
        let m = &self.metrics;
        m.inc(&m.exchanges);
        m.add(
            &m.heartbeats,
            beats.iter().filter(|(_, b)| b.is_ok()).count() as u64,
        );
        let results = checked
            .into_iter()
            .zip(written)
            .zip(handed.iter())
            .map(|((checked, written), h)| {
                let outcome = match (checked, written) {
                    (Ok(verdict), Some(written)) => self.count_hand_in(h.batch, verdict, written),
                    (Err(e), _) => Err(e),
                    // A verdict is written whenever there is one.
                    (Ok(_), None) => Err(LeaseError::SpotCheck("a hand-in went unwritten".into())),
                };
                (h.batch, outcome)
            })
            .collect();
        let leases = claims
            .into_iter()
            .zip(leases)
            .map(|(claim, worker)| match claim {
                Ok(Ok(claimed)) => {
                    self.count_claim(&claimed);
                    Ok(claimed)
                }
                Ok(Err(reason)) => Err(LeaseError::Quarantined { worker, reason }),
                Err(e) => Err(e.into()),
            })
            .collect();
        Ok(Traded {
            heartbeats: beats,
            results,
            leases,
        })
    }

    /// Reads every hand-in's checks on one reader snapshot: its secret against the batch's
    /// lease first (a sender that does not hold it gets nothing recomputed, and its refusal
    /// counts as a refused result), then the holder and the quorum's first hand-in.
    async fn read_all(
        &self,
        handed: &[Handed],
    ) -> Result<Vec<Result<HandInChecks, QueueError>>, QueueError> {
        if handed.is_empty() {
            return Ok(Vec::new());
        }
        let asked: Vec<(i64, u32, String)> = handed
            .iter()
            .map(|h| (h.batch, h.attempt, h.secret.as_str().to_string()))
            .collect();
        let now = now_ms();
        let read = self
            .store
            .writer
            .write(move |c| {
                asked
                    .iter()
                    .map(|(batch, attempt, secret)| {
                        let checked = queue::check_holder(c, *batch, secret)
                            .and_then(|_| read_checks(c, *batch, *attempt, now));
                        match checked {
                            Err(e) if e.refusal().is_none() => Err(e),
                            checked => Ok(checked),
                        }
                    })
                    .collect::<Result<Vec<_>, QueueError>>()
            })
            .await?;
        for (checks, h) in read.iter().zip(handed) {
            if let Err(e) = checks {
                if e.refusal() == Some(Refusal::NotHolder) {
                    self.metrics.inc(&self.metrics.results_refused);
                    tracing::warn!(batch = h.batch, "result refused: not the lease's secret");
                }
            }
        }
        Ok(read)
    }
}
