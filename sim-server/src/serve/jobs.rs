//! The server's jobs: a bounded queue, worker threads that run them (one
//! JSBSim and one current-thread runtime per run, like `saa-sim suite`), and
//! each job's state on disk (`jobs/<id>/job.json` beside the run's files), so
//! a restarted server lists what an earlier one did.

use super::{Result, ServeError};
use crate::RunOptions;
use crate::live::{LiveEvent, LiveSender};
use crate::scenario::Scenario;
use crate::suite::{Suite, SuiteOptions};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobKind {
    Run,
    Suite,
}

impl JobKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Run => "run",
            Self::Suite => "suite",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    Queued,
    Running,
    /// Finished, every pass criterion met.
    Passed,
    /// Finished, a pass criterion failed.
    Failed,
    /// Stopped by a cancel request or the server's shutdown; the files so far are complete.
    Cancelled,
    /// Could not run (the message says why).
    Error,
}

impl JobState {
    pub fn is_final(self) -> bool {
        !matches!(self, Self::Queued | Self::Running)
    }

    pub const ALL: [JobState; 6] =
        [Self::Queued, Self::Running, Self::Passed, Self::Failed, Self::Cancelled, Self::Error];

    pub fn name(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Running => "running",
            Self::Passed => "passed",
            Self::Failed => "failed",
            Self::Cancelled => "cancelled",
            Self::Error => "error",
        }
    }
}

/// Suite progress: runs finished of the suite's total.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Progress {
    pub done: usize,
    pub total: usize,
}

/// What the API says about a job (and `job.json` keeps).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct JobInfo {
    pub id: String,
    pub kind: JobKind,
    /// The scenario's or the suite's name.
    pub name: String,
    pub state: JobState,
    /// Wall-clock bookkeeping of the server (Unix seconds); never part of a run's results.
    pub submitted_unix_s: f64,
    pub started_unix_s: Option<f64>,
    pub finished_unix_s: Option<f64>,
    /// Why it failed, errored or was cancelled.
    pub message: Option<String>,
    pub cancel_requested: bool,
    pub progress: Option<Progress>,
    /// Runs: the seed used; the telemetry fingerprint once finished.
    pub seed: Option<u64>,
    pub telemetry_sha256: Option<String>,
    pub simulated_s: Option<f64>,
    /// While a run job runs under `serve --foxglove HOST`: its Foxglove live view (`ws://HOST:PORT`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub foxglove_url: Option<String>,
}

/// What a worker runs.
#[derive(Debug)]
pub enum Request {
    Run {
        text: String,
        scenario: Box<Scenario>,
        seed: Option<u64>,
        no_vision: bool,
        fc: Option<String>,
        realtime: bool,
    },
    /// The suite as loaded (overrides of fidelity, equipage and count already
    /// applied); `saa`: the SAA computer of every run (as `suite --saa`).
    Suite { suite: Box<Suite>, jobs: usize, saa: Option<String> },
}

#[derive(Debug)]
struct Job {
    info: JobInfo,
    dir: PathBuf,
    stop: Arc<AtomicBool>,
    /// The job's event channel while it can still change; dropped when it
    /// ends, because every channel holds a ring of 1024 slots (~70 kB) that
    /// a server with thousands of finished jobs would keep for nothing.
    live: Option<LiveSender>,
    done: Arc<AtomicUsize>,
    request: Option<Request>,
}

impl Job {
    /// The info with live progress.
    fn view(&self) -> JobInfo {
        let mut info = self.info.clone();
        if let Some(p) = &mut info.progress {
            p.done = p.done.max(self.done.load(Ordering::Relaxed));
        }
        info
    }

    /// Tells the job's listeners, if it still has a channel.
    fn announce(&self, event: LiveEvent) {
        if let Some(live) = &self.live {
            let _ = live.send(event);
        }
    }
}

/// Counters for the metrics endpoint.
#[derive(Debug, Default, Clone)]
pub struct Counters {
    pub submitted: BTreeMap<&'static str, u64>,
    pub rejected: BTreeMap<&'static str, u64>,
    pub finished: BTreeMap<&'static str, u64>,
    pub simulated_s: f64,
    pub run_wall_s: f64,
    pub http: BTreeMap<u16, u64>,
    pub live_listeners: i64,
}

#[derive(Debug, Default)]
struct Inner {
    jobs: BTreeMap<u64, Job>,
    queue: VecDeque<u64>,
    running: usize,
    next_id: u64,
    shutting_down: bool,
    counters: Counters,
}

