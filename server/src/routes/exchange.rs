//! `POST /v1/exchanges`: the heartbeats, results and lease requests of a worker process's
//! threads in one round trip (docs/service.md §3.11). Each item is answered as its own route
//! would answer it, in the order asked; a refusal is that item's `problem`, never the
//! request's.

use super::parse::{body, json};
use super::state::AppState;
use super::work::{bad_worker_name, lease_answer, lease_wait, LeaseQuery};
use crate::problem::ApiError;
use crate::services::leases::Traded;
use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, QueryRejection};
use axum::extract::{Query, State};
use axum::Json;
use std::collections::{HashMap, HashSet};
use uuid::Uuid;
use vbi_shared::api::{
    Exchange, ExchangeAnswer, HandInOutcome, HeartbeatAnswer, HeartbeatOutcome, LeaseOutcome,
    ResultAck, MAX_EXCHANGE_ITEMS,
};
use vbi_shared::validation::ValidationErrors;

/// Hands in results, extends leases and leases batches for many worker threads at once. With
/// `wait`, an exchange that carries no results and no heartbeats and gets no batch is held
/// like a long-polled `POST /v1/leases`, and answered as soon as a batch is leasable.
#[utoipa::path(post, path = "/v1/exchanges", tag = "workers", request_body = Exchange,
    params(LeaseQuery),
    responses((status = 200, body = ExchangeAnswer, description = "One outcome per item, in the order asked"),
              (status = 400, body = vbi_shared::api::Problem, content_type = "application/problem+json", description = "Malformed JSON or a bad parameter (e.g. `wait` out of range)"),
              (status = 403, body = vbi_shared::api::Problem, content_type = "application/problem+json", description = "The wrong token"),
              (status = 413, body = vbi_shared::api::Problem, content_type = "application/problem+json", description = "Body over `--max-exchange-bytes`"),
              (status = 415, body = vbi_shared::api::Problem, content_type = "application/problem+json", description = "Not `Content-Type: application/json`"),
              (status = 422, body = vbi_shared::api::Problem, content_type = "application/problem+json", description = "More than 256 items of a kind, or a worker name that is not one, named")),
    security(("bearer" = [])))]
pub async fn exchange(
    State(state): State<AppState>,
    query: Result<Query<LeaseQuery>, QueryRejection>,
    raw: Result<Bytes, BytesRejection>,
) -> Result<Json<ExchangeAnswer>, ApiError> {
    let wait = lease_wait(query, state.limits.max_lease_wait_seconds)?;
    let bytes = body(raw, state.max_exchange_bytes)?;
    // The slow path only to name the bad field.
    let ex: Exchange = serde_json::from_slice(&bytes).or_else(|_| json(&bytes, "exchange"))?;
    check(&ex)?;
    let Exchange {
        results,
        heartbeats,
        leases: names,
    } = ex;
    let held = results.is_empty() && heartbeats.is_empty();
    let leases = &state.leases;
    let deadline = tokio::time::Instant::now() + wait;
    // Held only while this exchange waits; none left: answered at once.
    let permit = if wait.is_zero() || !held || names.is_empty() {
        None
    } else {
        state.gates.lease_waits.clone().try_acquire_owned().ok()
    };
    // Taken before the claims, so work that appears between them and the wait wakes it.
    let mut ticket = leases.events().next_work();
    let mut traded = leases.exchange(heartbeats, results, names, true).await?;
    while permit.is_some() && traded.waits() {
        tokio::select! {
            _ = ticket => {}
            _ = tokio::time::sleep_until(deadline) => break,
            _ = leases.events().draining() => break,
        }
        ticket = leases.events().next_work();
        let names = traded.leases.iter().map(|(n, _)| n.clone()).collect();
        traded.leases = leases.claim_names(names).await?;
    }
    drop(permit);
    answer(traded, &state).map(Json)
}

/// Refuses an exchange over the item bounds, or one asking for a worker name that is not one
/// (or twice), naming the field.
fn check(ex: &Exchange) -> Result<(), ApiError> {
    let mut errors = ValidationErrors::default();
    for (field, n) in [
        ("results", ex.results.len()),
        ("heartbeats", ex.heartbeats.len()),
        ("leases", ex.leases.len()),
    ] {
        if n > MAX_EXCHANGE_ITEMS {
            errors.push(
                field,
                format!("at most {MAX_EXCHANGE_ITEMS} items an exchange, got {n}"),
            );
        }
    }
    let mut seen = HashSet::new();
    for (i, name) in ex.leases.iter().enumerate() {
        if let Some(message) = bad_worker_name(name) {
            errors.push(format!("leases[{i}]"), message);
        } else if !seen.insert(name.as_str()) {
            errors.push(
                format!("leases[{i}]"),
                "names a worker already asked for in this exchange",
            );
        }
    }
    if errors.is_empty() {
        Ok(())
    } else {
        Err(ApiError::invalid("exchange", errors))
    }
}

/// The answer: every item's outcome, each refusal as the problem its own route would answer;
/// a failure of the server fails the whole answer.
fn answer(traded: Traded, state: &AppState) -> Result<ExchangeAnswer, ApiError> {
    let leasing = state.leases.leasing();
    let heartbeats = traded
        .heartbeats
        .into_iter()
        .map(|beat| {
            let (batch_id, beat) = beat;
            Ok(match beat {
                Ok(beat) => HeartbeatOutcome {
                    batch_id,
                    answer: Some(HeartbeatAnswer {
                        cancel_requested: beat.cancel_requested,
                        lease_seconds: leasing.lease_seconds(),
                    }),
                    problem: None,
                },
                Err(e) => HeartbeatOutcome {
                    batch_id,
                    answer: None,
                    problem: Some(ApiError::from(e).into_problem()?),
                },
            })
        })
        .collect::<Result<_, ApiError>>()?;
    let results = traded
        .results
        .into_iter()
        .map(|(batch_id, result)| {
            Ok(match result {
                Ok(committed) => HandInOutcome {
                    batch_id,
                    ack: Some(ResultAck {
                        duplicate: committed.duplicate,
                    }),
                    problem: None,
                },
                Err(e) => HandInOutcome {
                    batch_id,
                    ack: None,
                    problem: Some(ApiError::from(e).into_problem()?),
                },
            })
        })
        .collect::<Result<_, ApiError>>()?;
    // One parse of a study's definition serves all its batches of this exchange.
    let mut definitions: HashMap<Uuid, serde_json::Value> = HashMap::new();
    let leases = traded
        .leases
        .into_iter()
        .map(|(worker, claim)| {
            Ok(match claim {
                Ok(Some(c)) => {
                    let definition = match definitions.get(&c.study_id) {
                        Some(d) => d.clone(),
                        None => {
                            let d: serde_json::Value =
                                serde_json::from_str(&c.definition).map_err(ApiError::internal)?;
                            definitions.insert(c.study_id, d.clone());
                            d
                        }
                    };
                    LeaseOutcome {
                        worker,
                        lease: Some(lease_answer(c, definition, leasing)),
                        problem: None,
                    }
                }
                Ok(None) => LeaseOutcome {
                    worker,
                    lease: None,
                    problem: None,
                },
                Err(e) => LeaseOutcome {
                    worker,
                    lease: None,
                    problem: Some(ApiError::from(e).into_problem()?),
                },
            })
        })
        .collect::<Result<_, ApiError>>()?;
    Ok(ExchangeAnswer {
        results,
        heartbeats,
        leases,
    })
}
