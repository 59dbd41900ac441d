//! Batch creation, cancellation and the batch/object lookups.

use sqlx::{PgConnection, Row};
use uuid::Uuid;

use super::enqueue::{insert_jobs, Inherited};
use super::PgStore;
use crate::{
    BatchCreated, BatchInfo, BatchOptions, CancelReport, NewBatch, NewPart, ObjectInfo, StoreError,
};

/// Largest value a `bigint` column holds; seeds above it are refused rather than wrapped.
fn seed_to_sql(seed: u64) -> Result<i64, StoreError> {
    i64::try_from(seed).map_err(|_| {
        StoreError::InvalidInput(format!("seed {seed} is too large (hint: use a seed below 2^63)"))
    })
}

impl PgStore {
    pub(super) async fn create_batch_impl(
        &self,
        batch: NewBatch,
    ) -> Result<BatchCreated, StoreError> {
        let seed = seed_to_sql(batch.options.seed)?;
        let options = serde_json::to_value(&batch.options)
            .map_err(|e| StoreError::InvalidInput(format!("batch options: {e}")))?;
        let max_attempts = batch.options.max_attempts.clamp(1, 1000) as i32;
        let mut tx = self.pool.begin().await?;
        sqlx::query(
            "INSERT INTO batches (id, name, priority, seed, options) VALUES ($1, $2, $3, $4, $5)",
        )
        .bind(batch.id)
        .bind(&batch.name)
        .bind(batch.options.priority)
        .bind(seed)
        .bind(&options)
        .execute(&mut *tx)
        .await?;
        let new_artifacts = super::artifacts::put_many(&mut *tx, &batch.artifacts).await?;
        for object in &batch.objects {
            sqlx::query(
                "INSERT INTO objects (id, batch_id, name, category, mesh_sha256, labels_sha256, part_names)
                 VALUES ($1, $2, $3, $4, $5, $6, $7)",
            )
            .bind(object.id)
            .bind(batch.id)
            .bind(&object.name)
            .bind(&object.category)
            .bind(object.mesh.to_hex())
            .bind(object.labels.map(|d| d.to_hex()))
            .bind(&object.part_names)
            .execute(&mut *tx)
            .await?;
            upsert_parts(&mut tx, object.id, &object.parts).await?;
        }
        let inherited = Inherited {
            batch_id: batch.id,
            object_id: None,
            priority: batch.options.priority,
            max_attempts,
            parent: None,
        };
        let jobs = insert_jobs(&mut tx, &inherited, &batch.jobs).await?;
        tx.commit().await?;
        tracing::info!(batch = %batch.id, objects = batch.objects.len(), jobs, "batch created");
        Ok(BatchCreated {
            batch_id: batch.id,
            objects: batch.objects.len() as u64,
            jobs,
            new_artifacts,
        })
    }

    pub(super) async fn batch_impl(&self, batch_id: Uuid) -> Result<Option<BatchInfo>, StoreError> {
        let row = sqlx::query(
            "SELECT id, name, state, priority, options, created_at, cancelled_at
             FROM batches WHERE id = $1",
        )
        .bind(batch_id)
        .fetch_optional(&self.pool)
        .await?;
        let Some(row) = row else { return Ok(None) };
        let options: serde_json::Value = row.try_get("options")?;
        let options: BatchOptions = serde_json::from_value(options)
            .map_err(|e| StoreError::Corrupt(format!("options of batch {batch_id}: {e}")))?;
        Ok(Some(BatchInfo {
            id: row.try_get("id")?,
            name: row.try_get("name")?,
            state: row.try_get("state")?,
            priority: row.try_get("priority")?,
            options,
            created_at: row.try_get("created_at")?,
            cancelled_at: row.try_get("cancelled_at")?,
        }))
    }

