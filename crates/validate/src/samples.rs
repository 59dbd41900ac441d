//! Dense samples of the hand's exact link shapes, in each shape's own frame.
//!
//! Balls and capsules are sampled exactly as *spheres*: points on the centre (segment) with the
//! shape's radius, so the surface distance of a sphere of centre `c` and radius `r` is
//! `sdf(c) − r` — exact for a flat object surface and an upper bound on the depth otherwise (the
//! signed distance is 1-Lipschitz). Every other supported shape is sampled on its surface, on a
//! barycentric grid of its triangulation with edge spacing at most `spacing`.

use nalgebra::{Isometry3, Point3};
use parry3d_f64::shape::SharedShape;

/// Segments of the cylinder triangulation: chord error `r·(1 − cos(π/64))` ≈ 0.12 % of `r`.
const CYLINDER_SUBDIVISIONS: u32 = 64;

/// Edge of the cells that group a shape's samples into [`SampleCluster`]s, metres.
const CLUSTER_CELL: f64 = 0.008;

/// A group of neighbouring samples of one shape and a sphere holding them: a query can skip all
/// of them at once when the object's (1-Lipschitz) signed distance at the centre, less the
/// radius, is already beyond what it looks for. The palm's eight boxes carry 143 000 samples at
/// 1 mm spacing, of which a grasp only ever brings a few patches near the object.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SampleCluster {
    /// Centre of the bounding sphere, shape frame, metres.
    pub centre: Point3<f64>,
    /// Radius of the bounding sphere of the sample points (not including the shape radius).
    pub radius: f64,
    /// The cluster's samples: `points[start..end]`.
    pub start: usize,
    /// End of the range (exclusive).
    pub end: usize,
}

/// Samples of one shape: sphere centres with a common radius (zero for surface points).
#[derive(Debug, Clone)]
pub(crate) struct ShapeSamples {
    /// Pose of the shape in its link.
    pub shape_in_link: Isometry3<f64>,
    /// Sample points (sphere centres), shape frame, metres, ordered cluster by cluster.
    pub points: Vec<Point3<f64>>,
    /// Contiguous groups of `points` with bounding spheres.
    pub clusters: Vec<SampleCluster>,
    /// Radius to subtract from the signed distance of every point, metres.
    pub radius: f64,
    /// Bounding sphere of the shape in its frame: centre and radius, metres.
    pub bounding_centre: Point3<f64>,
    /// Bounding-sphere radius, metres.
    pub bounding_radius: f64,
}

/// Whether [`sample_shape`] can sample this shape.
pub(crate) fn is_supported(shape: &SharedShape) -> bool {
    shape.as_ball().is_some()
        || shape.as_capsule().is_some()
        || shape.as_cuboid().is_some()
        || shape.as_cylinder().is_some()
        || shape.as_convex_polyhedron().is_some()
}

/// Samples `shape` with the given spacing (metres). Returns `None` for unsupported shapes.
pub(crate) fn sample_shape(
    shape: &SharedShape,
    shape_in_link: Isometry3<f64>,
    spacing: f64,
) -> Option<ShapeSamples> {
    let bounding = shape.compute_local_bounding_sphere();
    let (points, radius) = if let Some(ball) = shape.as_ball() {
        (vec![Point3::origin()], ball.radius)
    } else if let Some(capsule) = shape.as_capsule() {
        let a = capsule.segment.a;
        let b = capsule.segment.b;
        let n = ((b - a).norm() / spacing).ceil().max(1.0) as usize;
        ((0..=n).map(|i| a + (b - a) * (i as f64 / n as f64)).collect(), capsule.radius)
    } else {
        let (vertices, triangles) = if let Some(cuboid) = shape.as_cuboid() {
            cuboid.to_trimesh()
        } else if let Some(cylinder) = shape.as_cylinder() {
            cylinder.to_trimesh(CYLINDER_SUBDIVISIONS)
        } else if let Some(poly) = shape.as_convex_polyhedron() {
            poly.to_trimesh()
        } else {
            return None;
        };
        (sample_triangles(&vertices, &triangles, spacing), 0.0)
    };
    let (points, clusters) = cluster(points);
    Some(ShapeSamples {
        shape_in_link,
        points,
        clusters,
        radius,
        bounding_centre: *bounding.center(),
        bounding_radius: bounding.radius(),
    })
}

