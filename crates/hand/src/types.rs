//! The model's public value types: styles, fingers, links, spheres, contacts, poses.

use std::fmt;
use std::str::FromStr;

use nalgebra::{Isometry3, Point3, Unit, Vector3};
use parry3d_f64::shape::SharedShape;
use serde::{Deserialize, Serialize};

use crate::HandError;

/// Grasp style: which contact candidates and which canonical configuration apply.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Style {
    /// Power grasp: all five fingertips and the palm.
    Wrap,
    /// Precision grasp: thumb, index and middle fingertips (and a palm point).
    Pinch,
}

impl Style {
    /// Both styles, in order.
    pub const ALL: [Style; 2] = [Style::Wrap, Style::Pinch];

    /// The lowercase name used in files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Style::Wrap => "wrap",
            Style::Pinch => "pinch",
        }
    }
}

impl fmt::Display for Style {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Style {
    type Err = HandError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "wrap" => Ok(Style::Wrap),
            "pinch" => Ok(Style::Pinch),
            _ => Err(HandError::UnknownStyle(s.to_string())),
        }
    }
}

/// The finger a link or contact belongs to. The order (thumb first, palm last) is the order
/// captions list contacting fingers in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Finger {
    /// Thumb.
    Thumb,
    /// Index (first) finger.
    Index,
    /// Middle finger.
    Middle,
    /// Ring finger.
    Ring,
    /// Little finger.
    Little,
    /// The palm (not a finger, but a contact region of its own).
    Palm,
}

impl Finger {
    /// All values, in caption order.
    pub const ALL: [Finger; 6] =
        [Finger::Thumb, Finger::Index, Finger::Middle, Finger::Ring, Finger::Little, Finger::Palm];
    /// The five digits (everything but the palm), in caption order.
    pub const DIGITS: [Finger; 5] =
        [Finger::Thumb, Finger::Index, Finger::Middle, Finger::Ring, Finger::Little];

    /// The lowercase name used in files, JSON and captions.
    pub fn as_str(self) -> &'static str {
        match self {
            Finger::Thumb => "thumb",
            Finger::Index => "index",
            Finger::Middle => "middle",
            Finger::Ring => "ring",
            Finger::Little => "little",
            Finger::Palm => "palm",
        }
    }
}

impl fmt::Display for Finger {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Finger {
    type Err = HandError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Finger::ALL
            .into_iter()
            .find(|f| f.as_str().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| HandError::UnknownFinger(s.to_string()))
    }
}

/// One rigid body of the hand.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Name, as in the reference model (e.g. `rh_ffdistal`).
    pub name: String,
    /// Index of the parent link in [`crate::HandModel::links`]; `None` for the root (the palm).
    pub parent: Option<usize>,
    /// Index of the revolute joint that moves this link relative to its parent, if any.
    pub joint: Option<usize>,
    /// The finger the link belongs to.
    pub finger: Finger,
}

/// A sphere fixed on a link, part of the link's conservative sphere cover.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionSphere {
    /// Index of the link in [`crate::HandModel::links`].
    pub link: usize,
    /// Centre in the link frame (m).
    pub center_in_link: Point3<f64>,
    /// Radius (m).
    pub radius: f64,
}

/// A point on the hand's front (palmar) surface meant to touch the object.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactCandidate {
    /// Name, e.g. `thumb_tip` or `palm_center`.
    pub name: String,
    /// Index of the link in [`crate::HandModel::links`].
    pub link: usize,
    /// The finger the point belongs to.
    pub finger: Finger,
    /// The point in the link frame (m).
    pub point_in_link: Point3<f64>,
    /// Outward surface normal in the link frame.
    pub normal_in_link: Unit<Vector3<f64>>,
}

/// One exact collision shape of a link.
#[derive(Clone)]
pub struct LinkShape {
    /// Pose of the shape's own frame in the link frame.
    pub shape_in_link: Isometry3<f64>,
    /// The parry shape, in its own frame.
    pub shape: SharedShape,
}

impl fmt::Debug for LinkShape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LinkShape")
            .field("shape_in_link", &self.shape_in_link)
            .field("shape_type", &self.shape.shape_type())
            .finish()
    }
}

/// A full hand configuration: the palm pose (the 6-DoF "wrist") and every joint angle.
#[derive(Clone, Debug, PartialEq)]
pub struct HandPose {
    /// Pose of the palm frame (`rh_palm`) in the object (world) frame; translation in metres.
    pub palm_in_object: Isometry3<f64>,
    /// Joint angles in radians, in [`crate::HandModel::joint_names`] order.
    pub joints: Vec<f64>,
}

impl HandPose {
    /// A pose with the palm at `palm_in_object` and the given joint angles.
    pub fn new(palm_in_object: Isometry3<f64>, joints: Vec<f64>) -> Self {
        Self { palm_in_object, joints }
    }
}

/// Result of forward kinematics: where every link is.
#[derive(Clone, Debug, PartialEq)]
pub struct Kinematics {
    /// Pose of each link frame in the world (object) frame, indexed like
    /// [`crate::HandModel::links`].
    pub link_in_world: Vec<Isometry3<f64>>,
    /// Each joint's rotation axis in the world frame (unit), indexed like
    /// [`crate::HandModel::joint_names`]. The joint's anchor is its link's origin,
    /// `link_in_world[link].translation`.
    pub joint_axis_in_world: Vec<Vector3<f64>>,
}

impl Kinematics {
    /// An identity-filled buffer sized for a model with `num_links` links and `num_joints`
    /// joints, to be filled by [`crate::HandModel::forward_kinematics_into`].
    pub fn with_sizes(num_links: usize, num_joints: usize) -> Self {
        Self {
            link_in_world: vec![Isometry3::identity(); num_links],
            joint_axis_in_world: vec![Vector3::zeros(); num_joints],
        }
    }

    /// World position of a point fixed on `link`.
    pub fn point_in_world(&self, link: usize, point_in_link: &Point3<f64>) -> Point3<f64> {
        self.link_in_world[link] * point_in_link
    }
}
