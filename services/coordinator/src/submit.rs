//! The library API to submit batches and wait for them (what tests, benchmarks and the REST
//! upload build on).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use dexgrasp_pipeline::echo::{self, EchoInput};
use dexgrasp_pipeline::prepare::{self, ObjectOptions, PrepareInput};
use dexgrasp_pipeline::{ArtifactSet, FollowUp, JobKind};
use dexgrasp_store::{
    BatchOptions, JobState, NewArtifact, NewBatch, NewJob, NewObject, NewPart, Store,
};
use uuid::Uuid;

use crate::CoordinatorError;

/// Jobs of a batch by state.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct BatchProgress {
    /// Job counts by state.
    pub jobs: BTreeMap<JobState, u64>,
}

impl BatchProgress {
    /// Jobs in `state`.
    pub fn count(&self, state: JobState) -> u64 {
        self.jobs.get(&state).copied().unwrap_or(0)
    }

    /// All jobs.
    pub fn total(&self) -> u64 {
        self.jobs.values().sum()
    }

    /// No job is available or running any more (every job is completed, dead or cancelled).
    pub fn is_finished(&self) -> bool {
        self.count(JobState::Available) == 0 && self.count(JobState::Running) == 0
    }
}

/// The batch's jobs by state.
pub async fn progress(
    store: &dyn Store,
    batch_id: Uuid,
) -> Result<BatchProgress, CoordinatorError> {
    let mut progress = BatchProgress::default();
    for job in store.batch_jobs(batch_id).await? {
        *progress.jobs.entry(job.state).or_default() += 1;
    }
    Ok(progress)
}

/// Polls the batch every `poll` until it is finished, or fails after `timeout`.
pub async fn wait_for_batch(
    store: &dyn Store,
    batch_id: Uuid,
    timeout: Duration,
    poll: Duration,
) -> Result<BatchProgress, CoordinatorError> {
    let deadline = Instant::now() + timeout;
    loop {
        let now = progress(store, batch_id).await?;
        if now.is_finished() {
            return Ok(now);
        }
        if Instant::now() >= deadline {
            return Err(CoordinatorError::Timeout { batch: batch_id, seconds: timeout.as_secs() });
        }
        tokio::time::sleep(poll).await;
    }
}

/// One object of an echo batch: a name and the echo jobs to start with.
#[derive(Debug, Clone, PartialEq)]
pub struct EchoObject {
    /// Object name within the batch.
    pub name: String,
    /// Initial jobs of this object (their children follow on completion).
    pub jobs: Vec<EchoInput>,
}

/// A batch of echo-job objects (the engine's test workload): each object gets a small
/// placeholder mesh artifact (its name) so that grasp rows have an object to belong to.
/// Returns the batch and the objects' ids in order.
pub fn echo_batch(
    name: &str,
    options: BatchOptions,
    objects: Vec<EchoObject>,
) -> (NewBatch, Vec<Uuid>) {
    let batch_id = Uuid::new_v4();
    let mut batch = NewBatch {
        id: batch_id,
        name: name.to_owned(),
        options,
        artifacts: Vec::new(),
        objects: Vec::new(),
        jobs: Vec::new(),
    };
    let mut ids = Vec::new();
    for object in objects {
        let id = Uuid::new_v4();
        let mesh =
            NewArtifact::new("text/plain", format!("echo object {}", object.name).into_bytes());
        batch.objects.push(NewObject {
            id,
            name: object.name.clone(),
            category: object.name.clone(),
            mesh: mesh.digest(),
            labels: None,
            part_names: Vec::new(),
            parts: Vec::new(),
        });
        batch.artifacts.push(mesh);
        for input in &object.jobs {
            batch.jobs.push(new_job(echo::job(input), Some(id)));
        }
        ids.push(id);
    }
    (batch, ids)
}

/// A pipeline job as a store job for `object`.
pub fn new_job(job: FollowUp, object: Option<Uuid>) -> NewJob {
    let mut new = NewJob::new(job.kind.as_str(), job.dedupe_key, job.payload);
    new.object_id = object;
    new
}

