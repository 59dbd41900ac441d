//! Loading an object: a mesh file or an object manifest, plus optional per-face labels.
//!
//! The format is sniffed from the file's content. A file whose content is a known format other
//! than the one its extension names is refused with [`MeshError::FormatMismatch`] (rather than
//! loaded as what it is): a mislabelled file usually means a mix-up upstream, and part labels made
//! for one file must not be applied to another. Files with an extension dexgrasp does not know
//! are loaded as whatever their content is.

mod clean;
mod gltf_file;
mod labels;
mod manifest;
mod obj;
mod ply;
mod sniff;
mod stl;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::{MeshError, RawMesh, Repair};
pub use manifest::{object_manifest_in, Manifest, PartSource, OBJECT_MANIFESTS};
pub use sniff::Format;

/// Options for [`load_object`].
#[derive(Clone, Debug, PartialEq)]
pub struct LoadOptions {
    /// Refuse meshes with more vertices than this.
    pub max_vertices: usize,
    /// Refuse meshes with more faces than this (default 2 000 000, enough for Objaverse assets).
    pub max_faces: usize,
    /// Refuse meshes with more parts than this (default 256; SAMesh segmentations of the
    /// DexGraspNet 3.0 objects have a handful). Preparation keeps `samples_per_part` surface
    /// samples of every part and the pipeline schedules synthesis per part, so a CAD export with
    /// a group per face would otherwise cost memory and jobs by the million.
    pub max_parts: usize,
    /// Per-face labels in SAMesh's format (overrides the part source of the file or manifest).
    pub labels: Option<PathBuf>,
    /// Map from label to part name; required with `labels`.
    pub part_names: Option<PathBuf>,
    /// Object category used in captions (overrides the manifest; default: the file stem).
    pub category: Option<String>,
    /// Real size of the object as its bounding-box diagonal, m (overrides the manifest).
    pub real_size: Option<f64>,
    /// Read nothing but the file given, which must be a mesh: an object manifest or folder is
    /// refused ([`MeshError::NotAMesh`]), and so is a glTF buffer outside the file (GLB blobs
    /// and `data:` URIs are read). For files from elsewhere (uploads), since a manifest may name
    /// any path on this machine as its mesh or labels, and a glTF buffer URI any file.
    pub mesh_only: bool,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            max_vertices: 2_000_000,
            max_faces: 2_000_000,
            max_parts: 256,
            labels: None,
            part_names: None,
            category: None,
            real_size: None,
            mesh_only: false,
        }
    }
}

/// A loaded, validated and safely repaired object, still in the file's own frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LoadedObject {
    /// Object category used in captions (e.g. `mug`).
    pub category: String,
    /// The mesh with its parts, in the file's frame and units (metres).
    pub mesh: RawMesh,
    /// Real size as a bounding-box diagonal, m, if known.
    pub real_size: Option<f64>,
    /// SHA-256 (hex) of the input face index buffer (little-endian `u32` triples in file order,
    /// before any repair): the face order per-face labels must have been made for.
    pub label_checksum: Option<String>,
    /// Repairs applied while loading.
    pub repairs: Vec<Repair>,
}

impl LoadedObject {
    /// An object built in code rather than read from a file (the bundled examples, tests):
    /// no real size, no label checksum, no repairs.
    pub fn in_memory(category: &str, mesh: RawMesh) -> Self {
        Self {
            category: category.to_owned(),
            mesh,
            real_size: None,
            label_checksum: None,
            repairs: Vec::new(),
        }
    }
}

/// The size limits of [`LoadOptions`] that the parsers check as they read, so that a file over
/// them is refused before its mesh is built, whatever its format makes that cost (a PLY vertex
/// costs its reader more memory than its 12 bytes, an OBJ polygon's every further corner is a
/// triangle, a glTF mesh is read again for every node that uses it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Limits {
    pub max_vertices: usize,
    pub max_faces: usize,
    pub max_parts: usize,
}

impl Limits {
    fn of(opts: &LoadOptions) -> Self {
        Self {
            max_vertices: opts.max_vertices,
            max_faces: opts.max_faces,
            max_parts: opts.max_parts,
        }
    }

    /// Distinct group names a file may declare. Parts are counted (against `max_parts`) only
    /// once the part source is applied, since a file of many groups may be loaded as one part;
    /// names are capped at `max_faces`, which no file with a use for its names exceeds, so that
    /// their memory stays bounded too (beyond it the file is refused as having too many parts).
    fn max_group_names(&self) -> usize {
        self.max_faces.max(self.max_parts).max(1)
    }

