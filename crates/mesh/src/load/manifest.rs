//! Object manifests (JSON or TOML): category, mesh file, part source and real size.
//! The format is documented in `docs/objects.md`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Format, SINGLE_PART_NAME};
use crate::MeshError;

/// File names of an object folder's manifest, in order of preference: a folder holding one of
/// these is an object folder, which every command that takes an object accepts in its place.
pub const OBJECT_MANIFESTS: [&str; 2] = ["object.toml", "object.json"];

/// The manifest of object folder `dir` (the first of [`OBJECT_MANIFESTS`] that is a file), or
/// `None` when `dir` is not an object folder.
pub fn object_manifest_in(dir: &Path) -> Option<PathBuf> {
    OBJECT_MANIFESTS.iter().map(|name| dir.join(name)).find(|path| path.is_file())
}

/// An object manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Object category used in captions (e.g. `mug`); default: the mesh file's stem.
    #[serde(default)]
    pub category: Option<String>,
    /// The mesh file, relative to the manifest's folder (or absolute).
    pub mesh: PathBuf,
    /// Real size of the object as its bounding-box diagonal, m.
    #[serde(default)]
    pub real_size: Option<f64>,
    /// Where the part structure comes from; default `groups`.
    #[serde(default)]
    pub parts: PartSource,
}

/// Where an object's parts come from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "source", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PartSource {
    /// The mesh's own structure: OBJ `g`/`o` groups, glTF mesh nodes; STL and PLY have one part.
    #[default]
    Groups,
    /// The whole mesh is one part with this name.
    Single {
        /// The part's name (default `body`).
        #[serde(default = "single_name")]
        name: String,
    },
    /// Per-face labels in SAMesh's format plus a label → name map.
    Labels {
        /// The labels file (relative to the manifest).
        labels: PathBuf,
        /// The names file (relative to the manifest).
        names: PathBuf,
        /// SHA-256 of the face order the labels were made for; refused if it does not match.
        #[serde(default)]
        checksum: Option<String>,
    },
}

fn single_name() -> String {
    SINGLE_PART_NAME.to_string()
}

impl Manifest {
    /// The mesh path resolved against the manifest's folder.
    pub fn mesh_path(&self, manifest_path: &Path) -> PathBuf {
        resolve(manifest_path, &self.mesh)
    }

    /// The part source with its paths resolved against the manifest's folder.
    pub fn part_source(&self, manifest_path: &Path) -> PartSource {
        match &self.parts {
            PartSource::Labels { labels, names, checksum } => PartSource::Labels {
                labels: resolve(manifest_path, labels),
                names: resolve(manifest_path, names),
                checksum: checksum.clone(),
            },
            other => other.clone(),
        }
    }
}

fn resolve(manifest_path: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        manifest_path.parent().unwrap_or(Path::new(".")).join(p)
    }
}

/// Parses a manifest if the file is one (JSON that is not glTF, or TOML).
pub(crate) fn parse(
    path: &Path,
    bytes: &[u8],
    format: Format,
) -> Result<Option<Manifest>, MeshError> {
    let bad = |message: String| MeshError::Manifest { path: path.to_path_buf(), message };
    let manifest: Manifest = match format {
        Format::Json => serde_json::from_slice(bytes).map_err(|e| bad(e.to_string()))?,
        Format::Toml => {
            let text = std::str::from_utf8(bytes).map_err(|_| bad("not UTF-8 text".into()))?;
            toml::from_str(text).map_err(|e| bad(e.message().to_string()))?
        }
        _ => return Ok(None),
    };
    Ok(Some(manifest))
}
