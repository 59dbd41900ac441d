//! The crate's typed errors.

use thiserror::Error;

/// Everything that can go wrong while synthesizing grasps.
#[derive(Debug, Error)]
pub enum SynthError {
    /// The requested part index does not exist on the object.
    #[error("part index {index} is out of range: the object has {count} parts (hint: pick one of the object's part names)")]
    UnknownPart {
        /// The index asked for.
        index: usize,
        /// How many parts the object has.
        count: usize,
    },
    /// The target part has no surface samples, so no grasp point can be drawn on it.
    #[error(
        "part `{part}` has no surface samples (hint: prepare the object with more surface samples)"
    )]
    NoSamplesOnPart {
        /// The part's name.
        part: String,
    },
    /// A configuration value is out of its valid range.
    #[error("invalid synthesis configuration: {0} (hint: fix the value or remove it to use the default)")]
    InvalidConfig(String),
    /// The hand model does not fit what the optimiser supports.
    #[error("unsupported hand model: {0}")]
    UnsupportedHand(String),
    /// The reference QP solver failed.
    #[error("force-closure QP solver failed: {0}")]
    Solver(String),
}
