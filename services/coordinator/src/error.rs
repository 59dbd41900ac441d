//! The coordinator's errors and their gRPC status codes.

use dexgrasp_store::StoreError;

/// Errors of starting, running or using the coordinator.
#[derive(Debug, thiserror::Error)]
pub enum CoordinatorError {
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A listening socket could not be bound. (The cause is in the message and not also the
    /// `source()`, so that a printed error chain names it once.)
    #[error("cannot listen on {addr}: {error} (hint: is another process using the port?)")]
    Bind {
        /// The address.
        addr: std::net::SocketAddr,
        /// The cause.
        error: std::io::Error,
    },
    /// A server task failed.
    #[error("server failed: {0}")]
    Serve(String),
    /// A request or submission is invalid.
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// Waiting for a batch ran out of time.
    #[error("batch {batch} did not finish within {seconds} s (hint: are workers running?)")]
    Timeout {
        /// The batch.
        batch: uuid::Uuid,
        /// The wait, seconds.
        seconds: u64,
    },
}

/// The gRPC status for a store error: transient database trouble is `UNAVAILABLE` (workers retry),
/// bad input `INVALID_ARGUMENT`, missing things `NOT_FOUND`, the rest `INTERNAL`.
pub fn store_status(err: &StoreError) -> tonic::Status {
    match err {
        StoreError::Unavailable(_) | StoreError::Retry(_) => {
            tonic::Status::unavailable(err.to_string())
        }
        StoreError::InvalidInput(_) => tonic::Status::invalid_argument(err.to_string()),
        StoreError::NotFound { .. } => tonic::Status::not_found(err.to_string()),
        StoreError::Conflict(_) => tonic::Status::already_exists(err.to_string()),
        _ => tonic::Status::internal(err.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_taken_port_is_named_with_its_cause_once() {
        let taken = std::net::TcpListener::bind("127.0.0.1:0").expect("a free port");
        let addr = taken.local_addr().expect("its address");
        let error = std::net::TcpListener::bind(addr).expect_err("the port is taken");
        let cause = error.to_string();
        let err = CoordinatorError::Bind { addr, error };
        let message = err.to_string();
        assert!(message.contains(&addr.to_string()) && message.contains(&cause), "{message}");
        // A printed chain (`{:#}`) appends every source: none, so the cause appears once.
        assert!(std::error::Error::source(&err).is_none());
    }
}
