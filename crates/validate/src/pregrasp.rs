//! Pregrasp and squeeze joint configurations (BODex / DexGraspBench): the simulation closes the
//! hand from the pregrasp to the grasp, then drives it towards the squeeze `2·grasp − pregrasp`.

use nalgebra::{Isometry3, Matrix3, Point3};

use crate::config::{PregraspConfig, PregraspMethod};
use crate::hand_spec::{Finger, HandSpec};
use crate::object::ObjectGeometry;
use crate::proximity::link_clears;
use crate::samples::ShapeSamples;

/// Backs each digit of `grasp` off the object until its fingertip clears it by
/// `config.clearance_mm`, by the configured [`PregraspMethod`]. Digits whose fingertip is already
/// clear keep their grasp joints; the palm does not move. With `Normal`, a digit whose contact
/// point cannot retreat at least half the clearance along the normal (joint limits, a singular
/// pose) falls back to the opening direction.
pub(crate) fn pregrasp(
    hand: &HandSpec,
    link_samples: &[Vec<ShapeSamples>],
    object: &dyn ObjectGeometry,
    palm_in_object: &Isometry3<f64>,
    grasp: &[f64],
    config: &PregraspConfig,
) -> Vec<f64> {
    let clearance = config.clearance_mm * 1e-3;
    let grasp_poses = hand.link_poses(palm_in_object, grasp);
    let mut result = grasp.to_vec();
    for (digit, fingertip) in Finger::DIGITS.iter().zip(hand.fingertips) {
        let Some(tip) = fingertip else { continue };
        let joints = hand.finger_joints(*digit);
        if joints.is_empty()
            || link_clears(object, &link_samples[tip], &grasp_poses[tip], clearance)
        {
            continue;
        }
        let digit_ctx = Digit { hand, samples: &link_samples[tip], object, palm_in_object, tip };
        let opened = match config.method {
            PregraspMethod::Normal => digit_ctx
                .retreat_along_normal(grasp, &grasp_poses[tip], &joints, config)
                .unwrap_or_else(|| digit_ctx.open_along_direction(grasp, &joints, config)),
            PregraspMethod::Opening => digit_ctx.open_along_direction(grasp, &joints, config),
        };
        for &j in &joints {
            result[j] = opened[j];
        }
    }
    result
}

/// One digit being backed off: the hand, its fingertip link and that link's samples.
struct Digit<'a> {
    hand: &'a HandSpec,
    samples: &'a [ShapeSamples],
    object: &'a dyn ObjectGeometry,
    palm_in_object: &'a Isometry3<f64>,
    tip: usize,
}

