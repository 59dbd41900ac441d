//! The validator: the four checks of DexVLG §4.4 in cheap-first order, the metrics, the caption,
//! and the pregrasp/squeeze, for one grasp at a time.

use std::collections::BTreeMap;

use dexgrasp_format::{GravityResult, Validation};
use nalgebra::Isometry3;

use crate::caption::caption;
use crate::config::ValidateConfig;
use crate::hand_spec::{Finger, HandSpec};
use crate::object::ObjectGeometry;
use crate::pregrasp::{pregrasp, squeeze};
use crate::proximity::{measure_link, LinkProximity};
use crate::q1::{q1, WrenchContact};
use crate::samples::{sample_link, ShapeSamples};
use crate::self_collision::max_self_penetration;
use crate::sim::{gravity_test, SimObject};
use crate::ValidateError;

/// Reason code: hand–object penetration above the threshold.
pub const REASON_PENETRATION: &str = "penetration";
/// Reason code: self-penetration above the threshold.
pub const REASON_SELF_PENETRATION: &str = "self_penetration";
/// Reason code: a link near the object is closer to another part than to the target part.
pub const REASON_PART_ALIGNMENT: &str = "part_alignment";
/// Reason code: a joint lies outside its limits (by more than [`JOINT_LIMIT_TOLERANCE`]).
pub const REASON_JOINT_LIMITS: &str = "joint_limits";
/// Reason code: the pose has a non-finite value or a non-unit quaternion, or its palm lies
/// farther than [`MAX_PALM_DISTANCE`] from the object.
pub const REASON_INVALID_POSE: &str = "invalid_pose";
/// Farthest a palm may lie from the object frame's origin, metres, before its pose is
/// `invalid_pose`: far beyond any grasp (the normalised object fits within 0.5 m), near enough
/// that the links' positions stay exact to far below a micrometre. At 10^20 m their millimetre
/// offsets round away (a hand touching nothing reported penetration and self-penetration), and
/// at 10^308 the distance queries overflowed.
pub const MAX_PALM_DISTANCE: f64 = 1000.0;
/// Reason code: the rigid-body simulation failed numerically (a body's state became
/// non-finite); the grasp is rejected rather than the run aborted.
pub const REASON_SIMULATION_UNSTABLE: &str = "simulation_unstable";
/// Prefix of the per-direction gravity reason codes (`gravity_+x`, …).
pub const REASON_GRAVITY_PREFIX: &str = "gravity_";

/// Joint values may exceed their limits by this much (radians) before `joint_limits` applies;
/// within it they are clamped (optimisers stop a hair outside their box).
pub const JOINT_LIMIT_TOLERANCE: f64 = 0.01;

/// Validates grasps of one object with one hand. Cheap to share across threads.
pub struct Validator<'a> {
    object: &'a dyn ObjectGeometry,
    hand: HandSpec,
    link_samples: Vec<Vec<ShapeSamples>>,
    sim_object: Option<SimObject>,
    config: ValidateConfig,
}

impl<'a> Validator<'a> {
    /// Prepares the link samples and the simulation object.
    pub fn new(
        object: &'a dyn ObjectGeometry,
        mut hand: HandSpec,
        config: ValidateConfig,
    ) -> Result<Self, ValidateError> {
        config.check()?;
        hand.check()?;
        hand.normalise_adjacency();
        let spacing = config.sample_spacing_mm * 1e-3;
        let link_samples = hand.links.iter().map(|l| sample_link(&l.shapes, spacing)).collect();
        let sim_object = if config.sim.enabled {
            Some(SimObject::new(
                object.category(),
                &object.convex_pieces(),
                config.sim.object_mass_kg,
            )?)
        } else {
            None
        };
        Ok(Self { object, hand, link_samples, sim_object, config })
    }

    /// The hand being validated.
    pub fn hand(&self) -> &HandSpec {
        &self.hand
    }

    /// The object being validated.
    pub fn object(&self) -> &dyn ObjectGeometry {
        self.object
    }

    /// The configuration in force.
    pub fn config(&self) -> &ValidateConfig {
        &self.config
    }

