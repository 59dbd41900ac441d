//! Errors of the validation library.

/// Everything that can go wrong before a grasp can be judged. A grasp that is judged and fails
/// is not an error: it is a [`dexgrasp_format::Validation`] with reasons.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    /// A configuration value is unusable.
    #[error("invalid validation config `{field}`: {message} (hint: fix the value or remove it to use the default)")]
    Config {
        /// Dotted field name.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The hand description cannot be articulated.
    #[error("hand model `{hand}` cannot be validated: {message}")]
    Hand {
        /// Hand model name.
        hand: String,
        /// What is wrong.
        message: String,
    },
    /// The object has nothing the simulation can hold.
    #[error("object `{object}` cannot be validated: {message}")]
    Object {
        /// Object category.
        object: String,
        /// What is wrong.
        message: String,
    },
    /// A record names a part the object does not have.
    #[error("record {index}: unknown part `{part}` (hint: the object's parts are: {known})")]
    UnknownPart {
        /// 1-based position of the record in the input.
        index: usize,
        /// The part it names.
        part: String,
        /// The object's part names, comma-separated.
        known: String,
    },
    /// A record's hand or joints do not fit the hand model.
    #[error("record {index}: {message}")]
    BadRecord {
        /// 1-based position of the record in the input.
        index: usize,
        /// What is wrong.
        message: String,
    },
}