impl Digit<'_> {
    fn tip_pose(&self, joints: &[f64]) -> Isometry3<f64> {
        self.hand.link_poses(self.palm_in_object, joints)[self.tip]
    }

    /// Whether the fingertip link clears the object by `clearance` at `joints`.
    fn clears(&self, joints: &[f64], clearance: f64) -> bool {
        link_clears(self.object, self.samples, &self.tip_pose(joints), clearance)
    }

    /// BODex's pregrasp: the fingertip's closest point to the object moves back along the
    /// surface normal at its closest object point, `step_mm` at a time, each step a damped
    /// least-squares solve of the digit's joints against a finite-difference Jacobian of that
    /// point (the digit has at most five joints: five extra forward-kinematics passes per step).
    /// The point tracks `x₀ + s·n` (no drift). `None` when it cannot get half the clearance away.
    fn retreat_along_normal(
        &self,
        grasp: &[f64],
        tip_at_grasp: &Isometry3<f64>,
        joints: &[usize],
        config: &PregraspConfig,
    ) -> Option<Vec<f64>> {
        let clearance = config.clearance_mm * 1e-3;
        let step = config.step_mm * 1e-3;
        let (point_in_link, radius) = self.closest_sample(tip_at_grasp)?;
        let start = tip_at_grasp * point_in_link;
        let normal = self.object.closest_surface_point(&start).normal;
        if !normal.iter().all(|v| v.is_finite()) || normal.norm() < 0.5 {
            return None;
        }
        const H: f64 = 1e-6;
        let damping2 = config.damping * config.damping;
        // Three times the clearance in steps: the tip link's other samples may lag behind the
        // tracked point on a curved surface.
        let max_steps = (3.0 * clearance / step).ceil() as usize;
        let mut q = grasp.to_vec();
        let mut point = start;
        for k in 1..=max_steps {
            let target = start + normal * (k as f64 * step);
            let delta = target - point;
            let mut jacobian = nalgebra::Matrix3xX::<f64>::zeros(joints.len());
            for (c, &j) in joints.iter().enumerate() {
                let mut moved = q.clone();
                moved[j] += H;
                let column = (self.tip_pose(&moved) * point_in_link - point) / H;
                jacobian.set_column(c, &column);
            }
            let jjt = &jacobian * jacobian.transpose() + Matrix3::identity() * damping2;
            let Some(solved) = jjt.lu().solve(&delta) else { break };
            let dq = jacobian.transpose() * solved;
            for (c, &j) in joints.iter().enumerate() {
                let (lo, hi) = self.hand.joint_limits[j];
                q[j] = (q[j] + dq[c]).clamp(lo, hi);
            }
            let next = self.tip_pose(&q) * point_in_link;
            let progressed = (next - point).norm();
            point = next;
            // The tracked point is one of the link's samples, so the link cannot clear before it
            // does: one distance query per step until then, the whole link only after.
            if self.object.signed_distance(&point) - radius >= clearance
                && self.clears(&q, clearance)
            {
                return Some(q);
            }
            if progressed < 1e-3 * step {
                break; // stalled at the joint limits
            }
        }
        self.clears(&q, 0.5 * clearance).then_some(q)
    }

    /// The fingertip link's sample closest to the object, in the link frame, with the radius
    /// its distances are measured from.
    fn closest_sample(&self, tip_pose: &Isometry3<f64>) -> Option<(Point3<f64>, f64)> {
        let mut best: Option<(f64, Point3<f64>, f64)> = None;
        for shape in self.samples {
            for cluster in &shape.clusters {
                let centre = tip_pose * (shape.shape_in_link * cluster.centre);
                let bound = self.object.signed_distance(&centre) - cluster.radius - shape.radius;
                if best.is_some_and(|(b, _, _)| bound >= b) {
                    continue; // no sample of this cluster can be closer
                }
                for local in &shape.points[cluster.start..cluster.end] {
                    let in_link = shape.shape_in_link * local;
                    let d = self.object.signed_distance(&(tip_pose * in_link)) - shape.radius;
                    if d.is_finite() && best.is_none_or(|(b, _, _)| d < b) {
                        best = Some((d, in_link, shape.radius));
                    }
                }
            }
        }
        best.map(|(_, p, r)| (p, r))
    }

    /// Turns the digit's joints along the hand's opening direction in steps of `step_rad` until
    /// the fingertip clears the object (or the opening reaches `max_opening_rad`, or every joint
    /// of the digit is at its limit).
    fn open_along_direction(
        &self,
        grasp: &[f64],
        joints: &[usize],
        config: &PregraspConfig,
    ) -> Vec<f64> {
        let clearance = config.clearance_mm * 1e-3;
        let steps = (config.max_opening_rad / config.step_rad).floor() as usize;
        let mut trial = grasp.to_vec();
        let mut previous: Option<Vec<f64>> = None;
        for step in 0..=steps {
            let s = step as f64 * config.step_rad;
            for &j in joints {
                let (lo, hi) = self.hand.joint_limits[j];
                trial[j] = (grasp[j] + s * self.hand.opening_direction[j]).clamp(lo, hi);
            }
            let values: Vec<f64> = joints.iter().map(|&j| trial[j]).collect();
            if previous.as_ref() == Some(&values) {
                break; // every joint of the digit is at a limit
            }
            previous = Some(values);
            if self.clears(&trial, clearance) {
                break;
            }
        }
        trial
    }
}

/// `clamp(2·grasp − pregrasp)`, joint-wise (BODex's squeeze).
pub(crate) fn squeeze(hand: &HandSpec, grasp: &[f64], pregrasp: &[f64]) -> Vec<f64> {
    let mut result: Vec<f64> = grasp.iter().zip(pregrasp).map(|(g, p)| 2.0 * g - p).collect();
    hand.clamp_to_limits(&mut result);
    result
}
