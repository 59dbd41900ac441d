//! Per-face part labels in SAMesh's format, and the face-order checksum that guards them.
//!
//! Labels: a JSON object mapping every face index (as a string) to an integer label,
//! `{"0": 3, "1": 3, ...}`. It may also carry the checksum of the face order it was made for
//! under the key [`CHECKSUM_KEY`]. Names: a JSON object mapping labels to part names,
//! `{"3": "handle", ...}`. Parts are numbered by ascending label; labels sharing a name share a
//! part.

use std::collections::BTreeMap;
use std::path::Path;

use sha2::{Digest, Sha256};

use super::{read_file, Soup};
use crate::MeshError;

/// Key of the optional face-order checksum inside a labels file.
pub const CHECKSUM_KEY: &str = "face_order_sha256";

/// SHA-256 (hex) of the face index buffer as little-endian `u32` triples, in face order.
pub(crate) fn face_order_checksum(faces: &[[u64; 3]]) -> String {
    let mut hasher = Sha256::new();
    for face in faces {
        for &i in face {
            hasher.update((i as u32).to_le_bytes());
        }
    }
    hex::encode(hasher.finalize())
}

pub(crate) fn apply(
    soup: &mut Soup,
    labels_path: &Path,
    names_path: &Path,
    manifest_checksum: Option<&str>,
    actual_checksum: &str,
) -> Result<(), MeshError> {
    let bad =
        |path: &Path, message: String| MeshError::Labels { path: path.to_path_buf(), message };
    let labels_json: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(&read_file(labels_path)?)
            .map_err(|e| bad(labels_path, format!("not a JSON object: {e}")))?;
    let names_json: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(&read_file(names_path)?)
            .map_err(|e| bad(names_path, format!("not a JSON object: {e}")))?;

    let mut file_checksum = None;
    let mut labels: Vec<Option<i64>> = vec![None; soup.faces.len()];
    let mut count = 0usize;
    for (key, value) in &labels_json {
        if key == CHECKSUM_KEY {
            file_checksum = Some(
                value
                    .as_str()
                    .ok_or_else(|| bad(labels_path, format!("`{CHECKSUM_KEY}` must be a string")))?
                    .to_string(),
            );
            continue;
        }
        let face: usize = key
            .parse()
            .map_err(|_| bad(labels_path, format!("key {key:?} is not a face index")))?;
        let label = value
            .as_i64()
            .ok_or_else(|| bad(labels_path, format!("label of face {face} is not an integer")))?;
        count += 1;
        if let Some(slot) = labels.get_mut(face) {
            *slot = Some(label);
        }
    }
    for expected in [manifest_checksum, file_checksum.as_deref()].into_iter().flatten() {
        if !expected.eq_ignore_ascii_case(actual_checksum) {
            return Err(MeshError::LabelChecksumMismatch {
                expected: expected.to_string(),
                actual: actual_checksum.to_string(),
            });
        }
    }
    if count != soup.faces.len() {
        return Err(MeshError::LabelCountMismatch { labels: count, faces: soup.faces.len() });
    }
    if let Some(missing) = labels.iter().position(Option::is_none) {
        return Err(bad(labels_path, format!("face {missing} has no label")));
    }

    let mut names: BTreeMap<i64, String> = BTreeMap::new();
    for (key, value) in &names_json {
        let label: i64 = key
            .parse()
            .map_err(|_| bad(names_path, format!("key {key:?} is not an integer label")))?;
        let name = value
            .as_str()
            .ok_or_else(|| bad(names_path, format!("name of label {label} is not a string")))?;
        if name.trim().is_empty() {
            return Err(bad(names_path, format!("label {label} has an empty name")));
        }
        names.insert(label, name.to_string());
    }
    soup.set_group_names(Vec::new());
    let mut label_to_group = BTreeMap::new();
    for (label, name) in &names {
        label_to_group.insert(*label, soup.group(name)?);
    }
    let mut used = vec![false; soup.group_names.len()];
    for (face, label) in labels.iter().enumerate() {
        let label = label.unwrap_or_default();
        let group = *label_to_group.get(&label).ok_or_else(|| {
            bad(names_path, format!("label {label} (face {face}) has no part name"))
        })?;
        soup.face_groups[face] = group;
        used[group as usize] = true;
    }
    if let Some(empty) = used.iter().position(|u| !u) {
        return Err(MeshError::EmptyPart { name: soup.group_names[empty].clone() });
    }
    Ok(())
}
