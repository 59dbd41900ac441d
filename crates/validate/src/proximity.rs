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
/// `near` (metres) are not resolved: [`LinkProximity::distance`] is exact below `near` and
/// infinite otherwise, the part distances are clamped at `near`.
///
/// Every quantity is a minimum over the link's samples (the depth is minus the smallest
/// surface distance), so the link is measured by branch and bound over its sample clusters:
/// the object's signed distance is 1-Lipschitz, so a cluster whose centre has signed distance
/// `s` holds no sample nearer than `s − radius`, and distance to a part is bounded the same way.
/// Clusters are visited nearest first, and a cluster is opened only while one of its bounds is
/// still below the minimum it bounds; for a grasp that leaves the few clusters in contact and
/// those near another part. Each opened sample costs one closest-point query, which gives its
/// signed distance, its nearest part and its distance to that part; the distance to the target
/// part or to the other parts that the closest point does not give is only queried when it could
/// still lower the link's minimum. The result equals querying every distance of every sample,
/// ties included (the contact is that of the first closest sample in the link's sample order).
pub(crate) fn measure_link(
    object: &dyn ObjectGeometry,
    target_part: usize,
    shapes: &[ShapeSamples],
    link_in_object: &Isometry3<f64>,
    near: f64,
) -> LinkProximity {
    // Clusters that may hold a sample within `near`, with their centre's signed distance.
    let mut open: Vec<Candidate> = Vec::new();
    for (s, shape) in shapes.iter().enumerate() {
        let shape_in_object = link_in_object * shape.shape_in_link;
        let centre = shape_in_object * shape.bounding_centre;
        if object.signed_distance(&centre) - shape.bounding_radius > near {
            continue;
        }
        for (c, cluster) in shape.clusters.iter().enumerate() {
            let centre = shape_in_object * cluster.centre;
            let slack = cluster.radius + shape.radius;
            let signed = object.signed_distance(&centre);
            if signed - slack > near {
                continue;
            }
            open.push(Candidate {
                bound: signed - slack,
                signed,
                slack,
                centre,
                shape: s,
                cluster: c,
            });
        }
    }
    // Nearest first (ties in sample order): the minima fall fastest, so more clusters are
    // skipped.
    open.sort_by(|a, b| {
        a.bound.total_cmp(&b.bound).then(a.shape.cmp(&b.shape)).then(a.cluster.cmp(&b.cluster))
    });

    let mut result = LinkProximity::nothing_within(near);
    // The smallest surface distance below `near` so far, with its hit and sample order key.
    let mut closest: Option<(f64, SurfaceHit, (usize, usize))> = None;
    for candidate in &open {
        let shape = &shapes[candidate.shape];
        let cluster = &shape.clusters[candidate.cluster];
        let best = closest.as_ref().map_or(near, |(d, _, _)| *d);
        // A sample can lower the smallest distance (or tie it from earlier in sample order)
        // only if the cluster's bound is not above it; it can lower a part distance only if
        // its unsigned distance to the object, which bounds both, can.
        let may_lower_distance = candidate.bound <= best;
        let unsigned_bound = candidate.signed.abs() - candidate.slack;
        let may_lower_parts =
            unsigned_bound < result.target_distance || unsigned_bound < result.other_distance;
        if !may_lower_distance && !may_lower_parts {
            continue;
        }
        // Lower bounds of this cluster's (target, other) distances less the sample radius,
        // computed once a sample needs one.
        let mut bounds: Option<(f64, f64)> = None;
        let mut bounds_of = || {
            *bounds.get_or_insert_with(|| {
                let slack = candidate.slack + BOUND_MARGIN;
                let target = object.distance_to_part(&candidate.centre, target_part);
                (
                    target - slack,
                    other_parts_distance(object, target_part, &candidate.centre) - slack,
                )
            })
        };
        if !may_lower_distance {
            let (target_bound, other_bound) = bounds_of();
            if target_bound >= result.target_distance && other_bound >= result.other_distance {
                continue;
            }
        }
        let shape_in_object = link_in_object * shape.shape_in_link;
        for (i, local) in shape.points[cluster.start..cluster.end].iter().enumerate() {
            let point = shape_in_object * local;
            let hit = object.closest_surface_point(&point);
            let surface_distance = hit.signed_distance - shape.radius;
            if surface_distance >= near {
                continue;
            }
            let key = (candidate.shape, cluster.start + i);
            let closer = match &closest {
                None => true,
                Some((d, _, k)) => surface_distance < *d || (surface_distance == *d && key < *k),
            };
            if closer {
                closest = Some((surface_distance, hit, key));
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
    if let Some((distance, hit, _)) = closest {
        result.distance = distance;
        result.depth = (-distance).max(0.0);
        result.contact = Some(hit);
    }
    result
}

/// A sample cluster of [`measure_link`] that may hold a sample within `near`.
struct Candidate {
    /// Lower bound of its samples' surface distances: `signed − slack`.
    bound: f64,
    /// Signed distance of the cluster's centre.
    signed: f64,
    /// Cluster radius plus the shape's sample radius.
    slack: f64,
    /// Centre, object frame.
    centre: Point3<f64>,
    shape: usize,
    cluster: usize,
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

/// Whether every sample of a link, at pose `link_in_object`, has a surface distance of at least
/// `clearance` metres. Shapes and sample clusters whose bounding sphere is that far are skipped
/// whole (the signed distance is 1-Lipschitz), and the answer is `false` at the first sample
/// that is closer: a link in contact costs a handful of queries, a clear one the samples of the
/// clusters within `clearance`.
pub(crate) fn link_clears(
    object: &dyn ObjectGeometry,
    shapes: &[ShapeSamples],
    link_in_object: &Isometry3<f64>,
    clearance: f64,
) -> bool {
    for shape in shapes {
        let shape_in_object = link_in_object * shape.shape_in_link;
        let centre = shape_in_object * shape.bounding_centre;
        if object.signed_distance(&centre) - shape.bounding_radius >= clearance {
            continue;
        }
        for cluster in &shape.clusters {
            if object.signed_distance(&(shape_in_object * cluster.centre))
                - cluster.radius
                - shape.radius
                >= clearance
            {
                continue;
            }
            for local in &shape.points[cluster.start..cluster.end] {
                if object.signed_distance(&(shape_in_object * local)) - shape.radius < clearance {
                    return false;
                }
            }
        }
    }
    true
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
        } else {
            // Distances at or beyond `near` are not resolved.
            result.distance = f64::INFINITY;
        }
        result
    }

    #[test]
    fn the_shadow_hand_around_the_example_mug_measures_as_querying_everything() {
        // Curved surfaces, 31 convex pieces, two parts, and the Shadow hand's link shapes, at
        // palm poses on a ring around the mug's body and handle, inside and out.
        let loaded = dexgrasp_mesh::LoadedObject::in_memory("mug", dexgrasp_mesh::examples::mug());
        let object = dexgrasp_mesh::prepare(loaded, &dexgrasp_mesh::PrepareConfig::default())
            .expect("the example mug prepares");
        let model = dexgrasp_hand::HandModel::builtin("shadow_right").expect("built-in hand");
        let hand = crate::HandSpec::from_model(&model).expect("hand spec");
        let joints = model.canonical_joints(dexgrasp_hand::Style::Wrap).to_vec();
        let samples: Vec<_> = hand.links.iter().map(|l| sample_link(&l.shapes, 1e-3)).collect();
        let near = 0.01;
        let (mut compared, mut within, mut penetrating) = (0, 0, 0);
        for k in 0..12 {
            let angle = k as f64 * std::f64::consts::TAU / 12.0;
            for radius in [0.03, 0.06, 0.09] {
                let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle);
                let palm = Translation3::new(radius * angle.cos(), radius * angle.sin(), 0.0)
                    * turn
                    * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 1.2);
                let poses = hand.link_poses(&palm, &joints);
                for (link, pose) in samples.iter().zip(&poses) {
                    for target in 0..object.parts.len() {
                        let fast = measure_link(&object, target, link, pose, near);
                        let slow = every_query(&object, target, link, pose, near);
                        assert_eq!(fast.depth, slow.depth, "{k} {radius}");
                        assert_eq!(fast.distance, slow.distance, "{k} {radius}");
                        assert_eq!(fast.contact, slow.contact, "{k} {radius}");
                        assert_eq!(fast.target_distance, slow.target_distance, "{k} {radius}");
                        assert_eq!(fast.other_distance, slow.other_distance, "{k} {radius}");
                        compared += 1;
                        within += usize::from(slow.distance < near);
                        penetrating += usize::from(slow.depth > 0.0);
                    }
                }
            }
        }
        // The sweep reaches the surface from both sides.
        assert!(within > 50 && penetrating > 20, "{compared}: {within} near, {penetrating} inside");
    }

    #[test]
    fn a_link_clears_exactly_when_every_sample_is_that_far() {
        let (object, hand, palm) = holding_scene();
        let (mut clear, mut blocked) = (0, 0);
        for link in &hand.links {
            let samples = sample_link(&link.shapes, 1e-3);
            for dz in [-0.09, -0.05, 0.0, 0.04, 0.1] {
                for dx in [-0.045, -0.02, 0.0, 0.025, 0.06] {
                    let pose = Translation3::new(dx, 0.005, dz) * palm;
                    let object = &object;
                    let nearest = samples
                        .iter()
                        .flat_map(|shape| {
                            let shape_in_object = pose * shape.shape_in_link;
                            shape.points.iter().map(move |p| {
                                object.signed_distance(&(shape_in_object * p)) - shape.radius
                            })
                        })
                        .fold(f64::INFINITY, f64::min);
                    for clearance in [0.0, 0.002, 0.01, 0.03] {
                        let clears = link_clears(object, &samples, &pose, clearance);
                        assert_eq!(clears, nearest >= clearance, "{dx} {dz} {clearance}");
                        if clears {
                            clear += 1;
                        } else {
                            blocked += 1;
                        }
                    }
                }
            }
        }
        // The sweep has both answers.
        assert!(clear > 20 && blocked > 20, "{clear} clear, {blocked} blocked");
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
