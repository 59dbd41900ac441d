//! The `validate_part` job: a prepared object and one shard's candidates in; every candidate
//! judged by `dexgrasp_validate` (penetration, self-penetration, part alignment, gravity test,
//! Q1, caption, pregrasp and squeeze) out. Expansion stores the **valid** grasps as grasp rows
//! and the shard's yield (candidates, valid, rejection counts by reason).

use std::collections::BTreeMap;

use dexgrasp_format::packed::PackedGrasp;
use dexgrasp_format::GraspRecord;
use dexgrasp_validate::{HandSpec, Validator};
use serde::{Deserialize, Serialize};
use serde_json::json;
use uuid::Uuid;

use crate::{
    ArtifactSet, Effects, FollowUp, JobError, JobKind, JobOutput, PipelineConfig, PreparedCache,
    ShardYield,
};

/// Input of a `validate_part` job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidateInput {
    /// The object.
    pub object_id: Uuid,
    /// Digest of the prepared-object artifact.
    pub prepared: String,
    /// Digest of the candidates artifact (JSON Lines grasp records).
    pub candidates: String,
    /// Target part name.
    pub part: String,
    /// Grasp style.
    pub style: String,
    /// First initial-pose index of the shard.
    pub first_index: u64,
    /// Initial poses in the shard.
    pub count: u64,
    /// Seed of the synthesis run.
    pub seed: u64,
    /// The resolved pipeline configuration.
    pub config: PipelineConfig,
}

/// Output of a `validate_part` job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidateOutput {
    /// Candidates judged.
    pub candidates: u64,
    /// Candidates that passed every check.
    pub valid: u64,
    /// Rejection counts by reason code; a candidate may have several reasons, so the counts add
    /// up to at least `candidates − valid`.
    pub rejections: BTreeMap<String, u64>,
}

/// The dedupe key of a validation shard.
pub fn dedupe_key(input: &ValidateInput) -> String {
    format!(
        "{}/{}",
        JobKind::ValidatePart,
        crate::synthesize::shard_name(
            input.object_id,
            &input.part,
            &input.style,
            input.first_index
        )
    )
}

/// A validation job as a [`FollowUp`].
pub fn job(input: &ValidateInput) -> FollowUp {
    FollowUp {
        kind: JobKind::ValidatePart,
        dedupe_key: dedupe_key(input),
        payload: serde_json::to_value(input).unwrap_or(serde_json::Value::Null),
    }
}

pub(crate) fn required_artifacts(input: &ValidateInput) -> Vec<String> {
    vec![input.prepared.clone(), input.candidates.clone()]
}

/// Reads a JSON Lines artifact of grasp records; a bad line is a permanent error.
pub(crate) fn read_records(digest: &str, data: &[u8]) -> Result<Vec<GraspRecord>, JobError> {
    let text = std::str::from_utf8(data).map_err(|_| {
        JobError::permanent(format!("candidates artifact {digest} is not UTF-8 text"))
    })?;
    text.lines()
        .enumerate()
        .filter(|(_, line)| !line.trim().is_empty())
        .map(|(n, line)| {
            serde_json::from_str(line).map_err(|e| {
                JobError::permanent(format!(
                    "candidates artifact {digest}, line {}: not a grasp record: {e}",
                    n + 1
                ))
            })
        })
        .collect()
}

pub(crate) fn run(
    input: &ValidateInput,
    artifacts: &ArtifactSet,
    cache: &PreparedCache,
) -> Result<JobOutput, JobError> {
    input.config.check()?;
    let object = cache.get(&input.prepared, artifacts)?;
    let mut records = read_records(&input.candidates, artifacts.get(&input.candidates)?)?;
    crate::synthesize::part_and_style(&object, &input.part, &input.style)?;
    if let Some(other) = records.iter().find(|r| r.part != input.part || r.style != input.style) {
        return Err(JobError::permanent(format!(
            "candidate {} is for part `{}` / style `{}`, not `{}` / `{}` (hint: the job names \
             the wrong candidates artifact)",
            other.index, other.part, other.style, input.part, input.style
        )));
    }
    let hand = input.config.hand_model()?;
    let spec = HandSpec::from_model(&hand).map_err(|e| JobError::permanent(e.to_string()))?;
    let validator = Validator::new(&*object, spec, input.config.validate.clone())
        .map_err(|e| JobError::permanent(e.to_string()))?;
    dexgrasp_validate::validate_records_with(&validator, &mut records)
        .map_err(|e| JobError::permanent(e.to_string()))?;
    let mut rejections: BTreeMap<String, u64> = BTreeMap::new();
    let mut grasps = Vec::new();
    let candidates = records.len() as u64;
    for record in records {
        let Some(validation) = &record.validation else { continue };
        for reason in &validation.reasons {
            *rejections.entry(reason.clone()).or_default() += 1;
        }
        if validation.valid {
            grasps.push(record);
        }
    }
    let output = ValidateOutput { candidates, valid: grasps.len() as u64, rejections };
    let result = serde_json::to_value(&output)
        .map_err(|e| JobError::permanent(format!("validation output does not serialise: {e}")))?;
    // The valid grasps, each with its validation, in index order.
    Ok(JobOutput { result, grasps, artifacts: Vec::new() })
}

