//! The `echo` job: the engine's own deterministic test kind.
//!
//! It does what its payload says and nothing else: `work` rounds of SHA-256 (real CPU time, so
//! that a worker can be killed in the middle of a job), an optional artifact of
//! `artifact_bytes` pseudo-random bytes, `grasps` synthetic grasp records, an optional failure,
//! and `children` that become follow-up jobs reading this job's artifact. Everything derives
//! from the payload, so two runs give byte-identical output; the engine's tests compare what
//! the coordinator stored against a [`local`](crate::local) run of the same payloads.
//!
//! The grasp records are synthetic (well-formed, marked valid), not physical grasps.

use std::collections::BTreeMap;

use dexgrasp_format::packed::PackedGrasp;
use dexgrasp_format::{GraspRecord, Validation, Wrist, SCHEMA_VERSION};
use serde::{Deserialize, Serialize};
use sha2::{Digest as _, Sha256};

use crate::{Artifact, ArtifactSet, Effects, FollowUp, JobError, JobKind, JobOutput, ShardYield};

/// Media type of the artifact an echo job emits.
pub const ECHO_MEDIA_TYPE: &str = "application/vnd.dexgrasp.echo";

/// Input of an echo job.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EchoInput {
    /// Names the job; its dedupe key is `echo:{key}`.
    pub key: String,
    /// Object category written into the grasp records.
    #[serde(default)]
    pub object: String,
    /// Part written into the grasp records.
    #[serde(default)]
    pub part: String,
    /// Style written into the grasp records.
    #[serde(default)]
    pub style: String,
    /// Seed of the records.
    #[serde(default)]
    pub seed: u64,
    /// Index of the first record.
    #[serde(default)]
    pub first_index: u64,
    /// How many grasp records to emit.
    #[serde(default)]
    pub grasps: u32,
    /// Rounds of SHA-256 to compute (about 3 million per second on one core).
    #[serde(default)]
    pub work: u32,
    /// Size of the artifact to emit, bytes; 0 emits none.
    #[serde(default)]
    pub artifact_bytes: u32,
    /// An artifact to read and fold into the hash (set on children to their parent's artifact).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_artifact: Option<String>,
    /// Fail instead of producing output.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fail: Option<EchoFailure>,
    /// Follow-up jobs to enqueue on completion.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub children: Vec<EchoInput>,
}

/// A failure an echo job reports on purpose.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EchoFailure {
    /// The error message.
    pub message: String,
    /// Whether it is reported as retryable.
    pub retryable: bool,
}

/// Output of an echo job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EchoOutput {
    /// Hex SHA-256 after all rounds.
    pub chain: String,
    /// Digest of the emitted artifact.
    #[serde(default)]
    pub artifact: Option<String>,
}

/// The dedupe key of an echo job.
pub fn dedupe_key(input: &EchoInput) -> String {
    format!("echo:{}", input.key)
}

/// An echo job as a [`FollowUp`] (also the way to submit one).
pub fn job(input: &EchoInput) -> FollowUp {
    FollowUp {
        kind: JobKind::Echo,
        dedupe_key: dedupe_key(input),
        // Serialising a plain struct of strings and numbers into a JSON value cannot fail.
        payload: serde_json::to_value(input).unwrap_or(serde_json::Value::Null),
    }
}

pub(crate) fn required_artifacts(input: &EchoInput) -> Vec<String> {
    input.input_artifact.iter().cloned().collect()
}

pub(crate) fn run(input: &EchoInput, artifacts: &ArtifactSet) -> Result<JobOutput, JobError> {
    if let Some(fail) = &input.fail {
        return Err(JobError { message: fail.message.clone(), retryable: fail.retryable });
    }
    let mut hasher = Sha256::new();
    hasher.update(input.key.as_bytes());
    hasher.update(input.seed.to_le_bytes());
    if let Some(digest) = &input.input_artifact {
        hasher.update(artifacts.get(digest)?);
    }
    let mut state: [u8; 32] = hasher.finalize().into();
    for _ in 0..input.work {
        state = Sha256::digest(state).into();
    }
    let artifact = (input.artifact_bytes > 0)
        .then(|| Artifact::new(ECHO_MEDIA_TYPE, stream(&state, input.artifact_bytes as usize)));
    let grasps =
        (0..u64::from(input.grasps)).map(|i| record(input, input.first_index + i)).collect();
    let output = EchoOutput {
        chain: hex::encode(state),
        artifact: artifact.as_ref().map(|a| a.digest.clone()),
    };
    let result = serde_json::to_value(&output)
        .map_err(|e| JobError::permanent(format!("echo output does not serialise: {e}")))?;
    Ok(JobOutput { result, grasps, artifacts: artifact.into_iter().collect() })
}