    /// `count` vertices are within the limit.
    pub fn check_vertices(&self, count: usize) -> Result<(), MeshError> {
        if count > self.max_vertices {
            return Err(MeshError::TooLarge { what: "vertices", count, limit: self.max_vertices });
        }
        Ok(())
    }

    /// `count` faces are within the limit.
    pub fn check_faces(&self, count: usize) -> Result<(), MeshError> {
        if count > self.max_faces {
            return Err(MeshError::TooLarge { what: "faces", count, limit: self.max_faces });
        }
        Ok(())
    }
}

impl Default for Limits {
    fn default() -> Self {
        Self::of(&LoadOptions::default())
    }
}

/// A mesh as parsed, before validation: indices unchecked, one group index per face. The
/// parsers add to it through [`Soup::push_vertex`], [`Soup::push_face`] and [`Soup::group`],
/// which hold it to its [`Limits`].
#[derive(Debug, Default)]
pub(crate) struct Soup {
    pub vertices: Vec<Point3<f64>>,
    pub faces: Vec<[u64; 3]>,
    pub face_groups: Vec<u32>,
    pub group_names: Vec<String>,
    /// `group_names` by name (a file may declare groups by the million).
    group_index: HashMap<String, u32>,
    pub limits: Limits,
}

impl Soup {
    /// An empty soup held to `limits`.
    pub fn new(limits: Limits) -> Self {
        Self { limits, ..Self::default() }
    }

    /// Adds a vertex (an error once there would be more than the limit).
    pub fn push_vertex(&mut self, vertex: Point3<f64>) -> Result<(), MeshError> {
        self.limits.check_vertices(self.vertices.len() + 1)?;
        self.vertices.push(vertex);
        Ok(())
    }

    /// Adds a face of group `group` (an error once there would be more than the limit).
    pub fn push_face(&mut self, face: [u64; 3], group: u32) -> Result<(), MeshError> {
        self.limits.check_faces(self.faces.len() + 1)?;
        self.faces.push(face);
        self.face_groups.push(group);
        Ok(())
    }

    /// Index of the group called `name`, created if new.
    pub fn group(&mut self, name: &str) -> Result<u32, MeshError> {
        if let Some(&i) = self.group_index.get(name) {
            return Ok(i);
        }
        if self.group_names.len() >= self.limits.max_group_names() {
            let (count, limit) = (self.group_names.len() + 1, self.limits.max_parts);
            return Err(MeshError::TooManyParts { count, limit });
        }
        let i = self.group_names.len() as u32;
        self.group_names.push(name.to_string());
        self.group_index.insert(name.to_string(), i);
        Ok(i)
    }

    /// Replaces the group names (faces keep their indices).
    pub fn set_group_names(&mut self, names: Vec<String>) {
        self.group_index.clear();
        for (i, name) in names.iter().enumerate() {
            self.group_index.entry(name.clone()).or_insert(i as u32);
        }
        self.group_names = names;
    }
}

/// Largest file the loader reads, bytes (4 GiB): far above any mesh within the default vertex
/// and face limits (2 000 000 faces are ~100 MB of binary STL or ~150 MB of OBJ text), it keeps
/// a stray path from being read into memory whole.
pub const MAX_FILE_BYTES: u64 = 4 << 30;

/// Name of the single part of a mesh that has no part structure.
pub const SINGLE_PART_NAME: &str = "body";

