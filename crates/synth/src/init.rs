//! Part-aware initial poses (DexVLG paper, appendix "Aligning initial palm poses with part
//! geometry"), from the part's box, category and principal direction `p̂`:
//!
//! - **lid-like**: grasp points whose outward normal aligns with `p̂` (`n·p̂ ≥ align_cos`; `p̂`
//!   points away from the host part); the palm faces `−p̂` (palm plane perpendicular to `p̂`),
//!   retreated from the point along its normal, turned to one of `lid_rotations` (24) uniform
//!   angles about `p̂` (angle `k · 2π/24` with `k = index mod 24`).
//! - **disk-like**: grasp points with `|n·p̂| ≤ perpendicular_cos`; palm front facing the point
//!   (`−n`), palm "up" (the fingers' direction) along `±p̂` (the sign drawn at random, since a
//!   disk's normal has no preferred side), projected off `n`.
//! - **L-shaped**: same points; palm front facing `−n`, "up" from the grasp point towards the
//!   part's box centre (projected off `n`; `p̂` when that is degenerate).
//! - **shaft-like**: same points; palm front facing `−n`, the purlicue (the palm's thumb–little
//!   axis) along `±p̂` (sign at random: both hand orientations around a shaft are valid).
//!
//! Open choices, documented here and in [`InitConfig`]: the grasp point is drawn uniformly from
//! the part's surface samples that pass the normal test (all of the part's samples when none
//! does); the palm contact point is placed `retreat ∈ U[retreat_min, retreat_max]` from the grasp
//! point along its normal, plus, for styles whose fingertips reach further in front of the palm
//! than that, the canonical fingertips' depth (so a pinch starts with its pads near the
//! surface); the palm is shifted by `U(±sideways_jitter)` along both tangent directions and
//! rotated by `U(±rotation_jitter)` about each axis (about the palm point); the joints start at
//! the style's canonical configuration plus `U(±joint_jitter)` each, clamped to the limits.
//! With `backoff_max > 0` the palm then backs out along the grasp point's normal until the
//! hand starts clear of the object ([`back_off`], an addition to the paper).

use dexgrasp_hand::{Finger, HandModel, HandPose, Kinematics, Style};
use dexgrasp_mesh::{Part, PartCategory};
use nalgebra::{
    Isometry3, Matrix3, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3,
};
use rand::Rng;

use crate::config::InitConfig;

/// The palm's own frame, as the hand model defines it (palm link coordinates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PalmFrame {
    /// Mean of the style's palm contact points, palm frame, metres.
    pub point_in_palm: Point3<f64>,
    /// Palm front normal (out of the palm, towards a grasped object), unit.
    pub front_in_palm: Vector3<f64>,
    /// "Up": from the palm towards the finger knuckles, unit, perpendicular to `front`.
    pub up_in_palm: Vector3<f64>,
    /// `front × up`: the palm's thumb–little axis, unit.
    pub side_in_palm: Vector3<f64>,
    /// Mean depth of the style's fingertip contacts in front of the palm point in the canonical
    /// configuration, metres (along `front`).
    pub tip_depth: f64,
}

impl PalmFrame {
    /// Derives the palm frame from the style's palm contact candidates and the finger knuckles.
    pub fn new(hand: &HandModel, style: Style) -> Self {
        let contacts = hand.contact_candidates(style);
        let palm: Vec<_> = contacts.iter().filter(|c| c.finger == Finger::Palm).collect();
        let (point, front) = if palm.is_empty() {
            (Point3::origin(), -Vector3::y())
        } else {
            let mut p = Vector3::zeros();
            let mut n = Vector3::zeros();
            for c in &palm {
                p += c.point_in_link.coords;
                n += c.normal_in_link.into_inner();
            }
            (Point3::from(p / palm.len() as f64), n.normalize())
        };
        // Up: palm point → mean of the four fingers' first link origins (zero pose).
        let zero = HandPose::new(Isometry3::identity(), vec![0.0; hand.num_joints()]);
        let mut kin = Kinematics::with_sizes(hand.links().len(), hand.num_joints());
        hand.forward_kinematics_into(&zero, &mut kin);
        let mut knuckles = Vector3::zeros();
        let mut count = 0.0;
        for finger in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
            if let Some(i) = hand.links().iter().position(|l| l.finger == finger) {
                knuckles += kin.link_in_world[i].translation.vector;
                count += 1.0;
            }
        }
        let raw_up = if count > 0.0 { knuckles / count - point.coords } else { Vector3::z() };
        let up =
            (raw_up - raw_up.dot(&front) * front).try_normalize(1e-9).unwrap_or_else(Vector3::z);
        let side = front.cross(&up);
        // Canonical fingertip depth in front of the palm point.
        let canonical = HandPose::new(Isometry3::identity(), hand.canonical_joints(style).to_vec());
        hand.forward_kinematics_into(&canonical, &mut kin);
        let tips: Vec<f64> = contacts
            .iter()
            .filter(|c| c.finger != Finger::Palm)
            .map(|c| (kin.link_in_world[c.link] * c.point_in_link - point).dot(&front))
            .collect();
        let tip_depth =
            if tips.is_empty() { 0.0 } else { tips.iter().sum::<f64>() / tips.len() as f64 };
        Self {
            point_in_palm: point,
            front_in_palm: front,
            up_in_palm: up,
            side_in_palm: side,
            tip_depth,
        }
    }

    /// The palm rotation that maps the palm's (front, up, side) onto the given world directions
    /// (`front_in_object`, `up_in_object` must be orthonormal).
    fn rotation_onto(
        &self,
        front_in_object: &Vector3<f64>,
        up_in_object: &Vector3<f64>,
    ) -> UnitQuaternion<f64> {
        let side_in_object = front_in_object.cross(up_in_object);
        let world = Matrix3::from_columns(&[*front_in_object, *up_in_object, side_in_object]);
        let palm = Matrix3::from_columns(&[self.front_in_palm, self.up_in_palm, self.side_in_palm]);
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            world * palm.transpose(),
        ))
    }
}

