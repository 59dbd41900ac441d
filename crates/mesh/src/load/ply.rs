//! PLY (ASCII or binary), read with `ply-rs-bw`: `vertex` x/y/z and `face` vertex index lists.
//! One part unless labels are given.

use std::path::Path;

use nalgebra::Point3;
use ply_rs_bw::ply::{DefaultElement, Property};

use super::{Soup, SINGLE_PART_NAME};
use crate::MeshError;

pub(crate) fn parse(path: &Path, bytes: &[u8]) -> Result<Soup, MeshError> {
    let err = |message: String| MeshError::Parse {
        path: path.to_path_buf(),
        format: "PLY".to_string(),
        message,
    };
    let parser = ply_rs_bw::parser::Parser::<DefaultElement>::new();
    let mut reader = std::io::Cursor::new(bytes);
    let ply = parser.read_ply(&mut reader).map_err(|e| err(e.to_string()))?;
    let vertices = ply.payload.get("vertex").ok_or_else(|| err("no `vertex` element".into()))?;
    let faces = ply.payload.get("face").ok_or_else(|| err("no `face` element".into()))?;
    let mut soup = Soup::default();
    let g = soup.group(SINGLE_PART_NAME);
    for (i, v) in vertices.iter().enumerate() {
        let mut xyz = [0.0; 3];
        for (c, key) in xyz.iter_mut().zip(["x", "y", "z"]) {
            *c = v
                .get(key)
                .and_then(scalar)
                .ok_or_else(|| err(format!("vertex {i} has no numeric `{key}`")))?;
        }
        soup.vertices.push(Point3::from(xyz));
    }
    for (i, f) in faces.iter().enumerate() {
        let list = f
            .get("vertex_indices")
            .or_else(|| f.get("vertex_index"))
            .and_then(index_list)
            .ok_or_else(|| err(format!("face {i} has no `vertex_indices` list")))?;
        if list.len() < 3 {
            return Err(err(format!("face {i} has fewer than 3 corners")));
        }
        for k in 1..list.len() - 1 {
            for &index in [list[0], list[k], list[k + 1]].iter() {
                if index < 0 {
                    return Err(MeshError::IndexOutOfRange {
                        face: soup.faces.len(),
                        index: index.unsigned_abs(),
                        vertex_count: soup.vertices.len(),
                    });
                }
            }
            soup.faces.push([list[0] as u64, list[k] as u64, list[k + 1] as u64]);
            soup.face_groups.push(g);
        }
    }
    Ok(soup)
}

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Float(x) => f64::from(x),
        Property::Double(x) => x,
        Property::Char(x) => f64::from(x),
        Property::UChar(x) => f64::from(x),
        Property::Short(x) => f64::from(x),
        Property::UShort(x) => f64::from(x),
        Property::Int(x) => f64::from(x),
        Property::UInt(x) => f64::from(x),
        _ => return None,
    })
}

fn index_list(p: &Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.iter().map(|&x| i64::from(x)).collect(),
        Property::ListUChar(v) => v.iter().map(|&x| i64::from(x)).collect(),
        Property::ListShort(v) => v.iter().map(|&x| i64::from(x)).collect(),
        Property::ListUShort(v) => v.iter().map(|&x| i64::from(x)).collect(),
        Property::ListInt(v) => v.iter().map(|&x| i64::from(x)).collect(),
        Property::ListUInt(v) => v.iter().map(|&x| i64::from(x)).collect(),
        _ => return None,
    })
}
