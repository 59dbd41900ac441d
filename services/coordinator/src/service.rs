//! The workers' gRPC service (`dexgrasp.v1.WorkerService`) over the store.
//!
//! Every operation on a lease is fenced by the store on `(job, state = running, attempt)`; this
//! layer translates the store's outcomes into replies (`accepted = false` for a stale lease) and
//! keeps the metrics. Authentication happens before any of this, in the bearer-token interceptor
//! the server wraps the service in.

use std::pin::Pin;
use std::sync::Arc;
use std::time::{Duration, Instant};

use dexgrasp_format::packed::PackedGrasp;
use dexgrasp_proto::v1::worker_service_server::WorkerService;
use dexgrasp_proto::v1::{
    ArtifactChunk, CompleteRequest, CompleteResponse, FailRequest, FailResponse,
    FetchArtifactRequest, HeartbeatRequest, HeartbeatResponse, LeaseRef, LeaseRequest,
    LeaseResponse, LeaseState, LeaseStatus, LeasedJob, ReleaseRequest, ReleaseResponse,
};
use dexgrasp_store::{
    ClaimRequest, CompleteOutcome, FailOutcome, Failure, HeartbeatStatus, Lease, ReleaseOutcome,
    Sha256Digest,
};
use futures::Stream;
use rayon::prelude::*;
use tonic::{Request, Response, Status};
use tracing::{debug, info, warn};

use crate::completion::{self, CompletionError};
use crate::error::store_status;
use crate::leases::Leased;
use crate::AppState;

/// The gRPC service; wrap it with [`dexgrasp_proto::auth::RequireBearer`].
#[derive(Debug, Clone)]
pub struct WorkerGrpc {
    state: AppState,
}

impl WorkerGrpc {
    /// The service over `state`.
    pub fn new(state: AppState) -> Self {
        Self { state }
    }
}

