//! Completion: the fenced state change and every result in one transaction.

use sqlx::{PgConnection, Row};
use uuid::Uuid;

use super::batch::upsert_parts;
use super::enqueue::{insert_jobs, Inherited};
use super::grasps::insert_grasps;
use super::lease::classify_rejection;
use super::PgStore;
use crate::{
    CompleteOutcome, Completion, GraspCommit, Lease, ObjectPrepared, PartYield, StoreError,
};

/// The fence: only the running attempt named by the lease may complete the job. Also records the
/// attempt in the history. Returns what follow-ups inherit.
const FENCE_SQL: &str = "
WITH done AS (
    UPDATE jobs
    SET state = 'completed', result = $3, finished_at = now(), lease_expires_at = NULL
    WHERE id = $1 AND attempt = $2 AND state = 'running'
    RETURNING id, attempt, worker_id, started_at, batch_id, object_id, priority, max_attempts
), history AS (
    INSERT INTO job_attempts (job_id, attempt, worker_id, outcome, started_at)
    SELECT id, attempt, worker_id, 'completed', started_at FROM done
)
SELECT batch_id, object_id, priority, max_attempts FROM done";

impl PgStore {
    pub(super) async fn complete_impl(
        &self,
        lease: Lease,
        completion: Completion,
    ) -> Result<CompleteOutcome, StoreError> {
        let has_results = !completion.artifacts.is_empty()
            || !completion.grasps.is_empty()
            || !completion.yields.is_empty()
            || !completion.follow_ups.is_empty()
            || completion.object_prepared.is_some();
        if !has_results {
            // A bare state change is one statement: no explicit transaction needed.
            let fenced = sqlx::query(FENCE_SQL)
                .bind(lease.job_id)
                .bind(lease.attempt)
                .bind(&completion.result)
                .fetch_optional(&self.pool)
                .await?;
            return Ok(match fenced {
                Some(_) => CompleteOutcome::Completed {
                    grasps_inserted: 0,
                    grasps_existing: 0,
                    jobs_created: 0,
                    jobs_existing: 0,
                },
                None => CompleteOutcome::Rejected(classify_rejection(&self.pool, lease).await?),
            });
        }

        let mut tx = self.pool.begin().await?;
        if !completion.grasps.is_empty() && self.config.grasp_commit == GraspCommit::Asynchronous {
            sqlx::query("SET LOCAL synchronous_commit = off").execute(&mut *tx).await?;
        }
        if !completion.follow_ups.is_empty() {
            // Share-lock the batch before the job row (the order cancel uses too), so a
            // concurrent cancel either sees the follow-ups or is seen by their insert.
            sqlx::query(
                "SELECT b.id FROM batches b JOIN jobs j ON j.batch_id = b.id
                 WHERE j.id = $1 FOR SHARE OF b",
            )
            .bind(lease.job_id)
            .fetch_optional(&mut *tx)
            .await?;
        }
        let fenced = sqlx::query(FENCE_SQL)
            .bind(lease.job_id)
            .bind(lease.attempt)
            .bind(&completion.result)
            .fetch_optional(&mut *tx)
            .await?;
        let Some(job) = fenced else {
            let rejection = classify_rejection(&mut *tx, lease).await?;
            tx.rollback().await?;
            tracing::info!(
                job = lease.job_id,
                attempt = lease.attempt,
                ?rejection,
                "completion rejected"
            );
            return Ok(CompleteOutcome::Rejected(rejection));
        };
        let batch_id: Uuid = job.try_get(0)?;
        let object_id: Option<Uuid> = job.try_get(1)?;

        super::artifacts::put_many(&mut *tx, &completion.artifacts).await?;
        if let Some(prepared) = &completion.object_prepared {
            let object_id = require_object(object_id, lease, "object findings")?;
            record_prepared(&mut tx, object_id, prepared).await?;
        }
        let mut grasps_inserted = 0;
        if !completion.grasps.is_empty() {
            let object_id = require_object(object_id, lease, "grasps")?;
            grasps_inserted = insert_grasps(
                &mut tx,
                object_id,
                batch_id,
                lease.job_id,
                &completion.grasps,
                self.config.records,
            )
            .await?;
        }
        if !completion.yields.is_empty() {
            let object_id = require_object(object_id, lease, "yields")?;
            add_yields(&mut tx, object_id, batch_id, &completion.yields).await?;
        }
        let inherited = Inherited {
            batch_id,
            object_id,
            priority: job.try_get(2)?,
            max_attempts: job.try_get(3)?,
            parent: Some(lease.job_id),
        };
        let jobs_created = insert_jobs(&mut tx, &inherited, &completion.follow_ups).await?;
        tx.commit().await?;
        let outcome = CompleteOutcome::Completed {
            grasps_inserted,
            grasps_existing: completion.grasps.len() as u64 - grasps_inserted,
            jobs_created,
            jobs_existing: completion.follow_ups.len() as u64 - jobs_created,
        };
        tracing::debug!(job = lease.job_id, attempt = lease.attempt, ?outcome, "job completed");
        Ok(outcome)
    }
}

