//! [`PipelineConfig`]: everything that shapes an object's jobs besides its files, the batch's
//! sharding and its seed — the preparation, synthesis and validation settings and the hand.
//!
//! It travels as JSON in the batch options (`options.config`, missing fields take their
//! defaults, unknown fields are errors) and is copied, fully resolved, into every follow-up
//! job's payload, so a job never depends on defaults that may change between the coordinator
//! and the worker. Its [`hash`](PipelineConfig::config_hash) is recorded in every job summary
//! and in the object's findings; the synthesis part's own hash is in every grasp record.

use dexgrasp_mesh::PrepareConfig;
use dexgrasp_synth::SynthConfig;
use dexgrasp_validate::ValidateConfig;
use serde::{Deserialize, Serialize};
use sha2::{Digest as _, Sha256};

use crate::JobError;

/// The hand every job uses unless the configuration names another built-in one.
pub const DEFAULT_HAND: &str = "shadow_right";

/// Settings of every stage of the pipeline. `Default` gives the documented production values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    /// Built-in hand model (`dexgrasp_hand::HandModel::builtin`), default `shadow_right`.
    pub hand: String,
    /// Object preparation (`prepare_object`).
    pub prepare: PrepareConfig,
    /// Grasp synthesis (`synthesize_part`).
    pub synth: SynthConfig,
    /// Physical validation (`validate_part`).
    pub validate: ValidateConfig,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            hand: DEFAULT_HAND.to_owned(),
            prepare: PrepareConfig::default(),
            synth: SynthConfig::default(),
            validate: ValidateConfig::default(),
        }
    }
}

impl PipelineConfig {
    /// Reads a configuration given as JSON (`null` means all defaults) and checks its values.
    /// Every problem is permanent: the same JSON will never become valid.
    pub fn from_json(value: &serde_json::Value) -> Result<Self, JobError> {
        let config = if value.is_null() {
            Self::default()
        } else {
            // The error names the setting it is about (`synth.optim.iterations: invalid type…`).
            serde_path_to_error::deserialize::<_, Self>(value).map_err(|e| {
                JobError::permanent(format!(
                    "invalid pipeline configuration: {e} (hint: `config` takes the sections \
                     `hand`, `prepare`, `synth` and `validate`; see docs/api.md)"
                ))
            })?
        };
        config.check()?;
        Ok(config)
    }

    /// Checks every section's values as its stage will (so upload refuses a configuration
    /// that would fail every job of the batch), and that the hand exists.
    pub fn check(&self) -> Result<(), JobError> {
        self.prepare.check().map_err(|e| JobError::permanent(e.to_string()))?;
        self.synth.validate().map_err(|e| JobError::permanent(e.to_string()))?;
        self.validate.check().map_err(|e| JobError::permanent(e.to_string()))?;
        let hand = self.hand_model()?;
        // Joint overrides name the hand's joints, so only the hand can check them.
        self.synth.init.joint_overrides(&hand).map_err(|e| JobError::permanent(e.to_string()))?;
        Ok(())
    }

    /// The configured hand model.
    pub fn hand_model(&self) -> Result<dexgrasp_hand::HandModel, JobError> {
        dexgrasp_hand::HandModel::builtin(&self.hand).map_err(|e| {
            JobError::permanent(format!(
                "unknown hand `{}`: {e} (hint: the built-in hands are {})",
                self.hand,
                dexgrasp_hand::HandModel::builtin_names().join(", ")
            ))
        })
    }

    /// A stable hash of the whole configuration: SHA-256 of its JSON (fields in declaration
    /// order, shortest round-trip floats), first 16 hex digits.
    pub fn config_hash(&self) -> String {
        // Serialising plain data cannot fail.
        let json = serde_json::to_vec(self).unwrap_or_default();
        hex::encode(&Sha256::digest(&json)[..8])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn null_is_the_defaults_and_partial_sections_fill_in() {
        assert_eq!(
            PipelineConfig::from_json(&serde_json::Value::Null).unwrap(),
            Default::default()
        );
        let partial = serde_json::json!({"synth": {"optim": {"iterations": 7}}});
        let config = PipelineConfig::from_json(&partial).unwrap();
        assert_eq!(config.synth.optim.iterations, 7);
        assert_eq!(config.validate, ValidateConfig::default());
        assert_ne!(config.config_hash(), PipelineConfig::default().config_hash());
    }

    #[test]
    fn unknown_fields_bad_values_and_unknown_hands_are_permanent_errors() {
        for bad in [
            serde_json::json!({"synthesis": {}}),
            serde_json::json!({"synth": {"energy": {"w_pen": -1.0}}}),
            serde_json::json!({"hand": "octopus"}),
            serde_json::json!({"prepare": {"sdf_spacing": -1.0}}),
            serde_json::json!({"synth": {"init": {"joints": {"rh_NOJ1": 0.1}}}}),
            serde_json::json!({"synth": {"init": {"joints": {"rh_FFJ3": 9.0}}}}),
            serde_json::json!([1, 2]),
        ] {
            let err = PipelineConfig::from_json(&bad).unwrap_err();
            assert!(!err.retryable, "{bad}: {err}");
        }
    }
}
