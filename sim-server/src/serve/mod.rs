//! `saa-sim serve`: a long-running server with an HTTP control API (submit a
//! scenario or a suite, list, status, cancel, fetch the summary, report,
//! telemetry and frames), a live stream of a run in progress (server-sent
//! events), a bounded queue, a bearer token on everything but `/health`,
//! Prometheus metrics, and a graceful shutdown: on SIGTERM queued jobs are
//! cancelled, running ones stop with their files written whole and are
//! marked cancelled. The API is described in `docs/openapi.json`.

pub mod api;
pub mod jobs;
pub mod metrics;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("cannot listen on {addr}: {source}")]
    Bind { addr: SocketAddr, source: std::io::Error },
    #[error("the access token must be at least 16 characters (got {0})")]
    WeakToken(usize),
    #[error(
        "{0}: another `saa-sim serve` uses this data folder (it holds serve.lock); give each server its own --data"
    )]
    DataInUse(PathBuf),
}

pub type Result<T> = std::result::Result<T, ServeError>;

/// How to serve (the command line's options).
#[derive(Debug, Clone)]
pub struct ServeOptions {
    pub listen: SocketAddr,
    /// Where jobs keep their files: `DATA/jobs/<id>/`.
    pub data_dir: PathBuf,
    /// Where the paths of suites submitted by path start (and may not leave).
    pub root: PathBuf,
    /// The bearer token every request but `/health` must carry.
    pub token: String,
    /// Jobs run at once.
    pub workers: usize,
    /// Jobs waiting beyond those: a submission to a full queue gets 503.
    pub queue: usize,
    /// Parallel runs inside one suite job.
    pub suite_jobs: usize,
    /// Skip the vision pipeline in every run (as `saa-sim run --no-vision`).
    pub no_vision: bool,
    /// The flight controller of every run whose request names none (as `saa-sim run --fc`).
    pub fc: Option<String>,
    /// Where each run job's Foxglove live view listens (a free port, its URL in the job's info).
    pub foxglove_host: Option<String>,
}

/// Serves until `shutdown` resolves, then shuts down gracefully; `ready`
/// gets the bound address (the port when `listen` asked for 0).
pub async fn serve(
    opts: ServeOptions,
    shutdown: impl Future<Output = ()> + Send + 'static,
    ready: impl FnOnce(SocketAddr),
) -> Result<()> {
    if opts.token.len() < 16 {
        return Err(ServeError::WeakToken(opts.token.len()));
    }
    let manager = jobs::Manager::start(&opts.data_dir, opts.workers, opts.queue, opts.foxglove_host.clone())?;
    let listener = tokio::net::TcpListener::bind(opts.listen)
        .await
        .map_err(|source| ServeError::Bind { addr: opts.listen, source })?;
    let addr = listener.local_addr().map_err(|source| ServeError::Bind { addr: opts.listen, source })?;
    let state = api::AppState::new(Arc::clone(&manager), &opts);
    let app = api::router(state);
    ready(addr);
    // The jobs stop first (their event streams end with them), then the HTTP
    // server stops taking connections and lets the open ones finish.
    let (stopped_tx, stopped_rx) = tokio::sync::oneshot::channel::<()>();
    let mut server = tokio::spawn(async move {
        axum::serve(listener, app)
            .with_graceful_shutdown(async move {
                let _ = stopped_rx.await;
            })
            .await
    });
    let m = Arc::clone(&manager);
    let jobs_stopped = tokio::spawn(async move {
        shutdown.await;
        tracing::info!("shutting down: cancelling queued jobs, stopping running ones");
        if tokio::task::spawn_blocking(move || m.shutdown()).await.is_err() {
            tracing::error!("the job shutdown panicked");
        }
        let _ = stopped_tx.send(());
    });
    let http_error = |e: std::io::Error| ServeError::Io { path: PathBuf::from("http server"), source: e };
    tokio::select! {
        r = &mut server => {
            // The server ended by itself: stop the jobs too.
            tokio::task::spawn_blocking(move || manager.shutdown()).await.ok();
            return r.map_err(|e| http_error(std::io::Error::other(e)))?.map_err(http_error);
        }
        _ = jobs_stopped => {}
    }
    // A client that keeps a request in flight gets a few seconds.
    match tokio::time::timeout(Duration::from_secs(10), server).await {
        Ok(r) => r.map_err(|e| http_error(std::io::Error::other(e)))?.map_err(http_error),
        Err(_) => {
            tracing::warn!("connections still open 10 s after the jobs stopped: closed");
            Ok(())
        }
    }
}