/// Loads an object from a mesh file (OBJ, STL, PLY, glTF, GLB), an object manifest (JSON/TOML)
/// or an object folder (one holding a manifest named in [`OBJECT_MANIFESTS`]).
///
/// The result is validated (finite coordinates, indices in range, size limits, no empty part) and
/// safely repaired (exact duplicate vertices merged, degenerate faces dropped), every repair listed
/// in [`LoadedObject::repairs`].
pub fn load_object(path: &Path, opts: &LoadOptions) -> Result<LoadedObject, MeshError> {
    if path.is_dir() {
        return match object_manifest_in(path) {
            Some(_) if opts.mesh_only => Err(MeshError::NotAMesh { path: path.to_path_buf() }),
            Some(manifest) => load_object(&manifest, opts),
            None => Err(MeshError::NotAnObjectFolder { path: path.to_path_buf() }),
        };
    }
    let bytes = read_file(path)?;
    let format = sniff::check_format(path, &bytes)?;
    if opts.mesh_only && matches!(format, Format::Json | Format::Toml) {
        return Err(MeshError::NotAMesh { path: path.to_path_buf() });
    }
    let (mesh_path, mesh_bytes, mesh_format, source, mut category, mut real_size) =
        if let Some(m) = manifest::parse(path, &bytes, format)? {
            let mesh_path = m.mesh_path(path);
            let mesh_bytes = read_file(&mesh_path)?;
            let mesh_format = sniff::check_format(&mesh_path, &mesh_bytes)?;
            if matches!(mesh_format, Format::Json | Format::Toml) {
                return Err(MeshError::Manifest {
                    path: path.to_path_buf(),
                    message: format!("`mesh` must name a mesh file, not {}", mesh_path.display()),
                });
            }
            let source = m.part_source(path);
            (mesh_path, mesh_bytes, mesh_format, source, m.category, m.real_size)
        } else {
            (path.to_path_buf(), bytes, format, PartSource::Groups, None, None)
        };
    if let Some(c) = &opts.category {
        category = Some(c.clone());
    }
    if opts.real_size.is_some() {
        real_size = opts.real_size;
    }
    if let Some(size) = real_size {
        if !(size.is_finite() && size > 0.0) {
            return Err(MeshError::Manifest {
                path: path.to_path_buf(),
                message: format!("real size must be a positive length in metres, got {size}"),
            });
        }
    }
    let source = match (&opts.labels, &opts.part_names) {
        (Some(labels), Some(names)) => {
            PartSource::Labels { labels: labels.clone(), names: names.clone(), checksum: None }
        }
        (None, None) => source,
        _ => return Err(MeshError::LabelsWithoutNames),
    };

    let mut soup =
        parse_mesh(&mesh_path, &mesh_bytes, mesh_format, Limits::of(opts), !opts.mesh_only)?;
    clean::validate(&soup)?;
    let checksum = labels::face_order_checksum(&soup.faces);
    match &source {
        PartSource::Groups => {}
        PartSource::Single { name } => {
            soup.set_group_names(vec![name.clone()]);
            soup.face_groups.iter_mut().for_each(|g| *g = 0);
        }
        PartSource::Labels { labels: labels_path, names, checksum: stored } => {
            labels::apply(&mut soup, labels_path, names, stored.as_deref(), &checksum)?
        }
    }
    if soup.group_names.is_empty() {
        soup.set_group_names(vec![SINGLE_PART_NAME.to_string()]);
    }
    if soup.group_names.len() > opts.max_parts {
        return Err(MeshError::TooManyParts {
            count: soup.group_names.len(),
            limit: opts.max_parts,
        });
    }
    let (mesh, repairs) = clean::clean(soup)?;
    let category = category.unwrap_or_else(|| {
        mesh_path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "object".to_string())
    });
    tracing::debug!(
        path = %path.display(),
        vertices = mesh.vertices.len(),
        faces = mesh.faces.len(),
        parts = mesh.part_names.len(),
        "loaded object"
    );
    Ok(LoadedObject { category, mesh, real_size, label_checksum: Some(checksum), repairs })
}

/// `external_files`: whether a glTF may read buffers from files beside it (or anywhere its
/// URIs point).
fn parse_mesh(
    path: &Path,
    bytes: &[u8],
    format: Format,
    limits: Limits,
    external_files: bool,
) -> Result<Soup, MeshError> {
    let soup = Soup::new(limits);
    match format {
        Format::Obj => obj::parse(path, bytes, soup),
        Format::Stl => stl::parse(path, bytes, soup),
        Format::Ply => ply::parse(path, bytes, soup),
        Format::Gltf | Format::Glb => gltf_file::parse(path, bytes, soup, external_files),
        Format::Json | Format::Toml => {
            Err(MeshError::UnrecognisedFormat { path: path.to_path_buf() })
        }
    }
}

/// Reads a whole file, mapping "missing" and "empty" to their own errors.
/// Only regular files of at most [`MAX_FILE_BYTES`] are read: a device, pipe or socket (say
/// `/dev/zero`) could be read without end.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, MeshError> {
    let io = |source: std::io::Error| {
        if source.kind() == std::io::ErrorKind::NotFound {
            MeshError::NotFound { path: path.to_path_buf() }
        } else {
            MeshError::Io { path: path.to_path_buf(), error: source }
        }
    };
    let metadata = std::fs::metadata(path).map_err(io)?;
    if !metadata.is_file() {
        return Err(MeshError::NotAFile { path: path.to_path_buf() });
    }
    if metadata.len() > MAX_FILE_BYTES {
        return Err(MeshError::FileTooLarge {
            path: path.to_path_buf(),
            bytes: metadata.len(),
            limit: MAX_FILE_BYTES,
        });
    }
    let bytes = std::fs::read(path).map_err(io)?;
    if bytes.is_empty() {
        return Err(MeshError::EmptyFile { path: path.to_path_buf() });
    }
    Ok(bytes)
}