pub(crate) fn expand(
    input: &EchoInput,
    output: EchoOutput,
    grasps: Vec<PackedGrasp>,
) -> Result<Effects, JobError> {
    crate::expand::grasps_of_part(JobKind::Echo, &grasps, &input.part, &input.style)?;
    let summary = serde_json::json!({
        "chain": output.chain,
        "artifact": output.artifact,
        "grasps": grasps.len(),
    });
    let yields = if grasps.is_empty() {
        Vec::new()
    } else {
        let n = grasps.len() as u64;
        vec![ShardYield {
            part: input.part.clone(),
            style: input.style.clone(),
            candidates: n,
            valid: n,
            rejections: BTreeMap::new(),
        }]
    };
    let follow_ups = input
        .children
        .iter()
        .map(|child| {
            let mut child = child.clone();
            if child.input_artifact.is_none() {
                child.input_artifact.clone_from(&output.artifact);
            }
            job(&child)
        })
        .collect();
    Ok(Effects { summary, grasps, yields, follow_ups, object: None })
}

/// `len` pseudo-random bytes: SHA-256 in counter mode keyed by `state`.
fn stream(state: &[u8; 32], len: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(len + 32);
    let mut counter = 0u64;
    while out.len() < len {
        let mut h = Sha256::new();
        h.update(state);
        h.update(counter.to_le_bytes());
        out.extend_from_slice(&h.finalize());
        counter += 1;
    }
    out.truncate(len);
    out
}

/// A uniform number in [0, 1) from 8 bytes of `h`.
fn unit(h: &[u8], at: usize) -> f64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&h[at..at + 8]);
    (u64::from_le_bytes(b) >> 11) as f64 / (1u64 << 53) as f64
}

/// A synthetic, well-formed grasp record determined by (object, part, style, seed, index).
fn record(input: &EchoInput, index: u64) -> GraspRecord {
    let mut h = Sha256::new();
    for field in [&input.object, &input.part, &input.style] {
        h.update(field.as_bytes());
        h.update([0]);
    }
    h.update(input.seed.to_le_bytes());
    h.update(index.to_le_bytes());
    let h: [u8; 32] = h.finalize().into();
    let translation = [unit(&h, 0) * 0.2 - 0.1, unit(&h, 8) * 0.2 - 0.1, unit(&h, 16) * 0.2 - 0.1];
    let joints: BTreeMap<String, f64> = ["rh_FFJ3", "rh_MFJ3", "rh_THJ4"]
        .iter()
        .enumerate()
        .map(|(i, n)| ((*n).to_owned(), unit(&h, 8 * i + 1)))
        .collect();
    let fingers = vec!["thumb".to_owned(), "index".to_owned()];
    GraspRecord {
        schema: SCHEMA_VERSION,
        object: input.object.clone(),
        part: input.part.clone(),
        style: input.style.clone(),
        seed: input.seed,
        index,
        hand: "shadow_right".to_owned(),
        object_transform: None,
        wrist: Wrist { translation, quat_wxyz: [1.0, 0.0, 0.0, 0.0] },
        joints,
        energy: BTreeMap::from([("total".to_owned(), unit(&h, 24))]),
        config_hash: String::new(),
        validation: Some(Validation {
            valid: true,
            reasons: Vec::new(),
            pen_mm: unit(&h, 2) * 3.0,
            spen_mm: unit(&h, 3) * 3.0,
            gravity: BTreeMap::new(),
            q1: unit(&h, 4) * 0.1,
            caption: format!(
                "Grasp the {} of the {} object, with contacts on {}",
                input.part,
                input.object,
                crate::echo::join_fingers(&fingers)
            ),
            contact_fingers: fingers,
            touches_part: true,
            grasps_part: false,
            pregrasp: BTreeMap::new(),
            squeeze: BTreeMap::new(),
        }),
    }
}

