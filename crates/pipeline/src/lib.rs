//! The engine's job functions, their payloads and the DAG they form.
//!
//! Per object: [`prepare`] (`prepare_object`: load, normalise, repair, decompose, sample, SDF,
//! part boxes and categories) → one [`synthesize`] job (`synthesize_part`) per part × style ×
//! shard of initial-pose indices → one [`validate`] job (`validate_part`) per shard, whose valid
//! grasps become grasp rows. [`echo`] is the engine's own deterministic test kind.
//!
//! A job is a kind ([`JobKind`]), a JSON payload (the kind's input type) and the artifacts the
//! payload names. [`run_job`] is the one entry point workers and local runs share: it is pure —
//! the same payload and artifact bytes give byte-identical output, whatever the thread count.
//! [`expand`] turns a finished job into what the coordinator commits with it: grasp rows,
//! yields, the object's findings and follow-up jobs (the DAG prepare → synthesis shards →
//! validation of each shard). [`local::run_to_completion`] drives the same two functions in one
//! process, which is what the engine's results are compared against.
//!
//! This crate knows nothing of gRPC or SQL: inputs are values and bytes, outputs are values and
//! bytes.

use dexgrasp_format::packed::PackedGrasp;
use dexgrasp_format::GraspRecord;

mod artifact;
mod cache;
mod config;
pub mod echo;
mod error;
mod expand;
mod kind;
pub mod local;
pub mod prepare;
pub mod synthesize;
pub mod validate;

pub use artifact::{digest_hex, Artifact, ArtifactSet};
pub use cache::{PreparedCache, DEFAULT_PREPARED_CAPACITY};
pub use config::{PipelineConfig, DEFAULT_HAND};
pub use error::JobError;
pub use expand::{expand, Effects, FollowUp, JobResult, ObjectFindings, PartFindings, ShardYield};
pub use kind::JobKind;

/// What a job function returns: its output as JSON (the kind's output type), the grasps it
/// produced and the artifacts the output names by digest.
///
/// The grasps travel apart from the JSON: a worker sends them packed
/// (`dexgrasp_format::packed`), a third of the bytes of their JSON and read by the coordinator
/// without parsing any of it (a whole validated record: ~1 µs to check and read its keys
/// against ~14 µs to parse its JSON).
#[derive(Debug, Clone, PartialEq)]
pub struct JobOutput {
    /// The kind's output type, serialised.
    pub result: serde_json::Value,
    /// Grasps to store, in the order the kind documents.
    pub grasps: Vec<GraspRecord>,
    /// New artifacts named by `result`.
    pub artifacts: Vec<Artifact>,
}

/// `records` packed, as [`expand`] takes them; a record the layout cannot hold is a permanent
/// error.
pub fn pack_grasps(records: &[GraspRecord]) -> Result<Vec<PackedGrasp>, JobError> {
    records
        .iter()
        .map(|r| {
            PackedGrasp::pack(r).map_err(|e| {
                JobError::permanent(format!("grasp {} cannot be packed: {e}", r.index))
            })
        })
        .collect()
}

/// Digests of the artifacts a job needs before it can run (the worker fetches and caches them).
pub fn required_artifacts(
    kind: JobKind,
    payload: &serde_json::Value,
) -> Result<Vec<String>, JobError> {
    match kind {
        JobKind::Echo => Ok(echo::required_artifacts(&parse(kind, payload)?)),
        JobKind::PrepareObject => Ok(prepare::required_artifacts(&parse(kind, payload)?)),
        JobKind::SynthesizePart => Ok(synthesize::required_artifacts(&parse(kind, payload)?)),
        JobKind::ValidatePart => Ok(validate::required_artifacts(&parse(kind, payload)?)),
    }
}

/// Runs one job: `payload` is the kind's input type as JSON, `artifacts` holds at least the
/// digests [`required_artifacts`] names. Decodes prepared objects afresh; a process that runs
/// many jobs keeps a [`Runner`] instead.
pub fn run_job(
    kind: JobKind,
    payload: &serde_json::Value,
    artifacts: &ArtifactSet,
) -> Result<JobOutput, JobError> {
    Runner::new(PreparedCache::new(0)).run(kind, payload, artifacts)
}

/// Runs jobs with a cache of decoded prepared objects shared between them (and between threads).
/// The output is the same as [`run_job`]'s: the cache only saves decoding.
#[derive(Debug, Default)]
pub struct Runner {
    prepared: PreparedCache,
}

impl Runner {
    /// A runner with the given cache.
    pub fn new(prepared: PreparedCache) -> Self {
        Self { prepared }
    }

    /// Runs one job (see [`run_job`]).
    pub fn run(
        &self,
        kind: JobKind,
        payload: &serde_json::Value,
        artifacts: &ArtifactSet,
    ) -> Result<JobOutput, JobError> {
        match kind {
            JobKind::Echo => echo::run(&parse(kind, payload)?, artifacts),
            JobKind::PrepareObject => prepare::run(&parse(kind, payload)?, artifacts),
            JobKind::SynthesizePart => {
                synthesize::run(&parse(kind, payload)?, artifacts, &self.prepared)
            }
            JobKind::ValidatePart => {
                validate::run(&parse(kind, payload)?, artifacts, &self.prepared)
            }
        }
    }

    /// The prepared-object cache.
    pub fn prepared_cache(&self) -> &PreparedCache {
        &self.prepared
    }
}

/// Parses a payload or output as the given type; a mismatch is a non-retryable error, since the
/// same bytes will never parse on a second try.
pub(crate) fn parse<T: serde::de::DeserializeOwned>(
    kind: JobKind,
    value: &serde_json::Value,
) -> Result<T, JobError> {
    T::deserialize(value).map_err(|e| {
        JobError::permanent(format!(
            "malformed `{kind}` payload: {e} (hint: the payload must match the pipeline version of the worker)"
        ))
    })
}
