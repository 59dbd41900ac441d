//! Collision primitives of a link: validated geometry, parry shapes, and their sphere covers.
//!
//! Every primitive is covered by spheres whose union contains it *exactly* (the radii are the
//! distance from each centre to the farthest point of the piece of the shape it is responsible
//! for), so a sphere-based penetration test never misses real penetration; the price is an
//! outward excess, bounded per link by a target in the description and measured by
//! [`crate::HandModel::sphere_cover_report`].

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::SharedShape;

use crate::LinkShape;

/// A validated collision primitive in a link frame.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Primitive {
    /// Ball of `radius` at `center`.
    Sphere { center: Point3<f64>, radius: f64 },
    /// Capsule whose segment runs along the z axis of `pose`, from `-half_length` to `half_length`.
    Capsule { pose: Isometry3<f64>, radius: f64, half_length: f64 },
    /// Cylinder along the z axis of `pose`.
    Cylinder { pose: Isometry3<f64>, radius: f64, half_length: f64 },
    /// Box with `half_extents` in the frame `pose`.
    Cuboid { pose: Isometry3<f64>, half_extents: Vector3<f64> },
    /// Convex hull of points given in the link frame.
    Hull { points: Vec<Point3<f64>> },
}

/// Largest number of spheres along one direction of one primitive.
const MAX_SPHERES_PER_AXIS: usize = 16;

impl Primitive {
    /// The exact parry shape and its pose in the link frame; `None` if a hull is degenerate.
    pub(crate) fn to_link_shape(&self) -> Option<LinkShape> {
        let (shape_in_link, shape) = match self {
            Primitive::Sphere { center, radius } => (
                Isometry3::from_parts(
                    Translation3::from(center.coords),
                    UnitQuaternion::identity(),
                ),
                SharedShape::ball(*radius),
            ),
            Primitive::Capsule { pose, radius, half_length } => {
                (*pose, SharedShape::capsule_z(*half_length, *radius))
            }
            // parry's cylinder runs along its y axis; rotating +90° about x maps y onto z.
            Primitive::Cylinder { pose, radius, half_length } => (
                pose * UnitQuaternion::from_axis_angle(
                    &Vector3::x_axis(),
                    std::f64::consts::FRAC_PI_2,
                ),
                SharedShape::cylinder(*half_length, *radius),
            ),
            Primitive::Cuboid { pose, half_extents } => {
                (*pose, SharedShape::cuboid(half_extents.x, half_extents.y, half_extents.z))
            }
            Primitive::Hull { points } => {
                (Isometry3::identity(), SharedShape::convex_hull(points)?)
            }
        };
        Some(LinkShape { shape_in_link, shape })
    }

    /// Spheres (centre in the link frame, radius) whose union contains the primitive, aiming at
    /// an outward excess of at most `excess` metres where the shape allows it.
    pub(crate) fn sphere_cover(&self, excess: f64) -> Vec<(Point3<f64>, f64)> {
        match self {
            Primitive::Sphere { center, radius } => vec![(*center, *radius)],
            Primitive::Capsule { pose, radius, half_length } => {
                capsule_cover(pose, *radius, *half_length, excess)
            }
            Primitive::Cylinder { pose, radius, half_length } => {
                cylinder_cover(pose, *radius, *half_length, excess)
            }
            Primitive::Cuboid { pose, half_extents } => cuboid_cover(pose, half_extents, excess),
            Primitive::Hull { points } => hull_cover(points, excess),
        }
    }
}

