//! Generalised winding numbers (Jacobson et al. 2013, "Robust inside-outside segmentation using
//! generalized winding numbers"): w(p) = Σ Ω_t(p) / 4π over the triangles, with Ω_t the signed
//! solid angle of triangle t seen from p (Van Oosterom & Strackee 1983). w ≈ 1 inside and ≈ 0
//! outside even when the surface has holes, which makes it the inside test for repair.
//!
//! Speed-up after Barill et al. 2018 ("Fast winding numbers for soups and clouds"), first order
//! only: triangles are grouped in Morton order into clusters (two levels); a cluster farther
//! than [`FAR_FACTOR`] × its radius is replaced by its dipole, Ω ≈ A·(c − p)/|c − p|³ with A the
//! sum of area vectors and c the area-weighted centroid.

use nalgebra::{Point3, Vector3};

use crate::RawMesh;

/// A cluster is approximated by its dipole beyond this multiple of its radius.
pub const FAR_FACTOR: f64 = 2.5;
const LEAF: usize = 32;
const BRANCH: usize = 32;

#[derive(Debug, Clone)]
struct Cluster {
    centroid: Point3<f64>,
    area_vector: Vector3<f64>,
    radius: f64,
    start: usize,
    end: usize,
}

/// A mesh prepared for fast winding-number queries.
#[derive(Debug)]
pub struct WindingField {
    triangles: Vec<[Point3<f64>; 3]>,
    leaves: Vec<Cluster>,
    branches: Vec<Cluster>,
}

fn spread_bits(mut v: u64) -> u64 {
    v &= 0x1f_ffff;
    v = (v | v << 32) & 0x1f00000000ffff;
    v = (v | v << 16) & 0x1f0000ff0000ff;
    v = (v | v << 8) & 0x100f00f00f00f00f;
    v = (v | v << 4) & 0x10c30c30c30c30c3;
    v = (v | v << 2) & 0x1249249249249249;
    v
}

fn cluster(tris: &[[Point3<f64>; 3]], start: usize, end: usize) -> Cluster {
    let mut area_vector = Vector3::zeros();
    let mut weighted = Vector3::zeros();
    let mut total = 0.0;
    for t in &tris[start..end] {
        let a = (t[1] - t[0]).cross(&(t[2] - t[0])) * 0.5;
        let w = a.norm();
        area_vector += a;
        weighted += (t[0].coords + t[1].coords + t[2].coords) / 3.0 * w;
        total += w;
    }
    let centroid = if total > 0.0 { Point3::from(weighted / total) } else { tris[start][0] };
    let radius =
        tris[start..end].iter().flatten().map(|p| (p - centroid).norm()).fold(0.0, f64::max);
    Cluster { centroid, area_vector, radius, start, end }
}

/// Signed solid angle of triangle `t` seen from `p`, sr.
fn solid_angle(t: &[Point3<f64>; 3], p: &Point3<f64>) -> f64 {
    let (a, b, c) = (t[0] - p, t[1] - p, t[2] - p);
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let num = a.dot(&b.cross(&c));
    let den = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
    2.0 * num.atan2(den)
}

fn dipole(c: &Cluster, p: &Point3<f64>) -> f64 {
    let d = c.centroid - p;
    let r = d.norm();
    c.area_vector.dot(&d) / (r * r * r)
}

impl WindingField {
    /// Prepares the field of `mesh`.
    pub fn new(mesh: &RawMesh) -> WindingField {
        let (lo, hi) = mesh.bounds().unwrap_or((Point3::origin(), Point3::origin()));
        let size = (hi - lo).sup(&Vector3::repeat(1e-12));
        let mut keyed: Vec<(u64, usize)> = (0..mesh.faces.len())
            .map(|f| {
                let [a, b, c] = mesh.triangle(f);
                let centroid = (a.coords + b.coords + c.coords) / 3.0;
                let q = (centroid - lo.coords).component_div(&size) * 2_097_151.0;
                let code = spread_bits(q.x as u64)
                    | spread_bits(q.y as u64) << 1
                    | spread_bits(q.z as u64) << 2;
                (code, f)
            })
            .collect();
        keyed.sort_unstable();
        let triangles: Vec<[Point3<f64>; 3]> =
            keyed.iter().map(|&(_, f)| mesh.triangle(f)).collect();
        let leaves: Vec<Cluster> = (0..triangles.len())
            .step_by(LEAF)
            .map(|s| cluster(&triangles, s, (s + LEAF).min(triangles.len())))
            .collect();
        let branches = (0..leaves.len())
            .step_by(BRANCH)
            .map(|s| {
                let e = (s + BRANCH).min(leaves.len());
                let mut c = cluster(&triangles, leaves[s].start, leaves[e - 1].end);
                // Branch ranges index leaves, not triangles.
                c.start = s;
                c.end = e;
                c
            })
            .collect();
        WindingField { triangles, leaves, branches }
    }

    /// Generalised winding number at `p` (≈ 1 inside, ≈ 0 outside).
    pub fn winding_number(&self, p: &Point3<f64>) -> f64 {
        let mut omega = 0.0;
        for b in &self.branches {
            if (b.centroid - p).norm() > FAR_FACTOR * b.radius {
                omega += dipole(b, p);
                continue;
            }
            for leaf in &self.leaves[b.start..b.end] {
                if (leaf.centroid - p).norm() > FAR_FACTOR * leaf.radius {
                    omega += dipole(leaf, p);
                } else {
                    omega += self.triangles[leaf.start..leaf.end]
                        .iter()
                        .map(|t| solid_angle(t, p))
                        .sum::<f64>();
                }
            }
        }
        omega / (4.0 * std::f64::consts::PI)
    }
}
