//! Lookups and queue figures.

use std::collections::BTreeMap;
use std::time::Duration;

use sqlx::postgres::PgRow;
use sqlx::Row;
use uuid::Uuid;

use super::PgStore;
use crate::{
    AttemptRecord, JobCount, JobId, JobInfo, PartYield, QueueStats, StoreError, StoredGrasp,
};

const JOB_COLUMNS: &str = "id, batch_id, object_id, kind, dedupe_key, payload, priority, state,
    attempt, failures, max_attempts, rescues, scheduled_at, lease_expires_at, worker_id, result,
    last_error, parent_job_id, created_at, started_at, finished_at";

fn job_from_row(row: &PgRow) -> Result<JobInfo, StoreError> {
    Ok(JobInfo {
        id: row.try_get("id")?,
        batch_id: row.try_get("batch_id")?,
        object_id: row.try_get("object_id")?,
        kind: row.try_get("kind")?,
        dedupe_key: row.try_get("dedupe_key")?,
        payload: row.try_get("payload")?,
        priority: row.try_get("priority")?,
        state: row.try_get::<String, _>("state")?.parse()?,
        attempt: row.try_get("attempt")?,
        failures: row.try_get("failures")?,
        max_attempts: row.try_get("max_attempts")?,
        rescues: row.try_get("rescues")?,
        scheduled_at: row.try_get("scheduled_at")?,
        lease_expires_at: row.try_get("lease_expires_at")?,
        worker_id: row.try_get("worker_id")?,
        result: row.try_get("result")?,
        last_error: row.try_get("last_error")?,
        parent_job_id: row.try_get("parent_job_id")?,
        created_at: row.try_get("created_at")?,
        started_at: row.try_get("started_at")?,
        finished_at: row.try_get("finished_at")?,
    })
}

impl PgStore {
    pub(super) async fn job_impl(&self, job_id: JobId) -> Result<Option<JobInfo>, StoreError> {
        let row = sqlx::query(&format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = $1"))
            .bind(job_id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(job_from_row).transpose()
    }

    pub(super) async fn batch_jobs_impl(&self, batch_id: Uuid) -> Result<Vec<JobInfo>, StoreError> {
        let rows =
            sqlx::query(&format!("SELECT {JOB_COLUMNS} FROM jobs WHERE batch_id = $1 ORDER BY id"))
                .bind(batch_id)
                .fetch_all(&self.pool)
                .await?;
        rows.iter().map(job_from_row).collect()
    }

    pub(super) async fn job_attempts_impl(
        &self,
        job_id: JobId,
    ) -> Result<Vec<AttemptRecord>, StoreError> {
        let rows = sqlx::query(
            "SELECT attempt, worker_id, outcome, error, retryable, started_at, finished_at
             FROM job_attempts WHERE job_id = $1 ORDER BY attempt",
        )
        .bind(job_id)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|row| {
                Ok(AttemptRecord {
                    attempt: row.try_get(0)?,
                    worker_id: row.try_get(1)?,
                    outcome: row.try_get::<String, _>(2)?.parse()?,
                    error: row.try_get(3)?,
                    retryable: row.try_get(4)?,
                    started_at: row.try_get(5)?,
                    finished_at: row.try_get(6)?,
                })
            })
            .collect()
    }

    pub(super) async fn object_grasps_impl(
        &self,
        object_id: Uuid,
    ) -> Result<Vec<StoredGrasp>, StoreError> {
        let rows =
            // Through the object's blocks (migration 0010): the rows have no object index.
            sqlx::query(
                "SELECT g.id, g.packed, g.record FROM grasp_blocks b
                 JOIN grasps g ON g.id BETWEEN b.first_id AND b.last_id
                 WHERE b.object_id = $1 ORDER BY g.id",
            )
                .bind(object_id)
                .fetch_all(&self.pool)
                .await?;
        rows.iter()
            .map(|row| {
                let id: i64 = row.try_get(0)?;
                let corrupt =
                    |e: &dyn std::fmt::Display| StoreError::Corrupt(format!("grasp {id}: {e}"));
                // Packed, or JSON text in rows stored before migration 0009.
                let record = match row.try_get::<Option<&[u8]>, _>(1)? {
                    Some(packed) => crate::packed::unpack(packed).map_err(|e| corrupt(&e))?,
                    None => {
                        let text: Option<&str> = row.try_get(2)?;
                        let text = text.ok_or_else(|| corrupt(&"no record"))?;
                        serde_json::from_str(text).map_err(|e| corrupt(&e))?
                    }
                };
                Ok(StoredGrasp { id, object_id, record })
            })
            .collect()
    }

    pub(super) async fn object_yields_impl(
        &self,
        object_id: Uuid,
    ) -> Result<Vec<PartYield>, StoreError> {
        let rows = sqlx::query(
            "SELECT y.part, y.style, y.candidates, y.valid,
                    COALESCE(array_agg(r.reason ORDER BY r.reason) FILTER (WHERE r.reason IS NOT NULL), '{}'),
                    COALESCE(array_agg(r.count ORDER BY r.reason) FILTER (WHERE r.reason IS NOT NULL), '{}')
             FROM part_yields y
             LEFT JOIN rejection_counts r
                    ON r.object_id = y.object_id AND r.part = y.part AND r.style = y.style
             WHERE y.object_id = $1
             GROUP BY y.part, y.style, y.candidates, y.valid
             ORDER BY y.part, y.style",
        )
        .bind(object_id)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|row| {
                let reasons: Vec<String> = row.try_get(4)?;
                let counts: Vec<i64> = row.try_get(5)?;
                Ok(PartYield {
                    part: row.try_get(0)?,
                    style: row.try_get(1)?,
                    candidates: row.try_get::<i64, _>(2)?.max(0) as u64,
                    valid: row.try_get::<i64, _>(3)?.max(0) as u64,
                    rejections: reasons
                        .into_iter()
                        .zip(counts.into_iter().map(|c| c.max(0) as u64))
                        .collect::<BTreeMap<_, _>>(),
                })
            })
            .collect()
    }

