//! Shapes shared by the mesh crate's test files.

use dexgrasp_mesh::shapes::sphere;
use dexgrasp_mesh::RawMesh;
use nalgebra::Point3;

/// A ball of radius `r` at the origin (one part, `ball`) with a hole cut at the top: every face
/// with a corner at or above z = 0.9 r is dropped, so the surface is not watertight.
pub fn open_ball(r: f64, rings: usize, segments: usize) -> RawMesh {
    let mut ball = sphere("ball", Point3::origin(), r, rings, segments);
    let keep: Vec<usize> =
        (0..ball.faces.len()).filter(|&f| ball.triangle(f).iter().all(|p| p.z < 0.9 * r)).collect();
    ball.faces = keep.iter().map(|&f| ball.faces[f]).collect();
    ball.face_parts = vec![0; ball.faces.len()];
    ball
}
