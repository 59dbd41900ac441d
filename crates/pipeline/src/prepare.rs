//! The `prepare_object` job: the user's mesh (and optional SAMesh face labels and part names)
//! in, the prepared object (`dexgrasp_mesh::PreparedObject::to_bytes`) and its findings out.
//! Expansion creates one `synthesize_part` job per part × style × shard of initial-pose indices.
//!
//! The mesh loader reads files, so the job writes the artifacts into a private temporary folder,
//! the mesh under its original extension (the loader checks the extension against the content,
//! as the upload did). Paths of that folder never reach the output; error messages name the
//! uploaded file instead.

use std::path::{Path, PathBuf};

use dexgrasp_format::ObjectTransform;
use dexgrasp_mesh::{
    LoadOptions, LoadedObject, Manifest, MeshError, Obb, PartSource, PreparedObject,
};
use serde::{Deserialize, Serialize};
use serde_json::json;
use uuid::Uuid;

use crate::synthesize::SynthesizeInput;
use crate::{
    Artifact, ArtifactSet, Effects, FollowUp, JobError, JobKind, JobOutput, ObjectFindings,
    PartFindings, PipelineConfig,
};

/// Media type of the prepared-object artifact.
pub const PREPARED_MEDIA_TYPE: &str = "application/vnd.dexgrasp.prepared-object";

/// How an object's synthesis is split into jobs, and with which settings: the pipeline's part
/// of the batch options (`dexgrasp_store::BatchOptions` serialises into it; its scheduling
/// fields are ignored here).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ObjectOptions {
    /// Grasp styles (`wrap`, `pinch`).
    pub styles: Vec<String>,
    /// Initial poses per part and style.
    pub inits_per_part: u32,
    /// Initial poses per synthesis job.
    pub shard_size: u32,
    /// Seed of every synthesis run of the object.
    pub seed: u64,
    /// The pipeline configuration as given ([`PipelineConfig`] as JSON, `null` for defaults).
    pub config: serde_json::Value,
}

impl Default for ObjectOptions {
    fn default() -> Self {
        Self {
            styles: vec!["wrap".into(), "pinch".into()],
            inits_per_part: 5000,
            shard_size: 250,
            seed: 0,
            config: serde_json::Value::Null,
        }
    }
}

impl ObjectOptions {
    /// Most synthesis jobs one part and style may be split into (`inits_per_part` over
    /// `shard_size`, rounded up): the default 5000 over 250 makes 20, a million initial poses in
    /// shards of 100 make this many. A prepared object's follow-up jobs are built in memory and
    /// inserted in one transaction, so a request for billions (`shard_size` 1) is refused up
    /// front rather than exhausting the coordinator.
    pub const MAX_SHARDS: u32 = 10_000;

    /// Synthesis jobs per part and style (0 when `shard_size` is 0).
    pub fn shards(&self) -> u32 {
        shard_count(self.inits_per_part, self.shard_size)
    }

    /// Checks that the options describe at least one synthesis job of a known style, and at most
    /// [`Self::MAX_SHARDS`] per part and style.
    pub fn check(&self) -> Result<(), JobError> {
        if self.styles.is_empty() {
            return Err(JobError::permanent("`styles` must name at least one style"));
        }
        for style in &self.styles {
            style.parse::<dexgrasp_hand::Style>().map_err(|_| {
                JobError::permanent(format!("unknown style `{style}` (hint: use wrap or pinch)"))
            })?;
        }
        if self.inits_per_part == 0 || self.shard_size == 0 {
            return Err(JobError::permanent("`inits_per_part` and `shard_size` must be ≥ 1"));
        }
        check_shards(self.inits_per_part, self.shard_size).map_err(JobError::permanent)?;
        Ok(())
    }
}

/// Synthesis jobs `inits_per_part` initial poses make in shards of `shard_size` (0 when
/// `shard_size` is 0).
pub fn shard_count(inits_per_part: u32, shard_size: u32) -> u32 {
    if shard_size == 0 {
        0
    } else {
        inits_per_part.div_ceil(shard_size)
    }
}