/// Capsule: `n` centres evenly spaced on the segment. A centre responsible for a slab of half
/// width `s/2` must reach the rim at distance `sqrt(r² + (s/2)²)`; the end centres also cover
/// the hemispherical caps (within `r` of them). Outward excess: `sqrt(r² + (s/2)²) - r`.
fn capsule_cover(pose: &Isometry3<f64>, r: f64, h: f64, excess: f64) -> Vec<(Point3<f64>, f64)> {
    if h <= 0.0 {
        return vec![(pose * Point3::origin(), r)];
    }
    let half_slab_max = ((r + excess).powi(2) - r * r).sqrt();
    let gaps =
        ((2.0 * h) / (2.0 * half_slab_max)).ceil().clamp(1.0, MAX_SPHERES_PER_AXIS as f64) as usize;
    let spacing = 2.0 * h / gaps as f64;
    let radius = (r * r + (spacing / 2.0).powi(2)).sqrt();
    (0..=gaps)
        .map(|i| {
            let z = -h + spacing * i as f64;
            (pose * Point3::new(0.0, 0.0, z), radius)
        })
        .collect()
}

/// Cylinder: `n` equal slabs along the axis, one centre per slab on the axis, radius
/// `sqrt(r² + (w/2)²)` for slab width `w`. The outward excess is the larger of the radial
/// `R - r` and the axial `R - w/2` at the end faces; `n` is the smallest meeting `excess`, or
/// else the one with the least excess.
fn cylinder_cover(pose: &Isometry3<f64>, r: f64, h: f64, excess: f64) -> Vec<(Point3<f64>, f64)> {
    let excess_of = |n: usize| {
        let w = 2.0 * h / n as f64;
        let radius = (r * r + (w / 2.0).powi(2)).sqrt();
        (radius - r).max(radius - w / 2.0)
    };
    let mut best = 1;
    for n in 1..=MAX_SPHERES_PER_AXIS {
        if excess_of(n) <= excess {
            best = n;
            break;
        }
        if excess_of(n) < excess_of(best) {
            best = n;
        }
    }
    let w = 2.0 * h / best as f64;
    let radius = (r * r + (w / 2.0).powi(2)).sqrt();
    (0..best)
        .map(|i| {
            let z = -h + w * (i as f64 + 0.5);
            (pose * Point3::new(0.0, 0.0, z), radius)
        })
        .collect()
}

/// Box: one layer of centres on the mid-plane normal to the thinnest axis, on a grid of
/// `n_a × n_b` equal cells over the other two axes. Each sphere reaches its cell's corners:
/// `R = sqrt(a² + b² + t²)` for cell half sizes `a`, `b` and box half thickness `t`. The grid
/// is the smallest whose excess over the two large faces, `R - t`, meets `excess`. Beyond the
/// narrow side faces the boundary spheres reach out further (`R - a`, at least about `0.4 t`
/// however fine the grid): a single layer cannot do better there, and those faces are small
/// and mostly buried in neighbouring shapes.
fn cuboid_cover(
    pose: &Isometry3<f64>,
    half: &Vector3<f64>,
    excess: f64,
) -> Vec<(Point3<f64>, f64)> {
    // Thinnest axis first, then the two others.
    let mut axes = [0usize, 1, 2];
    axes.sort_by(|&i, &j| half[i].total_cmp(&half[j]));
    let (thin, a_axis, b_axis) = (axes[0], axes[1], axes[2]);
    let t = half[thin];
    let face_excess = |na: usize, nb: usize| {
        let a = half[a_axis] / na as f64;
        let b = half[b_axis] / nb as f64;
        (a * a + b * b + t * t).sqrt() - t
    };
    let mut best = (MAX_SPHERES_PER_AXIS, MAX_SPHERES_PER_AXIS);
    for na in 1..=MAX_SPHERES_PER_AXIS {
        for nb in 1..=MAX_SPHERES_PER_AXIS {
            let fits = face_excess(na, nb) <= excess;
            let fewer = na * nb < best.0 * best.1
                || (na * nb == best.0 * best.1
                    && face_excess(na, nb) < face_excess(best.0, best.1));
            if fits && fewer {
                best = (na, nb);
            }
        }
    }
    let (na, nb) = best;
    let a = half[a_axis] / na as f64;
    let b = half[b_axis] / nb as f64;
    let radius = (a * a + b * b + t * t).sqrt();
    let mut out = Vec::with_capacity(na * nb);
    for i in 0..na {
        for j in 0..nb {
            let mut c = Vector3::zeros();
            c[a_axis] = -half[a_axis] + a * (2 * i + 1) as f64;
            c[b_axis] = -half[b_axis] + b * (2 * j + 1) as f64;
            out.push((pose * Point3::from(c), radius));
        }
    }
    out
}

