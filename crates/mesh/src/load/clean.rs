//! Validation (finite coordinates, indices in range) and the safe repairs: merging exact
//! duplicate vertices, dropping degenerate faces and unused vertices. Every repair is reported.

use std::collections::HashMap;

use super::Soup;
use crate::{MeshError, RawMesh, Repair};

/// A face is degenerate when its area is at most this fraction of the squared bounding-box
/// diagonal (1e-12: a 1 m object's face below 1e-12 m², i.e. 1 µm × 1 µm), or when two of its
/// corners are the same vertex.
pub const DEGENERATE_AREA_FRACTION: f64 = 1e-12;

pub(crate) fn validate(soup: &Soup) -> Result<(), MeshError> {
    if soup.faces.is_empty() || soup.vertices.is_empty() {
        return Err(MeshError::NoFaces);
    }
    for (i, v) in soup.vertices.iter().enumerate() {
        if let Some(&value) = v.coords.iter().find(|c| !c.is_finite()) {
            return Err(MeshError::NonFiniteCoordinate { vertex: i, value });
        }
    }
    if soup.vertices.len() >= u32::MAX as usize {
        return Err(MeshError::TooLarge {
            what: "vertices",
            count: soup.vertices.len(),
            limit: u32::MAX as usize - 1,
        });
    }
    let n = soup.vertices.len() as u64;
    for (f, face) in soup.faces.iter().enumerate() {
        if let Some(&index) = face.iter().find(|&&i| i >= n) {
            return Err(MeshError::IndexOutOfRange {
                face: f,
                index,
                vertex_count: soup.vertices.len(),
            });
        }
    }
    Ok(())
}

/// Key of a position for exact-duplicate detection (`-0.0` and `0.0` are the same point).
fn key(p: &nalgebra::Point3<f64>) -> [u64; 3] {
    [p.x, p.y, p.z].map(|c| if c == 0.0 { 0u64 } else { c.to_bits() })
}

pub(crate) fn clean(soup: Soup) -> Result<(RawMesh, Vec<Repair>), MeshError> {
    let mut repairs = Vec::new();

    // 1. Merge vertices with identical coordinates (first occurrence wins: deterministic).
    let mut first_of: HashMap<[u64; 3], u32> = HashMap::with_capacity(soup.vertices.len());
    let mut merged_index = Vec::with_capacity(soup.vertices.len());
    let mut unique = Vec::with_capacity(soup.vertices.len());
    for v in &soup.vertices {
        let idx = *first_of.entry(key(v)).or_insert_with(|| {
            unique.push(*v);
            (unique.len() - 1) as u32
        });
        merged_index.push(idx);
    }
    let merged = soup.vertices.len() - unique.len();
    if merged > 0 {
        repairs.push(Repair::MergedDuplicateVertices { count: merged });
    }

    // 2. Drop faces with repeated corners or (near-)zero area.
    let (lo, hi) = unique.iter().fold((unique[0], unique[0]), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    let diag = crate::raw::checked_diagonal(&lo, &hi)?;
    let min_area = DEGENERATE_AREA_FRACTION * diag * diag;
    let mut faces = Vec::with_capacity(soup.faces.len());
    let mut face_parts = Vec::with_capacity(soup.faces.len());
    for (face, &group) in soup.faces.iter().zip(&soup.face_groups) {
        let [a, b, c] = face.map(|i| merged_index[i as usize]);
        if a == b || b == c || a == c {
            continue;
        }
        let (pa, pb, pc) = (unique[a as usize], unique[b as usize], unique[c as usize]);
        if 0.5 * (pb - pa).cross(&(pc - pa)).norm() <= min_area {
            continue;
        }
        faces.push([a, b, c]);
        face_parts.push(group);
    }
    let dropped = soup.faces.len() - faces.len();
    if dropped > 0 {
        repairs.push(Repair::DroppedDegenerateFaces { count: dropped });
    }
    if faces.is_empty() {
        return Err(MeshError::NoFaces);
    }

    // 3. Drop vertices no face uses (they would distort bounds and normalisation).
    let mut new_index = vec![u32::MAX; unique.len()];
    let mut vertices = Vec::with_capacity(unique.len());
    for face in &mut faces {
        for i in face.iter_mut() {
            if new_index[*i as usize] == u32::MAX {
                new_index[*i as usize] = vertices.len() as u32;
                vertices.push(unique[*i as usize]);
            }
            *i = new_index[*i as usize];
        }
    }
    let unused = unique.len() - vertices.len();
    if unused > 0 {
        repairs.push(Repair::DroppedUnusedVertices { count: unused });
    }

    // 4. Every named part must keep at least one face.
    let mut used = vec![false; soup.group_names.len()];
    for &p in &face_parts {
        used[p as usize] = true;
    }
    if let Some(empty) = used.iter().position(|u| !u) {
        return Err(MeshError::EmptyPart { name: soup.group_names[empty].clone() });
    }
    for r in &repairs {
        tracing::info!(repair = ?r, "repaired input mesh");
    }
    Ok((RawMesh { vertices, faces, face_parts, part_names: soup.group_names }, repairs))
}
