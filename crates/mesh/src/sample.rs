//! Area-weighted surface samples per part with outward normals, deterministic for a seed.
//!
//! Part `p` draws from its own ChaCha8 stream (`seed`, stream `p`), so a part's samples do not
//! depend on the other parts. A face is chosen with probability proportional to its area and a
//! point uniformly inside it (`√r1` barycentric rule, Osada et al. 2002, "Shape distributions",
//! §4.2).

use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{RawMesh, SurfaceSample};

/// Draws `per_part` samples on every part, grouped by part in part order.
pub fn sample_parts(mesh: &RawMesh, per_part: usize, seed: u64) -> Vec<SurfaceSample> {
    let mut out = Vec::with_capacity(per_part * mesh.part_names.len());
    for part in 0..mesh.part_names.len() {
        let faces: Vec<usize> = mesh.part_faces(part).collect();
        let mut cumulative = Vec::with_capacity(faces.len());
        let mut total = 0.0;
        for &f in &faces {
            total += mesh.face_area(f);
            cumulative.push(total);
        }
        if faces.is_empty() || total <= 0.0 {
            continue;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(part as u64);
        for _ in 0..per_part {
            let target = rng.gen::<f64>() * total;
            let k = cumulative.partition_point(|&c| c < target).min(faces.len() - 1);
            let f = faces[k];
            let [a, b, c] = mesh.triangle(f);
            let (r1, r2): (f64, f64) = (rng.gen(), rng.gen());
            let s = r1.sqrt();
            let point = Point3::from(
                a.coords * (1.0 - s) + b.coords * (s * (1.0 - r2)) + c.coords * (s * r2),
            );
            let normal = mesh.face_cross(f).normalize();
            out.push(SurfaceSample { point, normal, part: part as u32 });
        }
    }
    out
}
