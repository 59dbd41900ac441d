//! Claiming jobs: priority first, then round-robin across batches, with `SKIP LOCKED` so that
//! concurrent claimers (several coordinator replicas) never wait for or share a row.

use chrono::{DateTime, Utc};
use sqlx::Row;
use uuid::Uuid;

use super::PgStore;
use crate::{ClaimRequest, ClaimedJob, Lease, StoreError};

/// The claim is one statement, hence one short transaction:
///
/// 1. `candidates`: for every active batch, its best `$3` claimable jobs by (priority, age), each
///    ranked within its batch (`row_number`). A batch contributes at most `$3` rows, so the
///    statement's cost grows with the number of batches and the request, not the queue length.
/// 2. `load`: how many jobs each of those batches has running now.
/// 3. `picked`: the candidates ordered by priority, then by `running + rank` — the position the
///    job would have if every batch were served in turn, one job each — which is the
///    round-robin that keeps a small batch from waiting behind a big one, within one claim and
///    across successive claims. Locked with `FOR UPDATE SKIP LOCKED` up to `$2` rows: rows
///    another claimer holds are skipped; rows it claimed meanwhile fail the
///    `state = 'available'` recheck.
/// 4. The update bumps the attempt (the new fencing token) and sets the lease.
const CLAIM_SQL: &str = "
WITH candidates AS (
    SELECT c.id, c.batch_id, c.priority, c.rank
    FROM batches b
    CROSS JOIN LATERAL (
        SELECT j.id, j.batch_id, j.priority,
               row_number() OVER (ORDER BY j.priority DESC, j.id) AS rank
        FROM jobs j
        WHERE j.batch_id = b.id
          AND j.state = 'available'
          AND j.scheduled_at <= now()
          AND (cardinality($1::text[]) = 0 OR j.kind = ANY($1::text[]))
        ORDER BY j.priority DESC, j.id
        LIMIT $3
    ) c
    WHERE b.state = 'active'
), load AS (
    SELECT cb.batch_id,
           (SELECT count(*) FROM jobs r WHERE r.batch_id = cb.batch_id AND r.state = 'running')
               AS running
    FROM (SELECT DISTINCT batch_id FROM candidates) cb
), picked AS (
    SELECT j.id
    FROM jobs j
    JOIN candidates c ON c.id = j.id
    JOIN load l ON l.batch_id = c.batch_id
    WHERE j.state = 'available'
    ORDER BY c.priority DESC, l.running + c.rank, j.id
    LIMIT $2
    FOR UPDATE OF j SKIP LOCKED
)
UPDATE jobs j
SET state = 'running',
    attempt = j.attempt + 1,
    worker_id = $4,
    lease_expires_at = now() + make_interval(secs => $5::double precision),
    started_at = now()
FROM picked
WHERE j.id = picked.id
RETURNING j.id, j.attempt, j.kind, j.batch_id, j.object_id, j.payload, j.priority,
          j.lease_expires_at";

impl PgStore {
    pub(super) async fn claim_impl(
        &self,
        request: &ClaimRequest,
    ) -> Result<Vec<ClaimedJob>, StoreError> {
        if request.limit == 0 {
            return Ok(Vec::new());
        }
        let limit = request.limit.min(10_000) as i64;
        let per_batch = limit.saturating_mul(self.config.claim_overfetch.max(1) as i64);
        let rows = sqlx::query(CLAIM_SQL)
            .bind(&request.kinds)
            .bind(limit)
            .bind(per_batch)
            .bind(&request.worker_id)
            .bind(request.lease_duration.as_secs_f64())
            .fetch_all(&self.pool)
            .await?;
        let mut claimed = rows
            .into_iter()
            .map(|row| {
                Ok(ClaimedJob {
                    lease: Lease { job_id: row.try_get(0)?, attempt: row.try_get(1)? },
                    kind: row.try_get(2)?,
                    batch_id: row.try_get::<Uuid, _>(3)?,
                    object_id: row.try_get(4)?,
                    payload: row.try_get(5)?,
                    priority: row.try_get(6)?,
                    lease_expires_at: row.try_get::<DateTime<Utc>, _>(7)?,
                })
            })
            .collect::<Result<Vec<_>, StoreError>>()?;
        // RETURNING order is unspecified; hand jobs out in scheduling order.
        claimed
            .sort_by(|a, b| b.priority.cmp(&a.priority).then(a.lease.job_id.cmp(&b.lease.job_id)));
        if !claimed.is_empty() {
            tracing::debug!(worker = %request.worker_id, count = claimed.len(), "jobs claimed");
        }
        Ok(claimed)
    }
}