/// Why a submission was turned away.
#[derive(Debug, PartialEq, Eq)]
pub enum Refusal {
    QueueFull { capacity: usize },
    ShuttingDown,
}

/// A snapshot for the metrics endpoint.
#[derive(Debug, Clone)]
pub struct Snapshot {
    pub counters: Counters,
    pub queued: usize,
    pub running: usize,
    pub capacity: usize,
    pub workers: usize,
    pub by_state: BTreeMap<&'static str, usize>,
}

/// The queue, the jobs and their workers.
#[derive(Debug)]
pub struct Manager {
    inner: Mutex<Inner>,
    wake: Condvar,
    jobs_dir: PathBuf,
    capacity: usize,
    workers: usize,
    handles: Mutex<Vec<std::thread::JoinHandle<()>>>,
    /// Where run jobs' Foxglove live views listen (`serve --foxglove`).
    live_view_host: Option<String>,
    /// DATA/serve.lock, locked while this manager lives: a second server on
    /// the same folder would take the first's running jobs for abandoned.
    _data_lock: std::fs::File,
}

/// An exclusive lock on DATA/serve.lock (released by the OS when the process
/// ends, however it ends).
fn lock_data_dir(data_dir: &Path) -> Result<std::fs::File> {
    let path = data_dir.join("serve.lock");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|source| ServeError::Io { path: path.clone(), source })?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => Err(ServeError::DataInUse(data_dir.to_owned())),
        Err(std::fs::TryLockError::Error(source)) => Err(ServeError::Io { path, source }),
    }
}

#[allow(clippy::disallowed_methods)] // the server's bookkeeping, never a run's results
fn unix_now_s() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

fn write_info(dir: &Path, info: &JobInfo) {
    // job.json is replaced whole (rename), so a reader never sees half of one.
    let path = dir.join("job.json");
    let tmp = dir.join(".job.json.tmp");
    let result = serde_json::to_string_pretty(info)
        .map_err(std::io::Error::other)
        .and_then(|text| std::fs::write(&tmp, text + "\n"))
        .and_then(|()| std::fs::rename(&tmp, &path));
    if let Err(e) = result {
        tracing::error!("{}: {e}", path.display());
    }
}

