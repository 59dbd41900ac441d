//! `POST /v1/batches` (operator token): a multipart upload of a manifest plus the files it
//! names. The manifest format is in `docs/api.md`:
//!
//! ```json
//! {"name": "mugs", "options": {"styles": ["wrap"], "inits_per_part": 500, "seed": 7},
//!  "objects": [{"name": "mug_01", "mesh": "mug_01.obj", "category": "mug",
//!               "face_labels": "mug_01.labels.json", "part_names": "mug_01.parts.json"}]}
//! ```
//!
//! Policy: **all or nothing.** Every object is parsed (`dexgrasp_mesh::load_object`) before
//! anything is stored; if any object is bad the whole request is refused with 422
//! `invalid_objects` and one `details` entry per bad object, and nothing is stored. Otherwise the
//! batch, its artifacts, objects, parts and one `prepare_object` job per object are created in
//! one store transaction (201). Order of checks: token (401/403, body unread) → declared size
//! (413) → multipart and manifest (400; a body over the limit while reading is 413) → objects
//! (422). A refusal sent before the body is read leaves the rest of the body to
//! [`super::linger`], so the client gets to read it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Component, Path as FsPath};

use axum::extract::multipart::MultipartRejection;
use axum::extract::{Multipart, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::Json;
use dexgrasp_hand::Style;
use dexgrasp_pipeline::prepare::{check_shards, load_uploaded, UploadedParts};
use dexgrasp_pipeline::PipelineConfig;
use dexgrasp_store::BatchOptions;
use serde::Deserialize;
use serde_json::{json, Value};
use uuid::Uuid;

use super::auth::{check, Access};
use super::context::ApiContext;
use super::error::{ApiError, ApiResult, ErrorDetail};
use crate::submit::{object_batch, ObjectFiles};

/// The batch manifest.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchManifest {
    /// Batch name.
    #[serde(default)]
    pub name: String,
    /// Options; missing fields take the defaults of [`BatchOptions`].
    #[serde(default)]
    pub options: ManifestOptions,
    /// The objects.
    pub objects: Vec<ManifestObject>,
}

/// Batch options as a manifest gives them.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestOptions {
    /// Grasp styles (`wrap`, `pinch`).
    pub styles: Option<Vec<String>>,
    /// Initial poses per part and style.
    pub inits_per_part: Option<u32>,
    /// Initial poses per synthesis job.
    pub shard_size: Option<u32>,
    /// Seed.
    pub seed: Option<u64>,
    /// Priority (higher first).
    pub priority: Option<i32>,
    /// Failures a job may have before it is dead.
    pub max_attempts: Option<u32>,
    /// Pipeline configuration, passed through.
    pub config: Option<Value>,
}

/// One object of the manifest; file fields name uploaded files.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestObject {
    /// Unique within the batch.
    pub name: String,
    /// The mesh file (OBJ, STL, PLY, glTF, GLB).
    pub mesh: String,
    /// Category used in captions; default: the mesh file's stem.
    #[serde(default)]
    pub category: Option<String>,
    /// SAMesh per-face labels (JSON); requires `part_names`.
    #[serde(default)]
    pub face_labels: Option<String>,
    /// Label → part name map (JSON); requires `face_labels`.
    #[serde(default)]
    pub part_names: Option<String>,
    /// Real size as a bounding-box diagonal, metres.
    #[serde(default)]
    pub real_size: Option<f64>,
    /// SHA-256 (hex) of the face order the labels were made for (an object manifest's
    /// `parts.checksum`); requires `face_labels`.
    #[serde(default)]
    pub labels_checksum: Option<String>,
    /// The whole mesh is one part with this name (an object manifest's `source = "single"`);
    /// excludes `face_labels`.
    #[serde(default)]
    pub single_part: Option<String>,
}

impl ManifestObject {
    fn parts(&self, dir: &FsPath) -> UploadedParts {
        UploadedParts {
            labels: self
                .face_labels
                .as_ref()
                .zip(self.part_names.as_ref())
                .map(|(l, n)| (dir.join(l), dir.join(n))),
            labels_checksum: self.labels_checksum.clone(),
            single_part: self.single_part.clone(),
        }
    }
}