fn join_fingers(fingers: &[String]) -> String {
    fingers.join(" and ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input() -> EchoInput {
        EchoInput {
            key: "a".into(),
            object: "mug".into(),
            part: "handle".into(),
            style: "wrap".into(),
            seed: 7,
            grasps: 3,
            work: 10,
            artifact_bytes: 100,
            ..Default::default()
        }
    }

    #[test]
    fn zero_rounds_of_an_empty_key_is_sha256_of_the_seed_bytes() {
        // With no work, `chain` is SHA-256(key ‖ seed as 8 little-endian bytes).
        let job = EchoInput { key: String::new(), seed: 0, ..Default::default() };
        let out = run(&job, &ArtifactSet::new()).unwrap();
        let expected = hex::encode(Sha256::digest([0u8; 8]));
        assert_eq!(out.result["chain"], serde_json::Value::String(expected));
        assert!(out.artifacts.is_empty());
    }

    #[test]
    fn artifact_is_named_by_its_digest_and_has_the_asked_size() {
        let out = run(&input(), &ArtifactSet::new()).unwrap();
        assert_eq!(out.artifacts.len(), 1);
        let a = &out.artifacts[0];
        assert_eq!(a.data.len(), 100);
        assert_eq!(a.digest, crate::artifact::digest_hex(&a.data));
        assert_eq!(out.result["artifact"], serde_json::Value::String(a.digest.clone()));
    }

    #[test]
    fn records_depend_on_their_identity_not_on_the_shard() {
        // Index 4 of a shard starting at 3 equals index 4 of a shard starting at 4.
        let a =
            run(&EchoInput { first_index: 3, grasps: 2, ..input() }, &ArtifactSet::new()).unwrap();
        let b =
            run(&EchoInput { first_index: 4, grasps: 1, ..input() }, &ArtifactSet::new()).unwrap();
        assert_eq!(a.grasps[1], b.grasps[0]);
        assert_eq!(b.grasps[0].index, 4);
    }

    #[test]
    fn grasps_for_another_part_or_from_a_kind_without_grasps_are_a_malformed_output() {
        let job = input();
        let out = run(&job, &ArtifactSet::new()).unwrap();
        let payload = serde_json::to_value(&job).unwrap();
        let expand = |kind, records: &[GraspRecord]| {
            crate::expand(kind, &payload, &out.result, crate::pack_grasps(records).unwrap())
        };
        assert_eq!(expand(JobKind::Echo, &out.grasps).unwrap().grasps.len(), 3);
        let mut other = out.grasps.clone();
        other[1].part = "body".into();
        let err = expand(JobKind::Echo, &other).unwrap_err();
        assert!(!err.retryable && err.message.contains("part `body`"), "{err:?}");
        other[1].part = job.part.clone();
        other[2].style = "pinch".into();
        assert!(expand(JobKind::Echo, &other).unwrap_err().message.contains("style `pinch`"));
        for kind in [JobKind::PrepareObject, JobKind::SynthesizePart] {
            let err = expand(kind, &out.grasps).unwrap_err();
            assert!(err.message.contains("3 grasps from a kind that makes none"), "{err:?}");
        }
    }

    #[test]
    fn failure_is_reported_with_its_retryability() {
        let job = EchoInput {
            fail: Some(EchoFailure { message: "boom".into(), retryable: false }),
            ..input()
        };
        let err = run(&job, &ArtifactSet::new()).unwrap_err();
        assert_eq!(err, JobError::permanent("boom"));
    }

    #[test]
    fn children_inherit_the_parent_artifact_and_a_missing_one_is_transient() {
        let parent = EchoInput {
            children: vec![EchoInput { key: "c".into(), ..Default::default() }],
            ..input()
        };
        let out = run(&parent, &ArtifactSet::new()).unwrap();
        let grasps = crate::pack_grasps(&out.grasps).unwrap();
        let effects = expand(&parent, serde_json::from_value(out.result).unwrap(), grasps).unwrap();
        assert_eq!(effects.grasps.len(), 3);
        assert_eq!(effects.follow_ups.len(), 1);
        let child: EchoInput =
            serde_json::from_value(effects.follow_ups[0].payload.clone()).unwrap();
        assert_eq!(child.input_artifact.as_deref(), Some(out.artifacts[0].digest.as_str()));
        assert!(run(&child, &ArtifactSet::new()).unwrap_err().retryable);
        let mut set = ArtifactSet::new();
        set.insert(
            out.artifacts[0].digest.clone(),
            std::sync::Arc::new(out.artifacts[0].data.clone()),
        );
        assert!(run(&child, &set).is_ok());
    }
}