/// The grasp points a part offers its category: indices into `samples` (point, outward normal).
pub fn grasp_point_candidates(
    part: &Part,
    samples: &[(Point3<f64>, Vector3<f64>)],
    config: &InitConfig,
) -> Vec<usize> {
    let p = part.principal_direction;
    let pass = |n: &Vector3<f64>| match part.category {
        PartCategory::LidLike => n.dot(&p) >= config.align_cos,
        _ => n.dot(&p).abs() <= config.perpendicular_cos,
    };
    let chosen: Vec<usize> = (0..samples.len()).filter(|&i| pass(&samples[i].1)).collect();
    if chosen.is_empty() {
        (0..samples.len()).collect()
    } else {
        chosen
    }
}

/// Any unit vector perpendicular to `v`.
fn perpendicular(v: &Vector3<f64>) -> Vector3<f64> {
    let helper = if v.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    v.cross(&helper).normalize()
}

/// Projects `v` off the unit `n` and normalises; `fallback` when that is degenerate.
fn tangent(v: &Vector3<f64>, n: &Vector3<f64>, fallback: Vector3<f64>) -> Vector3<f64> {
    (v - v.dot(n) * n).try_normalize(1e-6).unwrap_or(fallback)
}

/// Initial pose `index` for a part: palm pose in the object frame and joints (`canonical`
/// jittered: the style's canonical configuration, with `InitConfig::joints` applied).
#[allow(clippy::too_many_arguments)]
pub fn initial_pose(
    hand: &HandModel,
    canonical: &[f64],
    frame: &PalmFrame,
    part: &Part,
    grasp_point: (Point3<f64>, Vector3<f64>),
    index: u64,
    rng: &mut impl Rng,
    config: &InitConfig,
) -> HandPose {
    let (point, normal) = grasp_point;
    let normal = normal.try_normalize(1e-9).unwrap_or_else(Vector3::z);
    let p = part.principal_direction.try_normalize(1e-9).unwrap_or_else(|| perpendicular(&normal));
    let sign = if rng.gen::<bool>() { 1.0 } else { -1.0 };
    let (front, up) = match part.category {
        PartCategory::LidLike => {
            let front = -p;
            let reference = perpendicular(&p);
            let angle = (index % u64::from(config.lid_rotations)) as f64 * std::f64::consts::TAU
                / f64::from(config.lid_rotations);
            let up = UnitQuaternion::from_axis_angle(&Unit::new_normalize(p), angle) * reference;
            (front, up)
        }
        PartCategory::DiskLike => {
            let front = -normal;
            (front, tangent(&(sign * p), &front, perpendicular(&front)))
        }
        PartCategory::LShaped => {
            let front = -normal;
            let towards_center = part.obb.center - point;
            (front, tangent(&towards_center, &front, tangent(&p, &front, perpendicular(&front))))
        }
        PartCategory::ShaftLike => {
            let front = -normal;
            let side = tangent(&(sign * p), &front, perpendicular(&front));
            // side = front × up  ⇒  up = side × front.
            (front, side.cross(&front))
        }
    };
    let mut rotation = frame.rotation_onto(&front, &up);
    let jitter = Vector3::new(
        rng.gen_range(-1.0..=1.0),
        rng.gen_range(-1.0..=1.0),
        rng.gen_range(-1.0..=1.0),
    ) * config.rotation_jitter;
    rotation = UnitQuaternion::from_scaled_axis(jitter) * rotation;

    let retreat = rng.gen_range(config.retreat_min..=config.retreat_max)
        + (frame.tip_depth - config.retreat_max).max(0.0);
    let t1 = perpendicular(&normal);
    let t2 = normal.cross(&t1);
    let shift = t1 * rng.gen_range(-1.0..=1.0) * config.sideways_jitter
        + t2 * rng.gen_range(-1.0..=1.0) * config.sideways_jitter;
    let palm_point_in_object = point + normal * retreat + shift;
    let translation = palm_point_in_object.coords - rotation * frame.point_in_palm.coords;

    let mut joints: Vec<f64> =
        canonical.iter().map(|q| q + rng.gen_range(-1.0..=1.0) * config.joint_jitter).collect();
    hand.clamp_to_limits(&mut joints);
    HandPose::new(Isometry3::from_parts(Translation3::from(translation), rotation), joints)
}

