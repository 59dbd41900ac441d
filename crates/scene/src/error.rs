//! The crate's typed errors.

use thiserror::Error;

/// Everything that can go wrong while building a tabletop scene.
#[derive(Debug, Error)]
pub enum SceneError {
    /// A configuration value is out of its valid range.
    #[error(
        "invalid tabletop configuration: {0} (hint: fix the value or remove it to use the default)"
    )]
    InvalidConfig(String),
    /// The object cannot be simulated or rendered.
    #[error("object `{object}`: {message}")]
    Object {
        /// The object's category.
        object: String,
        /// What is wrong with it.
        message: String,
    },
    /// A grasp record cannot be placed on the table.
    #[error("grasp {index}: {message}")]
    BadGrasp {
        /// 1-based position of the record.
        index: usize,
        /// What is wrong with it.
        message: String,
    },
    /// Writing an output file failed.
    #[error("writing {path}: {message}")]
    Write {
        /// The file.
        path: String,
        /// The underlying error.
        message: String,
    },
}
