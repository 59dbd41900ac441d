//! The lease loop, the heartbeat loop and one job's life.

use std::collections::HashMap;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use dexgrasp_format::packed;
use dexgrasp_pipeline::{required_artifacts, ArtifactSet, JobError, JobKind, JobOutput, Runner};
use dexgrasp_proto::v1::{
    ArtifactUpload, CompleteRequest, FailRequest, FetchArtifactRequest, HeartbeatRequest, LeaseRef,
    LeaseRequest, LeaseStatus, LeasedJob, ReleaseRequest,
};
use sha2::{Digest as _, Sha256};
use tokio::task::JoinSet;
use tokio_stream::StreamExt as _;
use tonic::Code;
use tracing::{debug, info, warn};

use crate::client::{client, is_transient, Backoff, Client};
use crate::{ArtifactCache, Shutdown, WorkerConfig, WorkerError};

/// What a worker did before it stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WorkerReport {
    /// Jobs completed (accepted by the coordinator).
    pub completed: u64,
    /// Jobs reported as failed.
    pub failed: u64,
    /// Leases given back unfinished at shutdown.
    pub released: u64,
    /// Results dropped because the lease was lost or cancelled (or the report was stale).
    pub dropped: u64,
}

/// Lease key: (job id, attempt).
type Key = (i64, i32);

struct Ctx {
    config: WorkerConfig,
    client: Client,
    cache: ArtifactCache,
    /// Runs the jobs, with decoded prepared objects cached across them.
    runner: Arc<Runner>,
    shutdown: Shutdown,
    /// Leases held, each with its "lost or cancelled" flag.
    held: Mutex<HashMap<Key, Arc<AtomicBool>>>,
    heartbeat_ms: AtomicU64,
    completed: AtomicU64,
    failed: AtomicU64,
    dropped: AtomicU64,
}

impl Ctx {
    fn held_leases(&self) -> Vec<Key> {
        let held = self.held.lock().unwrap_or_else(|p| p.into_inner());
        let mut keys: Vec<Key> = held.keys().copied().collect();
        keys.sort_unstable();
        keys
    }

    fn forget(&self, key: Key) {
        self.held.lock().unwrap_or_else(|p| p.into_inner()).remove(&key);
    }
}

fn lease_ref(key: Key) -> LeaseRef {
    LeaseRef { job_id: key.0, attempt: key.1 }
}