/// Orders `points` by the [`CLUSTER_CELL`] grid cell they fall in (a stable sort: the order is a
/// function of the points alone) and returns one cluster per occupied cell.
fn cluster(points: Vec<Point3<f64>>) -> (Vec<Point3<f64>>, Vec<SampleCluster>) {
    let key = |p: &Point3<f64>| p.coords.map(|v| (v / CLUSTER_CELL).floor() as i64);
    let mut keyed: Vec<_> = points.into_iter().map(|p| (key(&p), p)).collect();
    keyed.sort_by_key(|a| (a.0.x, a.0.y, a.0.z));
    let mut points = Vec::with_capacity(keyed.len());
    let mut clusters = Vec::new();
    let mut start = 0;
    while start < keyed.len() {
        let mut end = start + 1;
        while end < keyed.len() && keyed[end].0 == keyed[start].0 {
            end += 1;
        }
        let members = &keyed[start..end];
        let (mut lo, mut hi) = (members[0].1, members[0].1);
        for (_, p) in members {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let centre = nalgebra::center(&lo, &hi);
        let radius = members.iter().map(|(_, p)| (p - centre).norm()).fold(0.0, f64::max);
        clusters.push(SampleCluster { centre, radius, start, end });
        points.extend(members.iter().map(|(_, p)| *p));
        start = end;
    }
    (points, clusters)
}

/// Barycentric grid on every triangle, `n = ceil(longest edge / spacing)` divisions per edge.
/// Points shared by neighbouring triangles (vertices, edges) are kept twice: harmless for a
/// maximum, and cheaper than deduplicating.
fn sample_triangles(
    vertices: &[Point3<f64>],
    triangles: &[[u32; 3]],
    spacing: f64,
) -> Vec<Point3<f64>> {
    let mut points = Vec::new();
    for tri in triangles {
        let [a, b, c] = tri.map(|i| vertices[i as usize]);
        let longest = (b - a).norm().max((c - b).norm()).max((a - c).norm());
        let n = (longest / spacing).ceil().max(1.0) as usize;
        for i in 0..=n {
            for j in 0..=(n - i) {
                let u = i as f64 / n as f64;
                let v = j as f64 / n as f64;
                points.push(a + (b - a) * u + (c - a) * v);
            }
        }
    }
    points
}

/// Samples of every shape of one link.
pub(crate) fn sample_link(shapes: &[crate::LinkShape], spacing: f64) -> Vec<ShapeSamples> {
    shapes.iter().filter_map(|s| sample_shape(&s.shape, s.shape_in_link, spacing)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuboid_samples_cover_every_face_within_spacing() {
        let shape = SharedShape::cuboid(0.01, 0.02, 0.03);
        let samples = sample_shape(&shape, Isometry3::identity(), 0.002).unwrap();
        assert_eq!(samples.radius, 0.0);
        // Every sample lies on the surface: one coordinate at its half-extent.
        for p in &samples.points {
            let on_face = (p.x.abs() - 0.01).abs() < 1e-12
                || (p.y.abs() - 0.02).abs() < 1e-12
                || (p.z.abs() - 0.03).abs() < 1e-12;
            assert!(on_face, "{p:?} is not on the box surface");
        }
        // A probe grid on the +z face is within half a diagonal step of some sample.
        for i in 0..=10 {
            for j in 0..=10 {
                let probe = Point3::new(-0.01 + 0.002 * i as f64, -0.02 + 0.004 * j as f64, 0.03);
                let nearest =
                    samples.points.iter().map(|p| (p - probe).norm()).fold(f64::MAX, f64::min);
                assert!(nearest <= 0.002 * 1.5, "probe {probe:?} is {nearest} m from samples");
            }
        }
    }

    #[test]
    fn clusters_partition_the_samples_and_bound_them() {
        for shape in [
            SharedShape::cuboid(0.03, 0.045, 0.005),
            SharedShape::cylinder(0.01, 0.012),
            SharedShape::capsule_z(0.02, 0.008),
        ] {
            let samples = sample_shape(&shape, Isometry3::identity(), 0.001).unwrap();
            let mut next = 0;
            for c in &samples.clusters {
                assert_eq!(c.start, next, "clusters are contiguous and in order");
                assert!(c.end > c.start);
                for p in &samples.points[c.start..c.end] {
                    assert!((p - c.centre).norm() <= c.radius + 1e-12);
                }
                // A cell's points fit in its diagonal.
                assert!(c.radius <= CLUSTER_CELL * 3f64.sqrt() / 2.0 + 1e-12);
                next = c.end;
            }
            assert_eq!(next, samples.points.len());
        }
    }

    #[test]
    fn capsule_is_sampled_along_its_axis() {
        let shape = SharedShape::capsule_z(0.02, 0.008);
        let samples = sample_shape(&shape, Isometry3::identity(), 0.001).unwrap();
        assert_eq!(samples.radius, 0.008);
        assert_eq!(samples.points.len(), 41);
        assert!(samples.points.iter().all(|p| p.x == 0.0 && p.y == 0.0 && p.z.abs() <= 0.02));
    }
}
