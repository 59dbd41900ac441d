//! The engine's persistent state: batches, objects, parts, the job queue with leases and
//! fencing, content-addressed artifacts, validated grasps and rejection counts.
//!
//! The coordinator is the only writer. It talks to the [`Store`] and [`ArtifactStore`] traits;
//! [`PgStore`] implements them on PostgreSQL (schema in `migrations/`, applied by [`migrate`]).
//! The `testing` feature adds [`test_suite`], the tests every backend must pass, and a
//! fresh-database helper.
//!
//! *Invariant*: every lease operation is fenced by `(job, state = running, attempt)`; a stale
//! lease changes nothing.
//! *Invariant*: a completion's state change and all of its results commit in one transaction.

mod error;
pub mod model;
mod pg;
pub mod read;
mod retry;
mod store;

#[cfg(feature = "testing")]
pub mod test_suite;
#[cfg(feature = "testing")]
pub mod testing;

pub use error::StoreError;
pub use model::*;
pub use pg::{PgStore, PgStoreConfig};
pub use retry::RetryPolicy;
pub use store::{ArtifactStore, Store};

/// Re-exported so that callers need not depend on sqlx to hold a pool.
pub use sqlx::PgPool;

/// The schema migrations, embedded at build time from `migrations/`.
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("../../migrations");

/// Applies every pending migration (idempotent; safe when several replicas start at once, as
/// sqlx serialises migrations with an advisory lock).
pub async fn migrate(pool: &PgPool) -> Result<(), StoreError> {
    MIGRATOR.run(pool).await?;
    Ok(())
}

/// Opens a connection pool of at most `max_connections` to `database_url`.
pub async fn connect(database_url: &str, max_connections: u32) -> Result<PgPool, StoreError> {
    let pool = sqlx::postgres::PgPoolOptions::new()
        .max_connections(max_connections.max(1))
        .acquire_timeout(std::time::Duration::from_secs(10))
        .connect(database_url)
        .await?;
    Ok(pool)
}
