//! The coordinator: the only writer of job state.
//!
//! It serves the workers' gRPC protocol (`dexgrasp.v1.WorkerService`, [`service`]) over the
//! [`Store`](dexgrasp_store::Store), expands each object's job DAG when a job completes
//! ([`completion`], through the store's idempotent one-transaction completion), runs the
//! background loops (lease rescue, metrics refresh: [`loops`]), exports Prometheus [`metrics`],
//! reports `grpc.health.v1` (not serving while draining) and mounts the dataset REST API
//! (`rest::router`, port `listen`). gRPC and REST listen on two ports (`grpc_listen`, `listen`).
//!
//! [`Coordinator::start`] runs everything on the current Tokio runtime and returns the bound
//! addresses, so tests can start it on port 0; [`submit`] is the library API to submit a batch
//! and wait for it.
//!
//! Shutdown ([`Coordinator::shutdown`] or a signal through [`serve_until_signal`]): stop
//! leasing and report not-serving, let in-flight requests finish within the drain timeout,
//! stop the loops, exit. Leases held by workers stay valid in the database: workers complete
//! them against the next coordinator, or they expire and are rescued.

pub mod completion;
pub mod config;
pub mod error;
pub mod leases;
pub mod loops;
pub mod metrics;
pub mod rest;
mod server;
pub mod service;
pub mod state;
pub mod submit;

pub use config::{CoordinatorConfig, PoolSizes};
pub use error::CoordinatorError;
pub use server::{serve_until_signal, wait_for_signal, Coordinator};
pub use state::AppState;
