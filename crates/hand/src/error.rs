//! Typed errors of hand loading and pose handling.

use thiserror::Error;

/// Everything that can be wrong with a hand description or a request against a hand model.
///
/// Messages name the offending item and, where the user can act, end with a "(hint: …)".
#[derive(Debug, Error, Clone, PartialEq)]
pub enum HandError {
    /// `HandModel::builtin` was asked for a hand that is not shipped.
    #[error("unknown built-in hand `{name}` (hint: built-in hands are: {known})")]
    UnknownBuiltin {
        /// The requested name.
        name: String,
        /// Comma-separated list of the shipped hands.
        known: String,
    },
    /// The TOML text does not parse or does not have the expected fields.
    #[error("hand description is not valid TOML for this format: {message}")]
    Toml {
        /// The parser's message (with line and column).
        message: String,
    },
    /// The description has no link.
    #[error(
        "hand description has no link (hint: add at least a root `[[link]]` without `parent`)"
    )]
    NoLinks,
    /// No link without a parent, or more than one.
    #[error("hand description must have exactly one root link (a link without `parent`), found {found:?} (hint: give every other link a `parent`)")]
    RootCount {
        /// Names of the links without a parent.
        found: Vec<String>,
    },
    /// Two links share a name.
    #[error("duplicate link name `{name}` (hint: link names must be unique)")]
    DuplicateLink {
        /// The repeated name.
        name: String,
    },
    /// Two joints share a name.
    #[error("duplicate joint name `{name}` (hint: joint names must be unique)")]
    DuplicateJoint {
        /// The repeated name.
        name: String,
    },
    /// A link names a parent that does not exist.
    #[error("link `{link}` has unknown parent `{parent}` (hint: the parent must be another link's `name`)")]
    UnknownParent {
        /// The child link.
        link: String,
        /// The missing parent name.
        parent: String,
    },
    /// The parent relation has a cycle, so some links never reach the root.
    #[error("links {links:?} form a cycle or hang from one (hint: every link's parent chain must end at the root)")]
    Cycle {
        /// The links that could not be ordered.
        links: Vec<String>,
    },
    /// A joint axis is zero or not finite.
    #[error("joint `{joint}` has a bad axis {axis:?} (hint: the axis must be a finite, non-zero 3-vector)")]
    BadAxis {
        /// The joint.
        joint: String,
        /// The axis as written.
        axis: [f64; 3],
    },
    /// A joint range has lower > upper or non-finite bounds.
    #[error("joint `{joint}` has limits out of order [{lower}, {upper}] (hint: write `range = [lower, upper]` with lower <= upper, in radians)")]
    LimitsOutOfOrder {
        /// The joint.
        joint: String,
        /// Lower bound as written.
        lower: f64,
        /// Upper bound as written.
        upper: f64,
    },
    /// A quaternion is zero or not finite.
    #[error("{what} has a bad quaternion {quat:?} (hint: write a finite, non-zero `quat_wxyz = [w, x, y, z]`)")]
    BadQuaternion {
        /// Where the quaternion appears.
        what: String,
        /// The quaternion as written.
        quat: [f64; 4],
    },
    /// A number is not finite where a finite value is required.
    #[error("{what} is not finite (hint: write finite numbers, in metres / radians)")]
    NotFinite {
        /// Where the value appears.
        what: String,
    },
    /// A collision shape has a non-positive or non-finite size, or cannot be built.
    #[error("link `{link}` has a bad collision shape: {reason}")]
    BadShape {
        /// The link.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// A contact, fingertip, exclusion or sphere names a link that does not exist.
    #[error("{what} names unknown link `{link}` (hint: use one of the `[[link]]` names)")]
    UnknownLink {
        /// Where the name appears.
        what: String,
        /// The missing link name.
        link: String,
    },
    /// A joint name is not part of the model.
    #[error("unknown joint `{joint}` (hint: joints of this hand are: {known})")]
    UnknownJoint {
        /// The unknown name.
        joint: String,
        /// Comma-separated list of the model's joints.
        known: String,
    },
    /// A contact normal is zero or not finite.
    #[error("contact candidate `{name}` has a bad normal {normal:?} (hint: a finite, non-zero 3-vector pointing out of the surface)")]
    BadNormal {
        /// The candidate.
        name: String,
        /// The normal as written.
        normal: [f64; 3],
    },
    /// Two contact candidates share a name.
    #[error("duplicate contact candidate `{name}`")]
    DuplicateContact {
        /// The repeated name.
        name: String,
    },
    /// A style has no contact candidate.
    #[error(
        "style `{style}` has no contact candidate (hint: list it in some `[[contact]]`'s `styles`)"
    )]
    NoContacts {
        /// The style.
        style: String,
    },
    /// A finger has no fingertip entry.
    #[error("no fingertip for finger `{finger}` (hint: add `{finger} = {{ link = \"…\", point = [x, y, z] }}` under `[fingertips]`)")]
    MissingFingertip {
        /// The finger.
        finger: String,
    },
    /// A canonical configuration for a style is missing.
    #[error("no canonical joint configuration for style `{style}` (hint: add a `[canonical.{style}]` table)")]
    MissingCanonical {
        /// The style.
        style: String,
    },
    /// A canonical joint value lies outside the joint's limits.
    #[error("canonical `{style}` value {value} of joint `{joint}` is outside its limits [{lower}, {upper}]")]
    CanonicalOutOfLimits {
        /// The style.
        style: String,
        /// The joint.
        joint: String,
        /// The value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A collision shape refers to an unknown cross-section profile.
    #[error("link `{link}` uses unknown profile `{profile}` (hint: define it under `[profiles]`)")]
    UnknownProfile {
        /// The link.
        link: String,
        /// The missing profile.
        profile: String,
    },
    /// A string is not a known style.
    #[error("unknown grasp style `{0}` (hint: use `wrap` or `pinch`)")]
    UnknownStyle(String),
    /// A string is not a known finger.
    #[error("unknown finger `{0}` (hint: use thumb, index, middle, ring, little or palm)")]
    UnknownFinger(String),
    /// A joint vector has the wrong length.
    #[error("expected {expected} joint values, got {got}")]
    JointCount {
        /// The model's joint count.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A link sits below more joints than the compact Jacobian stores.
    #[error("link `{link}` is moved by {joints} joints, more than the supported {max}")]
    ChainTooLong {
        /// The link.
        link: String,
        /// Its chain length.
        joints: usize,
        /// [`crate::MAX_CHAIN`].
        max: usize,
    },
}
