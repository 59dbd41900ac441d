//! Candidates as JSON Lines grasp records (schema version 1, `dexgrasp-format`; see
//! `docs/formats.md`).

use dexgrasp_format::{GraspRecord, ObjectTransform, Wrist, SCHEMA_VERSION};
use dexgrasp_hand::{HandModel, Style};
use dexgrasp_mesh::PreparedObject;

use crate::config::SynthConfig;
use crate::synthesize::Candidate;

/// The grasp record of candidate `c` of a run on `part` of `object` with `style`, `seed` and
/// `config`. Unknown part indices give an empty part name (the caller has validated the part).
pub fn candidate_record(
    object: &PreparedObject,
    hand: &HandModel,
    part: usize,
    style: Style,
    seed: u64,
    config: &SynthConfig,
    c: &Candidate,
) -> GraspRecord {
    let palm = &c.pose.palm_in_object;
    let q = palm.rotation.quaternion();
    // One hemisphere for the quaternion (w ≥ 0), so equal rotations print equally.
    let sign = if q.w < 0.0 { -1.0 } else { 1.0 };
    GraspRecord {
        schema: SCHEMA_VERSION,
        object: object.category.clone(),
        part: object.parts.get(part).map(|p| p.name.clone()).unwrap_or_default(),
        style: style.as_str().to_owned(),
        seed,
        index: c.index,
        hand: hand.name().to_owned(),
        object_transform: Some(ObjectTransform {
            scale: object.transform.scale,
            translation: object.transform.translation.into(),
        }),
        wrist: Wrist {
            translation: palm.translation.vector.into(),
            quat_wxyz: [sign * q.w, sign * q.i, sign * q.j, sign * q.k],
        },
        joints: hand.joint_names().iter().cloned().zip(c.pose.joints.iter().copied()).collect(),
        energy: c.energy.named().iter().map(|(k, v)| ((*k).to_owned(), *v)).collect(),
        config_hash: config.config_hash(),
        validation: None,
    }
}