pub(crate) fn expand(
    input: &ValidateInput,
    output: ValidateOutput,
    grasps: Vec<PackedGrasp>,
) -> Result<Effects, JobError> {
    if output.valid != grasps.len() as u64 || output.valid > output.candidates {
        return Err(JobError::permanent(format!(
            "validation output is inconsistent: {} valid of {} candidates but {} grasps",
            output.valid,
            output.candidates,
            grasps.len()
        )));
    }
    if let Some((reason, count)) = output.rejections.iter().find(|(_, &n)| n > output.candidates) {
        return Err(JobError::permanent(format!(
            "validation output is inconsistent: {count} rejections for `{}` of {} candidates",
            reason.escape_debug(),
            output.candidates
        )));
    }
    crate::expand::grasps_of_part(JobKind::ValidatePart, &grasps, &input.part, &input.style)?;
    let summary = json!({
        "candidates": output.candidates,
        "valid": output.valid,
        "rejections": output.rejections,
        "config_hash": input.config.config_hash(),
    });
    let yields = vec![ShardYield {
        part: input.part.clone(),
        style: input.style.clone(),
        candidates: output.candidates,
        valid: output.valid,
        rejections: output.rejections,
    }];
    Ok(Effects { summary, grasps, yields, follow_ups: Vec::new(), object: None })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input() -> ValidateInput {
        ValidateInput {
            object_id: Uuid::nil(),
            prepared: "p".into(),
            candidates: "c".into(),
            part: "handle".into(),
            style: "wrap".into(),
            first_index: 0,
            count: 3,
            seed: 1,
            config: PipelineConfig::default(),
        }
    }

    fn packed(part: &str, style: &str, indices: std::ops::Range<u64>) -> Vec<PackedGrasp> {
        let records: Vec<GraspRecord> = indices
            .map(|index| {
                serde_json::from_value(json!({
                    "schema": 1, "hand": "shadow_right", "part": part, "style": style,
                    "seed": 1, "index": index,
                    "wrist": {"translation": [0.0, 0.0, 0.1], "quat_wxyz": [1.0, 0.0, 0.0, 0.0]},
                    "joints": {"rh_FFJ1": 0.1}
                }))
                .unwrap()
            })
            .collect();
        crate::pack_grasps(&records).unwrap()
    }

    #[test]
    fn the_grasps_must_be_the_valid_count_and_of_the_jobs_part_and_style() {
        let output = || ValidateOutput { candidates: 3, valid: 2, rejections: BTreeMap::new() };
        let effects = expand(&input(), output(), packed("handle", "wrap", 0..2)).unwrap();
        assert_eq!(effects.grasps.len(), 2);
        assert_eq!((effects.yields[0].candidates, effects.yields[0].valid), (3, 2));
        for (grasps, says) in [
            (packed("handle", "wrap", 0..1), "2 valid of 3 candidates but 1 grasps"),
            (packed("handle", "wrap", 0..3), "2 valid of 3 candidates but 3 grasps"),
            (packed("body", "wrap", 0..2), "part `body`"),
            (packed("handle", "pinch", 0..2), "style `pinch`"),
        ] {
            let err = expand(&input(), output(), grasps).unwrap_err();
            assert!(!err.retryable && err.message.contains(says), "{err:?}");
        }
        // A reason cannot reject more candidates than there are.
        let rejections = BTreeMap::from([("penetration".to_owned(), 4)]);
        let err = expand(
            &input(),
            ValidateOutput { rejections, ..output() },
            packed("handle", "wrap", 0..2),
        )
        .unwrap_err();
        assert!(!err.retryable && err.message.contains("4 rejections for `penetration` of 3"));
    }
}