/// The completion a worker reported, checked: `Err(Status)` when the request itself is at fault
/// (artifact bytes that do not match their digest, a result that is not JSON, a grasp that is
/// not a packed record), `Ok(Err(message))` when the output does not fit the job (recorded as a
/// failed attempt).
fn check_completion(
    kind: &str,
    payload: &serde_json::Value,
    result: Vec<u8>,
    grasps: Vec<Vec<u8>>,
    artifacts: Vec<dexgrasp_proto::v1::ArtifactUpload>,
) -> Result<Result<dexgrasp_store::Completion, String>, Status> {
    let artifacts =
        completion::artifacts(artifacts).map_err(|e| Status::invalid_argument(e.to_string()))?;
    // Text that is not JSON at all is the request's fault; JSON that is not the kind's output is
    // a failed attempt. Checking the syntax first (nothing is built) keeps the two apart while
    // the output is parsed straight from the bytes.
    serde_json::from_slice::<serde::de::IgnoredAny>(&result)
        .map_err(|e| Status::invalid_argument(format!("result is not JSON: {e}")))?;
    // So are bytes that are not a packed grasp record (reading one checks it and its keys
    // without building the record: ~1.5 µs for a whole validated record).
    let grasps = grasps
        .into_par_iter()
        .enumerate()
        .map(|(at, bytes)| {
            PackedGrasp::from_bytes(bytes)
                .map_err(|e| Status::invalid_argument(format!("grasp {at}: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    match completion::completion_of(kind, payload, result.as_slice(), grasps, artifacts) {
        Ok(c) => Ok(Ok(c)),
        Err(CompletionError::BadResult(message)) => Ok(Err(message)),
        Err(e) => Err(Status::invalid_argument(e.to_string())),
    }
}

fn lease_of(lease: Option<LeaseRef>) -> Result<Lease, Status> {
    let lease = lease.ok_or_else(|| Status::invalid_argument("the request names no lease"))?;
    Ok(Lease { job_id: lease.job_id, attempt: lease.attempt })
}

fn millis(d: Duration) -> u32 {
    u32::try_from(d.as_millis()).unwrap_or(u32::MAX)
}

type ChunkStream = Pin<Box<dyn Stream<Item = Result<ArtifactChunk, Status>> + Send>>;

#[tonic::async_trait]
impl WorkerService for WorkerGrpc {
    async fn lease(
        &self,
        request: Request<LeaseRequest>,
    ) -> Result<Response<LeaseResponse>, Status> {
        let request = request.into_inner();
        let config = &self.state.config;
        if self.state.is_draining() {
            return Err(Status::unavailable(
                "the coordinator is shutting down (hint: the worker retries with backoff)",
            ));
        }
        if request.worker_id.is_empty() {
            return Err(Status::invalid_argument("worker_id is empty"));
        }
        let limit = request.max.min(config.max_lease_batch);
        if limit == 0 || request.kinds.is_empty() {
            return Ok(Response::new(LeaseResponse {
                jobs: Vec::new(),
                lease_duration_ms: millis(config.lease_duration),
                heartbeat_interval_ms: millis(config.heartbeat_interval),
            }));
        }
        let claim = ClaimRequest {
            worker_id: request.worker_id,
            kinds: request.kinds,
            limit,
            lease_duration: config.lease_duration,
        };
        let claimed = self.state.store.claim(&claim).await.map_err(|e| store_status(&e))?;
        let mut jobs = Vec::with_capacity(claimed.len());
        for job in claimed {
            self.state.metrics.leases_granted.with_label_values(&[job.kind.as_str()]).inc();
            let payload =
                serde_json::to_vec(&job.payload).map_err(|e| Status::internal(e.to_string()))?;
            self.state.leases.insert(
                job.lease,
                Leased { kind: job.kind.clone(), payload: Arc::new(job.payload) },
                config.lease_duration,
            );
            jobs.push(LeasedJob {
                lease: Some(LeaseRef { job_id: job.lease.job_id, attempt: job.lease.attempt }),
                kind: job.kind,
                payload,
                lease_expires_unix_ms: job.lease_expires_at.timestamp_millis(),
            });
        }
        if !jobs.is_empty() {
            debug!(worker = %claim.worker_id, jobs = jobs.len(), "leased");
        }
        Ok(Response::new(LeaseResponse {
            jobs,
            lease_duration_ms: millis(config.lease_duration),
            heartbeat_interval_ms: millis(config.heartbeat_interval),
        }))
    }

    async fn heartbeat(
        &self,
        request: Request<HeartbeatRequest>,
    ) -> Result<Response<HeartbeatResponse>, Status> {
        let request = request.into_inner();
        let leases: Vec<Lease> =
            request.leases.iter().map(|l| Lease { job_id: l.job_id, attempt: l.attempt }).collect();
        let statuses = self
            .state
            .store
            .heartbeat(&leases, self.state.config.lease_duration)
            .await
            .map_err(|e| store_status(&e))?;
        let replies = request
            .leases
            .into_iter()
            .zip(statuses)
            .map(|(lease, status)| {
                let status = match status {
                    HeartbeatStatus::Ok { .. } => LeaseStatus::Ok,
                    HeartbeatStatus::Cancelled => LeaseStatus::Cancelled,
                    HeartbeatStatus::Lost => {
                        self.state.metrics.stale_reports.with_label_values(&["heartbeat"]).inc();
                        LeaseStatus::Lost
                    }
                };
                LeaseState { lease: Some(lease), status: status as i32 }
            })
            .collect();
        Ok(Response::new(HeartbeatResponse { leases: replies }))
    }

    async fn complete(
        &self,
        request: Request<CompleteRequest>,
    ) -> Result<Response<CompleteResponse>, Status> {
        let request = request.into_inner();
        let lease = lease_of(request.lease)?;
        let rejected = || {
            Response::new(CompleteResponse { accepted: false, jobs_created: 0, grasps_stored: 0 })
        };
        let job = match self.state.leases.take(lease) {
            Some(leased) => leased,
            None => {
                let Some(job) =
                    self.state.store.job(lease.job_id).await.map_err(|e| store_status(&e))?
                else {
                    return Err(Status::not_found(format!("job {} does not exist", lease.job_id)));
                };
                // Cheap early answer for a stale lease; the store's fenced completion is the
                // real guard.
                if job.attempt != lease.attempt || job.state != dexgrasp_store::JobState::Running {
                    self.state.metrics.stale_reports.with_label_values(&["complete"]).inc();
                    info!(job = lease.job_id, attempt = lease.attempt, current = job.attempt, state = %job.state, "stale completion dropped");
                    return Ok(rejected());
                }
                Leased { kind: job.kind, payload: Arc::new(job.payload) }
            }
        };
        // Checking a completion is milliseconds of CPU (5 000 packed grasps: ~6–10 ms; the
        // digests of megabytes of artifacts), so it runs on a blocking thread, the grasps spread
        // over the cores, while the runtime goes on serving leases and heartbeats.
        let duration_ms = request.duration_ms;
        let (kind, payload) = (job.kind.clone(), job.payload.clone());
        let checked = tokio::task::spawn_blocking(move || {
            check_completion(&kind, &payload, request.result, request.grasps, request.artifacts)
        })
        .await
        .map_err(|e| Status::internal(format!("checking the completion failed: {e}")))??;
        let completion = match checked {
            Ok(c) => c,
            Err(message) => {
                // The worker ran the job but its output does not fit: record it as a failure so
                // that the job is retried (another worker may run a matching pipeline version).
                warn!(job = lease.job_id, %message, "completion with an unusable result; failing the attempt");
                let failure =
                    Failure { message: format!("unusable result: {message}"), retryable: true };
                self.state.store.fail(lease, failure).await.map_err(|e| store_status(&e))?;
                return Err(Status::invalid_argument(message));
            }
        };
        let started = Instant::now();
        let outcome =
            self.state.store.complete(lease, completion).await.map_err(|e| store_status(&e))?;
        let metrics = &self.state.metrics;
        match outcome {
            CompleteOutcome::Completed { grasps_inserted, jobs_created, .. } => {
                metrics
                    .completion_commit
                    .with_label_values(&[job.kind.as_str()])
                    .observe(started.elapsed().as_secs_f64());
                metrics
                    .job_duration
                    .with_label_values(&[job.kind.as_str()])
                    .observe(duration_ms as f64 / 1000.0);
                metrics.jobs_completed.with_label_values(&[job.kind.as_str()]).inc();
                metrics.grasps_stored.inc_by(grasps_inserted);
                debug!(job = lease.job_id, kind = %job.kind, grasps_inserted, jobs_created, "completed");
                Ok(Response::new(CompleteResponse {
                    accepted: true,
                    jobs_created: u32::try_from(jobs_created).unwrap_or(u32::MAX),
                    grasps_stored: grasps_inserted,
                }))
            }
            CompleteOutcome::Rejected(why) => {
                metrics.stale_reports.with_label_values(&["complete"]).inc();
                info!(job = lease.job_id, ?why, "stale completion dropped");
                Ok(rejected())
            }
        }
    }

    async fn fail(&self, request: Request<FailRequest>) -> Result<Response<FailResponse>, Status> {
        let request = request.into_inner();
        let lease = lease_of(request.lease)?;
        let kind = match self.state.leases.take(lease) {
            Some(leased) => leased.kind,
            None => match self.state.store.job(lease.job_id).await.map_err(|e| store_status(&e))? {
                Some(job) => job.kind,
                None => {
                    return Err(Status::not_found(format!("job {} does not exist", lease.job_id)))
                }
            },
        };
        let failure = Failure { message: request.error, retryable: request.retryable };
        let outcome = self.state.store.fail(lease, failure).await.map_err(|e| store_status(&e))?;
        let metrics = &self.state.metrics;
        let reply = match outcome {
            FailOutcome::Retrying { .. } => {
                metrics.jobs_failed.with_label_values(&[kind.as_str(), "retrying"]).inc();
                FailResponse { accepted: true, dead: false }
            }
            FailOutcome::Dead => {
                metrics.jobs_failed.with_label_values(&[kind.as_str(), "dead"]).inc();
                metrics.jobs_dead.inc();
                FailResponse { accepted: true, dead: true }
            }
            FailOutcome::Rejected(_) => {
                metrics.stale_reports.with_label_values(&["fail"]).inc();
                FailResponse { accepted: false, dead: false }
            }
        };
        Ok(Response::new(reply))
    }

    async fn release(
        &self,
        request: Request<ReleaseRequest>,
    ) -> Result<Response<ReleaseResponse>, Status> {
        let request = request.into_inner();
        let mut released = 0;
        for lease in request.leases {
            let lease = Lease { job_id: lease.job_id, attempt: lease.attempt };
            self.state.leases.take(lease);
            match self.state.store.release(lease).await.map_err(|e| store_status(&e))? {
                ReleaseOutcome::Released => released += 1,
                ReleaseOutcome::Rejected(_) => {
                    self.state.metrics.stale_reports.with_label_values(&["release"]).inc()
                }
            }
        }
        info!(worker = %request.worker_id, released, "leases released");
        Ok(Response::new(ReleaseResponse { released }))
    }

    type FetchArtifactStream = ChunkStream;

    async fn fetch_artifact(
        &self,
        request: Request<FetchArtifactRequest>,
    ) -> Result<Response<Self::FetchArtifactStream>, Status> {
        let digest: Sha256Digest = request
            .into_inner()
            .sha256
            .parse()
            .map_err(|e: dexgrasp_store::StoreError| Status::invalid_argument(e.to_string()))?;
        let Some(artifact) =
            self.state.store.get_artifact(digest).await.map_err(|e| store_status(&e))?
        else {
            return Err(Status::not_found(format!("artifact {digest} is not stored")));
        };
        let data = std::sync::Arc::new(artifact.data);
        let total = data.len() as u64;
        let chunk = dexgrasp_proto::ARTIFACT_CHUNK_BYTES;
        let starts: Vec<usize> =
            if data.is_empty() { vec![0] } else { (0..data.len()).step_by(chunk).collect() };
        let stream = futures::stream::iter(starts.into_iter().map(move |start| {
            let end = (start + chunk).min(data.len());
            Ok(ArtifactChunk {
                total_size: total,
                offset: start as u64,
                data: data[start..end].to_vec(),
            })
        }));
        Ok(Response::new(Box::pin(stream)))
    }
}
