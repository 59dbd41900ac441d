//! From a worker's report to what the store commits: DAG expansion on completion.
//!
//! The pipeline decides what a finished job means ([`dexgrasp_pipeline::expand`]: grasps,
//! yields, object findings, follow-up jobs with dedupe keys); this module translates that into
//! the store's [`Completion`], which commits the job's state change with all of it in one
//! transaction. Expansion is pure and follow-ups carry dedupe keys, so a repeated completion
//! (or two coordinator replicas completing the same job) creates nothing twice.

use dexgrasp_format::packed::PackedGrasp;
use dexgrasp_pipeline::{Effects, JobKind, JobResult};
use dexgrasp_proto::v1::ArtifactUpload;
use dexgrasp_store::{
    Completion, NewArtifact, NewJob, NewPart, ObjectPrepared, PartYield, Sha256Digest,
};

/// Why a report cannot be turned into a completion.
#[derive(Debug, thiserror::Error)]
pub enum CompletionError {
    /// An uploaded artifact's bytes do not match its digest (corrupted in transit or a bug).
    #[error("artifact {claimed} does not match its content (sha256 {actual}) (hint: the upload was corrupted; the worker should retry)")]
    DigestMismatch {
        /// Digest the worker sent.
        claimed: String,
        /// Digest of the bytes received.
        actual: String,
    },
    /// The result does not fit the job (unknown kind, malformed output, bad digest).
    #[error("{0}")]
    BadResult(String),
}

/// Checks uploaded artifacts against their digests.
pub fn artifacts(uploads: Vec<ArtifactUpload>) -> Result<Vec<NewArtifact>, CompletionError> {
    uploads
        .into_iter()
        .map(|upload| {
            let artifact = NewArtifact::new(media_type(&upload.kind), upload.data);
            let actual = artifact.digest().to_hex();
            if actual != upload.sha256 {
                return Err(CompletionError::DigestMismatch { claimed: upload.sha256, actual });
            }
            Ok(artifact)
        })
        .collect()
}

fn media_type(kind: &str) -> String {
    if kind.contains('/') {
        kind.to_owned()
    } else if kind.is_empty() {
        "application/octet-stream".to_owned()
    } else {
        format!("application/vnd.dexgrasp.{kind}")
    }
}

/// The completion of a job of `kind` with input `payload` whose worker reported `result` and
/// `grasps` and uploaded `artifacts`.
pub fn completion_of<R: JobResult + ?Sized>(
    kind: &str,
    payload: &serde_json::Value,
    result: &R,
    grasps: Vec<PackedGrasp>,
    artifacts: Vec<NewArtifact>,
) -> Result<Completion, CompletionError> {
    let kind: JobKind = kind
        .parse()
        .map_err(|e: dexgrasp_pipeline::JobError| CompletionError::BadResult(e.message))?;
    let effects = dexgrasp_pipeline::expand(kind, payload, result, grasps)
        .map_err(|e| CompletionError::BadResult(e.message))?;
    into_completion(effects, artifacts)
}

/// Translates pipeline effects into the store's completion.
pub fn into_completion(
    effects: Effects,
    artifacts: Vec<NewArtifact>,
) -> Result<Completion, CompletionError> {
    let object_prepared = match effects.object {
        None => None,
        Some(found) => {
            let prepared = found
                .prepared
                .map(|d| d.parse::<Sha256Digest>())
                .transpose()
                .map_err(|e| CompletionError::BadResult(e.to_string()))?;
            Some(ObjectPrepared {
                prepared,
                transform: found.transform,
                category: found.category,
                info: found.info,
                parts: found
                    .parts
                    .into_iter()
                    .map(|p| NewPart {
                        name: p.name,
                        category: p.category,
                        obb: p.obb,
                        info: p.info,
                    })
                    .collect(),
            })
        }
    };
    Ok(Completion {
        result: Some(effects.summary),
        artifacts,
        grasps: effects.grasps,
        yields: effects
            .yields
            .into_iter()
            .map(|y| PartYield {
                part: y.part,
                style: y.style,
                candidates: y.candidates,
                valid: y.valid,
                rejections: y.rejections,
            })
            .collect(),
        follow_ups: effects
            .follow_ups
            .into_iter()
            .map(|f| NewJob::new(f.kind.as_str(), f.dedupe_key, f.payload))
            .collect(),
        object_prepared,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_artifact_whose_bytes_do_not_match_its_digest_is_refused() {
        let good = ArtifactUpload {
            // FIPS 180-2, appendix B.1: SHA-256("abc").
            sha256: "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad".into(),
            kind: "echo".into(),
            data: b"abc".to_vec(),
        };
        let stored = artifacts(vec![good.clone()]).unwrap();
        assert_eq!(stored[0].media_type, "application/vnd.dexgrasp.echo");
        let bad = ArtifactUpload { data: b"abd".to_vec(), ..good };
        assert!(matches!(artifacts(vec![bad]), Err(CompletionError::DigestMismatch { .. })));
    }
}
