//! The HTTP API (docs/openapi.json describes it; a test keeps the two in step).

use super::ServeOptions;
use super::jobs::{JobInfo, JobKind, Manager, Refusal, Request};
use crate::scenario::Scenario;
use crate::suite::{Suite, SuiteOptions};
use crate::vision::Fidelity;
use axum::Router;
use axum::body::Bytes;
use axum::extract::rejection::QueryRejection;
use axum::extract::{DefaultBodyLimit, Path, Query, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::convert::Infallible;
use std::path::{Component, PathBuf};
use std::sync::Arc;
use std::time::Duration;

/// The OpenAPI description served at `/openapi.json`.
pub const OPENAPI: &str = include_str!("../../../docs/openapi.json");

/// Every (method, path) the router serves, in OpenAPI's path syntax.
pub const ROUTES: &[(&str, &str)] = &[
    ("get", "/health"),
    ("get", "/metrics"),
    ("get", "/openapi.json"),
    ("get", "/runs"),
    ("post", "/runs"),
    ("post", "/suites"),
    ("get", "/runs/{id}"),
    ("post", "/runs/{id}/cancel"),
    ("get", "/runs/{id}/events"),
    ("get", "/runs/{id}/summary"),
    ("get", "/runs/{id}/report"),
    ("get", "/runs/{id}/telemetry"),
    ("get", "/runs/{id}/frames"),
    ("get", "/runs/{id}/files"),
    ("get", "/runs/{id}/files/{path}"),
];

#[derive(Debug)]
struct Shared {
    manager: Arc<Manager>,
    token: String,
    root: PathBuf,
    suite_jobs: usize,
    no_vision: bool,
    fc: Option<String>,
}

#[derive(Debug, Clone)]
pub struct AppState(Arc<Shared>);

impl AppState {
    pub fn new(manager: Arc<Manager>, opts: &ServeOptions) -> Self {
        Self(Arc::new(Shared {
            manager,
            token: opts.token.clone(),
            root: opts.root.clone(),
            suite_jobs: opts.suite_jobs.max(1),
            no_vision: opts.no_vision,
            fc: opts.fc.clone(),
        }))
    }

    /// Compares in time independent of where the strings differ.
    fn token_matches(&self, given: &str) -> bool {
        let (a, b) = (self.0.token.as_bytes(), given.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }
}

pub fn router(state: AppState) -> Router {
    let protected = Router::new()
        .route("/metrics", get(metrics))
        .route("/openapi.json", get(openapi))
        .route("/runs", get(list).post(submit_run))
        .route("/suites", post(submit_suite))
        .route("/runs/{id}", get(status))
        .route("/runs/{id}/cancel", post(cancel))
        .route("/runs/{id}/events", get(events))
        .route("/runs/{id}/summary", get(summary))
        .route("/runs/{id}/report", get(report))
        .route("/runs/{id}/telemetry", get(telemetry))
        .route("/runs/{id}/frames", get(frames))
        .route("/runs/{id}/files", get(files))
        .route("/runs/{id}/files/{*path}", get(file))
        .route_layer(middleware::from_fn_with_state(state.clone(), require_token));
    Router::new()
        .route("/health", get(health))
        .merge(protected)
        .fallback(|| async { ApiError::new(StatusCode::NOT_FOUND, "no such endpoint (see /openapi.json)") })
        .layer(middleware::from_fn_with_state(state.clone(), count_responses))
        .layer(DefaultBodyLimit::max(1 << 20))
        .with_state(state)
}

/// An error answer: `{"error": "..."}` with its status.
#[derive(Debug)]
pub struct ApiError {
    status: StatusCode,
    message: String,
    retry_after_s: Option<u64>,
}

impl ApiError {
    fn new(status: StatusCode, message: impl Into<String>) -> Self {
        Self { status, message: message.into(), retry_after_s: None }
    }

    fn bad_request(message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, message)
    }

    fn no_job(id: &str) -> Self {
        Self::new(StatusCode::NOT_FOUND, format!("no job {id}"))
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = axum::Json(serde_json::json!({ "error": self.message }));
        let mut response = (self.status, body).into_response();
        if let Some(s) = self.retry_after_s {
            response.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from(s));
        }
        if self.status == StatusCode::UNAUTHORIZED {
            response
                .headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer realm=\"saa-sim\""));
        }
        response
    }
}