    /// Full scans of `jobs` grouped by kind and state: fine for the job counts of one deployment
    /// (millions of rows scan in well under a second); scrape it every few seconds, not per request.
    pub(super) async fn queue_stats_impl(&self) -> Result<QueueStats, StoreError> {
        let by_kind_state = sqlx::query(
            "SELECT kind, state, count(*) FROM jobs GROUP BY kind, state ORDER BY kind, state",
        )
        .fetch_all(&self.pool)
        .await?
        .iter()
        .map(|row| {
            Ok(JobCount {
                kind: row.try_get(0)?,
                state: row.try_get::<String, _>(1)?.parse()?,
                count: row.try_get::<i64, _>(2)?.max(0) as u64,
            })
        })
        .collect::<Result<Vec<_>, StoreError>>()?;
        let queue = sqlx::query(
            "SELECT count(*) FILTER (WHERE state = 'available' AND scheduled_at <= now()),
                    count(*) FILTER (WHERE state = 'available' AND scheduled_at > now()),
                    EXTRACT(EPOCH FROM now() - min(scheduled_at)
                        FILTER (WHERE state = 'available' AND scheduled_at <= now()))::float8,
                    count(*) FILTER (WHERE state = 'running' AND lease_expires_at < now())
             FROM jobs WHERE state IN ('available', 'running')",
        )
        .fetch_one(&self.pool)
        .await?;
        let unhappy = sqlx::query(
            "SELECT count(*) FILTER (WHERE outcome = 'lease_expired'), count(*)
             FROM job_attempts WHERE outcome IN ('failed', 'lease_expired')",
        )
        .fetch_one(&self.pool)
        .await?;
        let age: Option<f64> = queue.try_get(2)?;
        Ok(QueueStats {
            by_kind_state,
            ready: queue.try_get::<i64, _>(0)?.max(0) as u64,
            scheduled: queue.try_get::<i64, _>(1)?.max(0) as u64,
            oldest_ready_age: age.map(|s| Duration::from_secs_f64(s.max(0.0))),
            expired_leases: queue.try_get::<i64, _>(3)?.max(0) as u64,
            rescues_total: unhappy.try_get::<i64, _>(0)?.max(0) as u64,
            failures_total: unhappy.try_get::<i64, _>(1)?.max(0) as u64,
        })
    }
}