/// Runs the worker until `shutdown` drains or forces it. Only configuration errors (bad URL,
/// refused token, unknown kind) end it early.
pub async fn run(config: WorkerConfig, shutdown: Shutdown) -> Result<WorkerReport, WorkerError> {
    let kinds: Vec<String> = if config.kinds.is_empty() {
        JobKind::ALL.iter().map(|k| k.as_str().to_owned()).collect()
    } else {
        for kind in &config.kinds {
            JobKind::from_str(kind).map_err(|e| WorkerError::UnknownKind(e.message))?;
        }
        config.kinds.clone()
    };
    let concurrency = config.concurrency.max(1);
    let ctx = Arc::new(Ctx {
        client: client(&config)?,
        cache: ArtifactCache::new(config.cache_bytes),
        runner: Arc::new(Runner::default()),
        shutdown: shutdown.clone(),
        held: Mutex::new(HashMap::new()),
        heartbeat_ms: AtomicU64::new(10_000),
        completed: AtomicU64::new(0),
        failed: AtomicU64::new(0),
        dropped: AtomicU64::new(0),
        config,
    });
    info!(worker = %ctx.config.worker_id, coordinator = %ctx.config.coordinator, concurrency, ?kinds, "worker started");
    let heartbeats = tokio::spawn(heartbeat_loop(ctx.clone()));
    let mut tasks: JoinSet<()> = JoinSet::new();
    let mut backoff = Backoff::new(ctx.config.backoff_min, ctx.config.backoff_max);
    let outcome = loop {
        while tasks.try_join_next().is_some() {}
        if shutdown.is_draining() {
            break Ok(());
        }
        let free = concurrency.saturating_sub(tasks.len());
        if free == 0 {
            tokio::select! {
                _ = tasks.join_next() => {}
                () = shutdown.reached(1) => {}
            }
            continue;
        }
        let request = LeaseRequest {
            worker_id: ctx.config.worker_id.clone(),
            kinds: kinds.clone(),
            max: u32::try_from(free).unwrap_or(u32::MAX),
        };
        let mut client = ctx.client.clone();
        match client.lease(request).await {
            Ok(response) => {
                backoff.reset();
                let response = response.into_inner();
                if response.heartbeat_interval_ms > 0 {
                    ctx.heartbeat_ms
                        .store(u64::from(response.heartbeat_interval_ms), Ordering::Relaxed);
                }
                if response.jobs.is_empty() {
                    idle(&ctx, &mut tasks, ctx.config.idle_poll).await;
                }
                for job in response.jobs {
                    let Some(lease) = job.lease else { continue };
                    let key = (lease.job_id, lease.attempt);
                    let flag = Arc::new(AtomicBool::new(false));
                    ctx.held.lock().unwrap_or_else(|p| p.into_inner()).insert(key, flag.clone());
                    tasks.spawn(run_one(ctx.clone(), key, job, flag));
                }
            }
            Err(status) if status.code() == Code::Unauthenticated => {
                break Err(WorkerError::Unauthenticated(status.message().to_owned()));
            }
            Err(status) => {
                let delay = backoff.next_delay();
                warn!(code = ?status.code(), message = status.message(), retry_in_ms = delay.as_millis() as u64, "lease failed; coordinator unreachable or busy");
                idle(&ctx, &mut tasks, delay).await;
            }
        }
    };
    if let Err(err) = outcome {
        heartbeats.abort();
        tasks.abort_all();
        return Err(err);
    }
    info!(running = tasks.len(), grace_s = ctx.config.grace_period.as_secs_f64(), "draining");
    let grace = tokio::time::sleep(ctx.config.grace_period);
    tokio::pin!(grace);
    while !tasks.is_empty() {
        tokio::select! {
            _ = tasks.join_next() => {}
            () = &mut grace => break,
            () = shutdown.reached(2) => break,
        }
    }
    tasks.abort_all();
    heartbeats.abort();
    let mut released = 0;
    let leftover = ctx.held_leases();
    if !leftover.is_empty() && !shutdown.is_forced() {
        let request = ReleaseRequest {
            worker_id: ctx.config.worker_id.clone(),
            leases: leftover.iter().copied().map(lease_ref).collect(),
        };
        let mut client = ctx.client.clone();
        match tokio::time::timeout(Duration::from_secs(5), client.release(request)).await {
            Ok(Ok(reply)) => released = u64::from(reply.into_inner().released),
            Ok(Err(status)) => {
                warn!(code = ?status.code(), message = status.message(), "release failed; the leases will expire")
            }
            Err(_) => warn!("release timed out; the leases will expire"),
        }
    }
    let report = WorkerReport {
        completed: ctx.completed.load(Ordering::Relaxed),
        failed: ctx.failed.load(Ordering::Relaxed),
        released,
        dropped: ctx.dropped.load(Ordering::Relaxed),
    };
    info!(?report, "worker stopped");
    Ok(report)
}

/// Waits `delay`, waking early on drain or when a job finishes.
async fn idle(ctx: &Ctx, tasks: &mut JoinSet<()>, delay: Duration) {
    if tasks.is_empty() {
        tokio::select! {
            () = tokio::time::sleep(delay) => {}
            () = ctx.shutdown.reached(1) => {}
        }
    } else {
        tokio::select! {
            () = tokio::time::sleep(delay) => {}
            () = ctx.shutdown.reached(1) => {}
            _ = tasks.join_next() => {}
        }
    }
}

