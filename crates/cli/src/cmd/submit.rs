//! `dexgrasp submit DIR|MANIFEST`: upload an object batch to the coordinator
//! (`POST /v1/batches`, multipart: the manifest, then every file it names), optionally waiting
//! for the batch to finish with a progress bar.
//!
//! What the input may be (the batch manifest format is in `docs/api.md`, object folders in
//! `docs/objects.md`):
//!
//! - a batch manifest (`*.json` with an `objects` list), or a directory holding `manifest.json`;
//!   its file names are relative to the manifest's folder;
//! - an object folder (with `object.toml` or `object.json`), or that manifest file itself;
//! - a folder of object folders, like `examples/objects/` (one object per subfolder, named by
//!   the subfolder), plus any mesh files at its top (one object per `*.obj|stl|ply|glb|gltf`,
//!   named by file stem, with `STEM.labels.json` / `STEM.parts.json` as face labels and part
//!   names when they exist).
//!
//! An object manifest's part source travels with the object: groups, face labels with their
//! checksum (`labels_checksum`), or one part (`single_part`). Objects' files are uploaded under
//! `OBJECT/FILE`, so objects with equally named files do not collide.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context as _;
use dexgrasp_mesh::{object_manifest_in, OBJECT_MANIFESTS};
use serde_json::{json, Map, Value};

use super::status::{
    check_response, fetch_batch, is_terminal, job_progress, send_unchecked, summarize, ServerArgs,
};

/// Times `submit` sends an upload again that the server refused as busy (503).
const SUBMIT_RETRIES: u32 = 30;
/// Wait before sending again when a 503 has no `Retry-After`, seconds.
const SUBMIT_RETRY_SECS: u64 = 5;

/// The upload as one `multipart/form-data` body: the manifest (JSON), then each file under its
/// upload name; and its content type.
///
/// The body is handed to the HTTP client whole rather than streamed (as `.multipart(form)`
/// would): the server answers some uploads before reading them (a wrong token, a declared size
/// over its limit, a 503 while busy), and a client streaming its body then fails with
/// "receiver is gone" instead of returning that answer. Every file is in memory already.
fn multipart_body(
    manifest: String,
    files: Vec<(String, Vec<u8>)>,
) -> anyhow::Result<(String, Vec<u8>)> {
    use reqwest::blocking::multipart::{Form, Part};
    use std::io::Read as _;

    let mut form = Form::new().part("manifest", Part::text(manifest).mime_str("application/json")?);
    for (name, bytes) in files {
        form = form.part("file", Part::bytes(bytes).file_name(name));
    }
    let content_type = format!("multipart/form-data; boundary={}", form.boundary());
    let mut body = Vec::new();
    form.into_reader().read_to_end(&mut body).context("cannot build the upload")?;
    Ok((content_type, body))
}

/// The whole seconds of a response's `Retry-After` header, if it has one.
fn retry_after(response: &reqwest::blocking::Response) -> Option<u64> {
    response.headers().get(reqwest::header::RETRY_AFTER)?.to_str().ok()?.trim().parse().ok()
}

/// Mesh file extensions a directory scan picks up.
const MESH_EXTENSIONS: [&str; 5] = ["obj", "stl", "ply", "glb", "gltf"];
/// Manifest keys of an object entry that name files to upload.
const FILE_KEYS: [&str; 3] = ["mesh", "face_labels", "part_names"];