/// One object to submit: its files as uploaded and what the mesh loader found in them.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectFiles {
    /// Unique within the batch.
    pub name: String,
    /// Category used in captions, as the loader resolved it.
    pub category: String,
    /// The mesh's file name (its extension names the format).
    pub mesh_file: String,
    /// The mesh's bytes.
    pub mesh: Vec<u8>,
    /// SAMesh per-face labels: file name and bytes.
    pub face_labels: Option<(String, Vec<u8>)>,
    /// Label → part name map: file name and bytes.
    pub part_names: Option<(String, Vec<u8>)>,
    /// Real size as a bounding-box diagonal, m.
    pub real_size: Option<f64>,
    /// SHA-256 of the face order the labels were made for, if the source gave one.
    pub labels_checksum: Option<String>,
    /// The whole mesh is one part with this name (`source = "single"`).
    pub single_part: Option<String>,
    /// Part names as the loader found them.
    pub parts: Vec<String>,
}

/// The MIME type the store records for an uploaded file, by extension.
pub fn media_type(file: &str) -> &'static str {
    match Path::new(file).extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase) {
        Some(e) if e == "obj" => "model/obj",
        Some(e) if e == "stl" => "model/stl",
        Some(e) if e == "ply" => "model/ply",
        Some(e) if e == "glb" => "model/gltf-binary",
        Some(e) if e == "gltf" => "model/gltf+json",
        Some(e) if e == "json" => "application/json",
        _ => "application/octet-stream",
    }
}

/// The pipeline's part of the batch options: what the prepare job needs to expand the object.
pub fn object_options(options: &BatchOptions) -> ObjectOptions {
    ObjectOptions {
        styles: options.styles.clone(),
        inits_per_part: options.inits_per_part,
        shard_size: options.shard_size,
        seed: options.seed,
        config: options.config.clone(),
    }
}

/// A batch of real objects: their files as artifacts (each digest once), the objects with the
/// parts the loader found, and one `prepare_object` job per object carrying the batch options.
/// The REST upload and the library path both build batches here. Returns the batch and the
/// objects' ids in order.
pub fn object_batch(
    batch_id: Uuid,
    name: &str,
    options: BatchOptions,
    objects: Vec<ObjectFiles>,
) -> (NewBatch, Vec<Uuid>) {
    let pipeline_options = object_options(&options);
    let mut batch = NewBatch {
        id: batch_id,
        name: name.to_owned(),
        options,
        artifacts: Vec::new(),
        objects: Vec::new(),
        jobs: Vec::new(),
    };
    let mut stored = BTreeSet::new();
    let mut ids = Vec::with_capacity(objects.len());
    for object in objects {
        let id = Uuid::new_v4();
        let mut add = |file: &str, bytes: Vec<u8>| {
            let artifact = NewArtifact::new(media_type(file), bytes);
            let digest = artifact.digest();
            if stored.insert(digest) {
                batch.artifacts.push(artifact);
            }
            digest
        };
        let mesh = add(&object.mesh_file, object.mesh);
        let labels = object.face_labels.map(|(file, bytes)| add(&file, bytes));
        let names = object.part_names.map(|(file, bytes)| add(&file, bytes));
        let input = PrepareInput {
            object_id: id,
            name: object.name.clone(),
            category: object.category.clone(),
            mesh: mesh.to_hex(),
            mesh_file: object.mesh_file,
            face_labels: labels.map(|d| d.to_hex()),
            part_names: names.map(|d| d.to_hex()),
            real_size: object.real_size,
            labels_checksum: object.labels_checksum,
            single_part: object.single_part,
            options: pipeline_options.clone(),
        };
        batch.jobs.push(new_job(prepare::job(&input), Some(id)));
        batch.objects.push(NewObject {
            id,
            name: object.name,
            category: object.category,
            mesh,
            labels,
            parts: object
                .parts
                .iter()
                .map(|name| NewPart {
                    name: name.clone(),
                    category: String::new(),
                    obb: None,
                    info: serde_json::Value::Null,
                })
                .collect(),
            part_names: object.parts,
        });
        ids.push(id);
    }
    (batch, ids)
}

