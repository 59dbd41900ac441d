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
/// The packed form of grasp records, as the grasp table keeps them.
pub use dexgrasp_format::packed;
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
pub use pg::{GraspCommit, PgStore, PgStoreConfig, RecordStorage};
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

/// Planner cost of a non-sequential page fetch on dexgrasp's sessions (PostgreSQL's default is
/// 4, tuned for spinning disks; 1.1 is the usual figure for SSDs and cached data).
///
/// It decides the plan of filtered grasp pages: `WHERE category = … AND style = … ORDER BY id
/// LIMIT n` can walk the primary key and filter (cheap only when the filter matches most rows)
/// or walk `(category, style, id)` (bounded by the matching rows). That index's order is not the
/// heap's, so at cost 4 the planner priced its heap fetches as random disk reads and walked the
/// primary key instead: on 1 M grasps with 1 in 16 matching, 1 681 rows read per 100 returned
/// and 4x the execution time of the index plan.
pub const RANDOM_PAGE_COST: &str = "1.1";

/// Opens a connection pool of at most `max_connections` to `database_url`. Its sessions plan
/// with [`RANDOM_PAGE_COST`].
pub async fn connect(database_url: &str, max_connections: u32) -> Result<PgPool, StoreError> {
    connect_with(database_url, max_connections, &[("random_page_cost", RANDOM_PAGE_COST)]).await
}

/// Opens a pool for the read models ([`read`]): as [`connect`], and its sessions run prepared
/// statements with generic plans (`plan_cache_mode = force_generic_plan`).
///
/// Each read is one of a few statement shapes (a keyset page under a combination of filters)
/// that every index in `migrations/` serves whatever the values, and PostgreSQL's default
/// (`auto`) re-planned them on every execution: the generic plan of a grasp page is estimated
/// dearer than the custom plans (it cannot see the `LIMIT`), so the server never switched to
/// it. On a filtered page of 100 grasps planning took as long as executing (0.15 ms each); with
/// generic plans `GET /v1/grasps` went from 3 000 to 3 650 requests/s on a 2-core host
/// (`tests/tests/api_load.rs`, 1 M grasps, 64 clients).
///
/// The sessions also plan without bitmap scans and sorts (`enable_bitmapscan`, `enable_sort`
/// off: PostgreSQL still uses them where no other plan exists). A generic plan cannot see the
/// filter values, multiplies the selectivities of the filters as if independent, and, expecting
/// fewer matches than a page, collected every row of an indexed prefix (a category and style)
/// with a bitmap scan and sorted them for the page; the grasps matched far more often than that
/// (a finger, a Q1 floor), so such a page read a whole category. Without those two plans every
/// keyset page walks an id-ordered index and stops when the page is full
/// (`crates/store/tests/postgres.rs::every_filtered_page_is_read_in_id_order`).
pub async fn connect_reads(database_url: &str, max_connections: u32) -> Result<PgPool, StoreError> {
    connect_with(
        database_url,
        max_connections,
        &[
            ("random_page_cost", RANDOM_PAGE_COST),
            ("plan_cache_mode", "force_generic_plan"),
            ("enable_bitmapscan", "off"),
            ("enable_sort", "off"),
        ],
    )
    .await
}

async fn connect_with(
    database_url: &str,
    max_connections: u32,
    settings: &[(&str, &str)],
) -> Result<PgPool, StoreError> {
    let options = <sqlx::postgres::PgConnectOptions as std::str::FromStr>::from_str(database_url)?
        .options(settings.iter().copied());
    let pool = sqlx::postgres::PgPoolOptions::new()
        .max_connections(max_connections.max(1))
        .acquire_timeout(std::time::Duration::from_secs(10))
        // sqlx pings every connection it hands out by default: a round trip to the server per
        // query. Only connections idle for `PING_IDLE_AFTER` are checked here.
        .test_before_acquire(false)
        .before_acquire(|conn, meta| {
            Box::pin(async move {
                if meta.idle_for >= PING_IDLE_AFTER {
                    sqlx::Connection::ping(conn).await?;
                }
                Ok(true)
            })
        })
        .connect_with(options)
        .await?;
    Ok(pool)
}

/// A pooled connection idle for at least this long is pinged before it is handed out (one
/// round trip to the server); one in steady use is not.
///
/// A connection that broke while idle (the server restarted, a proxy or firewall dropped it) is
/// then replaced before a query can fail on it: the pool closes it and hands out another or
/// opens a new one. A connection that breaks between two uses within this interval fails the
/// one query that finds it broken, which the caller sees as a transient error (REST: 503 with
/// `Retry-After`; gRPC: `UNAVAILABLE`, which workers retry), and the pool drops it. sqlx's
/// default pings on every acquire (and it pings again on every release, which a pool cannot
/// turn off): with the ping on acquire gone, `GET /v1/grasps` at 64 clients on a 2-core host
/// went from 3 040–3 130 to 3 190–3 460 requests/s, p99 25.0–26.8 → 21.6–25.8 ms, in three
/// alternated runs each (`tests/tests/api_load.rs`, 1 M small records).
pub const PING_IDLE_AFTER: std::time::Duration = std::time::Duration::from_secs(1);