/// Arguments of `dexgrasp submit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A batch manifest, an object folder (or its `object.toml`), or a folder of object folders.
    pub input: PathBuf,
    /// Batch name (overrides the manifest's; default: the folder's name).
    #[arg(long)]
    pub name: Option<String>,
    /// Grasp styles, comma-separated or repeated (overrides the manifest's): `--styles wrap,pinch`.
    #[arg(long = "styles", alias = "style", value_delimiter = ',')]
    pub styles: Vec<String>,
    /// Initial poses per part and style (overrides the manifest's `inits_per_part`).
    #[arg(long = "inits", alias = "initial-poses")]
    pub inits: Option<u32>,
    /// Initial poses per synthesis job (overrides the manifest's `shard_size`).
    #[arg(long)]
    pub shard_size: Option<u32>,
    /// Synthesis seed (overrides the manifest's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Scheduling priority; higher runs first (overrides the manifest's).
    #[arg(long, allow_negative_numbers = true)]
    pub priority: Option<i32>,
    /// Pipeline configuration file, TOML or JSON (`hand`, `prepare`, `synth`, `validate`
    /// sections; see docs/api.md); replaces the manifest's `config`.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Wait for the batch to finish, showing progress; exits non-zero unless it completes.
    #[arg(long)]
    pub wait: bool,
    /// Seconds between progress polls with `--wait`.
    #[arg(long, default_value_t = 2)]
    pub poll_secs: u64,
    #[command(flatten)]
    pub server: ServerArgs,
}

/// What to upload: the batch manifest and, per file name it uses, the local file.
#[derive(Debug, Default)]
struct Upload {
    manifest: Value,
    files: BTreeMap<String, PathBuf>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut upload = plan(&args.input)?;
    apply_overrides(&mut upload.manifest, &args)?;

    let manifest = serde_json::to_string(&upload.manifest)?;
    let mut files = Vec::new();
    for (name, path) in &upload.files {
        let bytes = read_upload_file(path)?;
        files.push((name.clone(), with_gltf_buffers_embedded(path, bytes)?));
    }
    let (content_type, body) = multipart_body(manifest, files)?;
    // Held once: each attempt sends a clone that shares its bytes.
    let body = bytes::Bytes::from(body);

    let client = args.server.client(true)?;
    // A busy server (503, e.g. other uploads being received) stored nothing: the upload is sent
    // again after its Retry-After, a bounded number of times.
    let mut retries = 0;
    let response = loop {
        let request = client
            .post(args.server.url("/v1/batches"))
            .header(reqwest::header::CONTENT_TYPE, &content_type)
            .body(body.clone());
        let request = args.server.authorize(request);
        let response = send_unchecked(request, "submit")?;
        if response.status() != reqwest::StatusCode::SERVICE_UNAVAILABLE
            || retries == SUBMIT_RETRIES
        {
            break response;
        }
        let wait = retry_after(&response).unwrap_or(SUBMIT_RETRY_SECS).clamp(1, 60);
        retries += 1;
        eprintln!(
            "submit: the server is busy (503); retrying in {wait} s ({retries} of {SUBMIT_RETRIES})"
        );
        std::thread::sleep(Duration::from_secs(wait));
    };
    let created: Value = check_response(response, "submit")?
        .json()
        .context("submit: the server's answer is not JSON")?;
    let id = created["id"].as_str().map(str::to_owned).unwrap_or_else(|| created["id"].to_string());
    println!("{id}");
    eprintln!(
        "submitted batch {id}: {} objects, {} jobs",
        created["objects"].as_array().map_or(0, Vec::len),
        created["jobs"]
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

/// Works out what `input` is and what to upload for it.
fn plan(input: &Path) -> anyhow::Result<Upload> {
    let folder_name = |dir: &Path| {
        std::fs::canonicalize(dir)
            .ok()
            .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "batch".into())
    };
    if input.is_dir() {
        let manifest_path = input.join("manifest.json");
        if manifest_path.is_file() {
            return batch_manifest(&manifest_path, read_json(&manifest_path)?);
        }
        if let Some(object_manifest) = object_manifest_in(input) {
            let mut upload = Upload::default();
            let object = object_entry(&object_manifest, &folder_name(input), &mut upload.files)?;
            upload.manifest = json!({ "name": folder_name(input), "objects": [object] });
            return Ok(upload);
        }
        return folder_of_objects(input, &folder_name(input));
    }
    if !input.exists() {
        anyhow::bail!(
            "{} does not exist (hint: give a batch manifest, an object folder or a folder of \
             object folders)",
            input.display()
        );
    }
    let extension = input.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let parent = input.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let is_object_manifest = match extension.as_deref() {
        Some("toml") => true,
        Some("json") => {
            let json = read_json(input)?;
            if json.get("objects").is_some() {
                return batch_manifest(input, json);
            }
            true
        }
        _ => false,
    };
    let mut upload = Upload::default();
    let object = if is_object_manifest {
        object_entry(input, &folder_name(parent), &mut upload.files)?
    } else {
        mesh_entry(input, &mut upload.files)?
    };
    let name = object["name"].as_str().unwrap_or("batch").to_owned();
    upload.manifest = json!({ "name": name, "objects": [object] });
    Ok(upload)
}

/// A batch manifest as given: its files are relative to its own folder.
fn batch_manifest(path: &Path, manifest: Value) -> anyhow::Result<Upload> {
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let objects = manifest["objects"].as_array().with_context(|| {
        format!("{}: no `objects` list (hint: see docs/api.md)", path.display())
    })?;
    let mut files = BTreeMap::new();
    for object in objects {
        for key in FILE_KEYS {
            if let Some(name) = object.get(key).and_then(Value::as_str) {
                files.insert(name.to_owned(), base.join(name));
            }
        }
    }
    Ok(Upload { manifest, files })
}

/// One object per object folder of `dir` (sorted by name), then one per mesh file at its top.
fn folder_of_objects(dir: &Path, name: &str) -> anyhow::Result<Upload> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    let mut upload = Upload::default();
    let mut objects = Vec::new();
    for path in &entries {
        if path.is_dir() {
            if let Some(manifest) = object_manifest_in(path) {
                let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
                objects.push(object_entry(
                    &manifest,
                    &name.unwrap_or_default(),
                    &mut upload.files,
                )?);
            }
        }
    }
    for path in &entries {
        let is_mesh = path.is_file()
            && path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| MESH_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()));
        if is_mesh {
            objects.push(mesh_entry(path, &mut upload.files)?);
        }
    }
    if objects.is_empty() {
        anyhow::bail!(
            "{} holds no manifest.json, no object folders (subfolders with {}) and no mesh files \
             (hint: {} are recognised; see docs/objects.md)",
            dir.display(),
            OBJECT_MANIFESTS.join(" or "),
            MESH_EXTENSIONS.join(", ")
        );
    }
    upload.manifest = json!({ "name": name, "objects": objects });
    Ok(upload)
}

