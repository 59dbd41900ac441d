//! What a finished job means for the engine: the rows and follow-up jobs committed with it.

use std::collections::BTreeMap;

use dexgrasp_format::packed::PackedGrasp;

use crate::{echo, parse, prepare, synthesize, validate, JobError, JobKind};

/// A job to enqueue after another completed (DAG expansion).
#[derive(Debug, Clone, PartialEq)]
pub struct FollowUp {
    /// Kind.
    pub kind: JobKind,
    /// Unique per logical job, so that expanding the same completion twice creates nothing new.
    pub dedupe_key: String,
    /// Input, the kind's input type as JSON.
    pub payload: serde_json::Value,
}

/// Validation counts of one shard for one part and style.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ShardYield {
    /// Part name.
    pub part: String,
    /// Style (`wrap`, `pinch`).
    pub style: String,
    /// Candidates validated.
    pub candidates: u64,
    /// Candidates kept.
    pub valid: u64,
    /// Candidates rejected, by reason code.
    pub rejections: BTreeMap<String, u64>,
}

/// A part as the prepare job found it.
#[derive(Debug, Clone, PartialEq)]
pub struct PartFindings {
    /// Name.
    pub name: String,
    /// Category (DexVLG's rules), e.g. `handle`.
    pub category: String,
    /// Oriented bounding box in the normalised object frame, metres, as JSON.
    pub obb: Option<serde_json::Value>,
    /// Anything else worth keeping.
    pub info: serde_json::Value,
}

/// What preparing an object found.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectFindings {
    /// Digest of the prepared-object artifact.
    pub prepared: Option<String>,
    /// Normalising transform (`dexgrasp_format::ObjectTransform`) as JSON.
    pub transform: Option<serde_json::Value>,
    /// Object category, when the job determined one.
    pub category: Option<String>,
    /// Summary (convex piece count, …).
    pub info: serde_json::Value,
    /// Parts.
    pub parts: Vec<PartFindings>,
}

/// Everything a completion commits besides the job's state change.
#[derive(Debug, Clone, PartialEq)]
pub struct Effects {
    /// Small summary kept on the job row (bulky parts of the output removed).
    pub summary: serde_json::Value,
    /// Grasp rows to store, packed.
    pub grasps: Vec<PackedGrasp>,
    /// Validation counts to add to the running totals.
    pub yields: Vec<ShardYield>,
    /// Jobs to enqueue.
    pub follow_ups: Vec<FollowUp>,
    /// The prepare job's findings.
    pub object: Option<ObjectFindings>,
}

impl Effects {
    /// Effects with only a summary.
    pub fn summary(summary: serde_json::Value) -> Self {
        Self {
            summary,
            grasps: Vec::new(),
            yields: Vec::new(),
            follow_ups: Vec::new(),
            object: None,
        }
    }
}

/// The effects of a job of `kind` with input `payload` that produced `result` and `grasps`.
/// Pure: expanding the same completion twice gives the same follow-ups with the same dedupe
/// keys. Grasps from a kind that makes none, or for another part or style than the job's, are
/// a malformed output.
pub fn expand<R: JobResult + ?Sized>(
    kind: JobKind,
    payload: &serde_json::Value,
    result: &R,
    grasps: Vec<PackedGrasp>,
) -> Result<Effects, JobError> {
    match kind {
        JobKind::Echo => echo::expand(&parse(kind, payload)?, parse_output(kind, result)?, grasps),
        JobKind::PrepareObject => {
            no_grasps(kind, &grasps)?;
            prepare::expand(&parse(kind, payload)?, parse_output(kind, result)?)
        }
        JobKind::SynthesizePart => {
            no_grasps(kind, &grasps)?;
            synthesize::expand(&parse(kind, payload)?, parse_output(kind, result)?)
        }
        JobKind::ValidatePart => {
            validate::expand(&parse(kind, payload)?, parse_output(kind, result)?, grasps)
        }
    }
}

fn no_grasps(kind: JobKind, grasps: &[PackedGrasp]) -> Result<(), JobError> {
    if grasps.is_empty() {
        return Ok(());
    }
    Err(JobError::permanent(format!(
        "malformed `{kind}` output: {} grasps from a kind that makes none",
        grasps.len()
    )))
}

/// Checks that every grasp is for the job's `part` and `style`.
pub(crate) fn grasps_of_part(
    kind: JobKind,
    grasps: &[PackedGrasp],
    part: &str,
    style: &str,
) -> Result<(), JobError> {
    match grasps.iter().map(PackedGrasp::keys).find(|k| k.part != part || k.style != style) {
        None => Ok(()),
        Some(k) => Err(JobError::permanent(format!(
            "malformed `{kind}` output: grasp {} is for part `{}` / style `{}`, not the job's \
             `{part}` / `{style}`",
            k.index, k.part, k.style
        ))),
    }
}

/// A job's output as it reaches [`expand`]: the JSON text a worker sent, or a `Value` (a local
/// run). The text is parsed straight into the kind's output type, at half the cost of a `Value`
/// first and the type from that (`cargo bench -p dexgrasp-store --bench packed`: 13 µs against
/// 29 µs for a grasp record's JSON); outputs are small now that their grasps travel packed
/// beside them, but an output type needs no detour through a `Value` either.
pub trait JobResult {
    /// The output as a `T`.
    fn parse_as<T: serde::de::DeserializeOwned>(&self) -> serde_json::Result<T>;
}

impl JobResult for serde_json::Value {
    fn parse_as<T: serde::de::DeserializeOwned>(&self) -> serde_json::Result<T> {
        T::deserialize(self)
    }
}

/// JSON text.
impl JobResult for [u8] {
    fn parse_as<T: serde::de::DeserializeOwned>(&self) -> serde_json::Result<T> {
        serde_json::from_slice(self)
    }
}

/// Parses a job's output; a mismatch is permanent (the worker runs another pipeline version).
fn parse_output<T: serde::de::DeserializeOwned, R: JobResult + ?Sized>(
    kind: JobKind,
    result: &R,
) -> Result<T, JobError> {
    result.parse_as().map_err(|e| {
        JobError::permanent(format!(
            "malformed `{kind}` output: {e} (hint: the worker must run the coordinator's pipeline version)"
        ))
    })
}
