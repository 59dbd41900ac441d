//! The job kinds.

use std::fmt;
use std::str::FromStr;

use crate::JobError;

/// What a job does. The names are the wire and database names (`jobs.kind`, `LeaseRequest.kinds`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum JobKind {
    /// The engine's own deterministic test job ([`crate::echo`]): hashes, emits synthetic grasp
    /// records and follow-ups as its payload says. Used by the engine's tests and benchmarks.
    Echo,
    /// Loads and prepares an object ([`crate::prepare`]); expands into synthesis shards.
    PrepareObject,
    /// Synthesizes one shard of candidates for one part and style ([`crate::synthesize`]);
    /// expands into the shard's validation.
    SynthesizePart,
    /// Validates one shard's candidates ([`crate::validate`]); stores the valid grasps.
    ValidatePart,
}

impl JobKind {
    /// Every kind.
    pub const ALL: [JobKind; 4] =
        [Self::Echo, Self::PrepareObject, Self::SynthesizePart, Self::ValidatePart];

    /// The wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Echo => "echo",
            Self::PrepareObject => "prepare_object",
            Self::SynthesizePart => "synthesize_part",
            Self::ValidatePart => "validate_part",
        }
    }
}

impl fmt::Display for JobKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for JobKind {
    type Err = JobError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL.into_iter().find(|k| k.as_str() == s).ok_or_else(|| {
            let known: Vec<&str> = Self::ALL.iter().map(|k| k.as_str()).collect();
            JobError::permanent(format!(
                "unknown job kind `{s}` (hint: this worker runs {})",
                known.join(", ")
            ))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_are_permanent_errors() {
        for kind in JobKind::ALL {
            assert_eq!(kind.as_str().parse::<JobKind>().ok(), Some(kind));
        }
        let err = "reticulate".parse::<JobKind>().unwrap_err();
        assert!(!err.retryable);
        assert!(err.message.contains("reticulate"));
    }
}
