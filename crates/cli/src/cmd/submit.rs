//! `dexgrasp submit DIR|MANIFEST`: upload an object batch to the coordinator
//! (`POST /v1/batches`, multipart: the manifest, then every file it names), optionally waiting
//! for the batch to finish with a progress bar.
//!
//! With a directory, `DIR/manifest.json` is used when present; otherwise a manifest is made from
//! the mesh files in the directory (one object per `*.obj|stl|ply|glb|gltf`, named by file stem,
//! with `STEM.labels.json` / `STEM.parts.json` attached as face labels and part names when they
//! exist). The manifest format is described in `docs/api.md`.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context as _;
use serde_json::{json, Value};

use super::status::{fetch_batch, is_terminal, job_progress, send, summarize, ServerArgs};

/// Mesh file extensions a directory scan picks up.
const MESH_EXTENSIONS: [&str; 5] = ["obj", "stl", "ply", "glb", "gltf"];
/// Manifest keys of an object entry that name files to upload.
const FILE_KEYS: [&str; 3] = ["mesh", "face_labels", "part_names"];

/// Arguments of `dexgrasp submit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A directory of objects (with or without `manifest.json`) or a manifest file.
    pub input: PathBuf,
    /// Batch name (overrides the manifest's).
    #[arg(long)]
    pub name: Option<String>,
    /// Grasp styles (overrides the manifest's), e.g. `--style wrap --style pinch`.
    #[arg(long = "style")]
    pub styles: Vec<String>,
    /// Initial poses per part and style (overrides the manifest's).
    #[arg(long)]
    pub initial_poses: Option<u32>,
    /// Synthesis seed (overrides the manifest's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Scheduling priority; higher runs first (overrides the manifest's).
    #[arg(long)]
    pub priority: Option<i32>,
    /// Wait for the batch to finish, showing progress.
    #[arg(long)]
    pub wait: bool,
    /// Seconds between progress polls with `--wait`.
    #[arg(long, default_value_t = 2)]
    pub poll_secs: u64,
    #[command(flatten)]
    pub server: ServerArgs,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (mut manifest, base) = load_manifest(&args.input)?;
    apply_overrides(&mut manifest, &args)?;
    let files = referenced_files(&manifest)?;

    let mut form = reqwest::blocking::multipart::Form::new().part(
        "manifest",
        reqwest::blocking::multipart::Part::text(serde_json::to_string(&manifest)?)
            .mime_str("application/json")?,
    );
    for name in &files {
        let path = base.join(name);
        let bytes =
            std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
        form = form
            .part("file", reqwest::blocking::multipart::Part::bytes(bytes).file_name(name.clone()));
    }

    let client = args.server.client(true)?;
    let request =
        args.server.authorize(client.post(args.server.url("/v1/batches")).multipart(form));
    let created: Value =
        send(request, "submit")?.json().context("submit: the server's answer is not JSON")?;
    let id = created["id"].as_str().map(str::to_owned).unwrap_or_else(|| created["id"].to_string());
    println!("{id}");
    eprintln!(
        "submitted batch {id}: {} objects",
        created["objects"].as_array().map_or(0, Vec::len)
    );

    if args.wait {
        let batch = wait_for(&args.server, &id, Duration::from_secs(args.poll_secs.max(1)))?;
        eprint!("{}", summarize(&batch));
        if batch["state"].as_str() != Some("completed") {
            anyhow::bail!("batch {id} ended {}", batch["state"]);
        }
    }
    Ok(())
}

/// Polls the batch until it is terminal, drawing a progress bar of finished jobs on stderr.
fn wait_for(server: &ServerArgs, id: &str, poll: Duration) -> anyhow::Result<Value> {
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} jobs {msg}",
        )
        .context("progress bar template")?,
    );
    loop {
        let batch = fetch_batch(server, id)?;
        let (finished, total) = job_progress(&batch);
        bar.set_length(total);
        bar.set_position(finished);
        bar.set_message(format!("{} grasps", batch["grasps"].as_u64().unwrap_or(0)));
        if is_terminal(&batch) {
            bar.finish();
            return Ok(batch);
        }
        std::thread::sleep(poll);
    }
}

/// Reads the manifest (or makes one from a directory); returns it with the directory its file
/// names are relative to.
fn load_manifest(input: &Path) -> anyhow::Result<(Value, PathBuf)> {
    if input.is_dir() {
        let manifest_path = input.join("manifest.json");
        if manifest_path.is_file() {
            return Ok((read_json(&manifest_path)?, input.to_path_buf()));
        }
        return Ok((manifest_from_dir(input)?, input.to_path_buf()));
    }
    let base = input.parent().map(Path::to_path_buf).unwrap_or_default();
    Ok((read_json(input)?, base))
}

fn read_json(path: &Path) -> anyhow::Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| {
        format!(
            "{} is not valid JSON (hint: see docs/api.md for the manifest format)",
            path.display()
        )
    })
}

/// One object per mesh file of `dir`, in file-name order.
fn manifest_from_dir(dir: &Path) -> anyhow::Result<Value> {
    let mut meshes: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|path| {
            path.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| MESH_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
        })
        .collect();
    meshes.sort();
    if meshes.is_empty() {
        anyhow::bail!(
            "{} holds no manifest.json and no mesh files (hint: {} are recognised)",
            dir.display(),
            MESH_EXTENSIONS.join(", ")
        );
    }
    let mut objects = Vec::new();
    for mesh in &meshes {
        let file_name = mesh.file_name().and_then(|n| n.to_str()).context("non-UTF-8 file name")?;
        let stem = mesh.file_stem().and_then(|n| n.to_str()).context("non-UTF-8 file name")?;
        let mut object = json!({ "name": stem, "mesh": file_name });
        for (key, suffix) in [("face_labels", "labels.json"), ("part_names", "parts.json")] {
            let candidate = format!("{stem}.{suffix}");
            if dir.join(&candidate).is_file() {
                object[key] = Value::String(candidate);
            }
        }
        objects.push(object);
    }
    let name = dir.file_name().and_then(|n| n.to_str()).unwrap_or("batch");
    Ok(json!({ "name": name, "objects": objects }))
}

fn apply_overrides(manifest: &mut Value, args: &Args) -> anyhow::Result<()> {
    let root = manifest.as_object_mut().context("the manifest must be a JSON object")?;
    if let Some(name) = &args.name {
        root.insert("name".into(), json!(name));
    }
    let options = root.entry("options").or_insert_with(|| json!({}));
    let options = options.as_object_mut().context("manifest `options` must be an object")?;
    if !args.styles.is_empty() {
        options.insert("styles".into(), json!(args.styles));
    }
    if let Some(n) = args.initial_poses {
        options.insert("inits_per_part".into(), json!(n));
    }
    if let Some(seed) = args.seed {
        options.insert("seed".into(), json!(seed));
    }
    if let Some(priority) = args.priority {
        options.insert("priority".into(), json!(priority));
    }
    Ok(())
}

/// The distinct file names the manifest's objects refer to, in order of first mention.
fn referenced_files(manifest: &Value) -> anyhow::Result<Vec<String>> {
    let objects = manifest["objects"]
        .as_array()
        .context("the manifest has no `objects` list (hint: see docs/api.md)")?;
    let mut files: Vec<String> = Vec::new();
    for object in objects {
        for key in FILE_KEYS {
            if let Some(name) = object.get(key).and_then(Value::as_str) {
                if !files.iter().any(|f| f == name) {
                    files.push(name.to_owned());
                }
            }
        }
    }
    Ok(files)
}
