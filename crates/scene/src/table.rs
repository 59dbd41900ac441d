//! Which grasps a stable pose leaves reachable: a grasp (palm pose and joints in the object's
//! frame) is table-safe in a pose when, with the object resting in that pose, every collision
//! sphere of the hand stays above the table top by at least the clearance. The spheres bulge
//! 3–4 mm past the hand's links, so a clearance of 0 keeps the links themselves a few
//! millimetres off the table.

use dexgrasp_hand::{HandModel, HandPose};
use serde::Serialize;

use crate::stable::StablePose;

/// How a grasp sits above the table in one stable pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TableClearance {
    /// Every sphere is at least the clearance above the table top.
    pub safe: bool,
    /// Height of the lowest sphere's bottom above the table top, metres (negative: below it).
    pub lowest_m: f64,
}

/// Checks `grasp` (in the object's frame) against the table of `pose`.
pub fn table_safe(
    hand: &HandModel,
    pose: &StablePose,
    grasp: &HandPose,
    clearance_m: f64,
) -> TableClearance {
    let placed = HandPose::new(pose.isometry() * grasp.palm_in_object, grasp.joints.clone());
    let kin = hand.forward_kinematics(&placed);
    let lowest_m = hand
        .collision_spheres()
        .iter()
        .map(|s| kin.point_in_world(s.link, &s.center_in_link).z - s.radius)
        .fold(f64::INFINITY, f64::min);
    TableClearance { safe: lowest_m >= clearance_m, lowest_m }
}
