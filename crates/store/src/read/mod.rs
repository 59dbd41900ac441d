//! Read-side queries behind the dataset REST API, one file per query shape. Every list is
//! keyset-paginated (`WHERE key > last ORDER BY key LIMIT n`): no `OFFSET`, so a page costs the
//! same wherever it is, and rows inserted while a client pages never shift the rows it has not
//! seen yet.
//!
//! These functions only read; all writes go through [`Store`](crate::Store).

pub mod batches;
pub mod grasps;
pub mod objects;
pub mod schema;
pub mod stats;

pub use batches::{
    batch_page, batch_progress, BatchFailure, BatchKey, BatchProgress, BatchSummary,
};
pub use grasps::{
    grasp_by_id, grasp_page, grasp_page_json, grasp_page_sql, GraspFilter, GraspRow, JsonLayout,
    JsonPage,
};
pub use objects::{object_page, ObjectFilter, ObjectSummary};
pub use schema::pending_migrations;
pub use stats::{dataset_stats, DatasetStats, StyleStats};

/// The largest page any list query returns; larger requests are capped to it.
pub const MAX_PAGE_SIZE: u32 = 1000;

/// `limit` capped to [`MAX_PAGE_SIZE`] and at least 1, as SQL `bigint`.
pub(crate) fn capped(limit: u32) -> i64 {
    i64::from(limit.clamp(1, MAX_PAGE_SIZE))
}
