//! The validated hand model and its accessors.

use nalgebra::{Isometry3, Point3, Unit, Vector3};

use crate::builtin;
use crate::{CollisionSphere, ContactCandidate, Finger, HandError, Link, LinkShape, Style};

/// A hand: a tree of links joined by revolute joints, rooted at the palm, with collision
/// geometry, contact candidates and canonical configurations.
///
/// Built from a TOML description ([`HandModel::from_toml_str`], [`HandModel::builtin`]); the
/// loader validates it, so every index stored here is in range. Joint coupling (the Shadow
/// Hand's J1/J2 tendons) is *not* modelled: every joint is independent, as DexGraspNet does.
#[derive(Clone, Debug)]
pub struct HandModel {
    pub(crate) name: String,
    pub(crate) description: String,
    /// Links in topological order (every parent before its children); index 0 is the root.
    pub(crate) links: Vec<Link>,
    /// Pose of each link's frame in its parent's frame at zero joint angle.
    pub(crate) link_in_parent: Vec<Isometry3<f64>>,
    pub(crate) joint_names: Vec<String>,
    pub(crate) joint_limits: Vec<(f64, f64)>,
    /// Each joint's unit axis in its link's frame.
    pub(crate) joint_axis_in_link: Vec<Unit<Vector3<f64>>>,
    /// The link each joint moves.
    pub(crate) joint_link: Vec<usize>,
    pub(crate) opening: Vec<f64>,
    pub(crate) ignored_joints: Vec<String>,
    /// `chain[chain_start[l]..chain_start[l + 1]]`: the joints that move link `l`, root first.
    pub(crate) chain_start: Vec<usize>,
    pub(crate) chain: Vec<usize>,
    pub(crate) shapes: Vec<Vec<LinkShape>>,
    /// Spheres grouped by link, in link order.
    pub(crate) spheres: Vec<CollisionSphere>,
    pub(crate) self_pairs: Vec<(usize, usize)>,
    /// Row-major `links × links` table of [`HandModel::adjacent`].
    pub(crate) adjacency: Vec<bool>,
    /// Link pairs excluded from self-collision because they overlap in the reference pose.
    pub(crate) touching_at_rest: Vec<(usize, usize)>,
    pub(crate) contacts: [Vec<ContactCandidate>; 2],
    /// Fingertip (link, point in link) for the five digits in [`Finger::DIGITS`] order.
    pub(crate) fingertips: [(usize, Point3<f64>); 5],
    pub(crate) canonical: [Vec<f64>; 2],
    /// `canonical` with the description's `[canonical_thin.STYLE]` values applied.
    pub(crate) canonical_thin: [Vec<f64>; 2],
}

fn style_slot(style: Style) -> usize {
    match style {
        Style::Wrap => 0,
        Style::Pinch => 1,
    }
}

impl HandModel {
    /// A hand shipped with the crate. Known names: `shadow_right`.
    pub fn builtin(name: &str) -> Result<HandModel, HandError> {
        builtin::load(name)
    }