fn require_object(object_id: Option<Uuid>, lease: Lease, what: &str) -> Result<Uuid, StoreError> {
    object_id.ok_or_else(|| {
        StoreError::InvalidInput(format!(
            "job {} has no object, so its completion cannot carry {what}",
            lease.job_id
        ))
    })
}

async fn record_prepared(
    conn: &mut PgConnection,
    object_id: Uuid,
    prepared: &ObjectPrepared,
) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE objects
         SET prepared_sha256 = COALESCE($2, prepared_sha256),
             transform = COALESCE($3, transform),
             category = COALESCE($4, category),
             info = $5,
             prepared_at = now()
         WHERE id = $1",
    )
    .bind(object_id)
    .bind(prepared.prepared.map(|d| d.to_hex()))
    .bind(&prepared.transform)
    .bind(&prepared.category)
    .bind(if prepared.info.is_null() { serde_json::json!({}) } else { prepared.info.clone() })
    .execute(&mut *conn)
    .await?;
    upsert_parts(conn, object_id, &prepared.parts).await
}

/// Adds a shard's counts to the per part/style totals (a completion happens once per job, so
/// adding is exact).
async fn add_yields(
    conn: &mut PgConnection,
    object_id: Uuid,
    batch_id: Uuid,
    yields: &[PartYield],
) -> Result<(), StoreError> {
    let as_i64 = |v: u64| i64::try_from(v).unwrap_or(i64::MAX);
    for y in yields {
        sqlx::query(
            "INSERT INTO part_yields (object_id, batch_id, part, style, candidates, valid)
             VALUES ($1, $2, $3, $4, $5, $6)
             ON CONFLICT (object_id, part, style) DO UPDATE
             SET candidates = part_yields.candidates + EXCLUDED.candidates,
                 valid = part_yields.valid + EXCLUDED.valid",
        )
        .bind(object_id)
        .bind(batch_id)
        .bind(&y.part)
        .bind(&y.style)
        .bind(as_i64(y.candidates))
        .bind(as_i64(y.valid))
        .execute(&mut *conn)
        .await?;
        if y.rejections.is_empty() {
            continue;
        }
        let reasons: Vec<&str> = y.rejections.keys().map(String::as_str).collect();
        let counts: Vec<i64> = y.rejections.values().map(|c| as_i64(*c)).collect();
        sqlx::query(
            "INSERT INTO rejection_counts (object_id, batch_id, part, style, reason, count)
             SELECT $1, $2, $3, $4, r, c FROM UNNEST($5::text[], $6::bigint[]) AS t(r, c)
             ON CONFLICT (object_id, part, style, reason) DO UPDATE
             SET count = rejection_counts.count + EXCLUDED.count",
        )
        .bind(object_id)
        .bind(batch_id)
        .bind(&y.part)
        .bind(&y.style)
        .bind(&reasons)
        .bind(&counts)
        .execute(&mut *conn)
        .await?;
    }
    Ok(())
}
