//! STL (binary or ASCII), read with `stl_io`: one part unless labels are given.

use std::path::Path;

use nalgebra::Point3;

use super::{Soup, SINGLE_PART_NAME};
use crate::MeshError;

pub(crate) fn parse(path: &Path, bytes: &[u8]) -> Result<Soup, MeshError> {
    let mut cursor = std::io::Cursor::new(bytes);
    let mesh = stl_io::read_stl(&mut cursor).map_err(|e| MeshError::Parse {
        path: path.to_path_buf(),
        format: "STL".to_string(),
        message: e.to_string(),
    })?;
    let mut soup = Soup::default();
    let g = soup.group(SINGLE_PART_NAME);
    soup.vertices = mesh
        .vertices
        .iter()
        .map(|v| Point3::new(f64::from(v.0[0]), f64::from(v.0[1]), f64::from(v.0[2])))
        .collect();
    for face in &mesh.faces {
        let [a, b, c] = face.vertices;
        soup.faces.push([a as u64, b as u64, c as u64]);
        soup.face_groups.push(g);
    }
    Ok(soup)
}