    /// Names of the hands [`HandModel::builtin`] knows.
    pub fn builtin_names() -> &'static [&'static str] {
        builtin::NAMES
    }

    /// Parses and validates a hand description (the format of `assets/hands/*.toml`).
    pub fn from_toml_str(text: &str) -> Result<HandModel, HandError> {
        crate::loader::from_toml_str(text)
    }

    /// The hand's name (e.g. `shadow_right`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// A one-line human description of the hand and its source.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// Number of revolute joints (22 for the Shadow Hand).
    pub fn num_joints(&self) -> usize {
        self.joint_names.len()
    }

    /// Number of parameters of a pose: 6 (palm translation and rotation increment) + joints.
    pub fn num_params(&self) -> usize {
        6 + self.joint_names.len()
    }

    /// Joint names in the order of the description file (and of [`crate::HandPose::joints`]).
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// `(lower, upper)` limits of each joint, radians.
    pub fn joint_limits(&self) -> &[(f64, f64)] {
        &self.joint_limits
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_names.iter().position(|n| n == name)
    }

    /// The link a joint moves.
    pub fn joint_link(&self, joint: usize) -> usize {
        self.joint_link[joint]
    }

    /// A joint's unit axis in the frame of the link it moves.
    pub fn joint_axis_in_link(&self, joint: usize) -> &Unit<Vector3<f64>> {
        &self.joint_axis_in_link[joint]
    }

    /// Joint names of the reference model that this model replaces by the palm pose (e.g. the
    /// Shadow Hand's wrist `rh_WRJ2`, `rh_WRJ1`). Pose readers may accept and ignore them.
    pub fn ignored_joints(&self) -> &[String] {
        &self.ignored_joints
    }

    /// All links, parents before children; the root (palm) is index 0.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Pose of a link's frame in its parent's frame at zero joint angle.
    pub fn link_in_parent(&self, link: usize) -> &Isometry3<f64> {
        &self.link_in_parent[link]
    }

    /// The joints that move `link`, root first (empty for the palm).
    pub fn chain_joints(&self, link: usize) -> &[usize] {
        &self.chain[self.chain_start[link]..self.chain_start[link + 1]]
    }

    /// The sphere cover of every link, grouped by link in link order. Each link's spheres
    /// contain its exact collision shapes ([`HandModel::link_shapes`]).
    pub fn collision_spheres(&self) -> &[CollisionSphere] {
        &self.spheres
    }

    /// Pairs of indices into [`HandModel::collision_spheres`] to test for self-collision:
    /// spheres on different links that are not [`HandModel::adjacent`] and that do not already
    /// overlap each other in the reference pose (every joint at 0, clamped to its limits). Only
    /// the overlapping sphere pairs themselves are left out, not the other spheres of their
    /// links (see [`HandModel::touching_at_rest`]). Each pair `(i, j)` has `i < j`.
    pub fn self_collision_pairs(&self) -> &[(usize, usize)] {
        &self.self_pairs
    }

    /// Link pairs (not adjacent) whose sphere covers already overlap with every joint at 0
    /// (clamped to its limits), e.g. neighbouring knuckles. The overlapping sphere pairs would
    /// report a collision in every pose, so they are left out of
    /// [`HandModel::self_collision_pairs`] (like MoveIt's "default" collision exclusions, but
    /// per sphere pair: the links' other spheres are still tested).
    pub fn touching_at_rest(&self) -> &[(usize, usize)] {
        &self.touching_at_rest
    }

    /// Contact candidates of a style: wrap = 5 fingertips + 2 palm points, pinch = thumb,
    /// index and middle fingertips + 1 palm point (for the Shadow Hand).
    pub fn contact_candidates(&self, style: Style) -> &[ContactCandidate] {
        &self.contacts[style_slot(style)]
    }

    /// The fingertip point of a digit: `(link, point_in_link)`. For the palm, the palm's first
    /// contact candidate of the wrap style (or the palm origin if it has none).
    pub fn fingertip(&self, finger: Finger) -> (usize, Point3<f64>) {
        match Finger::DIGITS.iter().position(|&f| f == finger) {
            Some(i) => self.fingertips[i],
            None => self.contacts[0]
                .iter()
                .find(|c| c.finger == Finger::Palm)
                .map(|c| (c.link, c.point_in_link))
                .unwrap_or((0, Point3::origin())),
        }
    }

    /// A hand-crafted initial joint configuration for a style, within limits.
    pub fn canonical_joints(&self, style: Style) -> &[f64] {
        &self.canonical[style_slot(style)]
    }

    /// The initial joint configuration for a style on thin parts, those a grasp starts with
    /// the palm just in front of rather than with the fingertip pads round them: the canonical
    /// configuration with the description's `[canonical_thin.STYLE]` values, within limits (the
    /// canonical configuration itself where the description has no such table).
    pub fn canonical_joints_thin(&self, style: Style) -> &[f64] {
        &self.canonical_thin[style_slot(style)]
    }

    /// Per-joint direction that opens the hand away from the palm (flexions −1, abductions 0,
    /// …), in joint order. Not normalised: a pregrasp is `clamp(q + s · opening)` for a step
    /// `s` in radians.
    pub fn opening_direction(&self) -> &[f64] {
        &self.opening
    }

    /// Clamps each joint value into its limits (only the first `num_joints` values are used;
    /// NaN values become the lower limit).
    pub fn clamp_to_limits(&self, joints: &mut [f64]) {
        for (q, &(lo, hi)) in joints.iter_mut().zip(&self.joint_limits) {
            *q = if q.is_nan() { lo } else { q.clamp(lo, hi) };
        }
    }

    /// Indices of joints whose value lies outside its limits by more than `tolerance` radians.
    pub fn out_of_limits(&self, joints: &[f64], tolerance: f64) -> Vec<usize> {
        joints
            .iter()
            .zip(&self.joint_limits)
            .enumerate()
            .filter(|(_, (q, &(lo, hi)))| !(**q >= lo - tolerance && **q <= hi + tolerance))
            .map(|(i, _)| i)
            .collect()
    }

    /// The exact collision shapes of a link, each with its pose in the link frame.
    pub fn link_shapes(&self, link: usize) -> &[LinkShape] {
        &self.shapes[link]
    }

    /// Whether two links never collide with each other by construction: the same link, a
    /// parent/child pair, or a pair listed in the description's `exclude` (for the Shadow Hand,
    /// Menagerie's `rh_thproximal`–`rh_thmiddle` exclusion). Siblings (e.g. two knuckles on the
    /// palm) are *not* adjacent.
    pub fn adjacent(&self, a: usize, b: usize) -> bool {
        let n = self.links.len();
        a < n && b < n && self.adjacency[a * n + b]
    }

    /// A pose with the palm at the identity and the canonical joints of `style`.
    pub fn canonical_pose(&self, style: Style) -> crate::HandPose {
        crate::HandPose::new(Isometry3::identity(), self.canonical_joints(style).to_vec())
    }
}