/// Renews every held lease each heartbeat interval; flags the lost and cancelled ones.
async fn heartbeat_loop(ctx: Arc<Ctx>) {
    loop {
        tokio::time::sleep(Duration::from_millis(ctx.heartbeat_ms.load(Ordering::Relaxed).max(50)))
            .await;
        let keys = ctx.held_leases();
        if keys.is_empty() {
            continue;
        }
        let request = HeartbeatRequest {
            worker_id: ctx.config.worker_id.clone(),
            leases: keys.iter().copied().map(lease_ref).collect(),
        };
        let mut client = ctx.client.clone();
        match client.heartbeat(request).await {
            Ok(reply) => {
                for state in reply.into_inner().leases {
                    let status =
                        LeaseStatus::try_from(state.status).unwrap_or(LeaseStatus::Unspecified);
                    if matches!(status, LeaseStatus::Lost | LeaseStatus::Cancelled) {
                        if let Some(lease) = state.lease {
                            let held = ctx.held.lock().unwrap_or_else(|p| p.into_inner());
                            if let Some(flag) = held.get(&(lease.job_id, lease.attempt)) {
                                info!(
                                    job = lease.job_id,
                                    attempt = lease.attempt,
                                    ?status,
                                    "lease no longer ours; result will be dropped"
                                );
                                flag.store(true, Ordering::SeqCst);
                            }
                        }
                    }
                }
            }
            Err(status) => {
                debug!(code = ?status.code(), message = status.message(), "heartbeat failed")
            }
        }
    }
}

/// Fetches, runs and reports one job.
async fn run_one(ctx: Arc<Ctx>, key: Key, job: LeasedJob, lost: Arc<AtomicBool>) {
    let started = Instant::now();
    let outcome = prepare_and_run(&ctx, &job).await;
    let duration_ms = u64::try_from(started.elapsed().as_millis()).unwrap_or(u64::MAX);
    if lost.load(Ordering::SeqCst) {
        ctx.dropped.fetch_add(1, Ordering::Relaxed);
        ctx.forget(key);
        return;
    }
    match outcome {
        Ok(output) => report_completion(&ctx, key, output, duration_ms, &lost).await,
        Err(err) => report_failure(&ctx, key, err, &lost).await,
    }
    ctx.forget(key);
}

async fn prepare_and_run(ctx: &Ctx, job: &LeasedJob) -> Result<JobOutput, JobError> {
    let kind: JobKind = job.kind.parse()?;
    let payload: serde_json::Value = serde_json::from_slice(&job.payload)
        .map_err(|e| JobError::permanent(format!("payload is not JSON: {e}")))?;
    let mut artifacts = ArtifactSet::new();
    for digest in required_artifacts(kind, &payload)? {
        let data = fetch_artifact(ctx, &digest).await?;
        artifacts.insert(digest, data);
    }
    debug!(job = job.lease.as_ref().map_or(0, |l| l.job_id), %kind, "running");
    let runner = ctx.runner.clone();
    tokio::task::spawn_blocking(move || runner.run(kind, &payload, &artifacts))
        .await
        .unwrap_or_else(|e| Err(JobError::transient(format!("the job function panicked: {e}"))))
}

/// The artifact's bytes, from the cache or streamed from the coordinator (digest checked).
async fn fetch_artifact(ctx: &Ctx, digest: &str) -> Result<Arc<Vec<u8>>, JobError> {
    if let Some(data) = ctx.cache.get(digest) {
        return Ok(data);
    }
    let mut backoff = Backoff::new(ctx.config.backoff_min, ctx.config.backoff_max);
    for _ in 0..5 {
        match try_fetch(ctx, digest).await {
            Ok(data) => {
                let data = Arc::new(data);
                ctx.cache.insert(digest.to_owned(), data.clone());
                return Ok(data);
            }
            Err(status) if is_transient(&status) => tokio::time::sleep(backoff.next_delay()).await,
            Err(status) => {
                return Err(JobError::transient(format!(
                    "cannot fetch artifact {digest}: {}",
                    status.message()
                )))
            }
        }
    }
    Err(JobError::transient(format!("cannot fetch artifact {digest}: coordinator unreachable")))
}

