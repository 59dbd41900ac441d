//! The one error a job function returns.

/// Why a job failed, and whether running it again may help.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct JobError {
    /// What went wrong, with a hint where the operator can act.
    pub message: String,
    /// `false` for failures that the same inputs will always reproduce (an unparseable mesh, a
    /// malformed payload): the job goes to `dead` at once instead of being retried.
    pub retryable: bool,
}

impl JobError {
    /// A failure the same inputs will always reproduce.
    pub fn permanent(message: impl Into<String>) -> Self {
        Self { message: message.into(), retryable: false }
    }

    /// A failure that may go away (a missing artifact, a resource limit).
    pub fn transient(message: impl Into<String>) -> Self {
        Self { message: message.into(), retryable: true }
    }
}
