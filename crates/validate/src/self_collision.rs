//! Self-penetration: the deepest overlap between the exact shapes of non-adjacent links, from
//! parry's exact contact queries (GJK/EPA for convex pairs, closed forms for balls and capsules).

use nalgebra::Isometry3;

use crate::hand_spec::HandSpec;

/// Deepest penetration between any two non-adjacent links, metres (0 when none overlap).
pub(crate) fn max_self_penetration(hand: &HandSpec, link_in_object: &[Isometry3<f64>]) -> f64 {
    let mut deepest: f64 = 0.0;
    let n = hand.links.len();
    for a in 0..n {
        for b in (a + 1)..n {
            if !hand.is_adjacent(a, b) {
                deepest = deepest.max(pair_depth(hand, link_in_object, a, b));
            }
        }
    }
    deepest
}

/// Deepest overlap between the shapes of links `a` and `b`, metres (0 when apart). Shape pairs
/// whose bounding spheres are apart are skipped.
fn pair_depth(hand: &HandSpec, link_in_object: &[Isometry3<f64>], a: usize, b: usize) -> f64 {
    let mut deepest: f64 = 0.0;
    for shape_a in &hand.links[a].shapes {
        let pose_a = link_in_object[a] * shape_a.shape_in_link;
        let sphere_a = shape_a.shape.compute_local_bounding_sphere();
        let centre_a = pose_a * sphere_a.center();
        for shape_b in &hand.links[b].shapes {
            let pose_b = link_in_object[b] * shape_b.shape_in_link;
            let sphere_b = shape_b.shape.compute_local_bounding_sphere();
            let centre_b = pose_b * sphere_b.center();
            if (centre_a - centre_b).norm() > sphere_a.radius() + sphere_b.radius() {
                continue;
            }
            // Supported shapes (see `samples::is_supported`) are all convex, which parry's
            // dispatcher handles; an unsupported pair would count as no overlap.
            if let Ok(Some(contact)) = parry3d_f64::query::contact(
                &pose_a,
                shape_a.shape.as_ref(),
                &pose_b,
                shape_b.shape.as_ref(),
                0.0,
            ) {
                deepest = deepest.max(-contact.dist);
            }
        }
    }
    deepest
}

/// Non-adjacent link pairs `(a, b)`, `a < b`, whose exact shapes overlap at these poses.
pub(crate) fn overlapping_pairs(
    hand: &HandSpec,
    link_in_object: &[Isometry3<f64>],
) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    let n = hand.links.len();
    for a in 0..n {
        for b in (a + 1)..n {
            if !hand.is_adjacent(a, b) && pair_depth(hand, link_in_object, a, b) > 0.0 {
                pairs.push((a, b));
            }
        }
    }
    pairs
}
