//! PLY (ASCII or binary), read with `ply-rs-bw`: `vertex` x/y/z and `face` vertex index lists.
//! One part unless labels are given.

use std::path::Path;

use nalgebra::Point3;
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{Property, PropertyAccess, PropertyAccessResult};

use super::{Soup, SINGLE_PART_NAME};
use crate::MeshError;

pub(crate) fn parse(path: &Path, bytes: &[u8], mut soup: Soup) -> Result<Soup, MeshError> {
    let err = |message: String| MeshError::Parse {
        path: path.to_path_buf(),
        format: "PLY".to_string(),
        message,
    };
    // The header first: the element counts it states are checked against the limits before any
    // element is read, and each element is read into a type that keeps only what the mesh needs
    // (the crate's generic element, a map of named properties, costs ~450 bytes per vertex).
    let mut reader = Reader::new(std::io::Cursor::new(bytes));
    let header =
        Parser::<Vertex>::new().read_header(&mut reader).map_err(|e| err(e.to_string()))?;
    let vertex_def =
        header.elements.get("vertex").ok_or_else(|| err("no `vertex` element".into()))?;
    let face_def = header.elements.get("face").ok_or_else(|| err("no `face` element".into()))?;
    soup.limits.check_vertices(vertex_def.count)?;
    // Fan triangulation makes at least one face of each polygon.
    soup.limits.check_faces(face_def.count)?;
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for (name, def) in &header.elements {
        match name.as_str() {
            "vertex" => {
                vertices = Parser::<Vertex>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(|e| err(e.to_string()))?
            }
            "face" => {
                faces = Parser::<Face>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(|e| err(e.to_string()))?
            }
            // Elements are stored one after the other: once both are read, the rest is not.
            _ if !vertices.is_empty() && !faces.is_empty() => break,
            _ => {
                // Elements before them are read past (nothing of them is kept), within the
                // same bounds so that a stated count cannot make the loop endless.
                soup.limits.check_faces(def.count)?;
                Parser::<Skipped>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(|e| err(e.to_string()))?;
            }
        }
    }
    let g = soup.group(SINGLE_PART_NAME)?;
    for (i, v) in vertices.iter().enumerate() {
        let mut xyz = [0.0; 3];
        for ((c, value), key) in xyz.iter_mut().zip(v.xyz).zip(["x", "y", "z"]) {
            *c = value.ok_or_else(|| err(format!("vertex {i} has no numeric `{key}`")))?;
        }
        soup.push_vertex(Point3::from(xyz))?;
    }
    for (i, f) in faces.iter().enumerate() {
        let list = f
            .indices
            .as_deref()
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
            soup.push_face([list[0] as u64, list[k] as u64, list[k + 1] as u64], g)?;
        }
    }
    Ok(soup)
}

/// A `vertex` element as read: its coordinates, `None` where missing or not a number.
#[derive(Default)]
struct Vertex {
    xyz: [Option<f64>; 3],
}

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        let axis = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return PropertyAccessResult::Ignored,
        };
        self.xyz[axis] = scalar(&property);
        PropertyAccessResult::Set
    }
}

/// A `face` element as read: its corner list (`vertex_indices`, or `vertex_index` as some
/// writers name it), `None` where missing or not an integer list.
#[derive(Default)]
struct Face {
    indices: Option<Vec<i64>>,
}

impl PropertyAccess for Face {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        match name {
            "vertex_indices" => self.indices = index_list(&property),
            "vertex_index" if self.indices.is_none() => self.indices = index_list(&property),
            _ => return PropertyAccessResult::Ignored,
        }
        PropertyAccessResult::Set
    }
}

/// An element of another kind, read past and dropped.
struct Skipped;

impl PropertyAccess for Skipped {
    fn new() -> Self {
        Skipped
    }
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
