//! Hand models for dexgrasp: descriptions, forward kinematics, Jacobians, collision spheres and
//! contact candidates.
//!
//! The shipped hand is the Shadow Dexterous Hand E3M5 (right), transcribed from MuJoCo
//! Menagerie's `right_hand.xml` into the project's own description file
//! (`assets/hands/shadow_right.toml`). The root is the palm (`rh_palm`): the wrist joints are
//! replaced by a free 6-DoF palm pose in the object frame ([`HandPose::palm_in_object`]), as in
//! DexGraspNet. The 22 finger joints are independent: the J1/J2 tendon coupling of the real hand
//! is not modelled as a constraint (DexGraspNet does the same).
//!
//! The description format is generic (any tree of revolute joints), so other hands (Allegro,
//! LEAP) are data files. This crate knows nothing of objects: it does no I/O beyond the
//! embedded descriptions.
//!
//! ```
//! use dexgrasp_hand::{HandModel, HandPose, Style};
//! let hand = HandModel::builtin("shadow_right").unwrap();
//! let pose = hand.canonical_pose(Style::Wrap);
//! let kin = hand.forward_kinematics(&pose);
//! let (link, tip) = hand.fingertip(dexgrasp_hand::Finger::Index);
//! let tip_in_world = kin.point_in_world(link, &tip);
//! assert!(tip_in_world.z > 0.1);
//! ```

mod builtin;
mod coverage;
mod description;
mod error;
mod jacobian;
mod kinematics;
mod loader;
mod model;
mod pose;
mod shapes;
mod types;

/// The linear-algebra crate of this API, re-exported so callers use the same version.
pub use nalgebra;
/// The geometry crate of [`LinkShape`], re-exported so callers use the same version.
pub use parry3d_f64;

pub use builtin::SHADOW_RIGHT_TOML;
pub use coverage::LinkCoverReport;
pub use error::HandError;
pub use jacobian::{PointJacobian, MAX_CHAIN};
pub use model::HandModel;
pub use pose::NamedJoints;
pub use types::{
    CollisionSphere, ContactCandidate, Finger, HandPose, Kinematics, Link, LinkShape, Style,
};