/// Refuses a split of one part and style into more than [`ObjectOptions::MAX_SHARDS`] jobs
/// (the message says so); what both the upload and the prepare job check.
pub fn check_shards(inits_per_part: u32, shard_size: u32) -> Result<(), String> {
    let shards = shard_count(inits_per_part, shard_size);
    if shards > ObjectOptions::MAX_SHARDS {
        return Err(format!(
            "`inits_per_part` over `shard_size` makes {shards} synthesis jobs per part and style, \
             more than {} (hint: raise `shard_size`)",
            ObjectOptions::MAX_SHARDS
        ));
    }
    Ok(())
}

/// Input of a `prepare_object` job (what the upload enqueues).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PrepareInput {
    /// The object.
    pub object_id: Uuid,
    /// Its name within the batch.
    pub name: String,
    /// Category used in captions (empty: the loader's default, the mesh file's stem).
    #[serde(default)]
    pub category: String,
    /// Digest of the uploaded mesh.
    pub mesh: String,
    /// The mesh's file name as uploaded (its extension tells the loader the format).
    pub mesh_file: String,
    /// Digest of the SAMesh per-face labels (JSON), if any.
    #[serde(default)]
    pub face_labels: Option<String>,
    /// Digest of the label → part name map (JSON), if any.
    #[serde(default)]
    pub part_names: Option<String>,
    /// Real size as a bounding-box diagonal, m.
    #[serde(default)]
    pub real_size: Option<f64>,
    /// SHA-256 of the face order the labels were made for (an object manifest's
    /// `parts.checksum`); refused at load if it does not match the mesh.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labels_checksum: Option<String>,
    /// The whole mesh is one part with this name (an object manifest's `source = "single"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub single_part: Option<String>,
    /// Sharding, seed and configuration (defaults when absent).
    #[serde(default)]
    pub options: ObjectOptions,
}

/// A part as preparation found it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PreparedPart {
    /// Name.
    pub name: String,
    /// Shape class (`lid-like`, `disk-like`, `l-shaped`, `shaft-like`).
    pub category: String,
    /// Minimum-volume oriented box, normalised frame, m.
    pub obb: Obb,
    /// Unit principal direction of the category, normalised frame.
    pub principal_direction: [f64; 3],
    /// Faces of the collision surface on this part.
    pub face_count: usize,
    /// Their area, m².
    pub area: f64,
}

/// Output of a `prepare_object` job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PrepareOutput {
    /// Digest of the prepared-object artifact.
    pub prepared: String,
    /// Object category used in captions.
    pub category: String,
    /// `p_norm = scale · p_raw + translation`.
    pub transform: ObjectTransform,
    /// Whether the input surface was watertight.
    pub watertight: bool,
    /// How the collision surface was obtained.
    pub repair_path: String,
    /// Every repair applied (`dexgrasp_mesh::Repair` as JSON).
    pub repairs: Vec<serde_json::Value>,
    /// Pieces of the convex decomposition.
    pub convex_pieces: usize,
    /// The parts, in the object's part order.
    pub parts: Vec<PreparedPart>,
    /// Hash of the resolved pipeline configuration.
    pub config_hash: String,
}

/// What a prepare job reports about the object must be what preparation can produce, since
/// the store records it and the synthesis jobs are made from it: a positive finite scale and
/// finite translation; at least one part; part names distinct, not blank and free of NUL (as the
/// loader makes them); each part of one of the four categories, with a finite box of unit axes
/// and non-negative extents, a unit principal direction and a finite non-negative area.
fn check_findings(output: &PrepareOutput) -> Result<(), String> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let unit = |v: &[f64; 3]| {
        finite(v) && ((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() - 1.0).abs() < 1e-6
    };
    let t = &output.transform;
    if !(t.scale.is_finite() && t.scale > 0.0 && finite(&t.translation)) {
        return Err(format!(
            "transform {t:?} is not a positive finite scale and a finite translation"
        ));
    }
    if output.category.contains('\0') {
        return Err("the category holds a NUL character".into());
    }
    if output.parts.is_empty() {
        return Err("no parts".into());
    }
    let mut names = std::collections::BTreeSet::new();
    for part in &output.parts {
        let name = part.name.escape_debug();
        if part.name.trim().is_empty()
            || part.name.contains('\0')
            || !names.insert(part.name.as_str())
        {
            return Err(format!("part \"{name}\" is blank, named twice or holds a NUL character"));
        }
        if !dexgrasp_mesh::PartCategory::ALL.iter().any(|c| c.as_str() == part.category) {
            return Err(format!(
                "part \"{name}\": unknown category \"{}\"",
                part.category.escape_debug()
            ));
        }
        let obb = &part.obb;
        let extents = [obb.extents.x, obb.extents.y, obb.extents.z];
        if !(finite(&[obb.center.x, obb.center.y, obb.center.z])
            && obb.axes.iter().all(|a| unit(&[a.x, a.y, a.z]))
            && finite(&extents)
            && extents.iter().all(|e| *e >= 0.0))
        {
            return Err(format!(
                "part \"{name}\": its box is not finite with unit axes and non-negative extents"
            ));
        }
        if !(unit(&part.principal_direction) && part.area.is_finite() && part.area >= 0.0) {
            return Err(format!(
                "part \"{name}\": its principal direction is not a unit vector or its area not \
                 a finite non-negative number"
            ));
        }
    }
    Ok(())
}

