//! Batches, objects, parts and artifacts as submitted.

use chrono::{DateTime, Utc};
use serde::{Deserialize, Serialize};
use uuid::Uuid;

use super::{NewJob, Sha256Digest};

/// Options of a batch, stored as submitted (the `options` jsonb of `batches`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchOptions {
    /// Grasp styles to synthesize (`wrap`, `pinch`).
    pub styles: Vec<String>,
    /// Initial poses per part and style.
    pub inits_per_part: u32,
    /// Initial poses per synthesis job (shard).
    pub shard_size: u32,
    /// Seed of the whole batch; every job derives its own from it.
    pub seed: u64,
    /// Scheduling priority; higher runs first. Jobs inherit it unless they set their own.
    pub priority: i32,
    /// Failures a job may have before it is `dead`.
    pub max_attempts: u32,
    /// Pipeline configuration, opaque to the store.
    #[serde(default)]
    pub config: serde_json::Value,
}

impl Default for BatchOptions {
    fn default() -> Self {
        Self {
            styles: vec!["wrap".into(), "pinch".into()],
            inits_per_part: 5000,
            shard_size: 250,
            seed: 0,
            priority: 0,
            max_attempts: 5,
            config: serde_json::Value::Null,
        }
    }
}

/// Bytes to store content-addressed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NewArtifact {
    /// MIME type, e.g. `model/obj` or `application/octet-stream`.
    pub media_type: String,
    /// The content.
    pub data: Vec<u8>,
}

impl NewArtifact {
    /// An artifact of the given type.
    pub fn new(media_type: impl Into<String>, data: Vec<u8>) -> Self {
        Self { media_type: media_type.into(), data }
    }

    /// Its content address.
    pub fn digest(&self) -> Sha256Digest {
        Sha256Digest::of(&self.data)
    }
}

/// A named part known at upload or found by the prepare job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewPart {
    /// Part name, unique within its object.
    pub name: String,
    /// Part category (e.g. `handle`), empty when unknown.
    #[serde(default)]
    pub category: String,
    /// Oriented bounding box in the normalised object frame (metres), when known.
    #[serde(default)]
    pub obb: Option<serde_json::Value>,
    /// Anything else worth keeping about the part.
    #[serde(default)]
    pub info: serde_json::Value,
}

/// One object of a new batch. Its mesh (and labels) must be among the batch's artifacts or
/// already stored.
#[derive(Debug, Clone, PartialEq)]
pub struct NewObject {
    /// Chosen by the caller so that job payloads can name the object before it is stored.
    pub id: Uuid,
    /// Name within the batch (unique per batch).
    pub name: String,
    /// Object category (used in captions), empty when unknown.
    pub category: String,
    /// The uploaded mesh.
    pub mesh: Sha256Digest,
    /// Optional per-face part labels.
    pub labels: Option<Sha256Digest>,
    /// Part names as uploaded.
    pub part_names: Vec<String>,
    /// Parts already known at upload.
    pub parts: Vec<NewPart>,
}

/// A batch to create in one transaction: batch row, artifacts, objects, parts and initial jobs.
#[derive(Debug, Clone, PartialEq)]
pub struct NewBatch {
    /// Chosen by the caller.
    pub id: Uuid,
    /// Human name, may be empty.
    pub name: String,
    /// Options as submitted.
    pub options: BatchOptions,
    /// Input blobs (meshes, labels).
    pub artifacts: Vec<NewArtifact>,
    /// The objects.
    pub objects: Vec<NewObject>,
    /// Initial jobs (usually one prepare job per object).
    pub jobs: Vec<NewJob>,
}

/// What [`create_batch`](crate::Store::create_batch) stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchCreated {
    /// The batch.
    pub batch_id: Uuid,
    /// Objects inserted.
    pub objects: u64,
    /// Jobs inserted.
    pub jobs: u64,
    /// Artifacts that were new (the rest were already stored).
    pub new_artifacts: u64,
}

/// A stored batch.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchInfo {
    /// Id.
    pub id: Uuid,
    /// Name.
    pub name: String,
    /// `active` or `cancelled`.
    pub state: String,
    /// Priority.
    pub priority: i32,
    /// Options as submitted.
    pub options: BatchOptions,
    /// Creation time.
    pub created_at: DateTime<Utc>,
    /// When it was cancelled.
    pub cancelled_at: Option<DateTime<Utc>>,
}

/// A stored object.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectInfo {
    /// Id.
    pub id: Uuid,
    /// Batch.
    pub batch_id: Uuid,
    /// Name within the batch.
    pub name: String,
    /// Category.
    pub category: String,
    /// Uploaded mesh.
    pub mesh: Sha256Digest,
    /// Uploaded part labels.
    pub labels: Option<Sha256Digest>,
    /// Part names as uploaded.
    pub part_names: Vec<String>,
    /// Prepared object artifact, once prepared.
    pub prepared: Option<Sha256Digest>,
    /// Normalising transform, once prepared.
    pub transform: Option<serde_json::Value>,
    /// Summary written by the prepare job.
    pub info: serde_json::Value,
    /// Parts, by name.
    pub parts: Vec<NewPart>,
}

/// A stored artifact.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StoredArtifact {
    /// Its address.
    pub digest: Sha256Digest,
    /// MIME type given at the first put.
    pub media_type: String,
    /// Content.
    pub data: Vec<u8>,
}

/// A stored grasp row.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredGrasp {
    /// Row id (increasing in insertion order).
    pub id: i64,
    /// Object.
    pub object_id: Uuid,
    /// The record as ingested.
    pub record: dexgrasp_format::GraspRecord,
}
