//! How closely each link's sphere cover fits its exact collision shapes.

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::HandModel;

/// Fit of one link's sphere cover to its exact shapes, measured by sampling.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LinkCoverReport {
    /// Link name.
    pub link: String,
    /// Number of exact collision shapes.
    pub shapes: usize,
    /// Number of covering spheres.
    pub spheres: usize,
    /// Largest distance (m) from a point on a sphere's surface to the union of the exact
    /// shapes: how far the cover reaches out beyond the link at worst.
    pub max_excess: f64,
    /// Mean of that distance over the sphere-surface samples that lie outside the shapes (m).
    pub mean_excess: f64,
    /// Volume of the union of spheres divided by the volume of the union of shapes (grid
    /// estimate), ≥ 1 for a cover.
    pub volume_ratio: f64,
    /// Grid samples inside a shape but outside every sphere (0 for a cover).
    pub uncovered_samples: usize,
    /// Grid spacing of the volume estimate (m).
    pub grid_step: f64,
}

/// Directions on the unit sphere, a Fibonacci lattice (deterministic, near-uniform).
fn fibonacci_directions(n: usize) -> Vec<Vector3<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            Vector3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}

impl HandModel {
    /// Measures, for every link with collision shapes, how much its sphere cover overestimates
    /// the exact shapes (outward excess from 256 samples per sphere surface, volume ratio on a
    /// grid of at most ~60 000 points) and checks that it covers them. Takes a fraction of a
    /// second; meant for reports and tests, not for inner loops.
    pub fn sphere_cover_report(&self) -> Vec<LinkCoverReport> {
        let directions = fibonacci_directions(256);
        let mut out = Vec::new();
        for (link, shapes) in self.shapes.iter().enumerate() {
            if shapes.is_empty() {
                continue;
            }
            let spheres: Vec<_> = self.spheres.iter().filter(|s| s.link == link).collect();
            let distance_to_shapes = |p: &Point3<f64>| {
                shapes
                    .iter()
                    .map(|s| s.shape.distance_to_point(&s.shape_in_link, p, true))
                    .fold(f64::INFINITY, f64::min)
            };
            let inside_shapes = |p: &Point3<f64>| {
                shapes.iter().any(|s| s.shape.contains_point(&s.shape_in_link, p))
            };
            let inside_spheres = |p: &Point3<f64>| {
                spheres.iter().any(|s| (p - s.center_in_link).norm_squared() <= s.radius * s.radius)
            };

            let mut max_excess: f64 = 0.0;
            let mut sum_excess = 0.0;
            let mut outside = 0usize;
            for s in &spheres {
                for d in &directions {
                    let p = s.center_in_link + d * s.radius;
                    // Only the cover's outer boundary counts: skip points inside another sphere.
                    let buried = spheres.iter().any(|o| {
                        !std::ptr::eq(*o, *s) && (p - o.center_in_link).norm() < o.radius - 1e-9
                    });
                    if buried {
                        continue;
                    }
                    let e = distance_to_shapes(&p);
                    if e > 0.0 {
                        max_excess = max_excess.max(e);
                        sum_excess += e;
                        outside += 1;
                    }
                }
            }

            let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
            let mut hi = Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
            for s in &spheres {
                let r = Vector3::repeat(s.radius);
                lo = lo.inf(&(s.center_in_link - r));
                hi = hi.sup(&(s.center_in_link + r));
            }
            let extent = hi - lo;
            let step = (extent.x * extent.y * extent.z / 60_000.0).cbrt().max(2.5e-4);
            let counts = extent.map(|e| (e / step).ceil() as usize + 1);
            let (mut in_shapes, mut in_spheres, mut uncovered) = (0usize, 0usize, 0usize);
            for i in 0..counts.x {
                for j in 0..counts.y {
                    for k in 0..counts.z {
                        let p = lo + Vector3::new(i as f64, j as f64, k as f64) * step;
                        let a = inside_shapes(&p);
                        let b = inside_spheres(&p);
                        in_shapes += a as usize;
                        in_spheres += b as usize;
                        uncovered += (a && !b) as usize;
                    }
                }
            }
            out.push(LinkCoverReport {
                link: self.links[link].name.clone(),
                shapes: shapes.len(),
                spheres: spheres.len(),
                max_excess,
                mean_excess: if outside > 0 { sum_excess / outside as f64 } else { 0.0 },
                volume_ratio: in_spheres as f64 / in_shapes.max(1) as f64,
                uncovered_samples: uncovered,
                grid_step: step,
            });
        }
        out
    }
}
