//! The worker protocol: package `dexgrasp.v1` compiled from `proto/dexgrasp/v1/worker.proto`,
//! plus the bearer-token authentication both ends share.
//!
//! The `.proto` file is the contract; this crate only adds the generated types and
//! [`auth`]. Fields are only ever added within `v1`.

pub mod auth;

/// Generated messages, client and server for `dexgrasp.v1`.
#[allow(missing_docs, clippy::all, clippy::pedantic)]
pub mod v1 {
    tonic::include_proto!("dexgrasp.v1");
}

/// Largest gRPC message either side accepts, bytes. Completions carry artifacts (a prepared
/// object with its SDF grid is a few MiB), so the 4 MiB tonic default is too small.
pub const MAX_MESSAGE_BYTES: usize = 256 * 1024 * 1024;

/// Size of the chunks `FetchArtifact` streams, bytes.
pub const ARTIFACT_CHUNK_BYTES: usize = 1024 * 1024;
