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
    let faces = soup.faces.len();
    let mut file_checksum = None;
    let mut labels: Vec<Option<i64>> = vec![None; faces];
    // Faces labelled (a key given twice counts once, the last value kept, as in a JSON map),
    // plus keys beyond the mesh's faces.
    let mut count = 0usize;
    for_each_entry(&read_file(labels_path)?, labels_path, |key, value| {
        if key == CHECKSUM_KEY {
            let checksum = value
                .as_str()
                .ok_or_else(|| bad(labels_path, format!("`{CHECKSUM_KEY}` must be a string")))?;
            file_checksum = Some(checksum.to_string());
            return Ok(());
        }
        let face: usize = key
            .parse()
            .map_err(|_| bad(labels_path, format!("key {key:?} is not a face index")))?;
        let label = value
            .as_i64()
            .ok_or_else(|| bad(labels_path, format!("label of face {face} is not an integer")))?;
        match labels.get_mut(face) {
            Some(slot) => count += usize::from(slot.replace(label).is_none()),
            None => count += 1,
        }
        Ok(())
    })?;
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
    for_each_entry(&read_file(names_path)?, names_path, |key, value| {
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
        // Every named label needs a face: more names than faces cannot all have one (and the
        // names are kept, so their number stays bounded).
        if names.len() > faces {
            return Err(bad(
                names_path,
                format!("more named labels than the mesh's {faces} faces, which leaves some without a face"),
            ));
        }
        Ok(())
    })?;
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

/// Calls `entry` on each key and value of the JSON object in `bytes`, in file order, as they are
/// parsed: the object is never built, so a file costs the memory of one entry at a time (a
/// labels file for two million faces would be a map of ~200 MB). The first error `entry`
/// returns stops the parse and is returned.
fn for_each_entry(
    bytes: &[u8],
    path: &Path,
    entry: impl FnMut(&str, serde_json::Value) -> Result<(), MeshError>,
) -> Result<(), MeshError> {
    use serde::de::{DeserializeSeed, Deserializer, MapAccess, Visitor};

    struct Entries<F> {
        entry: F,
        failed: Option<MeshError>,
    }

    impl<'de, F: FnMut(&str, serde_json::Value) -> Result<(), MeshError>> Visitor<'de>
        for &mut Entries<F>
    {
        type Value = ();

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a JSON object")
        }

        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
            while let Some(key) = map.next_key::<std::borrow::Cow<'de, str>>()? {
                let value: serde_json::Value = map.next_value()?;
                if let Err(e) = (self.entry)(&key, value) {
                    self.failed = Some(e);
                    return Err(serde::de::Error::custom("stopped"));
                }
            }
            Ok(())
        }
    }

    impl<'de, F: FnMut(&str, serde_json::Value) -> Result<(), MeshError>> DeserializeSeed<'de>
        for &mut Entries<F>
    {
        type Value = ();

        fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<(), D::Error> {
            deserializer.deserialize_map(self)
        }
    }

    let mut entries = Entries { entry, failed: None };
    let mut deserializer = serde_json::Deserializer::from_slice(bytes);
    let parsed = (&mut entries).deserialize(&mut deserializer).and_then(|()| deserializer.end());
    match (parsed, entries.failed) {
        (_, Some(failed)) => Err(failed),
        (Err(e), None) => Err(MeshError::Labels {
            path: path.to_path_buf(),
            message: format!("not a JSON object: {e}"),
        }),
        (Ok(()), None) => Ok(()),
    }
}