impl ManifestOptions {
    /// The batch options with defaults filled in, or the 400 an upload with them gets (styles,
    /// the shard split, the pipeline configuration in every section).
    pub fn resolve(self) -> ApiResult<BatchOptions> {
        let defaults = BatchOptions::default();
        let options = BatchOptions {
            styles: self.styles.unwrap_or(defaults.styles),
            inits_per_part: self.inits_per_part.unwrap_or(defaults.inits_per_part),
            shard_size: self.shard_size.unwrap_or(defaults.shard_size),
            seed: self.seed.unwrap_or(defaults.seed),
            priority: self.priority.unwrap_or(defaults.priority),
            max_attempts: self.max_attempts.unwrap_or(defaults.max_attempts),
            config: self.config.unwrap_or(defaults.config),
        };
        let bad = |m: String| ApiError::bad_request(format!("manifest options: {m}"));
        if options.styles.is_empty() {
            return Err(bad("`styles` must name at least one style".into()));
        }
        let styles = Style::ALL.map(Style::as_str);
        if let Some(s) = options.styles.iter().find(|s| !styles.contains(&s.as_str())) {
            return Err(bad(format!("unknown style `{s}` (hint: use {})", styles.join(" or "))));
        }
        if options.inits_per_part == 0 || options.shard_size == 0 || options.max_attempts == 0 {
            return Err(
                bad("`inits_per_part`, `shard_size` and `max_attempts` must be ≥ 1".into()),
            );
        }
        check_shards(options.inits_per_part, options.shard_size).map_err(bad)?;
        if options.seed > i64::MAX as u64 {
            return Err(bad(format!("`seed` must be at most {}", i64::MAX)));
        }
        // Refuse a configuration every job would refuse, before anything is stored.
        PipelineConfig::from_json(&options.config).map_err(|e| bad(e.message))?;
        Ok(options)
    }
}

fn malformed(message: impl Into<String>) -> ApiError {
    ApiError::new(StatusCode::BAD_REQUEST, "malformed_manifest", message)
}

/// A file name from the manifest: relative, no `..`, not empty, no NUL.
fn safe_relative(name: &str) -> bool {
    let path = FsPath::new(name);
    !name.is_empty()
        && !name.contains('\0')
        && path.components().all(|c| matches!(c, Component::Normal(_)))
}

/// What a text value may not contain: PostgreSQL's `text` and `jsonb` cannot hold U+0000, so a
/// name or configuration carrying one is refused at upload (a 400, or a problem of its object)
/// instead of failing the insert.
const NUL_PROBLEM: &str = "contains a NUL character (U+0000), which stored text cannot hold";

/// Whether a JSON value holds a NUL character in any string or key.
fn json_has_nul(value: &Value) -> bool {
    match value {
        Value::String(text) => text.contains('\0'),
        Value::Array(items) => items.iter().any(json_has_nul),
        Value::Object(map) => map.iter().any(|(k, v)| k.contains('\0') || json_has_nul(v)),
        _ => false,
    }
}

/// Reads the multipart body: the `manifest` field and `file` fields keyed by file name.
async fn read_parts(
    multipart: &mut Multipart,
    limit: usize,
) -> ApiResult<(BatchManifest, BTreeMap<String, Vec<u8>>)> {
    let mut manifest: Option<Vec<u8>> = None;
    let mut files = BTreeMap::new();
    let mut total = 0usize;
    loop {
        let field = match multipart.next_field().await {
            Ok(Some(field)) => field,
            Ok(None) => break,
            Err(err) => return Err(multipart_error(err, limit)),
        };
        let field_name = field.name().unwrap_or("").to_owned();
        let file_name = field.file_name().map(str::to_owned);
        let bytes = field.bytes().await.map_err(|e| multipart_error(e, limit))?;
        total += bytes.len();
        if total > limit {
            return Err(ApiError::too_large(limit));
        }
        match field_name.as_str() {
            "manifest" => {
                if manifest.replace(bytes.to_vec()).is_some() {
                    return Err(malformed("the upload has two `manifest` fields"));
                }
            }
            "file" => {
                let name = file_name.ok_or_else(|| malformed("a `file` field has no file name"))?;
                if !safe_relative(&name) {
                    return Err(malformed(format!(
                        "file name `{}` must be a relative path without `..` or NUL characters",
                        name.escape_debug()
                    )));
                }
                if files.insert(name.clone(), bytes.to_vec()).is_some() {
                    return Err(malformed(format!("file `{name}` is uploaded twice")));
                }
            }
            other => {
                return Err(malformed(format!(
                    "unexpected multipart field `{other}` (hint: send `manifest` and `file` fields)"
                )))
            }
        }
    }
    let manifest = manifest.ok_or_else(|| malformed("the upload has no `manifest` field"))?;
    let manifest: BatchManifest = serde_json::from_slice(&manifest).map_err(|e| {
        malformed(format!("the manifest is not valid: {e} (hint: see docs/api.md)"))
    })?;
    Ok((manifest, files))
}