    pub(super) async fn object_impl(
        &self,
        object_id: Uuid,
    ) -> Result<Option<ObjectInfo>, StoreError> {
        let row = sqlx::query(
            "SELECT id, batch_id, name, category, mesh_sha256, labels_sha256, part_names,
                    prepared_sha256, transform, info
             FROM objects WHERE id = $1",
        )
        .bind(object_id)
        .fetch_optional(&self.pool)
        .await?;
        let Some(row) = row else { return Ok(None) };
        let parts = sqlx::query(
            "SELECT name, category, obb, info FROM parts WHERE object_id = $1 ORDER BY name",
        )
        .bind(object_id)
        .fetch_all(&self.pool)
        .await?
        .into_iter()
        .map(|p| {
            Ok(NewPart {
                name: p.try_get("name")?,
                category: p.try_get("category")?,
                obb: p.try_get("obb")?,
                info: p.try_get("info")?,
            })
        })
        .collect::<Result<Vec<_>, StoreError>>()?;
        let digest = |col: &str| -> Result<Option<crate::Sha256Digest>, StoreError> {
            let text: Option<String> = row.try_get(col)?;
            text.map(|t| t.parse()).transpose()
        };
        Ok(Some(ObjectInfo {
            id: row.try_get("id")?,
            batch_id: row.try_get("batch_id")?,
            name: row.try_get("name")?,
            category: row.try_get("category")?,
            mesh: digest("mesh_sha256")?
                .ok_or_else(|| StoreError::Corrupt(format!("object {object_id} has no mesh")))?,
            labels: digest("labels_sha256")?,
            part_names: row.try_get("part_names")?,
            prepared: digest("prepared_sha256")?,
            transform: row.try_get("transform")?,
            info: row.try_get("info")?,
            parts,
        }))
    }

    pub(super) async fn cancel_batch_impl(
        &self,
        batch_id: Uuid,
    ) -> Result<CancelReport, StoreError> {
        let mut tx = self.pool.begin().await?;
        // Locking the batch row first serialises with completions that expand the DAG (they take
        // a share lock on it), so no follow-up job slips in as `available` after the cancel.
        let found = sqlx::query(
            "UPDATE batches SET state = 'cancelled', cancelled_at = COALESCE(cancelled_at, now())
             WHERE id = $1",
        )
        .bind(batch_id)
        .execute(&mut *tx)
        .await?;
        if found.rows_affected() == 0 {
            return Err(StoreError::NotFound { what: "batch", id: batch_id.to_string() });
        }
        let row = sqlx::query(
            "WITH target AS (
                 SELECT id, state AS old_state, attempt, worker_id, started_at FROM jobs
                 WHERE batch_id = $1 AND state IN ('available', 'running')
                 FOR UPDATE
             ), changed AS (
                 UPDATE jobs j SET state = 'cancelled', finished_at = now(), lease_expires_at = NULL
                 FROM target WHERE j.id = target.id
                 RETURNING target.*
             ), history AS (
                 INSERT INTO job_attempts (job_id, attempt, worker_id, outcome, started_at)
                 SELECT id, attempt, worker_id, 'cancelled', started_at FROM changed
                 WHERE old_state = 'running'
                 ON CONFLICT DO NOTHING
             )
             SELECT count(*) FILTER (WHERE old_state = 'available') AS queued,
                    count(*) FILTER (WHERE old_state = 'running') AS running
             FROM changed",
        )
        .bind(batch_id)
        .fetch_one(&mut *tx)
        .await?;
        tx.commit().await?;
        let report = CancelReport {
            queued: row.try_get::<i64, _>("queued")? as u64,
            running: row.try_get::<i64, _>("running")? as u64,
        };
        tracing::info!(batch = %batch_id, queued = report.queued, running = report.running, "batch cancelled");
        Ok(report)
    }
}

/// Inserts or updates parts by name.
pub(super) async fn upsert_parts(
    conn: &mut PgConnection,
    object_id: Uuid,
    parts: &[NewPart],
) -> Result<(), StoreError> {
    for part in parts {
        sqlx::query(
            "INSERT INTO parts (object_id, name, category, obb, info) VALUES ($1, $2, $3, $4, $5)
             ON CONFLICT (object_id, name) DO UPDATE
             SET category = EXCLUDED.category, obb = COALESCE(EXCLUDED.obb, parts.obb),
                 info = EXCLUDED.info",
        )
        .bind(object_id)
        .bind(&part.name)
        .bind(&part.category)
        .bind(&part.obb)
        .bind(if part.info.is_null() { serde_json::json!({}) } else { part.info.clone() })
        .execute(&mut *conn)
        .await?;
    }
    Ok(())
}