/// Reads an object folder with an `object.toml` (or `object.json`) manifest, as in
/// `examples/objects/*` (format: `docs/objects.md`), and loads it once to check it and find its
/// category and parts, as the upload does. Every part source is carried: groups, face labels
/// (with their checksum) and `source = "single"`.
pub fn read_object_folder(dir: &Path) -> Result<ObjectFiles, crate::CoordinatorError> {
    let bad = |message: String| {
        crate::CoordinatorError::InvalidInput(format!("object folder {}: {message}", dir.display()))
    };
    let (manifest_path, manifest) = ["object.toml", "object.json"]
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.is_file())
        .map(|p| std::fs::read_to_string(&p).map(|text| (p, text)))
        .transpose()
        .map_err(|e| bad(format!("cannot read the manifest: {e}")))?
        .ok_or_else(|| bad("no object.toml or object.json (hint: see docs/objects.md)".into()))?;
    let manifest: dexgrasp_mesh::Manifest =
        if manifest_path.extension().is_some_and(|e| e == "json") {
            serde_json::from_str(&manifest).map_err(|e| bad(format!("invalid manifest: {e}")))?
        } else {
            toml::from_str(&manifest).map_err(|e| bad(format!("invalid manifest: {e}")))?
        };
    let loaded = dexgrasp_mesh::load_object(&manifest_path, &dexgrasp_mesh::LoadOptions::default())
        .map_err(|e| bad(e.to_string()))?;
    let read = |path: &Path| -> Result<(String, Vec<u8>), crate::CoordinatorError> {
        let bytes =
            std::fs::read(path).map_err(|e| bad(format!("cannot read {}: {e}", path.display())))?;
        let file = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
        Ok((file, bytes))
    };
    let (mesh_file, mesh) = read(&manifest.mesh_path(&manifest_path))?;
    let (mut face_labels, mut part_names, mut labels_checksum, mut single_part) =
        (None, None, None, None);
    match manifest.part_source(&manifest_path) {
        dexgrasp_mesh::PartSource::Groups => {}
        dexgrasp_mesh::PartSource::Labels { labels, names, checksum } => {
            face_labels = Some(read(&labels)?);
            part_names = Some(read(&names)?);
            labels_checksum = checksum;
        }
        dexgrasp_mesh::PartSource::Single { name } => single_part = Some(name),
    }
    let name = dir
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| loaded.category.clone());
    Ok(ObjectFiles {
        name,
        category: loaded.category,
        mesh_file,
        mesh,
        face_labels,
        part_names,
        real_size: loaded.real_size,
        labels_checksum,
        single_part,
        parts: loaded.mesh.part_names,
    })
}

/// A batch of the objects in `dirs` (see [`read_object_folder`] and [`object_batch`]).
pub fn folder_batch(
    name: &str,
    options: BatchOptions,
    dirs: &[&Path],
) -> Result<(NewBatch, Vec<Uuid>), crate::CoordinatorError> {
    let objects = dirs.iter().map(|d| read_object_folder(d)).collect::<Result<Vec<_>, _>>()?;
    Ok(object_batch(Uuid::new_v4(), name, options, objects))
}

/// The batch's initial jobs and input artifacts as a local run takes them
/// ([`dexgrasp_pipeline::local::run_to_completion`]): the reference a distributed run is
/// compared against.
pub fn local_inputs(
    batch: &NewBatch,
) -> Result<(Vec<FollowUp>, ArtifactSet), crate::CoordinatorError> {
    let mut artifacts = ArtifactSet::new();
    for artifact in &batch.artifacts {
        artifacts.insert(artifact.digest().to_hex(), Arc::new(artifact.data.clone()));
    }
    let jobs = batch
        .jobs
        .iter()
        .map(|job| {
            let kind: JobKind = job.kind.parse().map_err(|e: dexgrasp_pipeline::JobError| {
                crate::CoordinatorError::InvalidInput(e.message)
            })?;
            Ok(FollowUp { kind, dedupe_key: job.dedupe_key.clone(), payload: job.payload.clone() })
        })
        .collect::<Result<Vec<_>, crate::CoordinatorError>>()?;
    Ok((jobs, artifacts))
}