/// Translates `pose`'s palm along `direction` (unit, object frame) in steps of `step` until no
/// collision sphere reaches deeper than `allowance` into the object (`distance` is its signed
/// distance, metres) or the palm has moved `max` metres. Returns how far it moved.
pub fn back_off(
    hand: &HandModel,
    pose: &mut HandPose,
    direction: &Vector3<f64>,
    distance: impl Fn(&Point3<f64>) -> f64,
    allowance: f64,
    step: f64,
    max: f64,
) -> f64 {
    let mut kin = Kinematics::with_sizes(hand.links().len(), hand.num_joints());
    let mut moved = 0.0;
    // The tolerance keeps a cap that is a whole number of steps from losing its last one.
    let steps = if step > 0.0 { (max / step + 1e-9).floor() as usize } else { 0 };
    for taken in 0..=steps {
        hand.forward_kinematics_into(pose, &mut kin);
        let clear = hand.collision_spheres().iter().all(|s| {
            let center = kin.point_in_world(s.link, &s.center_in_link);
            s.radius - distance(&center) <= allowance
        });
        if clear || taken == steps {
            break;
        }
        pose.palm_in_object.translation.vector += direction * step;
        moved += step;
    }
    moved
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The back-off moves the palm along the given direction, in whole steps, until the
    /// deepest sphere is within the allowance, and no further; it stops at `max` when the
    /// object cannot be cleared that way, and does nothing to a pose that is clear already.
    #[test]
    fn back_off_clears_the_hand_in_whole_steps_and_no_further() {
        let hand = HandModel::builtin("shadow_right").expect("built-in hand");
        let joints = hand.canonical_joints(Style::Wrap).to_vec();
        let start = HandPose::new(Isometry3::identity(), joints);
        // A ball of 3 cm around the palm origin: the palm starts deep inside.
        let ball = |p: &Point3<f64>| p.coords.norm() - 0.03;
        let deepest = |pose: &HandPose| {
            let kin = hand.forward_kinematics(pose);
            hand.collision_spheres()
                .iter()
                .map(|s| s.radius - ball(&kin.point_in_world(s.link, &s.center_in_link)))
                .fold(f64::NEG_INFINITY, f64::max)
        };
        assert!(deepest(&start) > 0.01, "the test pose starts inside the ball");
        let direction = Vector3::new(0.0, 0.0, -1.0);
        let (allowance, step) = (0.002, 0.002);

        let mut pose = start.clone();
        let moved = back_off(&hand, &mut pose, &direction, ball, allowance, step, 1.0);
        assert!(moved > 0.0 && moved < 1.0, "moved {moved}");
        assert!(((moved / step) - (moved / step).round()).abs() < 1e-9, "whole steps");
        let shift =
            pose.palm_in_object.translation.vector - start.palm_in_object.translation.vector;
        assert!((shift - direction * moved).norm() < 1e-12, "along the direction only");
        assert!(deepest(&pose) <= allowance, "clear after the back-off");
        let mut one_less = pose.clone();
        one_less.palm_in_object.translation.vector -= direction * step;
        assert!(deepest(&one_less) > allowance, "one step less is not clear");

        // Capped: 1 cm is not enough to clear the ball.
        let mut capped = start.clone();
        let moved = back_off(&hand, &mut capped, &direction, ball, allowance, step, 0.01);
        assert!((moved - 0.01).abs() < 1e-9, "stopped at the cap, moved {moved}");

        // Already clear: untouched.
        let mut clear = pose.clone();
        assert_eq!(back_off(&hand, &mut clear, &direction, ball, allowance, step, 1.0), 0.0);
        assert_eq!(clear.palm_in_object, pose.palm_in_object);
    }
}