type ApiResult<T> = std::result::Result<T, ApiError>;

async fn require_token(State(st): State<AppState>, req: axum::extract::Request, next: Next) -> Response {
    if authorized(&st, &req) {
        next.run(req).await
    } else {
        ApiError::new(StatusCode::UNAUTHORIZED, "missing or wrong access token (send `Authorization: Bearer TOKEN`)")
            .into_response()
    }
}

fn authorized(st: &AppState, req: &axum::extract::Request) -> bool {
    let bearer = req
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .is_some_and(|t| st.token_matches(t.trim()));
    // Browsers' EventSource cannot set headers: the token may come as `?access_token=`.
    bearer
        || Query::<HashMap<String, String>>::try_from_uri(req.uri())
            .is_ok_and(|q| q.get("access_token").is_some_and(|t| st.token_matches(t)))
}

async fn count_responses(State(st): State<AppState>, req: axum::extract::Request, next: Next) -> Response {
    let response = next.run(req).await;
    st.0.manager.count_http(response.status().as_u16());
    response
}

async fn health(State(st): State<AppState>) -> Response {
    let shutting_down = st.0.manager.shutting_down();
    let body = serde_json::json!({
        "status": if shutting_down { "shutting_down" } else { "ok" },
        "version": env!("CARGO_PKG_VERSION"),
    });
    let code = if shutting_down { StatusCode::SERVICE_UNAVAILABLE } else { StatusCode::OK };
    (code, axum::Json(body)).into_response()
}

async fn metrics(State(st): State<AppState>) -> Response {
    let text = super::metrics::render(&st.0.manager.snapshot());
    ([(header::CONTENT_TYPE, super::metrics::CONTENT_TYPE)], text).into_response()
}

async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/json")], OPENAPI).into_response()
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ListQuery {
    state: Option<String>,
    kind: Option<String>,
    /// The token may come in the query (see require_token).
    #[serde(rename = "access_token")]
    _access_token: Option<String>,
}