fn multipart_error(err: axum::extract::multipart::MultipartError, limit: usize) -> ApiError {
    if err.status() == StatusCode::PAYLOAD_TOO_LARGE {
        ApiError::too_large(limit)
    } else {
        ApiError::bad_request(format!("malformed multipart body: {err}"))
    }
}

/// Checks names and file references; returns per-object problems.
fn check_references(
    manifest: &BatchManifest,
    files: &BTreeMap<String, Vec<u8>>,
    max_objects: usize,
) -> ApiResult<Vec<ErrorDetail>> {
    if manifest.objects.is_empty() {
        return Err(malformed("the manifest lists no objects"));
    }
    if manifest.objects.len() > max_objects {
        return Err(ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "payload_too_large",
            format!(
                "the manifest lists {} objects; at most {max_objects} per batch (hint: split it)",
                manifest.objects.len()
            ),
        ));
    }
    let mut problems = Vec::new();
    let mut names = BTreeSet::new();
    let mut referenced = BTreeSet::new();
    if manifest.name.contains('\0') {
        return Err(malformed(format!("the batch name {NUL_PROBLEM}")));
    }
    if manifest.options.config.as_ref().is_some_and(json_has_nul) {
        return Err(malformed(format!("`options.config` {NUL_PROBLEM}")));
    }
    for object in &manifest.objects {
        let problem = |error: String| ErrorDetail { object: object.name.clone(), error };
        let texts = [
            ("name", Some(&object.name)),
            ("mesh", Some(&object.mesh)),
            ("category", object.category.as_ref()),
            ("face_labels", object.face_labels.as_ref()),
            ("part_names", object.part_names.as_ref()),
            ("labels_checksum", object.labels_checksum.as_ref()),
            ("single_part", object.single_part.as_ref()),
        ];
        for (field, text) in texts {
            if text.is_some_and(|t| t.contains('\0')) {
                problems.push(problem(format!("`{field}` {NUL_PROBLEM}")));
            }
        }
        if object.name.trim().is_empty() {
            problems.push(problem("the object has no name".into()));
        } else if !names.insert(object.name.as_str()) {
            problems.push(problem("the name is used twice in the manifest".into()));
        }
        if object.face_labels.is_some() != object.part_names.is_some() {
            problems.push(problem("`face_labels` and `part_names` go together".into()));
        }
        if object.single_part.is_some() && object.face_labels.is_some() {
            problems.push(problem("`single_part` and `face_labels` exclude each other".into()));
        }
        if object.labels_checksum.is_some() && object.face_labels.is_none() {
            problems.push(problem("`labels_checksum` needs `face_labels`".into()));
        }
        if let Err(e) = object.parts(FsPath::new("")).check() {
            problems.push(problem(e));
        }
        for file in [Some(&object.mesh), object.face_labels.as_ref(), object.part_names.as_ref()]
            .into_iter()
            .flatten()
        {
            referenced.insert(file.as_str());
            if !files.contains_key(file) {
                problems.push(problem(format!("file `{file}` was not uploaded")));
            }
        }
    }
    if let Some(extra) = files.keys().find(|f| !referenced.contains(f.as_str())) {
        return Err(malformed(format!("file `{extra}` is not named by the manifest")));
    }
    Ok(problems)
}

/// What parsing one object found.
struct Parsed {
    category: String,
    part_names: Vec<String>,
}

