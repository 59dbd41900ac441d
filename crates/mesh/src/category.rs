//! Part categories and principal directions by the four rules of DexVLG (appendix, "Aligning
//! initial palm poses"), applied in this order:
//!
//! 1. **lid-like**: at least [`LID_MIN_CORNERS`] of the part's box corners lie inside one other
//!    part's box, and it is *not* the case that the 4 corners at one end of the part's longest
//!    axis lie inside a single other box (that is a shaft plugged into its host, like a hammer
//!    handle into the head). Principal direction: the part-box axis along which the lid sits on
//!    its host, pointing away from the host (the end of that axis whose corners are *not* inside
//!    the host's box). When no single axis separates the inside corners (all 8 inside), the box
//!    axis most aligned with host-centre → lid-centre is used, pointing towards the lid.
//! 2. **disk-like**: second-shortest extent ≥ [`DISK_ASPECT`] × shortest, and no corner inside any
//!    other part's box. Principal direction: the shortest axis (the disk's normal).
//! 3. **L-shaped**: some corner section of the part's box does not intersect the part's surface.
//!    A corner section is the sub-box at one of the 8 corners spanning [`CORNER_FRACTION`] of
//!    the extent along each axis (the paper leaves the size open; 0.175 lies between two
//!    analytic limits: a round shaft hits all its corner sections for f > 0.146, a semicircular
//!    handle leaves its outer ones empty for f < 0.2). Principal direction: the
//!    longest axis.
//! 4. **shaft-like** otherwise. Principal direction: the longest axis.
//!
//! "Inside a box" is strict: a corner within [`INSIDE_MARGIN`] m of the box's faces is outside,
//! so parts that merely touch are not nested.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::{Cuboid, Triangle};

use crate::{Obb, PartCategory};

/// Corners inside another part's box needed for lid-like.
pub const LID_MIN_CORNERS: usize = 4;
/// Aspect ratio (second-shortest / shortest extent) from which a part is disk-like.
pub const DISK_ASPECT: f64 = 3.0;
/// Size of a corner section, as a fraction of the box extent along each axis.
pub const CORNER_FRACTION: f64 = 0.175;
/// A corner closer than this to a box's faces does not count as inside it, m.
pub const INSIDE_MARGIN: f64 = 1e-6;

/// The geometry of one part that classification needs.
pub struct PartGeometry<'a> {
    /// The part's oriented bounding box.
    pub obb: &'a Obb,
    /// The part's triangles.
    pub triangles: Vec<[Point3<f64>; 3]>,
}

/// Classifies every part; returns `(category, unit principal direction)` per part.
pub fn classify(parts: &[PartGeometry]) -> Vec<(PartCategory, Vector3<f64>)> {
    (0..parts.len()).map(|i| classify_one(parts, i)).collect()
}

fn corners_inside(corners: &[Point3<f64>; 8], host: &Obb) -> Vec<usize> {
    (0..8).filter(|&k| host.contains(&corners[k], INSIDE_MARGIN)).collect()
}

fn classify_one(parts: &[PartGeometry], i: usize) -> (PartCategory, Vector3<f64>) {
    let obb = parts[i].obb;
    let corners = obb.corners();
    let inside_per_host: Vec<(usize, Vec<usize>)> = (0..parts.len())
        .filter(|&j| j != i)
        .map(|j| (j, corners_inside(&corners, parts[j].obb)))
        .collect();
    let any_inside = inside_per_host.iter().any(|(_, c)| !c.is_empty());

    // Rule 1: lid-like.
    let end_plugged = inside_per_host.iter().any(|(_, c)| {
        // Corner k is at the +end of axis 0 when bit 0 is set.
        let plus = (0..8).filter(|k| k & 1 == 1).all(|k| c.contains(&k));
        let minus = (0..8).filter(|k| k & 1 == 0).all(|k| c.contains(&k));
        plus || minus
    });
    let host = inside_per_host
        .iter()
        .filter(|(_, c)| c.len() >= LID_MIN_CORNERS)
        .max_by_key(|(j, c)| (c.len(), usize::MAX - j));
    if let (Some((j, inside)), false) = (host, end_plugged) {
        return (PartCategory::LidLike, lid_direction(obb, parts[*j].obb, inside));
    }

    // Rule 2: disk-like.
    if obb.extents[1] >= DISK_ASPECT * obb.extents[2] && !any_inside {
        return (PartCategory::DiskLike, obb.axes[2]);
    }

    // Rule 3: L-shaped.
    if (0..8).any(|k| !corner_section_hit(obb, k, &parts[i].triangles)) {
        return (PartCategory::LShaped, obb.axes[0]);
    }

    // Rule 4: shaft-like.
    (PartCategory::ShaftLike, obb.axes[0])
}

/// The axis along which the lid sits on its host, pointing away from the host.
fn lid_direction(lid: &Obb, host: &Obb, inside: &[usize]) -> Vector3<f64> {
    // Prefer the shortest axis (a lid sits on its flat side), then the others.
    for a in [2usize, 1, 0] {
        let bit = 1 << a;
        let all_plus = inside.iter().all(|k| k & bit != 0);
        let all_minus = inside.iter().all(|k| k & bit == 0);
        if all_plus {
            return -lid.axes[a];
        }
        if all_minus {
            return lid.axes[a];
        }
    }
    let towards = lid.center - host.center;
    let a = (0..3)
        .max_by(|&x, &y| {
            lid.axes[x].dot(&towards).abs().total_cmp(&lid.axes[y].dot(&towards).abs())
        })
        .unwrap_or(2);
    if lid.axes[a].dot(&towards) < 0.0 {
        -lid.axes[a]
    } else {
        lid.axes[a]
    }
}

/// Whether any triangle intersects corner section `k` of the box.
fn corner_section_hit(obb: &Obb, k: usize, triangles: &[[Point3<f64>; 3]]) -> bool {
    let half_section = obb.extents * (0.5 * CORNER_FRACTION);
    // Centre of the section in box coordinates.
    let mut centre_local = Vector3::zeros();
    for a in 0..3 {
        let s = if k & (1 << a) != 0 { 1.0 } else { -1.0 };
        centre_local[a] = s * (0.5 * obb.extents[a] - half_section[a]);
    }
    let section = Cuboid::new(half_section);
    let to_local = |p: &Point3<f64>| Point3::from(obb.local(p) - centre_local);
    triangles.iter().any(|t| {
        let local = t.map(|p| to_local(&p));
        // Cheap rejection by the triangle's bounding box in section coordinates.
        let lo = local[0].coords.inf(&local[1].coords).inf(&local[2].coords);
        let hi = local[0].coords.sup(&local[1].coords).sup(&local[2].coords);
        if (0..3).any(|a| lo[a] > half_section[a] || hi[a] < -half_section[a]) {
            return false;
        }
        let tri = Triangle::new(local[0], local[1], local[2]);
        let identity = Isometry3::from_parts(Translation3::identity(), UnitQuaternion::identity());
        parry3d_f64::query::intersection_test(&identity, &section, &identity, &tri).unwrap_or(true)
    })
}