async fn try_fetch(ctx: &Ctx, digest: &str) -> Result<Vec<u8>, tonic::Status> {
    let mut client = ctx.client.clone();
    let mut stream = client
        .fetch_artifact(FetchArtifactRequest { sha256: digest.to_owned() })
        .await?
        .into_inner();
    let mut data = Vec::new();
    while let Some(chunk) = stream.next().await {
        let chunk = chunk?;
        if data.is_empty() {
            data.reserve(usize::try_from(chunk.total_size).unwrap_or(0));
        }
        if chunk.offset != data.len() as u64 {
            return Err(tonic::Status::data_loss("artifact chunks out of order"));
        }
        data.extend_from_slice(&chunk.data);
    }
    if hex::encode(Sha256::digest(&data)) != digest {
        return Err(tonic::Status::data_loss("artifact bytes do not match their digest"));
    }
    Ok(data)
}

/// Sends the completion, retrying while the coordinator is away and the lease is still ours.
async fn report_completion(
    ctx: &Ctx,
    key: Key,
    output: JobOutput,
    duration_ms: u64,
    lost: &AtomicBool,
) {
    // The output as the coordinator takes it: its JSON, and its grasps packed.
    let encoded = serde_json::to_vec(&output.result)
        .map_err(|e| format!("output does not serialise: {e}"))
        .and_then(|result| {
            let grasps = output.grasps.iter().map(packed::pack).collect::<Result<Vec<_>, _>>();
            Ok((result, grasps.map_err(|e| format!("a grasp record cannot be packed: {e}"))?))
        });
    let (result, grasps) = match encoded {
        Ok(encoded) => encoded,
        Err(message) => {
            return report_failure(ctx, key, JobError::permanent(message), lost).await;
        }
    };
    let request = CompleteRequest {
        worker_id: ctx.config.worker_id.clone(),
        lease: Some(lease_ref(key)),
        result,
        grasps,
        artifacts: output
            .artifacts
            .into_iter()
            .map(|a| ArtifactUpload { sha256: a.digest, kind: a.media_type, data: a.data })
            .collect(),
        duration_ms,
    };
    let mut backoff = Backoff::new(ctx.config.backoff_min, ctx.config.backoff_max);
    loop {
        let mut client = ctx.client.clone();
        match client.complete(request.clone()).await {
            Ok(reply) => {
                if reply.into_inner().accepted {
                    ctx.completed.fetch_add(1, Ordering::Relaxed);
                } else {
                    info!(
                        job = key.0,
                        attempt = key.1,
                        "completion was stale; dropped by the coordinator"
                    );
                    ctx.dropped.fetch_add(1, Ordering::Relaxed);
                }
                return;
            }
            Err(status)
                if is_transient(&status)
                    && !lost.load(Ordering::SeqCst)
                    && !ctx.shutdown.is_forced() =>
            {
                let delay = backoff.next_delay();
                warn!(job = key.0, code = ?status.code(), retry_in_ms = delay.as_millis() as u64, "completion not delivered; retrying");
                tokio::time::sleep(delay).await;
            }
            Err(status) => {
                warn!(job = key.0, code = ?status.code(), message = status.message(), "completion refused");
                ctx.dropped.fetch_add(1, Ordering::Relaxed);
                return;
            }
        }
    }
}

/// Sends the failure, retrying while the coordinator is away and the lease is still ours.
async fn report_failure(ctx: &Ctx, key: Key, err: JobError, lost: &AtomicBool) {
    warn!(job = key.0, attempt = key.1, retryable = err.retryable, error = %err.message, "job failed");
    let request = FailRequest {
        worker_id: ctx.config.worker_id.clone(),
        lease: Some(lease_ref(key)),
        error: err.message,
        retryable: err.retryable,
    };
    let mut backoff = Backoff::new(ctx.config.backoff_min, ctx.config.backoff_max);
    loop {
        let mut client = ctx.client.clone();
        match client.fail(request.clone()).await {
            Ok(_) => {
                ctx.failed.fetch_add(1, Ordering::Relaxed);
                return;
            }
            Err(status)
                if is_transient(&status)
                    && !lost.load(Ordering::SeqCst)
                    && !ctx.shutdown.is_forced() =>
            {
                tokio::time::sleep(backoff.next_delay()).await;
            }
            Err(status) => {
                warn!(job = key.0, code = ?status.code(), message = status.message(), "failure report refused");
                return;
            }
        }
    }
}
