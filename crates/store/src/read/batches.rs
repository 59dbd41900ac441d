//! Batches in creation order (keyset on `(created_at, id)`), and one batch's progress: objects
//! and jobs by state, grasps so far, failures with their reasons.

use std::collections::BTreeMap;

use chrono::{DateTime, Utc};
use sqlx::{PgPool, Row};
use uuid::Uuid;

use super::capped;
use crate::StoreError;

/// The keyset position of a batch in a listing.
pub type BatchKey = (DateTime<Utc>, Uuid);

/// One line of a batch listing.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchSummary {
    /// Id.
    pub id: Uuid,
    /// Name.
    pub name: String,
    /// Progress state derived from its jobs: `queued` (nothing started), `running`, `completed`
    /// (every job completed), `completed_with_errors` (all finished, some `dead`), `cancelled`.
    pub state: String,
    /// Priority.
    pub priority: i32,
    /// Options as submitted (JSON).
    pub options: serde_json::Value,
    /// Creation time.
    pub created_at: DateTime<Utc>,
    /// When it was cancelled.
    pub cancelled_at: Option<DateTime<Utc>>,
    /// Objects in the batch.
    pub objects: i64,
}

impl BatchSummary {
    /// Its position in a listing.
    pub fn key(&self) -> BatchKey {
        (self.created_at, self.id)
    }
}

/// A dead job of a batch and why it died.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchFailure {
    /// Job id.
    pub job_id: i64,
    /// Job kind.
    pub kind: String,
    /// The object it worked on, if any.
    pub object_id: Option<Uuid>,
    /// The object's name, if any.
    pub object_name: Option<String>,
    /// The last error.
    pub error: String,
    /// Failures counted.
    pub failures: i32,
}

/// A batch's progress.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchProgress {
    /// The batch.
    pub batch: BatchSummary,
    /// Jobs by state (`available`, `running`, `completed`, `dead`, `cancelled`; absent = 0).
    pub jobs_by_state: BTreeMap<String, i64>,
    /// Jobs by kind, then state.
    pub jobs_by_kind: BTreeMap<String, BTreeMap<String, i64>>,
    /// Objects whose prepare job completed.
    pub objects_prepared: i64,
    /// Objects with at least one dead job.
    pub objects_failed: i64,
    /// Grasps stored so far.
    pub grasps: i64,
    /// Dead jobs (at most [`MAX_FAILURES_LISTED`]), oldest first.
    pub failures: Vec<BatchFailure>,
}

/// How many dead jobs a progress report lists.
pub const MAX_FAILURES_LISTED: i64 = 100;

/// Derives the progress state of a batch from its stored state and job counts.
pub fn derive_state(stored: &str, jobs: &BTreeMap<String, i64>) -> &'static str {
    let count = |s: &str| jobs.get(s).copied().unwrap_or(0);
    if stored == "cancelled" {
        return "cancelled";
    }
    let unfinished = count("available") + count("running");
    if unfinished > 0 {
        let started = count("running") + count("completed") + count("dead") > 0;
        return if started { "running" } else { "queued" };
    }
    if count("dead") > 0 {
        "completed_with_errors"
    } else {
        "completed"
    }
}

const SUMMARY_COLUMNS: &str = "b.id, b.name, b.state, b.priority, b.options, b.created_at, \
     b.cancelled_at, (SELECT count(*) FROM objects o WHERE o.batch_id = b.id) AS objects, \
     (SELECT coalesce(jsonb_object_agg(s.state, s.n), '{}'::jsonb) FROM \
        (SELECT state, count(*) AS n FROM jobs j WHERE j.batch_id = b.id GROUP BY state) s) \
        AS jobs";

fn summary_of(
    row: &sqlx::postgres::PgRow,
) -> Result<(BatchSummary, BTreeMap<String, i64>), StoreError> {
    let jobs_json: serde_json::Value = row.try_get("jobs")?;
    let jobs: BTreeMap<String, i64> = serde_json::from_value(jobs_json)
        .map_err(|e| StoreError::Corrupt(format!("job counts: {e}")))?;
    let stored: String = row.try_get("state")?;
    let summary = BatchSummary {
        id: row.try_get("id")?,
        name: row.try_get("name")?,
        state: derive_state(&stored, &jobs).to_owned(),
        priority: row.try_get("priority")?,
        options: row.try_get("options")?,
        created_at: row.try_get("created_at")?,
        cancelled_at: row.try_get("cancelled_at")?,
        objects: row.try_get("objects")?,
    };
    Ok((summary, jobs))
}