    /// Judges one grasp of part `part` (an index into the object's parts): palm pose in the
    /// object frame and joint vector (radians, in the hand's joint order).
    pub fn validate(
        &self,
        part: usize,
        palm_in_object: &Isometry3<f64>,
        joints: &[f64],
    ) -> Validation {
        let mut reasons = Vec::new();
        let usable = joints.len() == self.hand.joint_names.len()
            && joints.iter().all(|q| q.is_finite())
            && palm_in_object.translation.vector.iter().all(|v| v.is_finite())
            && palm_in_object.rotation.coords.iter().all(|v| v.is_finite())
            && palm_in_object.translation.vector.norm() <= MAX_PALM_DISTANCE;
        if !usable || part >= self.object.part_count() {
            return self.rejected(part, vec![REASON_INVALID_POSE.to_owned()]);
        }
        let mut grasp = joints.to_vec();
        let outside = grasp.iter().zip(&self.hand.joint_limits).any(|(q, &(lo, hi))| {
            *q < lo - JOINT_LIMIT_TOLERANCE || *q > hi + JOINT_LIMIT_TOLERANCE
        });
        if outside {
            reasons.push(REASON_JOINT_LIMITS.to_owned());
        }
        self.hand.clamp_to_limits(&mut grasp);

        // 1–2, 4: the static checks, from one pass over the link samples.
        let poses = self.hand.link_poses(palm_in_object, &grasp);
        let near = (self.config.touch_distance_mm)
            .max(self.config.q1.contact_distance_mm)
            .max(self.config.alignment_distance_mm)
            .max(self.config.contact_distance_mm)
            * 1e-3;
        let links: Vec<LinkProximity> = self
            .link_samples
            .iter()
            .zip(&poses)
            .map(|(samples, pose)| measure_link(self.object, part, samples, pose, near))
            .collect();
        let pen = links.iter().map(|l| l.depth).fold(0.0, f64::max);
        let spen = max_self_penetration(&self.hand, &poses);
        if pen * 1e3 >= self.config.max_penetration_mm {
            reasons.push(REASON_PENETRATION.to_owned());
        }
        if spen * 1e3 >= self.config.max_self_penetration_mm {
            reasons.push(REASON_SELF_PENETRATION.to_owned());
        }
        let alignment = self.config.alignment_distance_mm * 1e-3;
        let misaligned =
            links.iter().any(|l| l.distance < alignment && l.target_distance >= l.other_distance);
        if misaligned {
            reasons.push(REASON_PART_ALIGNMENT.to_owned());
        }

        // Metrics that do not need the simulation.
        let contact_fingers = self.contact_fingers(&links);
        let (touches_part, grasps_part) = self.touches_and_grasps(&links);
        let q1 = self.q1(&links);
        let pregrasp = pregrasp(
            &self.hand,
            &self.link_samples,
            self.object,
            palm_in_object,
            &grasp,
            &self.config.pregrasp,
        );
        let squeeze = squeeze(&self.hand, &grasp, &pregrasp);

        // 3: the simulation, only for candidates that can still pass.
        let mut gravity = BTreeMap::new();
        if reasons.is_empty() {
            if let Some(sim_object) = &self.sim_object {
                let outcomes = gravity_test(
                    &self.hand,
                    sim_object,
                    palm_in_object,
                    &pregrasp,
                    &grasp,
                    &squeeze,
                    &self.config.sim,
                );
                for (direction, outcome) in outcomes {
                    if outcome.unstable {
                        if !reasons.iter().any(|r| r == REASON_SIMULATION_UNSTABLE) {
                            reasons.push(REASON_SIMULATION_UNSTABLE.to_owned());
                        }
                    } else if !outcome.ok {
                        reasons.push(format!("{REASON_GRAVITY_PREFIX}{direction}"));
                    }
                    gravity.insert(
                        direction,
                        GravityResult {
                            ok: outcome.ok,
                            translation_mm: outcome.translation_mm,
                            rotation_deg: outcome.rotation_deg,
                        },
                    );
                }
            }
        }

        Validation {
            valid: reasons.is_empty(),
            reasons,
            pen_mm: pen * 1e3,
            spen_mm: spen * 1e3,
            gravity,
            q1,
            contact_fingers: contact_fingers.iter().map(|f| f.as_str().to_owned()).collect(),
            touches_part,
            grasps_part,
            caption: caption(self.object.part_name(part), self.object.category(), &contact_fingers),
            pregrasp: self.by_name(&pregrasp),
            squeeze: self.by_name(&squeeze),
        }
    }

    /// A validation for a pose that could not be measured at all.
    fn rejected(&self, part: usize, reasons: Vec<String>) -> Validation {
        let part_name =
            if part < self.object.part_count() { self.object.part_name(part) } else { "" };
        Validation {
            valid: false,
            reasons,
            pen_mm: 0.0,
            spen_mm: 0.0,
            gravity: BTreeMap::new(),
            q1: 0.0,
            contact_fingers: Vec::new(),
            touches_part: false,
            grasps_part: false,
            caption: caption(part_name, self.object.category(), &[]),
            pregrasp: BTreeMap::new(),
            squeeze: BTreeMap::new(),
        }
    }

