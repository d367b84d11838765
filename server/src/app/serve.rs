//! The HTTP server's accept loop: every connection served by hyper with a deadline for its
//! request headers and for each read of its body, at most a bounded number at once, and a
//! shutdown that waits a bounded time for open requests before it closes them
//! (docs/service.md §4, §5).

use crate::settings::Connections;
use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{watch, OwnedSemaphorePermit, Semaphore};
use tokio::task::JoinSet;
use tower_http::timeout::RequestBodyTimeout;

/// The service every connection runs: the router, its request bodies bounded per read.
type Service = RequestBodyTimeout<Router>;

/// Serves `router` on `listener` until `shutdown` resolves, at most `max_connections` at
/// once; then stops accepting, lets open requests finish for the grace of `bounds`, and
/// closes what is left.
pub async fn serve(
    listener: TcpListener,
    router: Router,
    bounds: Connections,
    max_connections: usize,
    shutdown: impl Future<Output = ()>,
) {
    let service = RequestBodyTimeout::new(router, bounds.body_idle());
    let slots = Arc::new(Semaphore::new(max_connections));
    let (closing, closed) = watch::channel(false);
    let mut connections = JoinSet::new();
    let mut shutdown = std::pin::pin!(shutdown);
    loop {
        // A slot first: beyond the bound, new connections wait in the listen queue.
        let slot = tokio::select! {
            _ = &mut shutdown => break,
            slot = slots.clone().acquire_owned() => slot.expect("the semaphore is never closed"),
        };
        let tcp = tokio::select! {
            _ = &mut shutdown => break,
            accepted = listener.accept() => match accepted {
                Ok((tcp, _)) => tcp,
                Err(e) => {
                    accept_failed(e).await;
                    continue;
                }
            },
        };
        while connections.try_join_next().is_some() {}
        connections.spawn(connection(
            tcp,
            service.clone(),
            bounds.header_read(),
            closed.clone(),
            slot,
        ));
    }
    drop(listener);
    let _ = closing.send(true);
    let grace = bounds.shutdown_grace();
    let drained = tokio::time::timeout(grace, async {
        while connections.join_next().await.is_some() {}
    })
    .await;
    if drained.is_err() {
        tracing::warn!(
            open = connections.len(),
            grace_seconds = grace.as_secs_f64(),
            "shutdown: closing the connections still open after the grace"
        );
        connections.shutdown().await;
    }
}

/// Serves one connection until it closes, or until `closing` turns true and its request in
/// flight is answered. `_slot` is its place among the bounded connections.
async fn connection(
    tcp: TcpStream,
    service: Service,
    header_read: Duration,
    mut closing: watch::Receiver<bool>,
    _slot: OwnedSemaphorePermit,
) {
    // Small request/answer pairs: without TCP_NODELAY, Nagle's algorithm meets delayed ACKs
    // and every round trip waits milliseconds for nothing.
    let _ = tcp.set_nodelay(true);
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(header_read);
    let served = builder
        .serve_connection(TokioIo::new(tcp), TowerToHyperService::new(service))
        .with_upgrades();
    let mut served = std::pin::pin!(served);
    tokio::select! {
        _ = served.as_mut() => return,
        _ = closing.wait_for(|c| *c) => served.as_mut().graceful_shutdown(),
    }
    let _ = served.await;
}

/// Logs a failed accept; waits a second when it is not one connection's own failure (out of
/// descriptors, say), so the loop does not spin.
async fn accept_failed(e: std::io::Error) {
    use std::io::ErrorKind::{ConnectionAborted, ConnectionRefused, ConnectionReset};
    if matches!(
        e.kind(),
        ConnectionRefused | ConnectionAborted | ConnectionReset
    ) {
        return;
    }
    tracing::error!(error = %e, "accept error");
    tokio::time::sleep(Duration::from_secs(1)).await;
}