/// Up to `limit` batches after `after` in creation order.
pub async fn batch_page(
    pool: &PgPool,
    after: Option<BatchKey>,
    limit: u32,
) -> Result<Vec<BatchSummary>, StoreError> {
    let sql = format!(
        "SELECT {SUMMARY_COLUMNS} FROM batches b \
         WHERE ($1::timestamptz IS NULL OR (b.created_at, b.id) > ($1, $2)) \
         ORDER BY b.created_at, b.id LIMIT $3"
    );
    let rows = sqlx::query(&sql)
        .bind(after.map(|k| k.0))
        .bind(after.map(|k| k.1))
        .bind(capped(limit))
        .fetch_all(pool)
        .await?;
    rows.iter().map(|row| summary_of(row).map(|(summary, _)| summary)).collect()
}

/// The batch's progress, or `None` when there is no such batch.
pub async fn batch_progress(pool: &PgPool, id: Uuid) -> Result<Option<BatchProgress>, StoreError> {
    let sql = format!("SELECT {SUMMARY_COLUMNS} FROM batches b WHERE b.id = $1");
    let Some(row) = sqlx::query(&sql).bind(id).fetch_optional(pool).await? else {
        return Ok(None);
    };
    let (batch, jobs_by_state) = summary_of(&row)?;

    let mut jobs_by_kind: BTreeMap<String, BTreeMap<String, i64>> = BTreeMap::new();
    let kind_rows = sqlx::query(
        "SELECT kind, state, count(*) AS n FROM jobs WHERE batch_id = $1 GROUP BY kind, state",
    )
    .bind(id)
    .fetch_all(pool)
    .await?;
    for row in &kind_rows {
        let kind: String = row.try_get("kind")?;
        let state: String = row.try_get("state")?;
        jobs_by_kind.entry(kind).or_default().insert(state, row.try_get("n")?);
    }

    let counts = sqlx::query(
        "SELECT \
           (SELECT count(*) FROM objects WHERE batch_id = $1 AND prepared_at IS NOT NULL) AS prepared, \
           (SELECT count(DISTINCT object_id) FROM jobs \
              WHERE batch_id = $1 AND state = 'dead' AND object_id IS NOT NULL) AS failed, \
           (SELECT coalesce(sum(grasps), 0)::bigint FROM grasp_totals WHERE batch_id = $1) AS grasps",
    )
    .bind(id)
    .fetch_one(pool)
    .await?;

    let failure_rows = sqlx::query(
        "SELECT j.id, j.kind, j.object_id, o.name AS object_name, \
                coalesce(j.last_error, '') AS error, j.failures \
         FROM jobs j LEFT JOIN objects o ON o.id = j.object_id \
         WHERE j.batch_id = $1 AND j.state = 'dead' ORDER BY j.id LIMIT $2",
    )
    .bind(id)
    .bind(MAX_FAILURES_LISTED)
    .fetch_all(pool)
    .await?;
    let failures = failure_rows
        .iter()
        .map(|row| {
            Ok(BatchFailure {
                job_id: row.try_get("id")?,
                kind: row.try_get("kind")?,
                object_id: row.try_get("object_id")?,
                object_name: row.try_get("object_name")?,
                error: row.try_get("error")?,
                failures: row.try_get("failures")?,
            })
        })
        .collect::<Result<Vec<_>, StoreError>>()?;

    Ok(Some(BatchProgress {
        batch,
        jobs_by_state,
        jobs_by_kind,
        objects_prepared: counts.try_get("prepared")?,
        objects_failed: counts.try_get("failed")?,
        grasps: counts.try_get("grasps")?,
        failures,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jobs(pairs: &[(&str, i64)]) -> BTreeMap<String, i64> {
        pairs.iter().map(|(k, v)| ((*k).to_owned(), *v)).collect()
    }

    #[test]
    fn state_follows_the_jobs() {
        assert_eq!(derive_state("active", &jobs(&[("available", 3)])), "queued");
        assert_eq!(derive_state("active", &jobs(&[("available", 3), ("completed", 1)])), "running");
        assert_eq!(derive_state("active", &jobs(&[("completed", 4)])), "completed");
        assert_eq!(
            derive_state("active", &jobs(&[("completed", 4), ("dead", 1)])),
            "completed_with_errors"
        );
        assert_eq!(derive_state("cancelled", &jobs(&[("running", 1)])), "cancelled");
    }
}
