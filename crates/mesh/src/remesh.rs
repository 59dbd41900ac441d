//! Watertight repair of an open surface: sample the generalised winding number on a voxel grid,
//! extract its 1/2 level set with surface nets (Gibson 1998, "Constrained elastic surface
//! nets"; one vertex per sign-changing cell at the mean of its edge crossings, one quad per
//! sign-changing grid edge), and label each new face with the part of the nearest original face.
//!
//! The grid is padded by two cells of outside on every side, so the extracted surface is closed.
//! Like the paper's ManifoldPlus step, the result replaces the input as collision surface; its
//! accuracy is about one voxel (`longest side / resolution`).

use std::collections::HashMap;

use nalgebra::{Point3, Vector3};
use parry3d_f64::query::PointQueryWithLocation;
use parry3d_f64::shape::TriMesh;
use rayon::prelude::*;

use crate::winding::WindingField;
use crate::RawMesh;

/// Rebuilds `mesh` as a closed surface with `resolution` cells along its longest side.
pub fn winding_remesh(mesh: &RawMesh, resolution: usize) -> RawMesh {
    let (lo, hi) = mesh.bounds().unwrap_or((Point3::origin(), Point3::origin()));
    let longest = (hi - lo).max().max(1e-9);
    let h = longest / resolution.max(4) as f64;
    let origin = lo - Vector3::repeat(2.0 * h);
    let dims = [0, 1, 2].map(|a| (((hi[a] - lo[a]) / h).ceil() as usize) + 5);
    let field = WindingField::new(mesh);
    let node =
        |i: usize, j: usize, k: usize| origin + Vector3::new(i as f64, j as f64, k as f64) * h;
    let count = dims[0] * dims[1] * dims[2];
    // f = 1/2 − w: negative inside, like a signed distance.
    let values: Vec<f64> = (0..count)
        .into_par_iter()
        .map(|n| {
            let (i, j, k) = (n % dims[0], (n / dims[0]) % dims[1], n / (dims[0] * dims[1]));
            0.5 - field.winding_number(&node(i, j, k))
        })
        .collect();
    let idx = |i: usize, j: usize, k: usize| i + dims[0] * (j + dims[1] * k);
    let inside = |i: usize, j: usize, k: usize| values[idx(i, j, k)] < 0.0;

    // One vertex per cell with a sign change.
    let mut cell_vertex: HashMap<usize, u32> = HashMap::new();
    let mut vertices = Vec::new();
    const CORNERS: [[usize; 3]; 8] =
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]];
    const EDGES: [(usize, usize); 12] = [
        (0, 1),
        (2, 3),
        (4, 5),
        (6, 7),
        (0, 2),
        (1, 3),
        (4, 6),
        (5, 7),
        (0, 4),
        (1, 5),
        (2, 6),
        (3, 7),
    ];
    for k in 0..dims[2] - 1 {
        for j in 0..dims[1] - 1 {
            for i in 0..dims[0] - 1 {
                let vals = CORNERS.map(|c| values[idx(i + c[0], j + c[1], k + c[2])]);
                let any_in = vals.iter().any(|&v| v < 0.0);
                let any_out = vals.iter().any(|&v| v >= 0.0);
                if !(any_in && any_out) {
                    continue;
                }
                let mut sum = Vector3::zeros();
                let mut n = 0.0;
                for (a, b) in EDGES {
                    if (vals[a] < 0.0) != (vals[b] < 0.0) {
                        let t = vals[a] / (vals[a] - vals[b]);
                        let pa = Vector3::new(
                            CORNERS[a][0] as f64,
                            CORNERS[a][1] as f64,
                            CORNERS[a][2] as f64,
                        );
                        let pb = Vector3::new(
                            CORNERS[b][0] as f64,
                            CORNERS[b][1] as f64,
                            CORNERS[b][2] as f64,
                        );
                        sum += pa + (pb - pa) * t;
                        n += 1.0;
                    }
                }
                let p = node(i, j, k) + sum / n * h;
                cell_vertex.insert(idx(i, j, k), vertices.len() as u32);
                vertices.push(p);
            }
        }
    }

    // One quad per sign-changing edge, oriented so its normal points from inside to outside.
    let mut faces: Vec<[u32; 3]> = Vec::new();
    let cell = |i: usize, j: usize, k: usize| cell_vertex.get(&idx(i, j, k)).copied();
    let mut push_quad = |q: [Option<u32>; 4], flip: bool| {
        if let [Some(a), Some(b), Some(c), Some(d)] = q {
            let (a, b, c, d) = if flip { (a, d, c, b) } else { (a, b, c, d) };
            let pa = vertices[a as usize];
            let pc = vertices[c as usize];
            let pb = vertices[b as usize];
            let pd = vertices[d as usize];
            if (pa - pc).norm_squared() <= (pb - pd).norm_squared() {
                faces.push([a, b, c]);
                faces.push([a, c, d]);
            } else {
                faces.push([a, b, d]);
                faces.push([b, c, d]);
            }
        }
    };
    for k in 1..dims[2] - 1 {
        for j in 1..dims[1] - 1 {
            for i in 1..dims[0] - 1 {
                let here = inside(i, j, k);
                if i + 1 < dims[0] && here != inside(i + 1, j, k) {
                    // Around +x: (y, z) cells counter-clockwise, y × z = x.
                    push_quad(
                        [
                            cell(i, j - 1, k - 1),
                            cell(i, j, k - 1),
                            cell(i, j, k),
                            cell(i, j - 1, k),
                        ],
                        !here,
                    );
                }
                if j + 1 < dims[1] && here != inside(i, j + 1, k) {
                    // Around +y: (z, x) cells counter-clockwise, z × x = y.
                    push_quad(
                        [
                            cell(i - 1, j, k - 1),
                            cell(i - 1, j, k),
                            cell(i, j, k),
                            cell(i, j, k - 1),
                        ],
                        !here,
                    );
                }
                if k + 1 < dims[2] && here != inside(i, j, k + 1) {
                    // Around +z: (x, y) cells counter-clockwise, x × y = z.
                    push_quad(
                        [
                            cell(i - 1, j - 1, k),
                            cell(i, j - 1, k),
                            cell(i, j, k),
                            cell(i - 1, j, k),
                        ],
                        !here,
                    );
                }
            }
        }
    }
    let face_parts = transfer_labels(mesh, &vertices, &faces);
    RawMesh { vertices, faces, face_parts, part_names: mesh.part_names.clone() }
}

/// Part of each new face: the part of the original face nearest to its centroid.
fn transfer_labels(original: &RawMesh, vertices: &[Point3<f64>], faces: &[[u32; 3]]) -> Vec<u32> {
    let Ok(tm) = TriMesh::new(original.vertices.clone(), original.faces.clone()) else {
        return vec![0; faces.len()];
    };
    faces
        .par_iter()
        .map(|f| {
            let c = Point3::from(
                (vertices[f[0] as usize].coords
                    + vertices[f[1] as usize].coords
                    + vertices[f[2] as usize].coords)
                    / 3.0,
            );
            let (_, (tri, _)) = tm.project_local_point_and_get_location(&c, false);
            original.face_parts[tri as usize]
        })
        .collect()
}