/// The dedupe key of an object's prepare job.
pub fn dedupe_key(object_id: Uuid) -> String {
    format!("{}/{object_id}", JobKind::PrepareObject)
}

/// A prepare job as a [`FollowUp`] (the way to submit one).
pub fn job(input: &PrepareInput) -> FollowUp {
    FollowUp {
        kind: JobKind::PrepareObject,
        dedupe_key: dedupe_key(input.object_id),
        // A struct of strings, numbers and a JSON value always serialises.
        payload: serde_json::to_value(input).unwrap_or(serde_json::Value::Null),
    }
}

pub(crate) fn required_artifacts(input: &PrepareInput) -> Vec<String> {
    std::iter::once(input.mesh.clone())
        .chain(input.face_labels.clone())
        .chain(input.part_names.clone())
        .collect()
}

pub(crate) fn run(input: &PrepareInput, artifacts: &ArtifactSet) -> Result<JobOutput, JobError> {
    let config = PipelineConfig::from_json(&input.options.config)?;
    input.options.check()?;
    if input.face_labels.is_some() != input.part_names.is_some() {
        return Err(JobError::permanent(
            "`face_labels` and `part_names` go together (hint: give both or neither)",
        ));
    }
    let parts = UploadedParts {
        labels: None,
        labels_checksum: input.labels_checksum.clone(),
        single_part: input.single_part.clone(),
    };
    parts.check().map_err(JobError::permanent)?;
    let object = load_and_prepare(input, artifacts, &config)?;
    let data = object.to_bytes();
    let artifact = Artifact::new(PREPARED_MEDIA_TYPE, data);
    let output = PrepareOutput {
        prepared: artifact.digest.clone(),
        category: object.category.clone(),
        transform: ObjectTransform {
            scale: object.transform.scale,
            translation: object.transform.translation.into(),
        },
        watertight: object.watertight,
        repair_path: object.repair_path.clone(),
        repairs: object
            .repairs
            .iter()
            .map(|r| serde_json::to_value(r).unwrap_or(serde_json::Value::Null))
            .collect(),
        convex_pieces: object.convex_pieces.len(),
        parts: object
            .parts
            .iter()
            .map(|p| PreparedPart {
                name: p.name.clone(),
                category: p.category.as_str().to_owned(),
                obb: p.obb.clone(),
                principal_direction: p.principal_direction.into(),
                face_count: p.face_count,
                area: p.area,
            })
            .collect(),
        config_hash: config.config_hash(),
    };
    let result = serde_json::to_value(&output)
        .map_err(|e| JobError::permanent(format!("prepare output does not serialise: {e}")))?;
    Ok(JobOutput { result, grasps: Vec::new(), artifacts: vec![artifact] })
}

