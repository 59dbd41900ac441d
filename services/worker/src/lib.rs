//! The stateless worker: leases jobs from a coordinator over gRPC, runs the pipeline's job
//! functions on a bounded pool of threads, heartbeats its leases and reports each outcome.
//!
//! *Invariant*: a worker never talks to PostgreSQL and keeps nothing that matters; it can be
//! killed at any moment (its leases expire and the jobs are redone elsewhere).
//!
//! Behaviour worth knowing:
//! - The coordinator going away is normal: every call is retried with capped exponential
//!   backoff and jitter; the worker never exits because of it. Results are retried until their
//!   lease is lost, so a coordinator restart loses no finished work.
//! - A wrong token is not transient: the worker exits with [`WorkerError::Unauthenticated`].
//! - [`Shutdown::drain`] (first SIGTERM/SIGINT): stop leasing, let running jobs finish within
//!   the grace period, release the leases still held, return. [`Shutdown::force`] (second
//!   signal): return at once.
//! - Artifacts (prepared objects) are cached by digest, bounded in bytes.

mod cache;
mod client;
mod config;
mod error;
mod run;
mod shutdown;

pub use cache::ArtifactCache;
pub use config::WorkerConfig;
pub use error::WorkerError;
pub use run::{run, WorkerReport};
pub use shutdown::{wait_for_signal, Shutdown};
