//! A quick quality check of candidates before physical validation:
//! every style fingertip within 5 mm of the target part's surface, no collision sphere deeper
//! than 5 mm into the object, and no other part touched.
//!
//! "Touching" a part: a collision sphere whose surface is within [`TOUCH_DISTANCE`] of the
//! object (signed distance of its centre minus its radius) and whose centre is nearest that part.
//! Fingertips are the style's digit contact candidates (the finger pads). Distances use the exact
//! queries of the prepared object, not the optimiser's grid.

use dexgrasp_hand::{Finger, HandModel, HandPose, Style};
use dexgrasp_mesh::PreparedObject;
use serde::Serialize;

/// Fingertips farther than this from the target part fail, metres.
pub const TIP_DISTANCE: f64 = 0.005;
/// Spheres deeper than this into the object fail, metres: the validator's 3 mm limit on the
/// exact link shapes plus `EnergyConfig::pen_allowance` (2 mm), since the spheres bulge 3–4 mm
/// past the finger pads and palm. With the palm held 2 mm off the part a 3 mm sphere limit
/// failed every candidate (0 of 32 on the hammer handle wrap, 6 of which the validator accepts).
pub const MAX_PENETRATION: f64 = 0.005;
/// A sphere closer than this to the surface touches it, metres (DexGraspNet 3.0's 2 mm).
pub const TOUCH_DISTANCE: f64 = 0.002;

/// The quick check of one pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quality {
    /// Largest fingertip distance to the target part's surface, metres.
    pub max_tip_distance: f64,
    /// Deepest collision-sphere penetration into the object, metres (0 when none).
    pub max_penetration: f64,
    /// Whether some sphere touches a part other than the target.
    pub touches_other_part: bool,
}

impl Quality {
    /// All three criteria hold.
    pub fn passes(&self) -> bool {
        self.max_tip_distance <= TIP_DISTANCE
            && self.max_penetration < MAX_PENETRATION
            && !self.touches_other_part
    }
}

/// Checks `pose` against `part` of `object`.
pub fn assess(
    object: &PreparedObject,
    hand: &HandModel,
    part: usize,
    style: Style,
    pose: &HandPose,
) -> Quality {
    let kin = hand.forward_kinematics(pose);
    let max_tip_distance = hand
        .contact_candidates(style)
        .iter()
        .filter(|c| c.finger != Finger::Palm)
        .map(|c| {
            object
                .closest_point_on_part(&kin.point_in_world(c.link, &c.point_in_link), part)
                .signed_distance
                .abs()
        })
        .fold(0.0, f64::max);
    let mut max_penetration: f64 = 0.0;
    let mut touches_other_part = false;
    for sphere in hand.collision_spheres() {
        let center = kin.point_in_world(sphere.link, &sphere.center_in_link);
        let gap = object.signed_distance(&center) - sphere.radius;
        max_penetration = max_penetration.max(-gap);
        if gap < TOUCH_DISTANCE && object.nearest_part(&center).0 != part {
            touches_other_part = true;
        }
    }
    Quality { max_tip_distance, max_penetration, touches_other_part }
}

/// How many of a set of candidates pass the quick check, and each of its three criteria.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct QualityCounts {
    /// Candidates checked.
    pub candidates: usize,
    /// Passing all three criteria.
    pub pass: usize,
    /// Every style fingertip within [`TIP_DISTANCE`] of the target part.
    pub tips: usize,
    /// No sphere deeper than [`MAX_PENETRATION`].
    pub penetration: usize,
    /// No other part touched.
    pub no_other_part: usize,
}

impl QualityCounts {
    /// Counts `checks`.
    pub fn of(checks: &[Quality]) -> Self {
        let count = |f: &dyn Fn(&Quality) -> bool| checks.iter().filter(|q| f(q)).count();
        Self {
            candidates: checks.len(),
            pass: count(&|q| q.passes()),
            tips: count(&|q| q.max_tip_distance <= TIP_DISTANCE),
            penetration: count(&|q| q.max_penetration < MAX_PENETRATION),
            no_other_part: count(&|q| !q.touches_other_part),
        }
    }
}

impl std::ops::Add for QualityCounts {
    type Output = Self;

    /// The counts of both sets of candidates together.
    fn add(self, other: Self) -> Self {
        Self {
            candidates: self.candidates + other.candidates,
            pass: self.pass + other.pass,
            tips: self.tips + other.tips,
            penetration: self.penetration + other.penetration,
            no_other_part: self.no_other_part + other.no_other_part,
        }
    }
}

impl std::iter::Sum for QualityCounts {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::default(), |sum, counts| sum + counts)
    }
}

impl std::fmt::Display for QualityCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "quick pass {}/{} (tips {}, pen {}, no-other {})",
            self.pass, self.candidates, self.tips, self.penetration, self.no_other_part
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_each_criterion_and_the_conjunction() {
        let good =
            Quality { max_tip_distance: 0.001, max_penetration: 0.0, touches_other_part: false };
        let far = Quality { max_tip_distance: 0.02, ..good };
        let deep = Quality { max_penetration: MAX_PENETRATION + 0.001, ..good };
        let other = Quality { touches_other_part: true, ..good };
        let counts = QualityCounts::of(&[good, far, deep, other]);
        assert_eq!(
            counts,
            QualityCounts { candidates: 4, pass: 1, tips: 3, penetration: 3, no_other_part: 3 }
        );
        assert_eq!(counts.to_string(), "quick pass 1/4 (tips 3, pen 3, no-other 3)");
        // Counts of separate sets add up to the counts of their union.
        let rest = QualityCounts::of(&[far, good]);
        let together: QualityCounts = [counts, rest].into_iter().sum();
        assert_eq!(together, QualityCounts::of(&[good, far, deep, other, far, good]));
        assert_eq!(together.pass, 2);
    }
}
