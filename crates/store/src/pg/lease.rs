//! Heartbeat, failure, release, rescue of expired leases and requeue of dead jobs. Every lease
//! operation is fenced by `(job, state = 'running', attempt)`.

use std::time::Duration;

use chrono::{DateTime, Utc};
use sqlx::{PgExecutor, Row};

use super::PgStore;
use crate::{
    FailOutcome, Failure, HeartbeatStatus, JobState, Lease, LeaseRejection, ReleaseOutcome,
    RequeueScope, RescueReport, StoreError,
};

/// Why a fenced update matched no row: what the job is now.
pub(super) async fn classify_rejection<'e, E: PgExecutor<'e>>(
    executor: E,
    lease: Lease,
) -> Result<LeaseRejection, StoreError> {
    let row = sqlx::query("SELECT state, attempt FROM jobs WHERE id = $1")
        .bind(lease.job_id)
        .fetch_optional(executor)
        .await?;
    let Some(row) = row else { return Ok(LeaseRejection::NotFound) };
    let state: JobState = row.try_get::<String, _>(0)?.parse()?;
    if state == JobState::Completed {
        return Ok(LeaseRejection::AlreadyCompleted);
    }
    Ok(LeaseRejection::Stale { state, attempt: row.try_get(1)? })
}

impl PgStore {
    pub(super) async fn heartbeat_impl(
        &self,
        leases: &[Lease],
        lease_duration: Duration,
    ) -> Result<Vec<HeartbeatStatus>, StoreError> {
        if leases.is_empty() {
            return Ok(Vec::new());
        }
        let ids: Vec<i64> = leases.iter().map(|l| l.job_id).collect();
        let attempts: Vec<i32> = leases.iter().map(|l| l.attempt).collect();
        let rows = sqlx::query(
            "WITH req AS (
                 SELECT * FROM UNNEST($1::bigint[], $2::int[]) WITH ORDINALITY AS r(job_id, attempt, ord)
             ), renewed AS (
                 UPDATE jobs j
                 SET lease_expires_at = now() + make_interval(secs => $3::double precision)
                 FROM req
                 WHERE j.id = req.job_id AND j.attempt = req.attempt AND j.state = 'running'
                 RETURNING j.id, j.attempt, j.lease_expires_at
             )
             SELECT req.ord, renewed.lease_expires_at,
                    (j.state = 'cancelled' AND j.attempt = req.attempt) AS cancelled
             FROM req
             LEFT JOIN renewed ON renewed.id = req.job_id AND renewed.attempt = req.attempt
             LEFT JOIN jobs j ON j.id = req.job_id
             ORDER BY req.ord",
        )
        .bind(&ids)
        .bind(&attempts)
        .bind(lease_duration.as_secs_f64())
        .fetch_all(&self.pool)
        .await?;
        rows.into_iter()
            .map(|row| {
                let renewed: Option<DateTime<Utc>> = row.try_get(1)?;
                let cancelled: Option<bool> = row.try_get(2)?;
                Ok(match (renewed, cancelled) {
                    (Some(lease_expires_at), _) => HeartbeatStatus::Ok { lease_expires_at },
                    (None, Some(true)) => HeartbeatStatus::Cancelled,
                    _ => HeartbeatStatus::Lost,
                })
            })
            .collect()
    }

    pub(super) async fn fail_impl(
        &self,
        lease: Lease,
        failure: Failure,
    ) -> Result<FailOutcome, StoreError> {
        let mut tx = self.pool.begin().await?;
        let row = sqlx::query(
            "SELECT failures, max_attempts FROM jobs
             WHERE id = $1 AND attempt = $2 AND state = 'running' FOR UPDATE",
        )
        .bind(lease.job_id)
        .bind(lease.attempt)
        .fetch_optional(&mut *tx)
        .await?;
        let Some(row) = row else {
            let rejection = classify_rejection(&mut *tx, lease).await?;
            return Ok(FailOutcome::Rejected(rejection));
        };
        let failures: i32 = row.try_get::<i32, _>(0)? + 1;
        let max_attempts: i32 = row.try_get(1)?;
        let dead = !failure.retryable || failures >= max_attempts;
        let delay = self.config.retry.delay(lease.job_id, lease.attempt, failures);
        let updated = sqlx::query(
            "WITH changed AS (
                 UPDATE jobs
                 SET state = CASE WHEN $3 THEN 'dead' ELSE 'available' END,
                     failures = $4,
                     last_error = $5,
                     lease_expires_at = NULL,
                     scheduled_at = CASE WHEN $3 THEN scheduled_at
                                    ELSE now() + make_interval(secs => $6::double precision) END,
                     finished_at = CASE WHEN $3 THEN now() END
                 WHERE id = $1 AND attempt = $2
                 RETURNING id, attempt, worker_id, started_at, scheduled_at
             ), history AS (
                 INSERT INTO job_attempts (job_id, attempt, worker_id, outcome, error, retryable, started_at)
                 SELECT id, attempt, worker_id, 'failed', $5, $7, started_at FROM changed
             )
             SELECT scheduled_at FROM changed",
        )
        .bind(lease.job_id)
        .bind(lease.attempt)
        .bind(dead)
        .bind(failures)
        .bind(&failure.message)
        .bind(delay.as_secs_f64())
        .bind(failure.retryable)
        .fetch_one(&mut *tx)
        .await?;
        tx.commit().await?;
        if dead {
            tracing::warn!(job = lease.job_id, attempt = lease.attempt, failures, error = %failure.message, "job dead");
            Ok(FailOutcome::Dead)
        } else {
            tracing::info!(job = lease.job_id, attempt = lease.attempt, failures, error = %failure.message, "job will retry");
            Ok(FailOutcome::Retrying { retry_at: updated.try_get(0)?, failures })
        }
    }

    pub(super) async fn release_impl(&self, lease: Lease) -> Result<ReleaseOutcome, StoreError> {
        let released = sqlx::query(
            "WITH changed AS (
                 UPDATE jobs
                 SET state = 'available', scheduled_at = now(), lease_expires_at = NULL
                 WHERE id = $1 AND attempt = $2 AND state = 'running'
                 RETURNING id, attempt, worker_id, started_at
             ), history AS (
                 INSERT INTO job_attempts (job_id, attempt, worker_id, outcome, started_at)
                 SELECT id, attempt, worker_id, 'released', started_at FROM changed
             )
             SELECT count(*) FROM changed",
        )
        .bind(lease.job_id)
        .bind(lease.attempt)
        .fetch_one(&self.pool)
        .await?
        .try_get::<i64, _>(0)?;
        if released == 1 {
            Ok(ReleaseOutcome::Released)
        } else {
            Ok(ReleaseOutcome::Rejected(classify_rejection(&self.pool, lease).await?))
        }
    }

    pub(super) async fn rescue_expired_impl(&self, limit: u32) -> Result<RescueReport, StoreError> {
        if limit == 0 {
            return Ok(RescueReport::default());
        }
        let mut tx = self.pool.begin().await?;
        // SKIP LOCKED: a job whose worker is completing it right now is not rescued under it,
        // and two replicas rescuing at once split the work.
        let rows = sqlx::query(
            "SELECT id, attempt, failures, max_attempts FROM jobs
             WHERE state = 'running' AND lease_expires_at < now()
             ORDER BY lease_expires_at
             LIMIT $1
             FOR UPDATE SKIP LOCKED",
        )
        .bind(limit as i64)
        .fetch_all(&mut *tx)
        .await?;
        if rows.is_empty() {
            return Ok(RescueReport::default());
        }
        let mut ids = Vec::with_capacity(rows.len());
        let mut dead = Vec::with_capacity(rows.len());
        let mut failures = Vec::with_capacity(rows.len());
        let mut delays = Vec::with_capacity(rows.len());
        for row in &rows {
            let id: i64 = row.try_get(0)?;
            let attempt: i32 = row.try_get(1)?;
            let failed: i32 = row.try_get::<i32, _>(2)? + 1;
            let max_attempts: i32 = row.try_get(3)?;
            ids.push(id);
            dead.push(failed >= max_attempts);
            failures.push(failed);
            delays.push(self.config.retry.delay(id, attempt, failed).as_secs_f64());
        }
        sqlx::query(
            "WITH plan AS (
                 SELECT * FROM UNNEST($1::bigint[], $2::bool[], $3::int[], $4::double precision[])
                     AS p(id, dead, failures, delay)
             ), changed AS (
                 UPDATE jobs j
                 SET state = CASE WHEN plan.dead THEN 'dead' ELSE 'available' END,
                     failures = plan.failures,
                     rescues = j.rescues + 1,
                     last_error = 'lease expired',
                     lease_expires_at = NULL,
                     scheduled_at = CASE WHEN plan.dead THEN j.scheduled_at
                                    ELSE now() + make_interval(secs => plan.delay) END,
                     finished_at = CASE WHEN plan.dead THEN now() END
                 FROM plan WHERE j.id = plan.id
                 RETURNING j.id, j.attempt, j.worker_id, j.started_at
             )
             INSERT INTO job_attempts (job_id, attempt, worker_id, outcome, error, retryable, started_at)
             SELECT id, attempt, worker_id, 'lease_expired', 'lease expired', true, started_at FROM changed",
        )
        .bind(&ids)
        .bind(&dead)
        .bind(&failures)
        .bind(&delays)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        let dead_count = dead.iter().filter(|d| **d).count() as u64;
        let report = RescueReport { retried: ids.len() as u64 - dead_count, dead: dead_count };
        tracing::warn!(retried = report.retried, dead = report.dead, "expired leases rescued");
        Ok(report)
    }

    pub(super) async fn requeue_dead_impl(&self, scope: RequeueScope) -> Result<u64, StoreError> {
        let (job, batch) = match scope {
            RequeueScope::Job(id) => (Some(id), None),
            RequeueScope::Batch(id) => (None, Some(id)),
        };
        let done = sqlx::query(
            "UPDATE jobs SET state = 'available', failures = 0, scheduled_at = now(),
                             finished_at = NULL, lease_expires_at = NULL
             WHERE state = 'dead'
               AND ($1::bigint IS NULL OR id = $1)
               AND ($2::uuid IS NULL OR batch_id = $2)
               AND batch_id IN (SELECT id FROM batches WHERE state = 'active')",
        )
        .bind(job)
        .bind(batch)
        .execute(&self.pool)
        .await?;
        tracing::info!(?scope, requeued = done.rows_affected(), "dead jobs requeued");
        Ok(done.rows_affected())
    }
}