    fn by_name(&self, joints: &[f64]) -> BTreeMap<String, f64> {
        self.hand.joint_names.iter().cloned().zip(joints.iter().copied()).collect()
    }

    /// Fingers (and the palm) with a link within `contact_distance_mm`, in caption order.
    fn contact_fingers(&self, links: &[LinkProximity]) -> Vec<Finger> {
        let threshold = self.config.contact_distance_mm * 1e-3;
        Finger::ALL
            .into_iter()
            .filter(|&finger| {
                self.hand
                    .links
                    .iter()
                    .zip(links)
                    .any(|(spec, l)| spec.finger == finger && l.distance < threshold)
            })
            .collect()
    }

    /// PTA/PGA: digits within `touch_distance_mm` whose links are closer to the target part than
    /// to any other; touches with ≥ 1 such digit, grasps with ≥ `grasp_min_fingers`.
    fn touches_and_grasps(&self, links: &[LinkProximity]) -> (bool, bool) {
        let threshold = self.config.touch_distance_mm * 1e-3;
        let touching = Finger::DIGITS
            .into_iter()
            .filter(|&finger| {
                let mut target = f64::INFINITY;
                let mut other = f64::INFINITY;
                let mut distance = f64::INFINITY;
                for (spec, l) in self.hand.links.iter().zip(links) {
                    if spec.finger == finger {
                        target = target.min(l.target_distance);
                        other = other.min(l.other_distance);
                        distance = distance.min(l.distance);
                    }
                }
                distance < threshold && target < other
            })
            .count();
        (touching >= 1, touching >= self.config.grasp_min_fingers)
    }

    /// Q1 from one contact per counted link (the fingertips, or every link:
    /// [`crate::Q1Links`]) within the Q1 contact distance: the closest object point, pushed
    /// along the inward surface normal.
    fn q1(&self, links: &[LinkProximity]) -> f64 {
        let threshold = self.config.q1.contact_distance_mm * 1e-3;
        let counted: Vec<usize> = match self.config.q1.links {
            crate::Q1Links::Fingertips => self.hand.fingertips.iter().flatten().copied().collect(),
            crate::Q1Links::All => (0..links.len()).collect(),
        };
        let contacts: Vec<WrenchContact> = counted
            .into_iter()
            .filter_map(|link| {
                let l = &links[link];
                (l.distance < threshold)
                    .then_some(l.contact)
                    .flatten()
                    .map(|hit| WrenchContact { point: hit.point, inward_normal: -hit.normal })
            })
            .collect();
        q1(&contacts, self.config.q1.friction, self.config.q1.pyramid_edges)
    }
}

impl Validator<'_> {
    /// Re-runs the gravity test of one direction (`+x`, `-y`, …) **from a fresh start** —
    /// a new world, closing from the pregrasp, then the push — rather than from a clone of a
    /// closed world. Returns `None` for an unknown direction, an invalid pose, or when the
    /// simulation is disabled. Because the simulation is deterministic this reproduces the
    /// value [`Validator::validate`] recorded bit for bit.
    pub fn resimulate(
        &self,
        part: usize,
        palm_in_object: &Isometry3<f64>,
        joints: &[f64],
        direction: &str,
    ) -> Option<GravityResult> {
        let sim_object = self.sim_object.as_ref()?;
        let (_, dir) = crate::sim::DIRECTIONS.iter().find(|(k, _)| *k == direction)?;
        if joints.len() != self.hand.joint_names.len() || part >= self.object.part_count() {
            return None;
        }
        let mut grasp = joints.to_vec();
        self.hand.clamp_to_limits(&mut grasp);
        let pregrasp = pregrasp(
            &self.hand,
            &self.link_samples,
            self.object,
            palm_in_object,
            &grasp,
            &self.config.pregrasp,
        );
        let squeeze = squeeze(&self.hand, &grasp, &pregrasp);
        let mut world = crate::sim::World::new(
            &self.hand,
            sim_object,
            palm_in_object,
            &pregrasp,
            &self.config.sim,
        );
        world.close(&grasp, &squeeze);
        let outcome = world.push(nalgebra::Vector3::from(*dir));
        Some(GravityResult {
            ok: outcome.ok,
            translation_mm: outcome.translation_mm,
            rotation_deg: outcome.rotation_deg,
        })
    }
}