/// Writes the artifacts into a temporary folder and runs the loader and `prepare` on them.
fn load_and_prepare(
    input: &PrepareInput,
    artifacts: &ArtifactSet,
    config: &PipelineConfig,
) -> Result<PreparedObject, JobError> {
    let dir = tempfile::Builder::new()
        .prefix("dexgrasp-prepare-")
        .tempdir()
        .map_err(|e| JobError::transient(format!("cannot create a temporary folder: {e}")))?;
    let write = |name: &str, digest: &str| -> Result<std::path::PathBuf, JobError> {
        let path = dir.path().join(name);
        std::fs::write(&path, artifacts.get(digest)?).map_err(|e| {
            JobError::transient(format!("cannot write a temporary file ({name}): {e}"))
        })?;
        Ok(path)
    };
    let mesh_path = write(&mesh_file_name(&input.mesh_file), &input.mesh)?;
    let labels = input.face_labels.as_deref().map(|d| write("face_labels.json", d)).transpose()?;
    let names = input.part_names.as_deref().map(|d| write("part_names.json", d)).transpose()?;
    let parts = UploadedParts {
        labels: labels.zip(names),
        labels_checksum: input.labels_checksum.clone(),
        single_part: input.single_part.clone(),
    };
    let category = (!input.category.is_empty()).then(|| input.category.clone());
    let describe = |stage: &str, e: MeshError| {
        let dir_prefix = format!("{}/", dir.path().display());
        let message = e
            .to_string()
            .replace(&format!("{dir_prefix}{}", mesh_file_name(&input.mesh_file)), &input.mesh_file)
            .replace(&dir_prefix, "");
        let text =
            format!("cannot {stage} object `{}` ({}): {message}", input.name, input.mesh_file);
        match e {
            // Only our own temporary files can fail to read: that may pass next time.
            MeshError::Io { .. } => JobError::transient(text),
            _ => JobError::permanent(text),
        }
    };
    let loaded = load_uploaded(&mesh_path, &parts, category, input.real_size, dir.path())
        .map_err(|e| describe("load", e))?;
    dexgrasp_mesh::prepare(loaded, &config.prepare).map_err(|e| describe("prepare", e))
}

/// Where an uploaded object's parts come from when not from the mesh's own structure (OBJ
/// groups, glTF nodes): what an object manifest's `[parts]` says, in upload terms.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UploadedParts {
    /// SAMesh per-face labels and their label → name map.
    pub labels: Option<(PathBuf, PathBuf)>,
    /// SHA-256 of the face order the labels were made for; needs `labels`.
    pub labels_checksum: Option<String>,
    /// The whole mesh is one part with this name; excludes `labels`.
    pub single_part: Option<String>,
}

impl UploadedParts {
    /// Refuses combinations that do not describe one part source (labels are checked by the
    /// caller, which knows whether they were given).
    pub fn check(&self) -> Result<(), String> {
        if self.single_part.is_some() && self.labels_checksum.is_some() {
            return Err("`single_part` and `labels_checksum` exclude each other (hint: a \
                        checksum belongs to face labels)"
                .into());
        }
        if self.single_part.as_deref().is_some_and(|n| n.trim().is_empty()) {
            return Err("`single_part` must be a part name".into());
        }
        Ok(())
    }
}

/// Loads an uploaded object the way the upload checks it and the prepare job reads it: the
/// mesh with `parts`, the category and real size given. A single part or a labels checksum go
/// through an object manifest written into `scratch` (`object.json`), so the mesh loader applies
/// them exactly as it does for a manifest on disk.
pub fn load_uploaded(
    mesh: &Path,
    parts: &UploadedParts,
    category: Option<String>,
    real_size: Option<f64>,
    scratch: &Path,
) -> Result<LoadedObject, MeshError> {
    // Uploaded files only: a "mesh" that is an object manifest could name any file here.
    let options = LoadOptions { category, real_size, mesh_only: true, ..LoadOptions::default() };
    let manifest_parts = match (&parts.labels, &parts.single_part, &parts.labels_checksum) {
        (Some(_), Some(_), _) | (None, Some(_), Some(_)) => {
            return Err(MeshError::Manifest {
                path: mesh.to_path_buf(),
                message: "a single part excludes face labels and a labels checksum".into(),
            })
        }
        (None, Some(name), None) => Some(PartSource::Single { name: name.clone() }),
        (Some((labels, names)), None, Some(checksum)) => Some(PartSource::Labels {
            labels: absolute(labels),
            names: absolute(names),
            checksum: Some(checksum.clone()),
        }),
        (Some((labels, names)), None, None) => {
            let options = LoadOptions {
                labels: Some(labels.clone()),
                part_names: Some(names.clone()),
                ..options
            };
            return dexgrasp_mesh::load_object(mesh, &options);
        }
        (None, None, _) => None,
    };
    let Some(parts) = manifest_parts else {
        return dexgrasp_mesh::load_object(mesh, &options);
    };
    let manifest = Manifest { category: None, mesh: absolute(mesh), real_size: None, parts };
    let path = scratch.join("object.json");
    let text = serde_json::to_vec(&manifest).map_err(|e| MeshError::Manifest {
        path: path.clone(),
        message: format!("cannot write the object manifest: {e}"),
    })?;
    std::fs::write(&path, text)
        .map_err(|source| MeshError::Io { path: path.clone(), error: source })?;
    // The manifest is ours, and the loader refuses a manifest as a manifest's mesh.
    dexgrasp_mesh::load_object(&path, &LoadOptions { mesh_only: false, ..options })
}

fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}

/// `mesh.<ext>` with the uploaded file's extension (letters and digits only), so the loader
/// applies the same extension check the upload did.
fn mesh_file_name(uploaded: &str) -> String {
    let extension = Path::new(uploaded)
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .filter(|e| !e.is_empty() && e.chars().all(|c| c.is_ascii_alphanumeric()));
    match extension {
        Some(e) => format!("mesh.{e}"),
        None => "mesh".to_owned(),
    }
}

pub(crate) fn expand(input: &PrepareInput, output: PrepareOutput) -> Result<Effects, JobError> {
    check_findings(&output).map_err(|problem| {
        JobError::permanent(format!("malformed `{}` output: {problem}", JobKind::PrepareObject))
    })?;
    let config = PipelineConfig::from_json(&input.options.config)?;
    let options = &input.options;
    options.check()?;
    let mut follow_ups = Vec::new();
    for part in &output.parts {
        for style in &options.styles {
            let inits = u64::from(options.inits_per_part);
            let shard = u64::from(options.shard_size);
            let mut first = 0;
            while first < inits {
                let input = SynthesizeInput {
                    object_id: input.object_id,
                    prepared: output.prepared.clone(),
                    part: part.name.clone(),
                    style: style.clone(),
                    first_index: first,
                    count: shard.min(inits - first),
                    seed: options.seed,
                    config: config.clone(),
                };
                follow_ups.push(crate::synthesize::job(&input));
                first += shard;
            }
        }
    }
    let summary = json!({
        "prepared": output.prepared,
        "category": output.category,
        "parts": output.parts.iter().map(|p| &p.name).collect::<Vec<_>>(),
        "convex_pieces": output.convex_pieces,
        "watertight": output.watertight,
        "repair_path": output.repair_path,
        "config_hash": output.config_hash,
        "synthesis_jobs": follow_ups.len(),
    });
    let object = ObjectFindings {
        prepared: Some(output.prepared.clone()),
        transform: Some(json!(output.transform)),
        category: Some(output.category.clone()),
        info: json!({
            "convex_pieces": output.convex_pieces,
            "watertight": output.watertight,
            "repair_path": output.repair_path,
            "repairs": output.repairs,
            "config_hash": output.config_hash,
            "config": config,
        }),
        parts: output
            .parts
            .iter()
            .map(|p| PartFindings {
                name: p.name.clone(),
                category: p.category.clone(),
                obb: Some(json!(p.obb)),
                info: json!({
                    "principal_direction": p.principal_direction,
                    "face_count": p.face_count,
                    "area": p.area,
                }),
            })
            .collect(),
    };
    Ok(Effects {
        summary,
        grasps: Vec::new(),
        yields: Vec::new(),
        follow_ups,
        object: Some(object),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mesh_keeps_only_a_plain_extension() {
        assert_eq!(mesh_file_name("mug.OBJ"), "mesh.OBJ");
        assert_eq!(mesh_file_name("dir/cup.glb"), "mesh.glb");
        assert_eq!(mesh_file_name("noext"), "mesh");
        assert_eq!(mesh_file_name("weird.o/bj"), "mesh");
        assert_eq!(mesh_file_name("a.b c"), "mesh");
    }

    #[test]
    fn options_split_into_at_most_max_shards_jobs_per_part_and_style() {
        let with = |inits_per_part, shard_size| ObjectOptions {
            inits_per_part,
            shard_size,
            ..ObjectOptions::default()
        };
        assert_eq!(ObjectOptions::default().shards(), 20);
        assert!(ObjectOptions::default().check().is_ok());
        let most = ObjectOptions::MAX_SHARDS * 250;
        assert_eq!(with(most, 250).shards(), ObjectOptions::MAX_SHARDS);
        assert!(with(most, 250).check().is_ok());
        // One more initial pose needs one more job.
        let err = with(most + 1, 250).check().unwrap_err();
        assert!(err.message.contains("raise `shard_size`"), "{}", err.message);
        assert!(with(u32::MAX, 1).check().is_err());
        assert!(with(u32::MAX, u32::MAX).check().is_ok());
    }

    fn mug() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/objects/mug/mug.obj")
    }

    #[test]
    fn uploaded_parts_as_groups_a_single_part_or_checked_labels() {
        let scratch = tempfile::tempdir().unwrap();
        let load = |parts: &UploadedParts| {
            load_uploaded(&mug(), parts, Some("cup".into()), Some(0.15), scratch.path())
        };
        let groups = load(&UploadedParts::default()).unwrap();
        assert_eq!(groups.mesh.part_names, ["body", "handle"]);
        assert_eq!(groups.category, "cup");

        let single = UploadedParts { single_part: Some("whole".into()), ..Default::default() };
        let loaded = load(&single).unwrap();
        assert_eq!(loaded.mesh.part_names, ["whole"]);
        assert_eq!((loaded.category.as_str(), loaded.real_size), ("cup", Some(0.15)));

        // Labels with the mesh's own face-order checksum load; any other checksum is refused.
        let faces = groups.mesh.faces.len();
        let labels: serde_json::Map<String, serde_json::Value> =
            (0..faces).map(|i| (i.to_string(), serde_json::json!(0))).collect();
        let labels_path = scratch.path().join("labels.json");
        let names_path = scratch.path().join("names.json");
        std::fs::write(&labels_path, serde_json::to_vec(&labels).unwrap()).unwrap();
        std::fs::write(&names_path, br#"{"0": "all"}"#).unwrap();
        let checksum = groups.label_checksum.clone().unwrap();
        let labelled = UploadedParts {
            labels: Some((labels_path.clone(), names_path.clone())),
            labels_checksum: Some(checksum),
            single_part: None,
        };
        assert_eq!(load(&labelled).unwrap().mesh.part_names, ["all"]);
        let wrong = UploadedParts { labels_checksum: Some("00".repeat(32)), ..labelled };
        assert!(load(&wrong).is_err());
    }

    #[test]
    fn an_uploaded_mesh_that_is_an_object_manifest_reads_nothing_it_names() {
        // A manifest uploaded as the mesh, naming a mesh elsewhere on this machine (here the
        // example mug, which would load): refused in every part-source branch.
        let upload = tempfile::tempdir().unwrap();
        let scratch = tempfile::tempdir().unwrap();
        let elsewhere = mug().canonicalize().unwrap();
        let toml = upload.path().join("mesh.toml");
        std::fs::write(&toml, format!("mesh = {:?}\n", elsewhere.display().to_string())).unwrap();
        let json = upload.path().join("mesh.upload");
        let manifest = serde_json::json!({"mesh": elsewhere, "parts": {"source": "single"}});
        std::fs::write(&json, manifest.to_string()).unwrap();
        assert!(dexgrasp_mesh::load_object(&toml, &LoadOptions::default()).is_ok());
        let labels = upload.path().join("labels.json");
        let names = upload.path().join("names.json");
        std::fs::write(&labels, br#"{"0": 0}"#).unwrap();
        std::fs::write(&names, br#"{"0": "all"}"#).unwrap();
        let branches = [
            UploadedParts::default(),
            UploadedParts { single_part: Some("whole".into()), ..Default::default() },
            UploadedParts { labels: Some((labels.clone(), names.clone())), ..Default::default() },
            UploadedParts {
                labels: Some((labels, names)),
                labels_checksum: Some("00".repeat(32)),
                single_part: None,
            },
        ];
        for mesh in [&toml, &json] {
            for parts in &branches {
                let err = load_uploaded(mesh, parts, None, None, scratch.path()).unwrap_err();
                let refused = matches!(err, MeshError::NotAMesh { .. })
                    || matches!(&err, MeshError::Manifest { message, .. }
                        if message.contains("must name a mesh file"));
                assert!(refused, "{}: {parts:?}: {err}", mesh.display());
            }
        }
        // Nor does a folder stand for its manifest then (the object-mesh download reads stored
        // meshes with the same option).
        std::fs::copy(&toml, upload.path().join("object.toml")).unwrap();
        let opts = LoadOptions { mesh_only: true, ..LoadOptions::default() };
        assert!(dexgrasp_mesh::load_object(upload.path(), &LoadOptions::default()).is_ok());
        assert!(matches!(
            dexgrasp_mesh::load_object(upload.path(), &opts),
            Err(MeshError::NotAMesh { .. })
        ));
    }
}
