//! The `synthesize_part` job: a prepared object, one part, one style and one shard of
//! initial-pose indices in; the optimised candidates as grasp records (JSON Lines, schema 1) out,
//! as an artifact. Expansion creates the one `validate_part` job that reads it.

use dexgrasp_hand::Style;
use dexgrasp_mesh::PreparedObject;
use serde::{Deserialize, Serialize};
use serde_json::json;
use uuid::Uuid;

use crate::validate::ValidateInput;
use crate::{
    Artifact, ArtifactSet, Effects, FollowUp, JobError, JobKind, JobOutput, PipelineConfig,
    PreparedCache,
};

/// Media type of the candidates artifact: grasp records as JSON Lines.
pub const CANDIDATES_MEDIA_TYPE: &str = "application/vnd.dexgrasp.candidates+jsonl";

/// Input of a `synthesize_part` job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SynthesizeInput {
    /// The object.
    pub object_id: Uuid,
    /// Digest of the prepared-object artifact.
    pub prepared: String,
    /// Target part name.
    pub part: String,
    /// Grasp style (`wrap`, `pinch`).
    pub style: String,
    /// First initial-pose index of the shard.
    pub first_index: u64,
    /// Initial poses in the shard (`first_index .. first_index + count`).
    pub count: u64,
    /// Seed of the run.
    pub seed: u64,
    /// The resolved pipeline configuration.
    pub config: PipelineConfig,
}

/// Output of a `synthesize_part` job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SynthesizeOutput {
    /// Digest of the candidates artifact.
    pub candidates: String,
    /// Candidates in it (one per initial pose).
    pub count: u64,
    /// Hash of the synthesis configuration (as in every record).
    pub synth_config_hash: String,
    /// Lowest and median final energy (`null` for an empty shard).
    pub energy_min: Option<f64>,
    /// Median final energy.
    pub energy_median: Option<f64>,
}

/// Names the shard in dedupe keys: `{object}/{part}/{style}/{first}`.
pub(crate) fn shard_name(object_id: Uuid, part: &str, style: &str, first: u64) -> String {
    format!("{object_id}/{part}/{style}/{first}")
}

/// The dedupe key of a synthesis shard.
pub fn dedupe_key(input: &SynthesizeInput) -> String {
    format!(
        "{}/{}",
        JobKind::SynthesizePart,
        shard_name(input.object_id, &input.part, &input.style, input.first_index)
    )
}

/// A synthesis job as a [`FollowUp`].
pub fn job(input: &SynthesizeInput) -> FollowUp {
    FollowUp {
        kind: JobKind::SynthesizePart,
        dedupe_key: dedupe_key(input),
        payload: serde_json::to_value(input).unwrap_or(serde_json::Value::Null),
    }
}

pub(crate) fn required_artifacts(input: &SynthesizeInput) -> Vec<String> {
    vec![input.prepared.clone()]
}

/// The part index and style of a job, or a permanent error naming what is wrong.
pub(crate) fn part_and_style(
    object: &PreparedObject,
    part: &str,
    style: &str,
) -> Result<(usize, Style), JobError> {
    let index = object.part_index(part).ok_or_else(|| {
        let known: Vec<&str> = object.parts.iter().map(|p| p.name.as_str()).collect();
        JobError::permanent(format!(
            "the prepared object has no part `{part}` (hint: its parts are {})",
            known.join(", ")
        ))
    })?;
    let style = style.parse::<Style>().map_err(|_| {
        JobError::permanent(format!("unknown style `{style}` (hint: use wrap or pinch)"))
    })?;
    Ok((index, style))
}

pub(crate) fn run(
    input: &SynthesizeInput,
    artifacts: &ArtifactSet,
    cache: &PreparedCache,
) -> Result<JobOutput, JobError> {
    input.config.check()?;
    let object = cache.get(&input.prepared, artifacts)?;
    let hand = input.config.hand_model()?;
    let (part, style) = part_and_style(&object, &input.part, &input.style)?;
    let end = input.first_index.checked_add(input.count).ok_or_else(|| {
        JobError::permanent("`first_index + count` overflows (hint: use smaller indices)")
    })?;
    let synth = &input.config.synth;
    let candidates = dexgrasp_synth::synthesize(
        &object,
        &hand,
        part,
        style,
        input.first_index..end,
        input.seed,
        synth,
    )
    .map_err(|e| JobError::permanent(format!("synthesis of part `{}`: {e}", input.part)))?;
    let mut data = Vec::new();
    for c in &candidates {
        let record =
            dexgrasp_synth::candidate_record(&object, &hand, part, style, input.seed, synth, c);
        serde_json::to_writer(&mut data, &record)
            .map_err(|e| JobError::permanent(format!("a candidate does not serialise: {e}")))?;
        data.push(b'\n');
    }
    let mut energies: Vec<f64> = candidates.iter().map(|c| c.energy.total).collect();
    energies.sort_by(f64::total_cmp);
    let artifact = Artifact::new(CANDIDATES_MEDIA_TYPE, data);
    let output = SynthesizeOutput {
        candidates: artifact.digest.clone(),
        count: candidates.len() as u64,
        synth_config_hash: synth.config_hash(),
        energy_min: energies.first().copied(),
        energy_median: energies.get(energies.len() / 2).copied(),
    };
    let result = serde_json::to_value(&output)
        .map_err(|e| JobError::permanent(format!("synthesis output does not serialise: {e}")))?;
    Ok(JobOutput { result, grasps: Vec::new(), artifacts: vec![artifact] })
}

pub(crate) fn expand(
    input: &SynthesizeInput,
    output: SynthesizeOutput,
) -> Result<Effects, JobError> {
    let validate = ValidateInput {
        object_id: input.object_id,
        prepared: input.prepared.clone(),
        candidates: output.candidates.clone(),
        part: input.part.clone(),
        style: input.style.clone(),
        first_index: input.first_index,
        count: input.count,
        seed: input.seed,
        config: input.config.clone(),
    };
    let summary = json!({
        "candidates": output.candidates,
        "count": output.count,
        "synth_config_hash": output.synth_config_hash,
        "config_hash": input.config.config_hash(),
        "energy_min": output.energy_min,
        "energy_median": output.energy_median,
    });
    Ok(Effects {
        summary,
        grasps: Vec::new(),
        yields: Vec::new(),
        follow_ups: vec![crate::validate::job(&validate)],
        object: None,
    })
}
