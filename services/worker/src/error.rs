//! The worker's errors: only configuration problems stop a worker.

/// Why a worker stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    /// The coordinator URL cannot be used.
    #[error("invalid coordinator URL `{url}`: {message} (hint: e.g. http://127.0.0.1:50051)")]
    BadUrl {
        /// The URL.
        url: String,
        /// Why.
        message: String,
    },
    /// The token cannot be sent.
    #[error(transparent)]
    BadToken(#[from] dexgrasp_proto::auth::InvalidToken),
    /// The coordinator refused the token.
    #[error("the coordinator refused the worker token: {0} (hint: use the coordinator's DEXGRASP_WORKER_TOKEN)")]
    Unauthenticated(String),
    /// A job kind this build does not run was asked for.
    #[error("{0}")]
    UnknownKind(String),
}
