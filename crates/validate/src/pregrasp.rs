//! Pregrasp and squeeze joint configurations (BODex / DexGraspBench): the simulation closes the
//! hand from the pregrasp to the grasp, then drives it towards the squeeze `2·grasp − pregrasp`.

use nalgebra::Isometry3;

use crate::config::PregraspConfig;
use crate::hand_spec::{Finger, HandSpec};
use crate::object::ObjectGeometry;
use crate::proximity::link_distance;
use crate::samples::ShapeSamples;

/// Opens each digit of `grasp` along the hand's opening direction, in steps of
/// `config.step_rad`, until its fingertip clears the object by `config.clearance_mm` (or the
/// opening reaches `config.max_opening_rad`, or every joint of the digit is at its limit). Digits
/// whose fingertip is already clear keep their grasp joints. The palm does not move.
pub(crate) fn pregrasp(
    hand: &HandSpec,
    link_samples: &[Vec<ShapeSamples>],
    object: &dyn ObjectGeometry,
    palm_in_object: &Isometry3<f64>,
    grasp: &[f64],
    config: &PregraspConfig,
) -> Vec<f64> {
    let clearance = config.clearance_mm * 1e-3;
    let mut result = grasp.to_vec();
    for (digit, fingertip) in Finger::DIGITS.iter().zip(hand.fingertips) {
        let Some(tip) = fingertip else { continue };
        let joints = hand.finger_joints(*digit);
        if joints.is_empty() {
            continue;
        }
        let steps = (config.max_opening_rad / config.step_rad).floor() as usize;
        let mut trial = grasp.to_vec();
        let mut previous: Option<Vec<f64>> = None;
        for step in 0..=steps {
            let s = step as f64 * config.step_rad;
            for &j in &joints {
                let (lo, hi) = hand.joint_limits[j];
                trial[j] = (grasp[j] + s * hand.opening_direction[j]).clamp(lo, hi);
            }
            let values: Vec<f64> = joints.iter().map(|&j| trial[j]).collect();
            if previous.as_ref() == Some(&values) {
                break; // every joint of the digit is at a limit
            }
            previous = Some(values);
            let poses = hand.link_poses(palm_in_object, &trial);
            if link_distance(object, &link_samples[tip], &poses[tip], clearance) >= clearance {
                break;
            }
        }
        for &j in &joints {
            result[j] = trial[j];
        }
    }
    result
}

/// `clamp(2·grasp − pregrasp)`, joint-wise (BODex's squeeze).
pub(crate) fn squeeze(hand: &HandSpec, grasp: &[f64], pregrasp: &[f64]) -> Vec<f64> {
    let mut result: Vec<f64> = grasp.iter().zip(pregrasp).map(|(g, p)| 2.0 * g - p).collect();
    hand.clamp_to_limits(&mut result);
    result
}
