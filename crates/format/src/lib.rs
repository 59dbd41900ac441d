//! The grasp record written as JSON Lines by `dexgrasp synth` and `dexgrasp validate`, stored by
//! the coordinator and served by the REST API. This crate is the contract: field names here are
//! the field names everywhere. See `docs/formats.md`.
//!
//! Schema version 1. Adding an optional field keeps version 1; renaming or removing a field, or
//! changing a unit, bumps [`SCHEMA_VERSION`].

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

pub mod packed;

/// The schema version this crate reads and writes.
pub const SCHEMA_VERSION: u32 = 1;

/// `p_norm = scale · p_raw + translation`: maps the user's mesh into the frame of the grasp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObjectTransform {
    /// Uniform scale, dimensionless.
    pub scale: f64,
    /// Translation in metres, applied after scaling.
    pub translation: [f64; 3],
}

/// The palm frame's pose in the object's normalised frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wrist {
    /// Palm origin, metres.
    pub translation: [f64; 3],
    /// Palm orientation as a unit quaternion, `[w, x, y, z]`.
    pub quat_wxyz: [f64; 4],
}

/// One grasp: a synthesized candidate, optionally with its validation.
///
/// Records produced elsewhere may carry only `wrist` and `joints`; every other field defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspRecord {
    /// Schema version, [`SCHEMA_VERSION`].
    #[serde(default = "default_schema")]
    pub schema: u32,
    /// Object category used in captions (e.g. `mug`).
    #[serde(default)]
    pub object: String,
    /// Target part name.
    #[serde(default)]
    pub part: String,
    /// Grasp style: `wrap` or `pinch`.
    #[serde(default)]
    pub style: String,
    /// Seed of the synthesis run.
    #[serde(default)]
    pub seed: u64,
    /// Index of the initial pose within the run (with `seed`, identifies the candidate).
    #[serde(default)]
    pub index: u64,
    /// Hand model name, e.g. `shadow_right`.
    #[serde(default = "default_hand")]
    pub hand: String,
    /// From the user's mesh to the frame `wrist` is expressed in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_transform: Option<ObjectTransform>,
    /// Palm pose in the object's normalised frame.
    pub wrist: Wrist,
    /// Joint angles in radians, by joint name (all of the hand's joints when written by dexgrasp).
    pub joints: BTreeMap<String, f64>,
    /// Final energy: `total` and one entry per term (`fc`, `bar`, `dis`, `pen`, `spen`, `limit`, `dir`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub energy: BTreeMap<String, f64>,
    /// Hash of the synthesis configuration (hex), so records from different settings never mix silently.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub config_hash: String,
    /// Present once the record has been validated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation: Option<Validation>,
}

/// Outcome of one gravity direction of the simulation test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GravityResult {
    /// Whether the object stayed within the thresholds.
    pub ok: bool,
    /// Object displacement at the end of the push, millimetres.
    pub translation_mm: f64,
    /// Object rotation at the end of the push, degrees.
    pub rotation_deg: f64,
}

/// Validation results attached to a [`GraspRecord`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// All checks passed.
    pub valid: bool,
    /// Rejection reason codes (`penetration`, `self_penetration`, `gravity_+x`, `part_alignment`, …); empty when valid.
    pub reasons: Vec<String>,
    /// Maximum depth of the hand's exact link shapes inside the object, millimetres.
    pub pen_mm: f64,
    /// Maximum depth between non-adjacent links' exact shapes, millimetres.
    pub spen_mm: f64,
    /// Per direction (`+x`, `-x`, `+y`, `-y`, `+z`, `-z`); absent for directions not simulated.
    #[serde(default)]
    pub gravity: BTreeMap<String, GravityResult>,
    /// Ferrari–Canny ε (Q1); higher is better, 0 when not force closure.
    pub q1: f64,
    /// Contacting fingers in thumb→little order, then `palm`.
    pub contact_fingers: Vec<String>,
    /// At least one finger within 1 cm and closer to the target part (PTA).
    pub touches_part: bool,
    /// At least three such fingers (PGA).
    pub grasps_part: bool,
    /// "Grasp the {part} of the {object} object, with contacts on {fingers}".
    pub caption: String,
    /// Opened joint configuration the simulation closes from, by joint name (radians).
    pub pregrasp: BTreeMap<String, f64>,
    /// Squeeze target `2·grasp − pregrasp`, by joint name (radians).
    pub squeeze: BTreeMap<String, f64>,
}

fn default_schema() -> u32 {
    SCHEMA_VERSION
}

fn default_hand() -> String {
    "shadow_right".to_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimal_external_record_parses_with_defaults() {
        let line =
            r#"{"wrist":{"translation":[0,0,0.1],"quat_wxyz":[1,0,0,0]},"joints":{"rh_FFJ3":0.5}}"#;
        let record: GraspRecord = serde_json::from_str(line).unwrap();
        assert_eq!(record.schema, SCHEMA_VERSION);
        assert_eq!(record.hand, "shadow_right");
        assert_eq!(record.joints["rh_FFJ3"], 0.5);
        assert!(record.validation.is_none());
    }

    #[test]
    fn unvalidated_record_omits_empty_optional_fields() {
        let record = GraspRecord {
            schema: 1,
            object: "mug".into(),
            part: "handle".into(),
            style: "wrap".into(),
            seed: 7,
            index: 3,
            hand: "shadow_right".into(),
            object_transform: None,
            wrist: Wrist { translation: [0.0; 3], quat_wxyz: [1.0, 0.0, 0.0, 0.0] },
            joints: BTreeMap::new(),
            energy: BTreeMap::new(),
            config_hash: String::new(),
            validation: None,
        };
        let json = serde_json::to_value(&record).unwrap();
        let keys: Vec<&str> = json.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(
            keys,
            ["hand", "index", "joints", "object", "part", "schema", "seed", "style", "wrist"]
        );
    }
}