/// The bytes of a file to upload. Only regular files are read, as the mesh loader reads them: a
/// pipe, device or socket in an object folder (or named by a manifest) could be read without
/// end.
fn read_upload_file(path: &Path) -> anyhow::Result<Vec<u8>> {
    let metadata =
        std::fs::metadata(path).with_context(|| format!("cannot read {}", path.display()))?;
    if !metadata.is_file() {
        anyhow::bail!(
            "{} is not a regular file (hint: a pipe, device or socket cannot be uploaded; copy \
             what it holds into a file)",
            path.display()
        );
    }
    std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))
}

/// Adds `path` to the upload under `OBJECT/FILE` (numbered if that name is taken by another
/// file) and returns the name.
fn add_file(
    files: &mut BTreeMap<String, PathBuf>,
    object: &str,
    path: &Path,
) -> anyhow::Result<String> {
    let file = path
        .file_name()
        .and_then(|n| n.to_str())
        .with_context(|| format!("{}: not a UTF-8 file name", path.display()))?;
    let object = sanitize(object);
    let mut name = format!("{object}/{file}");
    let mut n = 1;
    while files.get(&name).is_some_and(|p| p != path) {
        n += 1;
        name = format!("{object}/{n}/{file}");
    }
    files.insert(name.clone(), path.to_path_buf());
    Ok(name)
}