/// Parses every object with the mesh loader (blocking work, off the async runtime).
fn parse_objects(
    manifest: &BatchManifest,
    files: &BTreeMap<String, Vec<u8>>,
) -> Result<Vec<Result<Parsed, String>>, String> {
    let dir = super::tempdir::TempDir::new().map_err(|e| format!("temporary directory: {e}"))?;
    for (name, bytes) in files {
        let path = dir.path().join(name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| format!("temporary directory: {e}"))?;
        }
        std::fs::write(&path, bytes).map_err(|e| format!("temporary file: {e}"))?;
    }
    Ok(manifest
        .objects
        .iter()
        .map(|object| {
            let scratch =
                super::tempdir::TempDir::new().map_err(|e| format!("temporary directory: {e}"))?;
            let mesh = dir.path().join(&object.mesh);
            let parts = object.parts(dir.path());
            let loaded = load_uploaded(
                &mesh,
                &parts,
                object.category.clone(),
                object.real_size,
                scratch.path(),
            );
            // Messages name the uploaded files, not the temporary folders.
            let strip = |text: String| {
                text.replace(&format!("{}/", dir.path().display()), "")
                    .replace(&format!("{}/", scratch.path().display()), "")
            };
            let loaded = loaded.map_err(|e| strip(e.to_string()))?;
            // Part names come from the mesh's groups or the part-names file.
            if let Some(name) = loaded.mesh.part_names.iter().find(|n| n.contains('\0')) {
                return Err(format!("part name `{}` {NUL_PROBLEM}", name.escape_debug()));
            }
            Ok(Parsed { category: loaded.category, part_names: loaded.mesh.part_names })
        })
        .collect())
}

/// `Retry-After` of an upload refused because others are being received, seconds.
const UPLOAD_RETRY_AFTER_SECS: u64 = 5;

/// `POST /v1/batches`.
pub async fn create(
    State(ctx): State<ApiContext>,
    headers: HeaderMap,
    multipart: Result<Multipart, MultipartRejection>,
) -> ApiResult<(StatusCode, Json<Value>)> {
    check(&ctx.config, &headers, Access::Operator)?;
    // The token first: a request without it is a 401 whatever its body.
    let mut multipart = multipart.map_err(|rejection| {
        ApiError::bad_request(format!(
            "the body is not a multipart/form-data upload: {} (hint: send the `manifest` and \
             `file` fields as multipart/form-data, see docs/api.md)",
            rejection.body_text()
        ))
    })?;
    // Held until the response: the body, its temporary files and the parse are this upload's.
    let upload = ctx.uploads.clone().try_acquire_owned().map_err(|_| {
        ApiError::unavailable(
            format!(
                "{} batch upload(s) are being received already; retry later",
                ctx.config.max_concurrent_uploads.max(1)
            ),
            UPLOAD_RETRY_AFTER_SECS,
        )
    })?;
    let limit = ctx.config.max_upload_bytes;
    let declared = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<usize>().ok());
    if declared.is_some_and(|n| n > limit) {
        return Err(ApiError::too_large(limit));
    }
    let (manifest, files) = read_parts(&mut multipart, limit).await?;
    let options = manifest.options.clone().resolve()?;
    let mut problems = check_references(&manifest, &files, ctx.config.max_objects_per_batch)?;
    if problems.is_empty() {
        let (manifest_for_parse, files) = (manifest.clone(), files);
        // The place travels with the parse and back: a request that timed out meanwhile does not
        // stop the parse, and its place is free only once the parse ends.
        let (parsed, files, _upload) = tokio::task::spawn_blocking(move || {
            let parsed = parse_objects(&manifest_for_parse, &files);
            (parsed, files, upload)
        })
        .await
        .map_err(|_| {
            ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", "parse task failed")
        })?;
        let parsed =
            parsed.map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", e))?;
        for (object, result) in manifest.objects.iter().zip(&parsed) {
            if let Err(error) = result {
                problems.push(ErrorDetail { object: object.name.clone(), error: error.clone() });
            }
        }
        if problems.is_empty() {
            let parsed: Vec<Parsed> = parsed.into_iter().filter_map(Result::ok).collect();
            return store_batch(&ctx, manifest, options, files, parsed).await;
        }
    }
    let count = problems.len();
    Err(ApiError::new(
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_objects",
        format!(
            "{count} object(s) of the batch cannot be used; nothing was stored (hint: fix or \
             remove them and upload again)"
        ),
    )
    .with_details(problems))
}

