//! Physical validation of grasps (DexGraspNet 3.0 / DexVLG §4.4), metrics and captions.
//!
//! A grasp is valid when it passes four checks, cheapest first:
//! 1. **penetration** — the hand's exact link shapes go less than 3 mm into the object
//!    (dense samples of the shapes against the object's exact signed distance);
//! 2. **self-penetration** — non-adjacent links' exact shapes overlap by less than 3 mm
//!    (parry contact queries);
//! 3. **part alignment** — every link within 2 mm of the object is closer to the target part
//!    than to any other part;
//! 4. **gravity** — in rapier, with the palm fixed and the fingers closed by PD joint motors from
//!    the pregrasp to the squeeze, the object resists its own weight applied along each of
//!    ±x, ±y, ±z for 2 s (moves < 5 cm, turns < 15°). See [`sim`](crate::sim) for the protocol.
//!
//! Each grasp also gets Q1, its contacting fingers, PTA/PGA flags, a caption, and the pregrasp
//! and squeeze joint configurations. `docs/validation.md` documents every constant.
//!
//! Entry points: [`Validator`] for many grasps of one object (what [`validate_records`] uses),
//! [`validate_grasp`] for one, [`Report`] for the dataset table.

use dexgrasp_format::{GraspRecord, Validation};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use rayon::prelude::*;

mod adapters;
mod caption;
mod config;
mod error;
pub mod fixtures;
mod hand_spec;
pub mod hull;
mod object;
mod pregrasp;
mod proximity;
pub mod q1;
mod report;
mod samples;
mod self_collision;
pub mod sim;
mod validator;

pub use adapters::{validate_grasp, validate_records};
pub use caption::{caption, english_list};
pub use config::{
    Articulation, PregraspConfig, PregraspMethod, Q1Config, Q1Links, SimConfig, ValidateConfig,
};
pub use error::ValidateError;
pub use hand_spec::{Finger, HandSpec, JointSpec, LinkShape, LinkSpec};
pub use object::{ObjectGeometry, SurfaceHit};
pub use report::{DirectionCount, GroupReport, Report};
pub use validator::{
    Validator, JOINT_LIMIT_TOLERANCE, MAX_PALM_DISTANCE, REASON_GRAVITY_PREFIX,
    REASON_INVALID_POSE, REASON_JOINT_LIMITS, REASON_PART_ALIGNMENT, REASON_PENETRATION,
    REASON_SELF_PENETRATION,
};

/// Largest accepted deviation of a record's quaternion norm from 1 (it is then renormalised).
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Validates every record in place with a prepared [`Validator`] (any [`ObjectGeometry`], any [`HandSpec`]).
pub fn validate_records_with(
    validator: &Validator<'_>,
    records: &mut [GraspRecord],
) -> Result<Report, ValidateError> {
    let object = validator.object();
    let hand = validator.hand();
    let mut inputs = Vec::with_capacity(records.len());
    for (index, record) in records.iter().enumerate() {
        // Errors name records by their 1-based position (the line number of a JSON Lines file).
        let part = object.part_index(&record.part).ok_or_else(|| ValidateError::UnknownPart {
            index: index + 1,
            part: record.part.clone(),
            known: object.part_list(),
        })?;
        if !record.hand.is_empty() && record.hand != hand.name {
            return Err(ValidateError::BadRecord {
                index: index + 1,
                message: format!(
                    "record is for hand `{}` but the validator has `{}` (hint: validate with the \
                     record's hand)",
                    record.hand, hand.name
                ),
            });
        }
        let (palm, joints) = record_pose(hand, record)
            .map_err(|message| ValidateError::BadRecord { index: index + 1, message })?;
        inputs.push((part, palm, joints));
    }
    let validations: Vec<Validation> = inputs
        .par_iter()
        .map(|(part, palm, joints)| validator.validate(*part, palm, joints))
        .collect();
    for (record, validation) in records.iter_mut().zip(validations) {
        if record.object.is_empty() {
            record.object = object.category().to_owned();
        }
        record.validation = Some(validation);
    }
    Ok(Report::from_records(records))
}

/// Palm pose and joint vector of a record.
pub fn record_pose(
    hand: &HandSpec,
    record: &GraspRecord,
) -> Result<(Isometry3<f64>, Vec<f64>), String> {
    let [w, x, y, z] = record.wrist.quat_wxyz;
    let quaternion = Quaternion::new(w, x, y, z);
    let norm = quaternion.norm();
    if !norm.is_finite() || (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(format!(
            "wrist quaternion {:?} has norm {norm} (hint: quat_wxyz must be a unit quaternion [w, x, y, z])",
            record.wrist.quat_wxyz
        ));
    }
    let [tx, ty, tz] = record.wrist.translation;
    if ![tx, ty, tz].iter().all(|v| v.is_finite()) {
        return Err("wrist translation is not finite".to_owned());
    }
    let palm = Isometry3::from_parts(
        Translation3::new(tx, ty, tz),
        UnitQuaternion::from_quaternion(quaternion),
    );
    let mut joints = vec![0.0; hand.joint_names.len()];
    for (name, &value) in &record.joints {
        let index = hand.joint_names.iter().position(|n| n == name).ok_or_else(|| {
            format!(
                "unknown joint `{name}` (hint: the hand's joints are {})",
                hand.joint_names.join(", ")
            )
        })?;
        if !value.is_finite() {
            return Err(format!("joint `{name}` is not finite"));
        }
        joints[index] = value;
    }
    Ok((palm, joints))
}
