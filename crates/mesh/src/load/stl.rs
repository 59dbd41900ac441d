//! STL (binary or ASCII), read with `stl_io`: one part unless labels are given.

use std::path::Path;

use nalgebra::Point3;

use super::{Soup, SINGLE_PART_NAME};
use crate::MeshError;

pub(crate) fn parse(path: &Path, bytes: &[u8], mut soup: Soup) -> Result<Soup, MeshError> {
    // A binary STL states its triangle count (which the format check matched to the size):
    // refuse it over the limit before reading. An ASCII STL's text is larger than its mesh.
    if bytes.len() >= 84 {
        let count = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]);
        if 84 + 50 * u64::from(count) == bytes.len() as u64 {
            soup.limits.check_faces(count as usize)?;
        }
    }
    let mut cursor = std::io::Cursor::new(bytes);
    let mesh = stl_io::read_stl(&mut cursor).map_err(|e| MeshError::Parse {
        path: path.to_path_buf(),
        format: "STL".to_string(),
        message: e.to_string(),
    })?;
    let g = soup.group(SINGLE_PART_NAME)?;
    for v in &mesh.vertices {
        soup.push_vertex(Point3::new(f64::from(v.0[0]), f64::from(v.0[1]), f64::from(v.0[2])))?;
    }
    for face in &mesh.faces {
        let [a, b, c] = face.vertices;
        soup.push_face([a as u64, b as u64, c as u64], g)?;
    }
    Ok(soup)
}
