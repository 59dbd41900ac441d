//! Per-link distances between the hand's exact shapes and the object: penetration depth, the
//! closest approach, and the distances to the target part and to every other part (for the part
//! alignment check, contacting fingers, PTA/PGA and Q1).

use nalgebra::{Isometry3, Point3};

use crate::object::{ObjectGeometry, SurfaceHit};
use crate::samples::ShapeSamples;

/// What one link's samples say about the object.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LinkProximity {
    /// Deepest penetration of the link's shapes into the object, metres (0 when outside).
    pub depth: f64,
    /// Smallest signed surface distance of the link, metres; `f64::INFINITY` when no shape came
    /// within the `near` distance (the link is farther than that).
    pub distance: f64,
    /// Closest object point to the link's closest sample (when within `near`).
    pub contact: Option<SurfaceHit>,
    /// Smallest distance of the link to the target part's surface, metres, clamped at `near`.
    pub target_distance: f64,
    /// Smallest distance of the link to any other part's surface, metres, clamped at `near`.
    pub other_distance: f64,
}

/// Measures one link whose samples are `shapes`, at pose `link_in_object`. Distances beyond
/// `near` (metres) are not resolved: a shape whose bounding sphere is farther is skipped, since
/// the 1-Lipschitz signed distance cannot drop below `sdf(centre) − radius` inside it.
pub(crate) fn measure_link(
    object: &dyn ObjectGeometry,
    target_part: usize,
    shapes: &[ShapeSamples],
    link_in_object: &Isometry3<f64>,
    near: f64,
) -> LinkProximity {
    let mut result = LinkProximity {
        depth: 0.0,
        distance: f64::INFINITY,
        contact: None,
        target_distance: near,
        other_distance: near,
    };
    let mut closest_point: Option<Point3<f64>> = None;
    for shape in shapes {
        let shape_in_object = link_in_object * shape.shape_in_link;
        let centre = shape_in_object * shape.bounding_centre;
        if object.signed_distance(&centre) - shape.bounding_radius > near {
            continue;
        }
        for cluster in &shape.clusters {
            if object.signed_distance(&(shape_in_object * cluster.centre))
                - cluster.radius
                - shape.radius
                > near
            {
                continue;
            }
            for local in &shape.points[cluster.start..cluster.end] {
                let point = shape_in_object * local;
                let surface_distance = object.signed_distance(&point) - shape.radius;
                result.depth = result.depth.max(-surface_distance);
                if surface_distance < result.distance {
                    result.distance = surface_distance;
                    closest_point = Some(point);
                }
                if surface_distance >= near {
                    continue;
                }
                let hit = object.closest_surface_point(&point);
                let (target, other) = part_distances(object, target_part, &point, &hit);
                result.target_distance = result.target_distance.min(target - shape.radius);
                result.other_distance = result.other_distance.min(other - shape.radius);
            }
        }
    }
    if result.distance < near {
        result.contact = closest_point.map(|p| object.closest_surface_point(&p));
    }
    result
}

/// Unsigned distances from `point` to the target part and to the nearest other part. The closest
/// surface point already answers one of the two.
fn part_distances(
    object: &dyn ObjectGeometry,
    target_part: usize,
    point: &Point3<f64>,
    hit: &SurfaceHit,
) -> (f64, f64) {
    let closest = hit.signed_distance.abs();
    let others = (0..object.part_count()).filter(|&k| k != target_part);
    if hit.part == target_part {
        let other = others.map(|k| object.distance_to_part(point, k)).fold(f64::INFINITY, f64::min);
        (closest, other)
    } else {
        (object.distance_to_part(point, target_part), closest)
    }
}

/// Smallest signed surface distance of a link, metres, or `cap` when every shape is provably
/// farther than `cap` (bounding-sphere test, as in [`measure_link`]).
pub(crate) fn link_distance(
    object: &dyn ObjectGeometry,
    shapes: &[ShapeSamples],
    link_in_object: &Isometry3<f64>,
    cap: f64,
) -> f64 {
    let mut distance = cap;
    for shape in shapes {
        let shape_in_object = link_in_object * shape.shape_in_link;
        let centre = shape_in_object * shape.bounding_centre;
        if object.signed_distance(&centre) - shape.bounding_radius >= distance {
            continue;
        }
        for cluster in &shape.clusters {
            if object.signed_distance(&(shape_in_object * cluster.centre))
                - cluster.radius
                - shape.radius
                >= distance
            {
                continue;
            }
            for local in &shape.points[cluster.start..cluster.end] {
                let point = shape_in_object * local;
                distance = distance.min(object.signed_distance(&point) - shape.radius);
            }
        }
    }
    distance
}
