//! The hand description file format (TOML), as parsed before validation.
//!
//! A description is any tree of links joined by revolute joints. Every joint sits at the origin
//! of the link it moves (as in MuJoCo Menagerie's hands) and rotates that link about an axis
//! fixed in the link frame:
//! `link_in_world = parent_in_world * offset(pos, quat) * rotation(axis, q)`.
//! See `assets/hands/shadow_right.toml` for a complete, commented example.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::{Finger, Style};

/// The whole file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct HandDescription {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Joint names of the reference model that this model does not have (e.g. the wrist); pose
    /// inputs may name them and they are ignored.
    #[serde(default)]
    pub ignored_joints: Vec<String>,
    /// Default sphere-cover target (m): largest outward excess of a generated sphere.
    #[serde(default = "default_sphere_excess")]
    pub sphere_excess: f64,
    /// Link pairs that never collide with each other beyond parent/child pairs.
    #[serde(default)]
    pub exclude: Vec<[String; 2]>,
    #[serde(rename = "link", default)]
    pub links: Vec<LinkDescription>,
    /// Named cross-section profiles for `slices` shapes.
    #[serde(default)]
    pub profiles: BTreeMap<String, Vec<[f64; 4]>>,
    #[serde(default)]
    pub fingertips: BTreeMap<Finger, FingertipDescription>,
    #[serde(rename = "contact", default)]
    pub contacts: Vec<ContactDescription>,
    #[serde(default)]
    pub canonical: BTreeMap<Style, BTreeMap<String, f64>>,
    /// Per style, joint values that replace the canonical ones for grasps of thin parts
    /// (`[canonical_thin.pinch]`); joints not named keep the style's canonical value.
    #[serde(default)]
    pub canonical_thin: BTreeMap<Style, BTreeMap<String, f64>>,
}

fn default_sphere_excess() -> f64 {
    0.002
}

/// One `[[link]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct LinkDescription {
    pub name: String,
    pub parent: Option<String>,
    pub finger: Finger,
    /// Link origin in the parent frame (m).
    #[serde(default)]
    pub pos: [f64; 3],
    /// Link orientation in the parent frame, before the joint rotation.
    #[serde(default = "identity_quat")]
    pub quat_wxyz: [f64; 4],
    pub joint: Option<JointDescription>,
    #[serde(default)]
    pub collision: Vec<ShapeDescription>,
    /// Per-link override of the sphere-cover target (m).
    pub sphere_excess: Option<f64>,
    /// Explicit spheres; when present they replace the generated cover of this link.
    pub spheres: Option<Vec<SphereDescription>>,
}

pub(crate) fn identity_quat() -> [f64; 4] {
    [1.0, 0.0, 0.0, 0.0]
}

/// A revolute joint.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct JointDescription {
    pub name: String,
    /// Axis in the link frame (normalised on load).
    pub axis: [f64; 3],
    /// `[lower, upper]` in radians.
    pub range: [f64; 2],
    /// Direction in which this joint opens the hand (usually -1, 0 or 1).
    #[serde(default)]
    pub opening: f64,
}

/// A collision primitive, in the link frame.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub(crate) enum ShapeDescription {
    Sphere {
        radius: f64,
        #[serde(default)]
        pos: [f64; 3],
    },
    /// Along the shape frame's z axis, centred on `pos`.
    Capsule {
        radius: f64,
        half_length: f64,
        #[serde(default)]
        pos: [f64; 3],
        #[serde(default = "identity_quat")]
        quat_wxyz: [f64; 4],
    },
    /// Along the shape frame's z axis, centred on `pos`.
    Cylinder {
        radius: f64,
        half_length: f64,
        #[serde(default)]
        pos: [f64; 3],
        #[serde(default = "identity_quat")]
        quat_wxyz: [f64; 4],
    },
    Box {
        half_extents: [f64; 3],
        #[serde(default)]
        pos: [f64; 3],
        #[serde(default = "identity_quat")]
        quat_wxyz: [f64; 4],
    },
    /// Convex hull of explicit points (link frame).
    ConvexHull { points: Vec<[f64; 3]> },
    /// Convex hull of elliptical cross-sections along the link's z axis, rows of a named profile
    /// `[z, half_width_x, y_min, y_max]`.
    Slices { profile: String },
}

/// An explicit sphere.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SphereDescription {
    pub center: [f64; 3],
    pub radius: f64,
}

/// A fingertip point.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct FingertipDescription {
    pub link: String,
    pub point: [f64; 3],
}

/// A contact candidate.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ContactDescription {
    pub name: String,
    pub link: String,
    /// Defaults to the link's finger.
    pub finger: Option<Finger>,
    pub point: [f64; 3],
    pub normal: [f64; 3],
    pub styles: Vec<Style>,
}
