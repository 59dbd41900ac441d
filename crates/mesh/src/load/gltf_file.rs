//! glTF 2.0 / GLB, read with the `gltf` crate: every mesh node of the default scene is a part
//! (node name, else mesh name, else `node<i>`), with node transforms applied. Nodes sharing a
//! name share a part. Only triangle primitives are read; points and lines carry no surface.

use std::path::Path;

use gltf::accessor::{DataType, Dimensions};
use nalgebra::{Matrix4, Point3};

use super::Soup;
use crate::MeshError;

/// With `external_files` false only the file's own bytes are read: a buffer whose URI names
/// a file (relative or absolute) is an error, so a glTF from elsewhere cannot make the loader
/// read this machine's files (or `/dev/zero`, without end).
pub(crate) fn parse(
    path: &Path,
    bytes: &[u8],
    mut soup: Soup,
    external_files: bool,
) -> Result<Soup, MeshError> {
    let err = |message: String| MeshError::Parse {
        path: path.to_path_buf(),
        format: "glTF".to_string(),
        message,
    };
    let unchecked =
        gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| err(e.to_string()))?;
    let json = unchecked.document.into_json();
    check_primitive_accessors(&json).map_err(err)?;
    let gltf = gltf::Gltf {
        document: gltf::Document::from_json(json).map_err(|e| err(e.to_string()))?,
        blob: unchecked.blob,
    };
    // Without a base folder the gltf crate decodes `data:` URIs and refuses file references.
    let base = if external_files { path.parent() } else { None };
    let buffers =
        gltf::import_buffers(&gltf.document, base, gltf.blob.clone()).map_err(|e| match e {
            gltf::Error::ExternalReferenceInSliceImport => {
                err("a buffer refers to a file outside the glTF, which is not read here (hint: \
                 upload a GLB, or a glTF with its buffers embedded as data: URIs, as `dexgrasp \
                 submit` sends them)"
                    .into())
            }
            e => err(format!("cannot read buffers: {e}")),
        })?;
    let roots: Vec<gltf::Node> =
        match gltf.document.default_scene().or_else(|| gltf.document.scenes().next()) {
            Some(scene) => scene.nodes().collect(),
            None => gltf.document.nodes().collect(),
        };
    let mut stack: Vec<(gltf::Node, Matrix4<f64>)> =
        roots.into_iter().rev().map(|n| (n, Matrix4::identity())).collect();
    let mut visited = 0usize;
    while let Some((node, parent)) = stack.pop() {
        visited += 1;
        if visited > 1_000_000 {
            return Err(err("node hierarchy too deep or cyclic".into()));
        }
        let local = node.transform().matrix();
        let local = Matrix4::from_fn(|r, c| f64::from(local[c][r]));
        let node_in_root = parent * local;
        if let Some(mesh) = node.mesh() {
            let name = node
                .name()
                .or(mesh.name())
                .map(str::to_string)
                .unwrap_or_else(|| format!("node{}", node.index()));
            let group = soup.group(&name)?;
            let flips = node_in_root.fixed_view::<3, 3>(0, 0).determinant() < 0.0;
            for primitive in mesh.primitives() {
                if primitive.mode() != gltf::mesh::Mode::Triangles {
                    tracing::warn!(node = %name, mode = ?primitive.mode(), "skipping non-triangle primitive");
                    continue;
                }
                // The gltf crate reads an accessor as the type asked for, whatever its stated
                // type (and panics on indices that are not unsigned integers): check both first.
                let positions = primitive.get(&gltf::Semantic::Positions);
                if positions.as_ref().is_some_and(|a| {
                    a.data_type() != DataType::F32 || a.dimensions() != Dimensions::Vec3
                }) {
                    return Err(err(format!(
                        "mesh of node {name:?}: positions are not float VEC3"
                    )));
                }
                if primitive.indices().is_some_and(|a| {
                    !matches!(a.data_type(), DataType::U8 | DataType::U16 | DataType::U32)
                        || a.dimensions() != Dimensions::Scalar
                }) {
                    return Err(err(format!(
                        "mesh of node {name:?}: indices are not unsigned integer scalars"
                    )));
                }
                let reader = primitive.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
                let positions = reader
                    .read_positions()
                    .ok_or_else(|| err(format!("mesh of node {name:?} has no positions")))?;
                let offset = soup.vertices.len() as u64;
                for p in positions {
                    let p = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                    soup.push_vertex(node_in_root.transform_point(&p))?;
                }
                let count = soup.vertices.len() as u64 - offset;
                // Read as they come (an accessor may state more indices than its data holds,
                // sparse accessors fill the rest with zeros), held to the face limit.
                let mut indices: Box<dyn Iterator<Item = u64>> = match reader.read_indices() {
                    Some(ix) => Box::new(ix.into_u32().map(u64::from)),
                    None => Box::new(0..count),
                };
                loop {
                    let t = match (indices.next(), indices.next(), indices.next()) {
                        (Some(a), Some(b), Some(c)) => [a, b, c],
                        (None, None, None) => break,
                        _ => {
                            return Err(err(format!(
                                "mesh of node {name:?}: index count not a multiple of 3"
                            )))
                        }
                    };
                    let face = if flips {
                        [t[0] + offset, t[2] + offset, t[1] + offset]
                    } else {
                        [t[0] + offset, t[1] + offset, t[2] + offset]
                    };
                    // Indices are checked against this primitive's own vertices.
                    if let Some(&bad) = t.iter().find(|&&i| i >= count) {
                        return Err(MeshError::IndexOutOfRange {
                            face: soup.faces.len(),
                            index: bad,
                            vertex_count: count as usize,
                        });
                    }
                    soup.push_face(face, group)?;
                }
            }
        }
        for child in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((child, node_in_root));
        }
    }
    super::obj::drop_unused_groups(&mut soup);
    Ok(soup)
}

/// Refuses a primitive whose attributes, indices or morph targets name an accessor the file
/// does not have. The gltf crate's validation reads a primitive's `POSITION` accessor before it
/// checks that the accessor exists, and panics on such a file (gltf-json 1.4), so this runs
/// first.
fn check_primitive_accessors(json: &gltf::json::Root) -> Result<(), String> {
    let count = json.accessors.len();
    for (m, mesh) in json.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            let targets = primitive.targets.iter().flatten();
            let named = primitive
                .attributes
                .values()
                .chain(primitive.indices.iter())
                .chain(targets.flat_map(|t| [&t.positions, &t.normals, &t.tangents]).flatten());
            if let Some(bad) = named.map(|a| a.value()).find(|&a| a >= count) {
                return Err(format!(
                    "mesh {m}, primitive {p}: accessor {bad} does not exist (the file has {count})"
                ));
            }
        }
    }
    Ok(())
}