async fn list(State(st): State<AppState>, q: Result<Query<ListQuery>, QueryRejection>) -> ApiResult<Response> {
    let Query(q) = q.map_err(|e| ApiError::bad_request(e.body_text()))?;
    let jobs: Vec<JobInfo> =
        st.0.manager
            .list()
            .into_iter()
            .filter(|j| q.state.as_deref().is_none_or(|s| j.state.name() == s))
            .filter(|j| q.kind.as_deref().is_none_or(|k| j.kind.name() == k))
            .collect();
    Ok(axum::Json(serde_json::json!({ "jobs": jobs })).into_response())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RunQuery {
    seed: Option<u64>,
    /// Flight controller spec (as `saa-sim run --fc`), e.g. `udp:fc-emu:14600`.
    fc: Option<String>,
    realtime: Option<bool>,
    avoidance: Option<String>,
    fidelity: Option<String>,
    no_vision: Option<bool>,
    /// Which SAA computer flies (as `saa-sim run --saa`), e.g. `external:detector:7100`.
    saa: Option<String>,
    /// The token may come in the query (see require_token).
    #[serde(rename = "access_token")]
    _access_token: Option<String>,
}

fn parse_fidelity(f: Option<&str>) -> ApiResult<Option<Fidelity>> {
    f.map(|f| f.parse::<Fidelity>().map_err(|m| ApiError::bad_request(format!("fidelity: {m}")))).transpose()
}

fn text_of(body: &Bytes) -> ApiResult<String> {
    String::from_utf8(body.to_vec()).map_err(|e| ApiError::bad_request(format!("the body is not UTF-8: {e}")))
}

fn refused(r: Refusal) -> ApiError {
    match r {
        Refusal::QueueFull { capacity } => ApiError {
            status: StatusCode::SERVICE_UNAVAILABLE,
            message: format!("the queue is full ({capacity} jobs waiting); retry later"),
            retry_after_s: Some(5),
        },
        Refusal::ShuttingDown => ApiError {
            status: StatusCode::SERVICE_UNAVAILABLE,
            message: "the server is shutting down".into(),
            retry_after_s: None,
        },
    }
}

fn created(info: &JobInfo) -> Response {
    let mut response = (StatusCode::CREATED, axum::Json(info)).into_response();
    if let Ok(v) = HeaderValue::from_str(&format!("/runs/{}", info.id)) {
        response.headers_mut().insert(header::LOCATION, v);
    }
    response
}

/// POST /runs: the body is a scenario file (TOML).
async fn submit_run(
    State(st): State<AppState>,
    q: Result<Query<RunQuery>, QueryRejection>,
    body: Bytes,
) -> ApiResult<Response> {
    let Query(q) = q.map_err(|e| ApiError::bad_request(e.body_text()))?;
    let text = text_of(&body)?;
    let mut scenario = Scenario::parse(&text, std::path::Path::new("scenario.toml"))
        .map_err(|e| ApiError::bad_request(e.to_string()))?;
    match q.avoidance.as_deref() {
        None => {}
        Some("on") => scenario.avoidance.enabled = true,
        Some("off") => scenario.avoidance.enabled = false,
        Some(other) => return Err(ApiError::bad_request(format!("avoidance: `{other}`: must be on or off"))),
    }
    if let Some(f) = parse_fidelity(q.fidelity.as_deref())? {
        scenario.vision.fidelity = f;
    }
    if let Some(spec) = &q.saa {
        spec.parse::<crate::ComputerSpec>().map_err(|m| ApiError::bad_request(format!("saa: {m}")))?;
        scenario.saa.computer = spec.clone();
    }
    let fc = q.fc.clone().or_else(|| st.0.fc.clone());
    if let Some(spec) = &fc {
        hil_bridge::FcSpec::parse(spec).map_err(|e| ApiError::bad_request(format!("fc: {e}")))?;
    }
    let request_json = serde_json::json!({
        "seed": q.seed, "avoidance": q.avoidance, "fidelity": q.fidelity, "no_vision": q.no_vision,
        "fc": fc, "realtime": q.realtime, "saa": q.saa,
    });
    let name = scenario.name.clone();
    let request = Request::Run {
        text: text.clone(),
        scenario: Box::new(scenario),
        seed: q.seed,
        no_vision: q.no_vision.unwrap_or(st.0.no_vision),
        fc,
        realtime: q.realtime.unwrap_or(false),
    };
    let info =
        st.0.manager
            .submit(JobKind::Run, name, request, |dir| {
                std::fs::write(dir.join("scenario.toml"), &text)?;
                std::fs::write(dir.join("request.json"), request_json.to_string() + "\n")
            })
            .map_err(refused)?;
    Ok(created(&info))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SuiteQuery {
    jobs: Option<usize>,
    fidelity: Option<String>,
    /// `on`, `off` or `both`.
    avoidance: Option<String>,
    count: Option<usize>,
    /// Which SAA computer flies every run (as `saa-sim suite --saa`).
    saa: Option<String>,
    /// The token may come in the query (see require_token).
    #[serde(rename = "access_token")]
    _access_token: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SuiteByPath {
    path: PathBuf,
}

/// POST /suites: a suite file (TOML) in the body, or `{"path": ...}` (JSON) naming one under the server's root.
async fn submit_suite(
    State(st): State<AppState>,
    q: Result<Query<SuiteQuery>, QueryRejection>,
    headers: HeaderMap,
    body: Bytes,
) -> ApiResult<Response> {
    let Query(q) = q.map_err(|e| ApiError::bad_request(e.body_text()))?;
    let avoidance = match q.avoidance.as_deref() {
        None => None,
        Some(a) => Some(
            crate::suite::parse_equipage(a)
                .ok_or_else(|| ApiError::bad_request(format!("avoidance: `{a}`: must be on, off or both")))?,
        ),
    };
    if q.count == Some(0) {
        return Err(ApiError::bad_request("count: a suite needs at least one encounter"));
    }
    if let Some(spec) = &q.saa {
        spec.parse::<crate::ComputerSpec>().map_err(|m| ApiError::bad_request(format!("saa: {m}")))?;
    }
    let opts = SuiteOptions {
        fidelity: parse_fidelity(q.fidelity.as_deref())?,
        avoidance,
        count: q.count,
        ..SuiteOptions::default()
    };
    let is_json = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"));
    let root = st.0.root.clone();
    let text = text_of(&body)?;
    let (suite, suite_text) = if is_json {
        let by: SuiteByPath =
            serde_json::from_str(&text).map_err(|e| ApiError::bad_request(format!("the JSON body: {e}")))?;
        let inside = by.path.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir));
        if !inside || by.path.as_os_str().is_empty() {
            return Err(ApiError::bad_request(format!(
                "path `{}`: must be relative to the server's root, without `..`",
                by.path.display()
            )));
        }
        let path = root.join(&by.path);
        if !path.exists() {
            return Err(ApiError::bad_request(format!("path `{}`: no such file or folder", by.path.display())));
        }
        let suite = tokio::task::spawn_blocking(move || Suite::load(&path, &opts))
            .await
            .map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?;
        (suite, None)
    } else {
        let t = text.clone();
        let suite =
            tokio::task::spawn_blocking(move || Suite::from_text(std::path::Path::new("suite.toml"), &t, &root, &opts))
                .await
                .map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?;
        (suite, Some(text))
    };
    let suite = suite.map_err(|e| ApiError::bad_request(e.to_string()))?;
    let name = suite.name.clone();
    let jobs = q.jobs.unwrap_or(st.0.suite_jobs).clamp(1, 64);
    let request = Request::Suite { suite: Box::new(suite), jobs, saa: q.saa };
    let info =
        st.0.manager
            .submit(JobKind::Suite, name, request, |dir| match &suite_text {
                Some(t) => std::fs::write(dir.join("suite.toml"), t),
                None => Ok(()),
            })
            .map_err(refused)?;
    Ok(created(&info))
}

async fn status(State(st): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    let info = st.0.manager.get(&id).ok_or_else(|| ApiError::no_job(&id))?;
    Ok(axum::Json(info).into_response())
}

async fn cancel(State(st): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    match st.0.manager.cancel(&id, "cancelled by request") {
        None => Err(ApiError::no_job(&id)),
        Some(Ok(info)) => Ok((StatusCode::ACCEPTED, axum::Json(info)).into_response()),
        Some(Err(info)) => {
            Err(ApiError::new(StatusCode::CONFLICT, format!("job {id} already ended ({})", info.state.name())))
        }
    }
}

/// Counts an open event stream for the metrics while it lives.
#[derive(Debug)]
struct ListenerGuard(Arc<Manager>);

impl ListenerGuard {
    fn new(m: Arc<Manager>) -> Self {
        m.listeners(1);
        Self(m)
    }
}

impl Drop for ListenerGuard {
    fn drop(&mut self) {
        self.0.listeners(-1);
    }
}

struct Stream {
    /// `None` once the job has ended (its channel is gone).
    rx: Option<tokio::sync::broadcast::Receiver<crate::live::LiveEvent>>,
    first: Option<Event>,
    /// The job had ended when the stream opened: its status, then `end`.
    ended: bool,
    done: bool,
    _guard: ListenerGuard,
}

/// GET /runs/{id}/events: `status` now and at every change, `telemetry`
/// (a few topics at ≤ 10 Hz of simulation time), `run` (a suite's finished
/// runs), `end` when the job ends (then the stream closes).
async fn events(State(st): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    let (info, rx) = st.0.manager.subscribe(&id).ok_or_else(|| ApiError::no_job(&id))?;
    let first = Event::default().event("status").data(serde_json::to_string(&info).unwrap_or_default());
    let state = Stream {
        rx,
        first: Some(first),
        ended: info.state.is_final(),
        done: false,
        _guard: ListenerGuard::new(Arc::clone(&st.0.manager)),
    };
    let stream = futures_util::stream::unfold(state, |mut s| async move {
        if let Some(e) = s.first.take() {
            return Some((Ok::<_, Infallible>(e), s));
        }
        if s.done {
            return None;
        }
        let Some(rx) = s.rx.as_mut().filter(|_| !s.ended) else {
            s.done = true;
            let state = r#"{"state":"ended"}"#;
            return Some((Ok(Event::default().event("end").data(state)), s));
        };
        use tokio::sync::broadcast::error::RecvError;
        match rx.recv().await {
            Ok(e) => {
                s.done = e.event == "end";
                Some((Ok(Event::default().event(e.event).data(&*e.data)), s))
            }
            Err(RecvError::Lagged(n)) => {
                let data = format!(r#"{{"dropped":{n}}}"#);
                Some((Ok(Event::default().event("lagged").data(data)), s))
            }
            Err(RecvError::Closed) => None,
        }
    });
    Ok(Sse::new(stream).keep_alive(KeepAlive::new().interval(Duration::from_secs(15))).into_response())
}

fn content_type(path: &std::path::Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "json" => "application/json",
        "jsonl" => "application/x-ndjson",
        "html" => "text/html; charset=utf-8",
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "svg" => "image/svg+xml",
        "toml" => "application/toml",
        "xml" => "application/xml",
        "txt" | "log" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

async fn send_file(path: PathBuf) -> ApiResult<Response> {
    let p = path.clone();
    let bytes = tokio::task::spawn_blocking(move || std::fs::read(&p))
        .await
        .map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?
        .map_err(|e| ApiError::new(StatusCode::NOT_FOUND, format!("{}: {e}", path.display())))?;
    Ok(([(header::CONTENT_TYPE, content_type(&path))], bytes).into_response())
}

/// One of a job's result files; before the job ends it does not exist yet (409).
async fn result_file(st: &AppState, id: &str, run_file: &str, suite_file: &str) -> ApiResult<Response> {
    let (info, dir) = st.0.manager.files(id).ok_or_else(|| ApiError::no_job(id))?;
    let name = match info.kind {
        JobKind::Run => run_file,
        JobKind::Suite => suite_file,
    };
    if !info.state.is_final() {
        return Err(ApiError::new(
            StatusCode::CONFLICT,
            format!("job {id} is {}: {name} is written when it ends", info.state.name()),
        ));
    }
    let Some(path) = resolve_inside(&dir, std::path::Path::new(name)) else {
        let why = info.message.as_deref().unwrap_or("not written");
        return Err(ApiError::new(StatusCode::NOT_FOUND, format!("job {id} has no {name} ({why})")));
    };
    send_file(path).await
}

async fn summary(State(st): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    result_file(&st, &id, "summary.json", "suite.json").await
}

async fn report(State(st): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    result_file(&st, &id, "report.html", "index.html").await
}

async fn telemetry(State(st): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    result_file(&st, &id, "telemetry.mcap", "runs.jsonl").await
}

#[derive(Debug, Serialize)]
struct FileEntry {
    path: String,
    bytes: u64,
    url: String,
}

/// Every file under `dir`, relative, sorted.
fn walk(dir: &std::path::Path) -> Vec<(String, u64)> {
    let mut out = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(dir.join(&rel)) else { continue };
        for e in entries.flatten() {
            let r = rel.join(e.file_name());
            match e.file_type() {
                Ok(t) if t.is_dir() => stack.push(r),
                Ok(t) if t.is_file() => {
                    let name = r.to_string_lossy().into_owned();
                    if !name.starts_with('.') {
                        out.push((name, e.metadata().map_or(0, |m| m.len())));
                    }
                }
                _ => {}
            }
        }
    }
    out.sort();
    out
}

async fn listing(st: &AppState, id: &str, keep: fn(&str) -> bool) -> ApiResult<Response> {
    let (_, dir) = st.0.manager.files(id).ok_or_else(|| ApiError::no_job(id))?;
    let files = tokio::task::spawn_blocking(move || walk(&dir))
        .await
        .map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?;
    let files: Vec<FileEntry> = files
        .into_iter()
        .filter(|(p, _)| keep(p))
        .map(|(path, bytes)| FileEntry { url: format!("/runs/{id}/files/{path}"), path, bytes })
        .collect();
    Ok(axum::Json(serde_json::json!({ "files": files })).into_response())
}

async fn files(State(st): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    listing(&st, &id, |_| true).await
}

/// Camera frames (`[render] frames_to = "png"`) and the crops around first detection.
async fn frames(State(st): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    listing(&st, &id, |p| (p.starts_with("frames/") || p.contains("first-detection/")) && p.ends_with(".png")).await
}

async fn file(State(st): State<AppState>, Path((id, rel)): Path<(String, String)>) -> ApiResult<Response> {
    let (_, dir) = st.0.manager.files(&id).ok_or_else(|| ApiError::no_job(&id))?;
    let rel = PathBuf::from(rel);
    if !rel.components().all(|c| matches!(c, Component::Normal(_))) {
        return Err(ApiError::bad_request("a file path inside the job, without `..`"));
    }
    let path = resolve_inside(&dir, &rel)
        .ok_or_else(|| ApiError::new(StatusCode::NOT_FOUND, format!("job {id} has no file {}", rel.display())))?;
    send_file(path).await
}

/// `dir/rel` as a regular file whose real path (links followed) is inside
/// `dir`: a link in a job folder to anything outside it is not served.
fn resolve_inside(dir: &std::path::Path, rel: &std::path::Path) -> Option<PathBuf> {
    let root = dir.canonicalize().ok()?;
    let real = dir.join(rel).canonicalize().ok()?;
    (real.starts_with(&root) && real.is_file()).then_some(real)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn openapi_describes_every_route_and_nothing_else() {
        let spec: serde_json::Value = serde_json::from_str(OPENAPI).expect("docs/openapi.json is JSON");
        assert_eq!(spec["openapi"].as_str().map(|v| &v[..2]), Some("3."));
        let paths = spec["paths"].as_object().expect("paths");
        let mut described = Vec::new();
        for (path, item) in paths {
            for method in ["get", "post", "put", "delete", "patch"] {
                if item.get(method).is_some() {
                    described.push((method.to_owned(), path.clone()));
                }
            }
        }
        described.sort();
        let mut served: Vec<(String, String)> = ROUTES.iter().map(|(m, p)| (m.to_string(), p.to_string())).collect();
        served.sort();
        assert_eq!(described, served);
        // Everything but /health needs the token.
        for (method, path) in &described {
            let security = &paths[path][method]["security"];
            let open = security.as_array().is_some_and(|a| a.is_empty());
            assert_eq!(open, path == "/health", "{method} {path}: security {security}");
        }
    }

    #[test]
    fn files_are_served_only_from_inside_the_job_folder() {
        let tmp = tempdir().join("resolve");
        let _ = std::fs::remove_dir_all(&tmp);
        let job = tmp.join("jobs/a");
        std::fs::create_dir_all(job.join("frames")).unwrap();
        std::fs::write(job.join("summary.json"), "{}").unwrap();
        std::fs::write(tmp.join("secret"), "x").unwrap();
        std::os::unix::fs::symlink("/etc/passwd", job.join("passwd")).unwrap();
        std::os::unix::fs::symlink("../../secret", job.join("frames/up")).unwrap();
        std::os::unix::fs::symlink("../summary.json", job.join("frames/s.json")).unwrap();
        std::os::unix::fs::symlink("/etc", job.join("etc")).unwrap();
        let p = std::path::Path::new;
        assert!(resolve_inside(&job, p("summary.json")).is_some());
        assert!(resolve_inside(&job, p("frames/s.json")).is_some(), "a link inside the job is fine");
        for outside in ["passwd", "frames/up", "etc/passwd", "frames", "missing"] {
            assert_eq!(resolve_inside(&job, p(outside)), None, "{outside}");
        }
    }

    #[test]
    fn token_comparison() {
        let m = Manager::start(&tempdir(), 1, 1, None).unwrap();
        let opts = ServeOptions {
            listen: "127.0.0.1:0".parse().unwrap(),
            data_dir: PathBuf::new(),
            root: PathBuf::new(),
            token: "0123456789abcdef".into(),
            workers: 1,
            queue: 1,
            suite_jobs: 1,
            no_vision: true,
            fc: None,
            foxglove_host: None,
        };
        let st = AppState::new(Arc::clone(&m), &opts);
        assert!(st.token_matches("0123456789abcdef"));
        assert!(!st.token_matches("0123456789abcdeF"));
        assert!(!st.token_matches("0123456789abcde"));
        assert!(!st.token_matches(""));
        m.shutdown();
    }

    fn tempdir() -> PathBuf {
        let d = std::env::temp_dir().join(format!("saa-serve-unit-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}