/// A `.gltf` file with its buffers in files (the usual `.gltf` + `.bin`) becomes one with them
/// embedded as `data:` URIs: the server reads nothing but the uploaded file (`docs/api.md`).
/// Any other file, or a `.gltf` that is not JSON (the server reports it), is returned as it is.
/// Buffer URIs are relative to the `.gltf` (percent-encoded, as glTF writes them); a `file://`
/// URI names a local path.
fn with_gltf_buffers_embedded(path: &Path, bytes: Vec<u8>) -> anyhow::Result<Vec<u8>> {
    use base64::Engine as _;
    if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("gltf")) {
        return Ok(bytes);
    }
    let Ok(mut document) = serde_json::from_slice::<Value>(&bytes) else { return Ok(bytes) };
    let Some(buffers) = document.get_mut("buffers").and_then(Value::as_array_mut) else {
        return Ok(bytes);
    };
    let folder = path.parent().unwrap_or(Path::new("."));
    let mut embedded = false;
    for (i, buffer) in buffers.iter_mut().enumerate() {
        let Some(uri) = buffer.get("uri").and_then(Value::as_str) else { continue };
        if uri.starts_with("data:") {
            continue;
        }
        let decoded =
            percent_encoding::percent_decode_str(uri.strip_prefix("file://").unwrap_or(uri))
                .decode_utf8()
                .with_context(|| format!("{}: buffer {i}'s URI is not UTF-8", path.display()))?;
        let file = folder.join(&*decoded);
        let data = read_upload_file(&file)
            .with_context(|| format!("{}: cannot read buffer {i}", path.display()))?;
        let encoded = base64::engine::general_purpose::STANDARD.encode(data);
        buffer["uri"] = json!(format!("data:application/octet-stream;base64,{encoded}"));
        embedded = true;
    }
    if !embedded {
        return Ok(bytes);
    }
    Ok(serde_json::to_vec(&document)?)
}

/// An object name as a single safe path component.
fn sanitize(name: &str) -> String {
    let cleaned: String = name
        .chars()
        .map(|c| if c.is_alphanumeric() || "-_.".contains(c) { c } else { '_' })
        .collect();
    match cleaned.trim_matches('.') {
        "" => "object".into(),
        _ => cleaned,
    }
}

/// The batch-manifest entry of an object folder's manifest (`object.toml` / `object.json`).
fn object_entry(
    manifest_path: &Path,
    name: &str,
    files: &mut BTreeMap<String, PathBuf>,
) -> anyhow::Result<Value> {
    let text = std::fs::read_to_string(manifest_path)
        .with_context(|| format!("object `{name}`: cannot read {}", manifest_path.display()))?;
    let is_json = manifest_path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let manifest: dexgrasp_mesh::Manifest = if is_json {
        serde_json::from_str(&text).map_err(anyhow::Error::from)
    } else {
        toml::from_str(&text).map_err(anyhow::Error::from)
    }
    .with_context(|| {
        format!(
            "object `{name}`: {} is not a valid object manifest (hint: see docs/objects.md)",
            manifest_path.display()
        )
    })?;
    let mut entry = Map::new();
    entry.insert("name".into(), json!(name));
    entry.insert("mesh".into(), json!(add_file(files, name, &manifest.mesh_path(manifest_path))?));
    if let Some(category) = &manifest.category {
        entry.insert("category".into(), json!(category));
    }
    if let Some(size) = manifest.real_size {
        entry.insert("real_size".into(), json!(size));
    }
    match manifest.part_source(manifest_path) {
        dexgrasp_mesh::PartSource::Groups => {}
        dexgrasp_mesh::PartSource::Single { name: part } => {
            entry.insert("single_part".into(), json!(part));
        }
        dexgrasp_mesh::PartSource::Labels { labels, names, checksum } => {
            entry.insert("face_labels".into(), json!(add_file(files, name, &labels)?));
            entry.insert("part_names".into(), json!(add_file(files, name, &names)?));
            if let Some(checksum) = checksum {
                entry.insert("labels_checksum".into(), json!(checksum));
            }
        }
    }
    Ok(Value::Object(entry))
}