async fn store_batch(
    ctx: &ApiContext,
    manifest: BatchManifest,
    options: BatchOptions,
    files: BTreeMap<String, Vec<u8>>,
    parsed: Vec<Parsed>,
) -> ApiResult<(StatusCode, Json<Value>)> {
    let batch_id = Uuid::new_v4();
    // A file may serve several objects: each takes a copy, the batch stores it once.
    let file = |name: &String| (name.clone(), files.get(name).cloned().unwrap_or_default());
    let objects: Vec<ObjectFiles> = manifest
        .objects
        .iter()
        .zip(parsed)
        .map(|(entry, parsed)| ObjectFiles {
            name: entry.name.clone(),
            category: parsed.category,
            mesh_file: entry.mesh.clone(),
            mesh: file(&entry.mesh).1,
            face_labels: entry.face_labels.as_ref().map(file),
            part_names: entry.part_names.as_ref().map(file),
            real_size: entry.real_size,
            labels_checksum: entry.labels_checksum.clone(),
            single_part: entry.single_part.clone(),
            parts: parsed.part_names,
        })
        .collect();
    let created: Vec<Value> = objects
        .iter()
        .map(|o| json!({"name": o.name, "category": o.category, "parts": o.parts}))
        .collect();
    let (batch, ids) = object_batch(batch_id, &manifest.name, options, objects);
    let created: Vec<Value> = created
        .into_iter()
        .zip(ids)
        .map(|(mut object, id)| {
            object["id"] = json!(id);
            object
        })
        .collect();
    let outcome = ctx.store.create_batch(batch).await?;
    tracing::info!(batch = %batch_id, objects = outcome.objects, jobs = outcome.jobs, "batch created");
    Ok((
        StatusCode::CREATED,
        Json(json!({
            "id": batch_id,
            "name": manifest.name,
            "state": "queued",
            "objects": created,
            "jobs": outcome.jobs,
        })),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_names_must_stay_inside_the_upload() {
        assert!(safe_relative("mug.obj"));
        assert!(safe_relative("sub/mug.obj"));
        assert!(!safe_relative("../mug.obj"));
        assert!(!safe_relative("/etc/passwd"));
        assert!(!safe_relative(""));
    }

    #[test]
    fn options_default_and_validate() {
        let options = ManifestOptions::default().resolve().unwrap();
        assert_eq!(options, BatchOptions::default());
        let bad = ManifestOptions { styles: Some(vec!["grab".into()]), ..Default::default() };
        assert_eq!(bad.resolve().unwrap_err().status, 400);
        let bad = ManifestOptions {
            config: Some(json!({"synth": {"optim": {"iters": 3}}})),
            ..Default::default()
        };
        assert_eq!(bad.resolve().unwrap_err().status, 400);
        // Out of range or of the wrong type in any section, preparation included (every job
        // would refuse it): refused, naming the setting.
        for (config, setting) in [
            (json!({"synth": {"optim": {"iterations": 1_000_000_000}}}), "optim.iterations"),
            (json!({"synth": {"optim": {"iterations": "many"}}}), "synth.optim.iterations"),
            (json!({"validate": {"sim": {"dt": 0.0}}}), "sim.dt"),
            (json!({"prepare": {"samples_per_part": 0}}), "samples_per_part"),
            (json!({"synth": {"init": {"joints": {"rh_NOJ1": 0.1}}}}), "rh_NOJ1"),
        ] {
            let bad = ManifestOptions { config: Some(config.clone()), ..Default::default() };
            let err = bad.resolve().unwrap_err();
            assert_eq!(err.status, 400, "{config}");
            assert!(err.message.contains(setting), "{config}: {}", err.message);
        }
        let good = ManifestOptions {
            config: Some(json!({"synth": {"optim": {"iterations": 3}}})),
            ..Default::default()
        };
        assert!(good.resolve().is_ok());
    }
}
