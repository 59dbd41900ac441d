//! Wavefront OBJ: `v` and `f` records, `g`/`o` groups as parts.
//!
//! A small reader of our own rather than a general OBJ crate: it keeps the file's vertex buffer
//! and face order exactly (per-face labels and their checksum refer to that order), reports
//! out-of-range indices with the face they occur in, and ignores materials, texture coordinates
//! and normals, which preparation does not use. Polygons are fan-triangulated in file order.

use std::path::Path;

use nalgebra::Point3;

use super::{Soup, SINGLE_PART_NAME};
use crate::MeshError;

pub(crate) fn parse(path: &Path, bytes: &[u8], mut soup: Soup) -> Result<Soup, MeshError> {
    let err = |line: usize, message: String| MeshError::Parse {
        path: path.to_path_buf(),
        format: "OBJ".to_string(),
        message: format!("line {line}: {message}"),
    };
    let text = String::from_utf8_lossy(bytes);
    let mut group: Option<u32> = None;
    for (n, raw_line) in text.lines().enumerate() {
        let line_no = n + 1;
        let line = raw_line.split('#').next().unwrap_or("").trim();
        let mut tokens = line.split_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        match keyword {
            "v" => {
                let mut xyz = [0.0; 3];
                for c in &mut xyz {
                    let tok = tokens.next().ok_or_else(|| {
                        err(line_no, "vertex with fewer than 3 coordinates".into())
                    })?;
                    *c = tok
                        .parse::<f64>()
                        .map_err(|_| err(line_no, format!("bad coordinate {tok:?}")))?;
                }
                soup.push_vertex(Point3::from(xyz))?;
            }
            "g" | "o" => {
                let name: Vec<&str> = tokens.collect();
                let name =
                    if name.is_empty() { SINGLE_PART_NAME.to_string() } else { name.join(" ") };
                group = Some(soup.group(&name)?);
            }
            "f" => {
                let count = soup.vertices.len() as i64;
                let mut corners = Vec::with_capacity(4);
                for tok in tokens {
                    let index_text = tok.split('/').next().unwrap_or("");
                    let index: i64 = index_text
                        .parse()
                        .map_err(|_| err(line_no, format!("bad face index {tok:?}")))?;
                    // OBJ indices are 1-based; negative ones count back from the last vertex.
                    let zero_based = match index {
                        i if i > 0 => i - 1,
                        i if i < 0 => count + i,
                        _ => {
                            return Err(err(
                                line_no,
                                "face index 0 (OBJ indices start at 1)".into(),
                            ))
                        }
                    };
                    if zero_based < 0 {
                        return Err(MeshError::IndexOutOfRange {
                            face: soup.faces.len(),
                            index: index.unsigned_abs(),
                            vertex_count: soup.vertices.len(),
                        });
                    }
                    corners.push(zero_based as u64);
                }
                if corners.len() < 3 {
                    return Err(err(line_no, "face with fewer than 3 corners".into()));
                }
                let g = match group {
                    Some(g) => g,
                    None => {
                        let g = soup.group(SINGLE_PART_NAME)?;
                        group = Some(g);
                        g
                    }
                };
                for k in 1..corners.len() - 1 {
                    soup.push_face([corners[0], corners[k], corners[k + 1]], g)?;
                }
            }
            _ => {}
        }
    }
    // Groups that received no face are not parts (e.g. a `g` line before a material switch).
    drop_unused_groups(&mut soup);
    Ok(soup)
}

/// Removes group names no face refers to, renumbering the rest in order of first appearance.
pub(crate) fn drop_unused_groups(soup: &mut Soup) {
    let mut used = vec![false; soup.group_names.len()];
    for &g in &soup.face_groups {
        used[g as usize] = true;
    }
    let mut remap = vec![0u32; used.len()];
    let mut names = Vec::new();
    for (i, name) in soup.group_names.iter().enumerate() {
        if used[i] {
            remap[i] = names.len() as u32;
            names.push(name.clone());
        }
    }
    soup.set_group_names(names);
    soup.face_groups.iter_mut().for_each(|g| *g = remap[*g as usize]);
}