/// Convex hull: equal slabs along the hull's longest bounding-box axis, one sphere per slab,
/// centred on the bounding box of the hull's part inside the slab, with the exact distance to
/// that part's farthest point as radius. The clipped part is the convex hull of the points
/// inside the slab and of the intersections of point-to-point segments with the slab planes (a
/// superset of its vertices, all inside the hull by convexity). The slab width follows `excess`
/// for the hull's smallest half-extent; a tapering end (a fingertip dome) is overestimated more,
/// as [`crate::HandModel::sphere_cover_report`] shows.
fn hull_cover(points: &[Point3<f64>], excess: f64) -> Vec<(Point3<f64>, f64)> {
    let (lo, hi) = bounds(points);
    let half = (hi - lo) / 2.0;
    let long = half.imax();
    let t = half.min();
    let half_slab_max = ((t + excess).powi(2) - t * t).sqrt();
    let n = ((2.0 * half[long]) / (2.0 * half_slab_max))
        .ceil()
        .clamp(1.0, MAX_SPHERES_PER_AXIS as f64) as usize;
    let w = 2.0 * half[long] / n as f64;
    (0..n)
        .map(|i| {
            let z0 = lo[long] + w * i as f64;
            let part = clipped_points(points, long, z0, z0 + w);
            let (plo, phi) = bounds(&part);
            let c = Point3::from((plo.coords + phi.coords) / 2.0);
            let radius = part.iter().map(|p| (p - c).norm()).fold(0.0, f64::max);
            (c, radius)
        })
        .collect()
}

/// Points spanning the part of the convex hull of `points` with `z0 <= p[axis] <= z1`.
fn clipped_points(points: &[Point3<f64>], axis: usize, z0: f64, z1: f64) -> Vec<Point3<f64>> {
    let tol = 1e-12;
    let mut out = Vec::new();
    for (i, p) in points.iter().enumerate() {
        if p[axis] >= z0 - tol && p[axis] <= z1 + tol {
            out.push(*p);
        }
        for q in &points[i + 1..] {
            for plane in [z0, z1] {
                let (a, b) = (p[axis] - plane, q[axis] - plane);
                if a * b < 0.0 {
                    out.push(p + (q - p) * (a / (a - b)));
                }
            }
        }
    }
    out
}

/// Axis-aligned bounds of a non-empty point set.
pub(crate) fn bounds(points: &[Point3<f64>]) -> (Point3<f64>, Point3<f64>) {
    let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut hi = Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}

/// The convex-hull points of a `slices` profile: per row `[z, half_width_x, y_min, y_max]`, the
/// octagon circumscribed about the ellipse with semi-axes `half_width_x` and
/// `(y_max - y_min) / 2` centred at `(0, (y_min + y_max) / 2, z)` (edges tangent at 0°, 45°, 90°, …;
/// vertices at `1 / cos 22.5°` of the ellipse radius), so the hull contains each elliptical
/// section, touches its extremes and over-fills it by at most 8.2 % between them.
pub(crate) fn slice_points(rows: &[[f64; 4]]) -> Vec<Point3<f64>> {
    let mut out = Vec::with_capacity(rows.len() * 8);
    let scale = 1.0 / (std::f64::consts::PI / 8.0).cos();
    for &[z, hx, y_min, y_max] in rows {
        let cy = (y_min + y_max) / 2.0;
        let hy = (y_max - y_min) / 2.0 * scale;
        let hx = hx * scale;
        for k in 0..8 {
            let angle = std::f64::consts::PI / 8.0 + k as f64 * std::f64::consts::FRAC_PI_4;
            out.push(Point3::new(hx * angle.cos(), cy + hy * angle.sin(), z));
        }
    }
    out
}