/// The batch-manifest entry of a bare mesh file, named by its stem, with `STEM.labels.json` /
/// `STEM.parts.json` beside it as face labels and part names when both exist.
fn mesh_entry(mesh: &Path, files: &mut BTreeMap<String, PathBuf>) -> anyhow::Result<Value> {
    let stem = mesh
        .file_stem()
        .and_then(|n| n.to_str())
        .with_context(|| format!("{}: not a UTF-8 file name", mesh.display()))?;
    let mut entry = Map::new();
    entry.insert("name".into(), json!(stem));
    entry.insert("mesh".into(), json!(add_file(files, stem, mesh)?));
    let dir = mesh.parent().unwrap_or(Path::new("."));
    let labels = dir.join(format!("{stem}.labels.json"));
    let names = dir.join(format!("{stem}.parts.json"));
    if labels.is_file() && names.is_file() {
        entry.insert("face_labels".into(), json!(add_file(files, stem, &labels)?));
        entry.insert("part_names".into(), json!(add_file(files, stem, &names)?));
    }
    Ok(Value::Object(entry))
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

/// A pipeline configuration file (TOML or JSON, by extension) as JSON.
fn read_config(path: &Path) -> anyhow::Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let is_toml = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let value = if is_toml {
        toml::from_str::<Value>(&text).map_err(anyhow::Error::from)
    } else {
        serde_json::from_str::<Value>(&text).map_err(anyhow::Error::from)
    };
    value.with_context(|| {
        format!(
            "{} is not a valid pipeline configuration (hint: sections `hand`, `prepare`, `synth`, \
             `validate`; see docs/api.md)",
            path.display()
        )
    })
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
    for (key, value) in [
        ("inits_per_part", args.inits.map(|n| json!(n))),
        ("shard_size", args.shard_size.map(|n| json!(n))),
        ("seed", args.seed.map(|n| json!(n))),
        ("priority", args.priority.map(|n| json!(n))),
    ] {
        if let Some(value) = value {
            options.insert(key.into(), value);
        }
    }
    if let Some(path) = &args.config {
        options.insert("config".into(), read_config(path)?);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn examples() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/objects")
    }

    #[test]
    fn a_gltf_travels_with_its_buffer_files_embedded() {
        let dir = tempfile::tempdir().unwrap();
        let positions: [f32; 9] = [0., 0., 0., 1., 0., 0., 0., 1., 0.];
        let bin: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
        std::fs::write(dir.path().join("tri angle.bin"), &bin).unwrap();
        let gltf = json!({"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}],
            "nodes": [{"name": "tri", "mesh": 0}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                           "min": [0, 0, 0], "max": [1, 1, 0]}],
            "bufferViews": [{"buffer": 0, "byteLength": 36}],
            "buffers": [{"byteLength": 36, "uri": "tri%20angle.bin"}]});
        let path = dir.path().join("tri.gltf");
        std::fs::write(&path, gltf.to_string()).unwrap();
        let mesh_only = dexgrasp_mesh::LoadOptions { mesh_only: true, ..Default::default() };
        assert!(dexgrasp_mesh::load_object(&path, &mesh_only).is_err(), "as it is, refused");

        // What submit uploads loads where nothing but the file is read, as the local file does.
        let sent = with_gltf_buffers_embedded(&path, std::fs::read(&path).unwrap()).unwrap();
        let uploaded = dir.path().join("uploaded").join("mesh.gltf");
        std::fs::create_dir_all(uploaded.parent().unwrap()).unwrap();
        std::fs::write(&uploaded, &sent).unwrap();
        let local = dexgrasp_mesh::load_object(&path, &Default::default()).unwrap();
        assert_eq!(dexgrasp_mesh::load_object(&uploaded, &mesh_only).unwrap().mesh, local.mesh);

        // Other files are sent as they are; a missing buffer file is named.
        let obj = b"v 0 0 0\n".to_vec();
        assert_eq!(with_gltf_buffers_embedded(Path::new("a.obj"), obj.clone()).unwrap(), obj);
        std::fs::remove_file(dir.path().join("tri angle.bin")).unwrap();
        let err = with_gltf_buffers_embedded(&path, std::fs::read(&path).unwrap()).unwrap_err();
        assert!(format!("{err:#}").contains("tri angle.bin"), "{err:#}");
    }

    #[test]
    fn a_folder_of_object_folders_is_one_object_per_subfolder() {
        let upload = plan(&examples()).unwrap();
        assert_eq!(upload.manifest["name"], "objects");
        let names: Vec<&str> = upload.manifest["objects"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| o["name"].as_str().unwrap())
            .collect();
        assert_eq!(names, ["bottle", "hammer", "mug", "pan", "pot"]);
        let mug = &upload.manifest["objects"][2];
        assert_eq!(mug["mesh"], "mug/mug.obj");
        assert_eq!(mug["category"], "mug");
        assert_eq!(upload.files["mug/mug.obj"], examples().join("mug/mug.obj"));
        assert_eq!(upload.files.len(), 5);
    }

    #[test]
    fn an_object_folder_or_its_manifest_is_one_object() {
        for input in [examples().join("hammer"), examples().join("hammer/object.toml")] {
            let upload = plan(&input).unwrap();
            assert_eq!(upload.manifest["objects"].as_array().unwrap().len(), 1, "{input:?}");
            assert_eq!(upload.manifest["objects"][0]["name"], "hammer");
            assert_eq!(upload.manifest["objects"][0]["mesh"], "hammer/hammer.obj");
        }
    }

    #[test]
    fn part_sources_travel_with_the_object() {
        let dir = tempfile::tempdir().unwrap();
        let make = |name: &str, manifest: &str| {
            let folder = dir.path().join(name);
            std::fs::create_dir(&folder).unwrap();
            std::fs::write(folder.join("object.toml"), manifest).unwrap();
            std::fs::write(folder.join("m.obj"), "v 0 0 0\n").unwrap();
            std::fs::write(folder.join("l.json"), "{}").unwrap();
            std::fs::write(folder.join("n.json"), "{}").unwrap();
        };
        make(
            "a",
            "mesh = \"m.obj\"\nreal_size = 0.2\n[parts]\nsource = \"single\"\nname = \"all\"\n",
        );
        make(
            "b",
            "mesh = \"m.obj\"\n[parts]\nsource = \"labels\"\nlabels = \"l.json\"\nnames = \
             \"n.json\"\nchecksum = \"abc\"\n",
        );
        let upload = plan(dir.path()).unwrap();
        let objects = upload.manifest["objects"].as_array().unwrap();
        assert_eq!(objects[0]["single_part"], "all");
        assert_eq!(objects[0]["real_size"], 0.2);
        assert_eq!(objects[1]["face_labels"], "b/l.json");
        assert_eq!(objects[1]["part_names"], "b/n.json");
        assert_eq!(objects[1]["labels_checksum"], "abc");
        // Same file names in two objects stay apart.
        assert_eq!(objects[0]["mesh"], "a/m.obj");
        assert_eq!(objects[1]["mesh"], "b/m.obj");
    }

    #[test]
    fn options_override_the_manifest() {
        let dir = tempfile::tempdir().unwrap();
        let config = dir.path().join("tiny.toml");
        std::fs::write(&config, "[synth.optim]\niterations = 5\n").unwrap();
        let args = Args {
            input: examples(),
            name: Some("n".into()),
            styles: vec!["wrap".into()],
            inits: Some(4),
            shard_size: Some(2),
            seed: Some(9),
            priority: Some(-1),
            config: Some(config),
            wait: false,
            poll_secs: 1,
            server: ServerArgs { server: String::new(), token: None, timeout_secs: 1 },
        };
        let mut manifest =
            json!({"name": "x", "options": {"seed": 1, "max_attempts": 2}, "objects": []});
        apply_overrides(&mut manifest, &args).unwrap();
        assert_eq!(
            manifest["options"],
            json!({"styles": ["wrap"], "inits_per_part": 4, "shard_size": 2, "seed": 9,
                   "priority": -1, "max_attempts": 2,
                   "config": {"synth": {"optim": {"iterations": 5}}}})
        );
        assert_eq!(manifest["name"], "n");
    }
}
