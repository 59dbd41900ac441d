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

impl LinkProximity {
    /// What a link with no sample within `near` of the object measures.
    fn nothing_within(near: f64) -> Self {
        Self {
            depth: 0.0,
            distance: f64::INFINITY,
            contact: None,
            target_distance: near,
            other_distance: near,
        }
    }
}

/// Measures one link whose samples are `shapes`, at pose `link_in_object`. Distances beyond
/// `near` (metres) are not resolved: a shape whose bounding sphere is farther is skipped, since
/// the 1-Lipschitz signed distance cannot drop below `sdf(centre) − radius` inside it.
///
/// Each sample costs one closest-point query, which gives its signed distance, its nearest part
/// and its distance to that part. The distance to the target part or to the other parts that
/// the closest point does not give is only queried when it could still lower the link's
/// minimum: a cluster's distance to a part bounds its samples' from below (distance to a set is
/// 1-Lipschitz), so a sample whose bound is not below the minimum so far cannot change it. The
/// result is the same as querying every distance of every near sample.
pub(crate) fn measure_link(
    object: &dyn ObjectGeometry,
    target_part: usize,
    shapes: &[ShapeSamples],
    link_in_object: &Isometry3<f64>,
    near: f64,
) -> LinkProximity {
    let mut result = LinkProximity::nothing_within(near);
    let mut closest: Option<SurfaceHit> = None;
    for shape in shapes {
        let shape_in_object = link_in_object * shape.shape_in_link;
        let centre = shape_in_object * shape.bounding_centre;
        if object.signed_distance(&centre) - shape.bounding_radius > near {
            continue;
        }
        for cluster in &shape.clusters {
            let cluster_centre = shape_in_object * cluster.centre;
            if object.signed_distance(&cluster_centre) - cluster.radius - shape.radius > near {
                continue;
            }
            // Lower bounds of this cluster's (target, other) distances less the sample radius,
            // computed once a sample needs one.
            let mut bounds: Option<(f64, f64)> = None;
            let mut bounds_of = || {
                *bounds.get_or_insert_with(|| {
                    let slack = cluster.radius + shape.radius + BOUND_MARGIN;
                    let target = object.distance_to_part(&cluster_centre, target_part);
                    (
                        target - slack,
                        other_parts_distance(object, target_part, &cluster_centre) - slack,
                    )
                })
            };
            for local in &shape.points[cluster.start..cluster.end] {
                let point = shape_in_object * local;
                let hit = object.closest_surface_point(&point);
                let surface_distance = hit.signed_distance - shape.radius;
                result.depth = result.depth.max(-surface_distance);
                if surface_distance < result.distance {
                    result.distance = surface_distance;
                    closest = Some(hit);
                }
                if surface_distance >= near {
                    continue;
                }
                // The nearest part's distance comes with the hit; the other one is queried only
                // when it could lower its minimum.
                let nearest = hit.signed_distance.abs() - shape.radius;
                if hit.part == target_part {
                    result.target_distance = result.target_distance.min(nearest);
                    if bounds_of().1 < result.other_distance {
                        let other = other_parts_distance(object, target_part, &point);
                        result.other_distance = result.other_distance.min(other - shape.radius);
                    }
                } else {
                    result.other_distance = result.other_distance.min(nearest);
                    if bounds_of().0 < result.target_distance {
                        let target = object.distance_to_part(&point, target_part);
                        result.target_distance = result.target_distance.min(target - shape.radius);
                    }
                }
            }
        }
    }
    if result.distance < near {
        result.contact = closest;
    }
    result
}

/// Taken off the clusters' distance bounds, metres: far above the rounding error of the
/// distances, far below anything measured.
const BOUND_MARGIN: f64 = 1e-9;

/// Unsigned distance from `point` to the nearest part other than `target_part` (infinite when
/// there is none).
fn other_parts_distance(
    object: &dyn ObjectGeometry,
    target_part: usize,
    point: &Point3<f64>,
) -> f64 {
    (0..object.part_count())
        .filter(|&k| k != target_part)
        .map(|k| object.distance_to_part(point, k))
        .fold(f64::INFINITY, f64::min)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::holding_scene;
    use crate::samples::sample_link;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    /// The definition [`measure_link`] must agree with: every distance of every near sample
    /// queried, and the contact looked up again.
    fn every_query(
        object: &dyn ObjectGeometry,
        target_part: usize,
        shapes: &[ShapeSamples],
        link_in_object: &Isometry3<f64>,
        near: f64,
    ) -> LinkProximity {
        let mut result = LinkProximity::nothing_within(near);
        let mut closest_point = None;
        for shape in shapes {
            let shape_in_object = link_in_object * shape.shape_in_link;
            for cluster in &shape.clusters {
                let centre = shape_in_object * cluster.centre;
                if object.signed_distance(&centre) - cluster.radius - shape.radius > near {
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
                    let target = object.distance_to_part(&point, target_part);
                    let other = other_parts_distance(object, target_part, &point);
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

    #[test]
    fn skipping_distances_that_cannot_lower_a_minimum_changes_no_result() {
        let (object, hand, palm) = holding_scene();
        let near = 0.01;
        let mut compared = 0;
        let mut both_parts_near = 0;
        for link in &hand.links {
            let samples = sample_link(&link.shapes, 1e-3);
            // Poses sweeping the link across the box's faces, its edge and the part boundary
            // (z = −5 cm), inside and out.
            for (i, dz) in [-0.11, -0.09, -0.07, -0.05, 0.0, 0.04].into_iter().enumerate() {
                for dx in [-0.045, -0.03, -0.02, 0.0, 0.025] {
                    let turn = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.3 * i as f64);
                    let pose = Translation3::new(dx, 0.005, dz) * turn * palm;
                    for target in 0..2 {
                        let fast = measure_link(&object, target, &samples, &pose, near);
                        let slow = every_query(&object, target, &samples, &pose, near);
                        assert_eq!(fast.depth, slow.depth);
                        assert_eq!(fast.distance, slow.distance);
                        assert_eq!(fast.contact, slow.contact);
                        assert_eq!(
                            fast.target_distance, slow.target_distance,
                            "{dx} {dz} {target}"
                        );
                        assert_eq!(fast.other_distance, slow.other_distance, "{dx} {dz} {target}");
                        compared += 1;
                        both_parts_near +=
                            usize::from(slow.target_distance < near && slow.other_distance < near);
                    }
                }
            }
        }
        assert!(compared >= 60, "{compared}");
        // The sweep reaches links near both parts at once, where the skipped queries matter.
        assert!(both_parts_near > 0, "no pose came near both parts");
    }
}
