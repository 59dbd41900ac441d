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
//!   axis) along `±p̂` (sign at random: both hand orientations around a shaft are valid), then
//!   turned about the palm's front normal by [`InitConfig::shaft_tilt`] so that the shaft runs
//!   from the heel of the palm's little-finger side towards the index knuckle (wraps: 0.3 rad;
//!   pinches: 0).
//!
//! Open choices, documented here and in [`InitConfig`]: the grasp point is drawn uniformly from
//! the part's surface samples that pass the normal test, face away from the parts beside it and
//! lie `other_part_clearance` from every other part ([`grasp_point_candidates`], which drops
//! these tests in turn while none passes); the hand is placed by one of two anchors
//! ([`Anchor`], chosen by the part's width along the grasp point's normal against
//! [`InitConfig::pad_thickness`]): on thin parts the palm
//! contact point `retreat ∈ U[retreat_min, retreat_max]` from the grasp point along its normal,
//! plus, for styles whose fingertips reach further in front of the palm than that, the canonical
//! fingertips' depth; on thick parts the centroid of the canonical fingertip pads on the grasp
//! point, so the part starts between the thumb and the fingers. The palm is then shifted by
//! `U(±sideways_jitter)` along both tangent directions and
//! rotated by `U(±rotation_jitter)` about each axis (about the palm point); the joints start at
//! the style's canonical configuration plus `U(±joint_jitter)` each, clamped to the limits. Thin
//! parts, those placed by the palm, start from the hand's thin-part variant of that
//! configuration ([`HandModel::canonical_joints_thin`]; the Shadow Hand's pinch there starts its
//! thumb half opposed, so that it meets the fingers across a part held close to the palm).
//! With `backoff_max > 0` the palm then backs out along the grasp point's normal until the
//! hand starts clear of the object ([`back_off`], an addition to the paper).

use dexgrasp_hand::{Finger, HandModel, HandPose, Kinematics, Style};
use dexgrasp_mesh::{Part, PartCategory, PreparedObject};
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
    /// Centroid of the style's fingertip contacts in the canonical configuration, palm frame
    /// (the palm point when the style has none).
    pub pads_in_palm: Point3<f64>,
}

/// Which point of the hand an initial pose puts at its grasp point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    /// The palm point, retreated from the grasp point along its normal (the paper's placement).
    Palm,
    /// The canonical fingertip pads' centroid, on the grasp point: the part starts between the
    /// thumb and the fingers. With the palm placement the canonical thumb, which reaches 7–8 cm
    /// in front of the palm, starts with the part behind its nail (95 of 96 hammer-handle
    /// pinches) or with its middle phalanx on the part (wraps), and the optimiser folds it aside
    /// onto the palm or along the index finger instead of bringing its pad round.
    Pads,
}

impl Anchor {
    /// The anchor for a grasp point whose part is `width` thick along the point's normal
    /// (metres): the pads from `pad_thickness` up, the palm below it.
    pub fn for_width(width: f64, pad_thickness: f64) -> Anchor {
        if width >= pad_thickness {
            Anchor::Pads
        } else {
            Anchor::Palm
        }
    }
}