impl Manager {
    /// Opens the jobs folder (listing earlier jobs; those a stopped server
    /// left queued or running are marked cancelled) and starts `workers` threads.
    /// `live_view_host`: where each run job's Foxglove live view listens (a free port), if anywhere.
    pub fn start(
        data_dir: &Path,
        workers: usize,
        capacity: usize,
        live_view_host: Option<String>,
    ) -> Result<Arc<Self>> {
        let jobs_dir = data_dir.join("jobs");
        std::fs::create_dir_all(&jobs_dir).map_err(|source| ServeError::Io { path: jobs_dir.clone(), source })?;
        let data_lock = lock_data_dir(data_dir)?;
        let mut inner = Inner { next_id: 1, ..Inner::default() };
        let entries =
            std::fs::read_dir(&jobs_dir).map_err(|source| ServeError::Io { path: jobs_dir.clone(), source })?;
        for entry in entries.flatten() {
            let dir = entry.path();
            let Ok(n) = entry.file_name().to_string_lossy().parse::<u64>() else { continue };
            let Ok(text) = std::fs::read_to_string(dir.join("job.json")) else { continue };
            let mut info: JobInfo = match serde_json::from_str(&text) {
                Ok(i) => i,
                Err(e) => {
                    tracing::warn!("{}: {e}; skipped", dir.join("job.json").display());
                    continue;
                }
            };
            if !info.state.is_final() {
                info.state = JobState::Cancelled;
                info.message = Some("the server stopped before the job finished".into());
                info.finished_unix_s = Some(unix_now_s());
                write_info(&dir, &info);
            }
            inner.next_id = inner.next_id.max(n + 1);
            let job = Job { info, dir, stop: Arc::default(), live: None, done: Arc::default(), request: None };
            inner.jobs.insert(n, job);
        }
        let manager = Arc::new(Self {
            inner: Mutex::new(inner),
            wake: Condvar::new(),
            jobs_dir,
            capacity,
            workers: workers.max(1),
            handles: Mutex::new(Vec::new()),
            live_view_host,
            _data_lock: data_lock,
        });
        let mut handles = Vec::new();
        for k in 0..manager.workers {
            let m = Arc::clone(&manager);
            let handle = std::thread::Builder::new()
                .name(format!("saa-worker-{k}"))
                .spawn(move || m.work())
                .map_err(|source| ServeError::Io { path: PathBuf::from("worker thread"), source })?;
            handles.push(handle);
        }
        *manager.handles.lock().unwrap_or_else(|p| p.into_inner()) = handles;
        Ok(manager)
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // A worker that panicked mid-update leaves consistent enough state for listing.
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn workers(&self) -> usize {
        self.workers
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Queues a job whose files go to `jobs/<id>/`; `prepare` writes its inputs there first.
    pub fn submit(
        &self,
        kind: JobKind,
        name: String,
        request: Request,
        prepare: impl FnOnce(&Path) -> std::io::Result<()>,
    ) -> std::result::Result<JobInfo, Refusal> {
        let mut inner = self.lock();
        if inner.shutting_down {
            *inner.counters.rejected.entry("shutting_down").or_default() += 1;
            return Err(Refusal::ShuttingDown);
        }
        if inner.queue.len() >= self.capacity {
            *inner.counters.rejected.entry("queue_full").or_default() += 1;
            return Err(Refusal::QueueFull { capacity: self.capacity });
        }
        let n = inner.next_id;
        inner.next_id += 1;
        let id = format!("{n:06}");
        let dir = self.jobs_dir.join(&id);
        let (seed, total) = match &request {
            Request::Run { scenario, seed, .. } => (Some(seed.unwrap_or(scenario.seed)), None),
            Request::Suite { suite, .. } => (None, Some(suite.runs.len())),
        };
        let info = JobInfo {
            id,
            kind,
            name,
            state: JobState::Queued,
            submitted_unix_s: unix_now_s(),
            started_unix_s: None,
            finished_unix_s: None,
            message: None,
            cancel_requested: false,
            progress: total.map(|total| Progress { done: 0, total }),
            seed,
            telemetry_sha256: None,
            simulated_s: None,
            foxglove_url: None,
        };
        let prepared = std::fs::create_dir_all(&dir).and_then(|()| prepare(&dir));
        let mut job = Job {
            info,
            dir,
            stop: Arc::default(),
            live: Some(crate::live::channel()),
            done: Arc::default(),
            request: Some(request),
        };
        if let Err(e) = prepared {
            // Kept and listed: the client learns the id and why it did not run.
            job.info.state = JobState::Error;
            job.info.message = Some(format!("{}: {e}", job.dir.display()));
            job.request = None;
        } else {
            inner.queue.push_back(n);
        }
        write_info(&job.dir, &job.info);
        *inner.counters.submitted.entry(kind.name()).or_default() += 1;
        let info = job.info.clone();
        inner.jobs.insert(n, job);
        drop(inner);
        self.wake.notify_one();
        Ok(info)
    }

    fn key(id: &str) -> Option<u64> {
        id.parse().ok()
    }

    pub fn get(&self, id: &str) -> Option<JobInfo> {
        let inner = self.lock();
        inner.jobs.get(&Self::key(id)?).map(Job::view)
    }

    /// The job's folder (its files) and info.
    pub fn files(&self, id: &str) -> Option<(JobInfo, PathBuf)> {
        let inner = self.lock();
        inner.jobs.get(&Self::key(id)?).map(|j| (j.view(), j.dir.clone()))
    }

    pub fn list(&self) -> Vec<JobInfo> {
        self.lock().jobs.values().map(Job::view).collect()
    }

    /// The job's info and a receiver of its events from now on (taken under
    /// the lock, so a job that ends after this call is seen ending).
    pub fn subscribe(&self, id: &str) -> Option<(JobInfo, Option<tokio::sync::broadcast::Receiver<LiveEvent>>)> {
        let inner = self.lock();
        inner.jobs.get(&Self::key(id)?).map(|j| (j.view(), j.live.as_ref().map(LiveSender::subscribe)))
    }

    /// Cancels a queued job at once, asks a running one to stop; `None` for
    /// an unknown id, `Err(info)` for a job already finished.
    pub fn cancel(&self, id: &str, why: &str) -> Option<std::result::Result<JobInfo, JobInfo>> {
        let mut guard = self.lock();
        let inner = &mut *guard;
        let n = Self::key(id)?;
        let job = inner.jobs.get(&n)?;
        let state = job.info.state;
        match state {
            s if s.is_final() => Some(Err(job.view())),
            JobState::Queued => {
                inner.queue.retain(|k| *k != n);
                let (counters, job) = (&mut inner.counters, inner.jobs.get_mut(&n)?);
                job.request = None;
                job.info.cancel_requested = true;
                Self::finish(counters, job, JobState::Cancelled, Some(format!("{why} before it started")));
                Some(Ok(job.view()))
            }
            _ => {
                let job = inner.jobs.get_mut(&n)?;
                job.info.cancel_requested = true;
                job.info.message = Some(why.to_owned());
                job.stop.store(true, Ordering::Relaxed);
                write_info(&job.dir, &job.info);
                job.announce(status_event(&job.view()));
                Some(Ok(job.view()))
            }
        }
    }

    /// A job reaches a final state: persisted, counted, announced, and its stream ends.
    fn finish(counters: &mut Counters, job: &mut Job, state: JobState, message: Option<String>) {
        job.info.state = state;
        if message.is_some() {
            job.info.message = message;
        }
        job.info.finished_unix_s = Some(unix_now_s());
        if let Some(p) = &mut job.info.progress {
            p.done = job.done.load(Ordering::Relaxed);
        }
        write_info(&job.dir, &job.info);
        *counters.finished.entry(state.name()).or_default() += 1;
        job.announce(status_event(&job.info));
        job.announce(LiveEvent::new("end", format!(r#"{{"state":"{}"}}"#, state.name())));
        // Listeners still get what is buffered, then the stream closes.
        job.live = None;
    }

    /// Stops taking jobs, cancels the queued ones, stops the running ones
    /// (their summaries and telemetry are written whole, marked interrupted)
    /// and waits for the workers.
    pub fn shutdown(&self) {
        {
            let mut inner = self.lock();
            inner.shutting_down = true;
            let queued: Vec<u64> = inner.queue.drain(..).collect();
            let inner = &mut *inner;
            for n in queued {
                if let Some(job) = inner.jobs.get_mut(&n) {
                    job.request = None;
                    let why = "the server shut down before it started".to_owned();
                    Self::finish(&mut inner.counters, job, JobState::Cancelled, Some(why));
                }
            }
            for job in inner.jobs.values_mut().filter(|j| j.info.state == JobState::Running) {
                job.info.message = Some("the server shut down during the run".into());
                job.stop.store(true, Ordering::Relaxed);
            }
        }
        self.wake.notify_all();
        let handles = std::mem::take(&mut *self.handles.lock().unwrap_or_else(|p| p.into_inner()));
        for h in handles {
            if h.join().is_err() {
                tracing::error!("a worker thread panicked");
            }
        }
    }

    pub fn shutting_down(&self) -> bool {
        self.lock().shutting_down
    }

    pub fn count_http(&self, status: u16) {
        *self.lock().counters.http.entry(status).or_default() += 1;
    }

    pub fn listeners(&self, delta: i64) {
        self.lock().counters.live_listeners += delta;
    }

    pub fn snapshot(&self) -> Snapshot {
        let inner = self.lock();
        let mut by_state: BTreeMap<&'static str, usize> = JobState::ALL.iter().map(|s| (s.name(), 0)).collect();
        for j in inner.jobs.values() {
            *by_state.entry(j.info.state.name()).or_default() += 1;
        }
        Snapshot {
            counters: inner.counters.clone(),
            queued: inner.queue.len(),
            running: inner.running,
            capacity: self.capacity,
            workers: self.workers,
            by_state,
        }
    }

    /// A run job's Foxglove live view, when the server offers them (its URL
    /// goes into the job's info while it runs). One that cannot start costs
    /// the job nothing but the view.
    fn live_view(&self, job: &mut Job) -> Option<Arc<crate::foxglove_live::LiveServer>> {
        let host = self.live_view_host.as_deref()?;
        if !matches!(job.request, Some(Request::Run { .. })) {
            return None;
        }
        match crate::foxglove_live::LiveServer::start(host, 0) {
            Ok(server) => {
                job.info.foxglove_url = Some(server.url());
                Some(Arc::new(server))
            }
            Err(e) => {
                tracing::warn!(job = %job.info.id, error = %e, "no live view for the job");
                None
            }
        }
    }

    /// A worker: takes the oldest queued job until the server shuts down.
    fn work(&self) {
        loop {
            let (n, request, dir, stop, live, view, done) = {
                let mut inner = self.lock();
                let n = loop {
                    if inner.shutting_down {
                        return;
                    }
                    if let Some(n) = inner.queue.pop_front() {
                        break n;
                    }
                    inner = self.wake.wait(inner).unwrap_or_else(|p| p.into_inner());
                };
                let Some(job) = inner.jobs.get_mut(&n) else { continue };
                job.info.state = JobState::Running;
                job.info.started_unix_s = Some(unix_now_s());
                let view = self.live_view(job);
                write_info(&job.dir, &job.info);
                job.announce(status_event(&job.info));
                let live = job.live.get_or_insert_with(crate::live::channel).clone();
                let taken = (n, job.request.take(), job.dir.clone(), job.stop.clone(), live, view, job.done.clone());
                inner.running += 1;
                taken
            };
            let outcome = match request {
                Some(r) => execute(r, &dir, &stop, &live, view.clone(), &done),
                None => Outcome::error("the job lost its request".into()),
            };
            let mut inner = self.lock();
            inner.running -= 1;
            inner.counters.simulated_s += outcome.simulated_s.unwrap_or(0.0);
            inner.counters.run_wall_s += outcome.wall_s;
            let inner = &mut *inner;
            drop(view);
            if let Some(job) = inner.jobs.get_mut(&n) {
                job.info.foxglove_url = None;
                job.info.telemetry_sha256 = outcome.sha256.clone();
                job.info.simulated_s = outcome.simulated_s;
                let state = if outcome.interrupted && stop.load(Ordering::Relaxed) {
                    JobState::Cancelled
                } else {
                    outcome.state
                };
                let message = match state {
                    // Keep the cancel reason set by the request or the shutdown.
                    JobState::Cancelled => None,
                    _ => outcome.message,
                };
                Self::finish(&mut inner.counters, job, state, message);
            }
        }
    }
}

fn status_event(info: &JobInfo) -> LiveEvent {
    LiveEvent::new("status", serde_json::to_string(info).unwrap_or_default())
}

#[derive(Debug)]
struct Outcome {
    state: JobState,
    message: Option<String>,
    interrupted: bool,
    sha256: Option<String>,
    simulated_s: Option<f64>,
    wall_s: f64,
}

impl Outcome {
    fn error(message: String) -> Self {
        Self {
            state: JobState::Error,
            message: Some(message),
            interrupted: false,
            sha256: None,
            simulated_s: None,
            wall_s: 0.0,
        }
    }
}

fn execute(
    request: Request,
    dir: &Path,
    stop: &Arc<AtomicBool>,
    live: &LiveSender,
    view: Option<Arc<crate::foxglove_live::LiveServer>>,
    done: &Arc<AtomicUsize>,
) -> Outcome {
    match request {
        Request::Run { text, scenario, seed, no_vision, fc, realtime } => {
            let opts = RunOptions {
                out_dir: dir.to_owned(),
                seed,
                fc,
                realtime,
                stop: Some(Arc::clone(stop)),
                no_vision,
                live: Some(live.clone()),
                view,
                ..RunOptions::default()
            };
            let runtime = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
                Ok(r) => r,
                Err(e) => return Outcome::error(format!("runtime: {e}")),
            };
            let path = dir.join("scenario.toml");
            match runtime.block_on(crate::run(&path, &text, &scenario, &opts)) {
                Ok(s) => Outcome {
                    state: if s.pass.passed { JobState::Passed } else { JobState::Failed },
                    message: (!s.pass.failures.is_empty()).then(|| s.pass.failures.join("; ")),
                    interrupted: s.interrupted,
                    sha256: Some(s.telemetry_sha256.clone()),
                    simulated_s: Some(s.simulated_s),
                    wall_s: s.wall_s,
                },
                Err(e) => Outcome::error(e.to_string()),
            }
        }
        Request::Suite { suite, jobs, saa } => {
            let opts = SuiteOptions {
                jobs,
                saa,
                out_dir: dir.to_owned(),
                stop: Some(Arc::clone(stop)),
                live: Some(live.clone()),
                done: Some(Arc::clone(done)),
                ..SuiteOptions::default()
            };
            match crate::suite::run(&suite, &opts) {
                Ok(o) => {
                    let failed = o.records.iter().filter(|r| !r.passed).count();
                    Outcome {
                        state: if failed == 0 { JobState::Passed } else { JobState::Failed },
                        message: (failed > 0).then(|| format!("{failed} of {} runs failed", o.records.len())),
                        interrupted: o.report.interrupted,
                        sha256: None,
                        simulated_s: None,
                        wall_s: o.report.wall_s,
                    }
                }
                Err(e) => Outcome::error(e.to_string()),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_server_on_the_same_data_folder_is_refused() {
        let dir = std::env::temp_dir().join(format!("saa-serve-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let first = lock_data_dir(&{
            std::fs::create_dir_all(&dir).unwrap();
            dir.clone()
        })
        .unwrap();
        let second = lock_data_dir(&dir);
        assert!(matches!(second, Err(ServeError::DataInUse(ref p)) if p == &dir), "{second:?}");
        drop(first);
        assert!(lock_data_dir(&dir).is_ok(), "the lock goes with its holder");
        std::fs::remove_dir_all(&dir).ok();
    }
}
