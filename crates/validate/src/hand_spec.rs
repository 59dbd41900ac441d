//! The articulated hand as the validator sees it: a tree of links joined by revolute joints, each
//! with exact collision shapes. Built from [`dexgrasp_hand::HandModel`] (see `adapters.rs`) or by
//! hand in tests (e.g. a two-finger gripper).

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use parry3d_f64::shape::SharedShape;

use crate::ValidateError;

/// What a link belongs to, in caption order (thumb → little, then palm): the hand crate's type.
pub use dexgrasp_hand::Finger;

/// One exact collision shape rigidly attached to a link.
#[derive(Clone)]
pub struct LinkShape {
    /// Pose of the shape in the link frame.
    pub shape_in_link: Isometry3<f64>,
    /// The parry shape (ball, capsule, cuboid, cylinder or convex polyhedron).
    pub shape: SharedShape,
}

impl std::fmt::Debug for LinkShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkShape")
            .field("shape_in_link", &self.shape_in_link)
            .field("shape_type", &self.shape.shape_type())
            .finish()
    }
}

/// The revolute joint between a link and its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSpec {
    /// Index of the joint in the hand's joint vector.
    pub index: usize,
    /// Rotation axis in the child link frame, through the child frame's origin.
    pub axis_in_link: Unit<Vector3<f64>>,
}

/// One rigid link of the hand.
#[derive(Debug, Clone)]
pub struct LinkSpec {
    /// Link (body) name.
    pub name: String,
    /// Parent link index (always smaller than this link's); `None` only for the root (palm).
    pub parent: Option<usize>,
    /// Pose of this link's frame in the parent's frame when its joint is at 0.
    pub origin_in_parent: Isometry3<f64>,
    /// The joint to the parent, `None` for a rigid attachment (and the root).
    pub joint: Option<JointSpec>,
    /// Which finger the link belongs to.
    pub finger: Finger,
    /// Exact collision shapes.
    pub shapes: Vec<LinkShape>,
}

/// An articulated hand: links in topological order (root first), joint names and limits, the
/// per-joint opening direction, adjacency for self-collision, and the fingertip links.
#[derive(Debug, Clone)]
pub struct HandSpec {
    /// Hand model name (e.g. `shadow_right`).
    pub name: String,
    /// Joint names, in joint-vector order.
    pub joint_names: Vec<String>,
    /// `(lower, upper)` limits of every joint, radians.
    pub joint_limits: Vec<(f64, f64)>,
    /// Per-joint direction that opens the hand (unitless, typically −1, 0 or +1).
    pub opening_direction: Vec<f64>,
    /// Links, root first; every parent precedes its children.
    pub links: Vec<LinkSpec>,
    /// Link pairs that never count as self-penetration (parent–child and any other pair the
    /// model declares adjacent), stored as `(a, b)` with `a < b`.
    pub adjacent_pairs: Vec<(usize, usize)>,
    /// Fingertip (distal) link of each digit, thumb first; `None` for a hand without that digit.
    pub fingertips: [Option<usize>; 5],
}

impl HandSpec {
    /// Checks the description: topological order, joint indices, limits, axis lengths, and that
    /// every shape is of a supported kind.
    pub fn check(&self) -> Result<(), ValidateError> {
        let fail = |message: String| ValidateError::Hand { hand: self.name.clone(), message };
        let n = self.joint_names.len();
        if self.joint_limits.len() != n || self.opening_direction.len() != n {
            return Err(fail(format!(
                "{n} joints but {} limits and {} opening directions",
                self.joint_limits.len(),
                self.opening_direction.len()
            )));
        }
        for (i, &(lo, hi)) in self.joint_limits.iter().enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(fail(format!("joint `{}` has limits {lo}..{hi}", self.joint_names[i])));
            }
        }
        if self.links.is_empty() || self.links[0].parent.is_some() {
            return Err(fail("the first link must be the root (no parent)".into()));
        }
        let mut seen_joint = vec![false; n];
        for (i, link) in self.links.iter().enumerate() {
            match link.parent {
                Some(p) if p >= i => {
                    return Err(fail(format!("link `{}` comes before its parent", link.name)))
                }
                None if i > 0 => return Err(fail(format!("link `{}` has no parent", link.name))),
                _ => {}
            }
            if let Some(joint) = link.joint {
                if joint.index >= n || seen_joint[joint.index] {
                    return Err(fail(format!("link `{}` has a bad joint index", link.name)));
                }
                seen_joint[joint.index] = true;
            }
            for shape in &link.shapes {
                if !crate::samples::is_supported(&shape.shape) {
                    return Err(fail(format!(
                        "link `{}` has a {:?} shape, which the validator cannot sample \
                         (supported: ball, capsule, cuboid, cylinder, convex polyhedron)",
                        link.name,
                        shape.shape.shape_type()
                    )));
                }
            }
        }
        Ok(())
    }

    /// Whether links `a` and `b` are adjacent (never checked against each other).
    pub fn is_adjacent(&self, a: usize, b: usize) -> bool {
        let key = (a.min(b), a.max(b));
        a == b || self.adjacent_pairs.binary_search(&key).is_ok()
    }

    /// Sorts and deduplicates `adjacent_pairs` and adds every parent–child pair.
    pub fn normalise_adjacency(&mut self) {
        for (i, link) in self.links.iter().enumerate() {
            if let Some(p) = link.parent {
                self.adjacent_pairs.push((p.min(i), p.max(i)));
            }
        }
        for pair in &mut self.adjacent_pairs {
            *pair = (pair.0.min(pair.1), pair.0.max(pair.1));
        }
        self.adjacent_pairs.sort_unstable();
        self.adjacent_pairs.dedup();
    }

    /// Pose of this link relative to its parent for joint value `q` (radians):
    /// `origin_in_parent · R(axis, q)`, the MJCF/URDF convention of a joint at the child origin.
    pub fn link_in_parent(&self, link: usize, joints: &[f64]) -> Isometry3<f64> {
        let spec = &self.links[link];
        match spec.joint {
            Some(joint) => {
                let q = joints.get(joint.index).copied().unwrap_or(0.0);
                spec.origin_in_parent
                    * Isometry3::from_parts(
                        Translation3::identity(),
                        UnitQuaternion::from_axis_angle(&joint.axis_in_link, q),
                    )
            }
            None => spec.origin_in_parent,
        }
    }

    /// World (object-frame) pose of every link for a palm pose and joint vector.
    pub fn link_poses(
        &self,
        palm_in_object: &Isometry3<f64>,
        joints: &[f64],
    ) -> Vec<Isometry3<f64>> {
        let mut poses: Vec<Isometry3<f64>> = Vec::with_capacity(self.links.len());
        for i in 0..self.links.len() {
            let pose = match self.links[i].parent {
                None => palm_in_object * self.links[i].origin_in_parent,
                Some(p) => poses[p] * self.link_in_parent(i, joints),
            };
            poses.push(pose);
        }
        poses
    }

    /// Clamps a joint vector into the limits.
    pub fn clamp_to_limits(&self, joints: &mut [f64]) {
        for (q, &(lo, hi)) in joints.iter_mut().zip(&self.joint_limits) {
            *q = q.clamp(lo, hi);
        }
    }

    /// Joint indices driving the links of `finger`.
    pub fn finger_joints(&self, finger: Finger) -> Vec<usize> {
        let mut joints: Vec<usize> = self
            .links
            .iter()
            .filter(|l| l.finger == finger)
            .filter_map(|l| l.joint.map(|j| j.index))
            .collect();
        joints.sort_unstable();
        joints
    }
}