/// The width of `part`'s box along the unit direction `n`, metres.
pub fn width_along(part: &Part, n: &Vector3<f64>) -> f64 {
    (0..3).map(|i| part.obb.extents[i] * part.obb.axes[i].dot(n).abs()).sum()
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
        let pads: Vec<Point3<f64>> = contacts
            .iter()
            .filter(|c| c.finger != Finger::Palm)
            .map(|c| kin.link_in_world[c.link] * c.point_in_link)
            .collect();
        let tips: Vec<f64> = pads.iter().map(|p| (p - point).dot(&front)).collect();
        let pads_in_palm = if pads.is_empty() {
            point
        } else {
            Point3::from(pads.iter().map(|p| p.coords).sum::<Vector3<f64>>() / pads.len() as f64)
        };
        let tip_depth =
            if tips.is_empty() { 0.0 } else { tips.iter().sum::<f64>() / tips.len() as f64 };
        Self {
            point_in_palm: point,
            front_in_palm: front,
            up_in_palm: up,
            side_in_palm: side,
            tip_depth,
            pads_in_palm,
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

/// Directions from `part`'s box centre towards the other parts' centroids (one per part, each
/// the centroid of that part's surface samples), perpendicular to `part`'s principal direction
/// and normalised; parts less than [`AXIS_OFFSET_MIN`] off that axis are left out.
pub fn other_part_directions(
    part: &Part,
    other_centroids: impl IntoIterator<Item = Point3<f64>>,
) -> Vec<Vector3<f64>> {
    let axis = part.principal_direction.try_normalize(1e-9);
    other_centroids
        .into_iter()
        .filter_map(|c| {
            let d = c - part.obb.center;
            let d = match axis {
                Some(axis) => d - axis * d.dot(&axis),
                None => d,
            };
            (d.norm() >= AXIS_OFFSET_MIN).then(|| d.normalize())
        })
        .collect()
}

/// Other parts closer than this to a part's axis do not orient its grasp points, metres.
pub const AXIS_OFFSET_MIN: f64 = 0.01;

/// The grasp points a part offers its category, facing away from the other parts (`away`,
/// from [`other_part_directions`], within `config.away_from_other_parts_cos`) and clear of them
/// (`clear[i]`: sample `i` lies at least `config.other_part_clearance` from every other part;
/// samples past the end of `clear` count as clear):
/// indices into `samples` (point, outward normal). When none passes all three, those that pass
/// the first two; when none passes those, those the category allows; when none passes that
/// either, all.
pub fn grasp_point_candidates(
    part: &Part,
    samples: &[(Point3<f64>, Vector3<f64>)],
    away: &[Vector3<f64>],
    clear: &[bool],
    config: &InitConfig,
) -> Vec<usize> {
    let p = part.principal_direction;
    let category = |n: &Vector3<f64>| match part.category {
        PartCategory::LidLike => n.dot(&p) >= config.align_cos,
        _ => n.dot(&p).abs() <= config.perpendicular_cos,
    };
    let facing_away = |n: &Vector3<f64>| {
        config.away_from_other_parts_cos >= 1.0
            || away.iter().all(|d| n.dot(d) <= config.away_from_other_parts_cos)
    };
    let is_clear = |i: usize| clear.get(i).copied().unwrap_or(true);
    // The tests in the order they are dropped: the first tier some sample passes wins.
    let tiers: [&dyn Fn(usize) -> bool; 3] = [
        &|i| category(&samples[i].1) && facing_away(&samples[i].1) && is_clear(i),
        &|i| category(&samples[i].1) && facing_away(&samples[i].1),
        &|i| category(&samples[i].1),
    ];
    tiers
        .iter()
        .map(|keep| (0..samples.len()).filter(|&i| keep(i)).collect::<Vec<_>>())
        .find(|kept| !kept.is_empty())
        .unwrap_or_else(|| (0..samples.len()).collect())
}

/// For each of `samples` (points of `part` of `object`), whether it lies at least `clearance`
/// (metres) from every other part's surface. All true when `clearance` is 0 or the object has
/// one part.
pub fn clear_of_other_parts(
    object: &PreparedObject,
    part: usize,
    samples: &[(Point3<f64>, Vector3<f64>)],
    clearance: f64,
) -> Vec<bool> {
    let others: Vec<usize> = (0..object.parts.len()).filter(|&q| q != part).collect();
    if clearance <= 0.0 || others.is_empty() {
        return vec![true; samples.len()];
    }
    samples
        .iter()
        .map(|(p, _)| {
            others
                .iter()
                .all(|&q| object.closest_point_on_part(p, q).signed_distance.abs() >= clearance)
        })
        .collect()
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
/// jittered: the style's canonical configuration, with `InitConfig::joints` applied), placed
/// by `anchor`. The random draws are the same for both anchors.
#[allow(clippy::too_many_arguments)]
pub fn initial_pose(
    hand: &HandModel,
    canonical: &[f64],
    frame: &PalmFrame,
    part: &Part,
    grasp_point: (Point3<f64>, Vector3<f64>),
    anchor: Anchor,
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
    if part.category == PartCategory::ShaftLike && config.shaft_tilt != 0.0 {
        // Turning the hand by −θ about its front normal turns the shaft, in the hand's frame,
        // by +θ: from the side axis (towards the little finger) towards −up (the wrist), so its
        // little-finger end moves to the heel of the palm.
        rotation = UnitQuaternion::from_axis_angle(&Unit::new_normalize(front), -config.shaft_tilt)
            * rotation;
    }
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
    let (anchor_in_palm, offset) = match anchor {
        Anchor::Palm => (frame.point_in_palm, retreat),
        Anchor::Pads => (frame.pads_in_palm, 0.0),
    };
    let anchor_in_object = point + normal * offset + shift;
    let translation = anchor_in_object.coords - rotation * anchor_in_palm.coords;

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
    use dexgrasp_mesh::Obb;

    /// A shaft-like part: a 30 × 3 × 2 cm box along x at the origin.
    fn shaft() -> Part {
        Part {
            name: "handle".into(),
            face_count: 12,
            area: 0.0,
            obb: Obb {
                center: Point3::origin(),
                axes: [Vector3::x(), Vector3::y(), Vector3::z()],
                extents: Vector3::new(0.3, 0.03, 0.02),
            },
            category: PartCategory::ShaftLike,
            principal_direction: Vector3::x(),
        }
    }

    /// Samples round the shaft (along x) every 30° from θ = 15°, normal (0, cos θ, sin θ).
    fn ring() -> Vec<(Point3<f64>, Vector3<f64>)> {
        (0..12)
            .map(|k| {
                let t = (k as f64 + 0.5) * std::f64::consts::PI / 6.0;
                let n = Vector3::new(0.0, t.cos(), t.sin());
                (Point3::from(n * 0.015), n)
            })
            .collect()
    }

    #[test]
    fn grasp_points_face_away_from_parts_beside_the_part_but_not_along_it() {
        let part = shaft();
        // A part 5 cm to the +y side (like a mug's handle beside its body), one 20 cm along
        // the axis (like a hammer's head at the end of its handle) and one 5 mm off the axis.
        let away = other_part_directions(
            &part,
            [
                Point3::new(0.02, 0.05, 0.0),
                Point3::new(0.2, 0.0, 0.0),
                Point3::new(0.2, 0.0, 0.005),
            ],
        );
        assert_eq!(away.len(), 1, "{away:?}");
        assert!((away[0] - Vector3::y()).norm() < 1e-12, "{away:?}");

        let samples = ring();
        let config = InitConfig::default();
        let kept = grasp_point_candidates(&part, &samples, &away, &[], &config);
        // cos ≤ 0: the half of the ring facing −y (θ = 105° … 255°).
        assert_eq!(kept, vec![3, 4, 5, 6, 7, 8], "{kept:?}");
        for &i in &kept {
            assert!(samples[i].1.dot(&Vector3::y()) <= 0.0);
        }
        // cos ≤ −0.6: within 53° of −y (θ = 135° … 225°).
        let stricter = InitConfig { away_from_other_parts_cos: -0.6, ..config.clone() };
        assert_eq!(
            grasp_point_candidates(&part, &samples, &away, &[], &stricter),
            vec![4, 5, 6, 7]
        );
        // Off, or with no part beside it: the whole ring.
        let off = InitConfig { away_from_other_parts_cos: 1.0, ..config.clone() };
        assert_eq!(grasp_point_candidates(&part, &samples, &away, &[], &off).len(), 12);
        assert_eq!(grasp_point_candidates(&part, &samples, &[], &[], &config).len(), 12);
        // Parts on both sides leave no grasp point facing away from both: all are kept.
        let both = [Vector3::y(), -Vector3::y()];
        let strict = InitConfig { away_from_other_parts_cos: -0.1, ..config };
        assert_eq!(grasp_point_candidates(&part, &samples, &both, &[], &strict).len(), 12);
    }

    #[test]
    fn grasp_points_clear_of_other_parts_are_kept_unless_none_is() {
        let part = shaft();
        let samples = ring();
        let away = [Vector3::y()];
        let config = InitConfig::default();
        // Facing away from +y keeps samples 3..=8; of those only 4 and 7 are clear.
        let mut clear = vec![false; samples.len()];
        clear[4] = true;
        clear[7] = true;
        clear[0] = true; // clear, but facing the other part
        assert_eq!(grasp_point_candidates(&part, &samples, &away, &clear, &config), vec![4, 7]);
        // None of the facing-away samples is clear: the clearance rule gives way.
        let mut only_facing = vec![false; samples.len()];
        only_facing[0] = true;
        assert_eq!(
            grasp_point_candidates(&part, &samples, &away, &only_facing, &config),
            vec![3, 4, 5, 6, 7, 8]
        );
    }

    #[test]
    fn the_width_along_a_direction_is_the_boxs_projected_extent() {
        let part = shaft();
        assert!((width_along(&part, &Vector3::y()) - 0.03).abs() < 1e-15);
        assert!((width_along(&part, &-Vector3::z()) - 0.02).abs() < 1e-15);
        let diagonal = Vector3::new(0.0, 1.0, 1.0).normalize();
        let expected = (0.03 + 0.02) / 2f64.sqrt();
        assert!((width_along(&part, &diagonal) - expected).abs() < 1e-15);
        assert_eq!(Anchor::for_width(0.03, 0.04), Anchor::Palm);
        assert_eq!(Anchor::for_width(0.04, 0.04), Anchor::Pads);
        assert_eq!(Anchor::for_width(0.02, 0.0), Anchor::Pads);
    }

    /// Without jitter, the palm anchor puts the palm point `retreat` out along the normal and
    /// the pads anchor puts the canonical pads' centroid on the grasp point, with the same hand
    /// orientation and joints: the part starts between the thumb and the fingers.
    #[test]
    fn each_anchor_puts_its_point_of_the_hand_where_it_says() {
        let hand = HandModel::builtin("shadow_right").expect("built-in hand");
        let config = InitConfig {
            sideways_jitter: 0.0,
            rotation_jitter: 0.0,
            joint_jitter: 0.0,
            ..InitConfig::default()
        };
        let part = shaft();
        let grasp = (Point3::new(0.05, 0.015, 0.0), Vector3::y());
        for style in [Style::Wrap, Style::Pinch] {
            let frame = PalmFrame::new(&hand, style);
            let canonical = hand.canonical_joints(style);
            let draw = |anchor| {
                let mut rng = crate::rng::pose_rng(5, 2);
                initial_pose(&hand, canonical, &frame, &part, grasp, anchor, 2, &mut rng, &config)
            };
            let (palm, pads) = (draw(Anchor::Palm), draw(Anchor::Pads));
            assert_eq!(palm.joints, pads.joints);
            assert_eq!(palm.palm_in_object.rotation, pads.palm_in_object.rotation);

            let palm_point = palm.palm_in_object * frame.point_in_palm;
            let out = (palm_point - grasp.0).dot(&grasp.1);
            assert!(
                (palm_point - grasp.0 - grasp.1 * out).norm() < 1e-12,
                "{style}: on the normal"
            );
            let least = config.retreat_min + (frame.tip_depth - config.retreat_max).max(0.0);
            let most = config.retreat_max + (frame.tip_depth - config.retreat_max).max(0.0);
            assert!(out >= least - 1e-12 && out <= most + 1e-12, "{style}: retreat {out}");

            let kin = hand.forward_kinematics(&pads);
            let tips: Vec<Point3<f64>> = hand
                .contact_candidates(style)
                .iter()
                .filter(|c| c.finger != Finger::Palm)
                .map(|c| kin.point_in_world(c.link, &c.point_in_link))
                .collect();
            let centroid = tips.iter().map(|p| p.coords).sum::<Vector3<f64>>() / tips.len() as f64;
            assert!((centroid - grasp.0.coords).norm() < 1e-9, "{style}: pads on the point");
            // The thumb's pad and the fingers' pads lie on opposite sides of the grasp point
            // along the palm's "up" (the part between them), not all beyond it.
            let up = pads.palm_in_object.rotation * frame.up_in_palm;
            let thumb = (tips[0] - grasp.0).dot(&up);
            let index = (tips[1] - grasp.0).dot(&up);
            assert!(thumb < -0.01 && index > 0.01, "{style}: thumb {thumb}, index {index}");
        }
    }

    /// Without jitter, a shaft-like part's palm faces the grasp point with the shaft along the
    /// palm's thumb–little axis; `shaft_tilt` turns the hand about its front normal so that, in
    /// the hand's frame, the shaft's little-finger end moves towards the wrist by that angle,
    /// and the anchor stays where it was.
    #[test]
    fn the_shaft_tilt_runs_the_shaft_from_the_palms_heel_to_the_index_knuckle() {
        let hand = HandModel::builtin("shadow_right").expect("built-in hand");
        let frame = PalmFrame::new(&hand, Style::Wrap);
        let canonical = hand.canonical_joints(Style::Wrap);
        // The palm frame's side axis points from the index finger towards the little finger.
        let kin =
            hand.forward_kinematics(&HandPose::new(Isometry3::identity(), canonical.to_vec()));
        let knuckle = |finger: Finger| {
            let link = hand.links().iter().position(|l| l.finger == finger).expect("finger");
            kin.link_in_world[link].translation.vector
        };
        let across = (knuckle(Finger::Little) - knuckle(Finger::Index)).dot(&frame.side_in_palm);
        assert!(across > 0.05, "index → little along the side axis: {across}");

        let part = shaft();
        let grasp = (Point3::new(0.05, 0.015, 0.0), Vector3::y());
        for tilt in [0.0, 0.3, -0.2] {
            let config = InitConfig {
                sideways_jitter: 0.0,
                rotation_jitter: 0.0,
                joint_jitter: 0.0,
                shaft_tilt: tilt,
                ..InitConfig::default()
            };
            let mut rng = crate::rng::pose_rng(5, 2);
            let pose = initial_pose(
                &hand,
                canonical,
                &frame,
                &part,
                grasp,
                Anchor::Palm,
                2,
                &mut rng,
                &config,
            );
            let rotation = pose.palm_in_object.rotation;
            assert!((rotation * frame.front_in_palm + grasp.1).norm() < 1e-12, "faces the point");
            let palm_point = pose.palm_in_object * frame.point_in_palm;
            let out = (palm_point - grasp.0).dot(&grasp.1);
            assert!((palm_point - grasp.0 - grasp.1 * out).norm() < 1e-12, "anchor on the normal");
            // The shaft (x) in the hand's frame, its little-finger end chosen.
            let mut shaft = rotation.inverse() * Vector3::x();
            if shaft.dot(&frame.side_in_palm) < 0.0 {
                shaft = -shaft;
            }
            assert!(shaft.dot(&frame.front_in_palm).abs() < 1e-12, "in the palm's plane");
            let angle = (-shaft.dot(&frame.up_in_palm)).atan2(shaft.dot(&frame.side_in_palm));
            assert!((angle - tilt).abs() < 1e-9, "tilt {tilt}: the shaft turned by {angle}");
        }
    }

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
