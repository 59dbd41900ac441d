//! Inserting jobs, shared by batch creation and DAG expansion at completion.

use sqlx::PgConnection;
use uuid::Uuid;

use crate::{JobId, NewJob, StoreError};

/// What a job inherits when it leaves a field unset.
pub(super) struct Inherited {
    pub batch_id: Uuid,
    pub object_id: Option<Uuid>,
    pub priority: i32,
    pub max_attempts: i32,
    pub parent: Option<JobId>,
}

/// Inserts `jobs` in one statement; a dedupe key that exists already creates nothing. Jobs of a
/// cancelled batch are inserted as `cancelled` (the caller holds a share lock on the batch row,
/// so a concurrent cancel either sees these jobs or is seen by this insert). Returns how many
/// were created.
pub(super) async fn insert_jobs(
    conn: &mut PgConnection,
    inherited: &Inherited,
    jobs: &[NewJob],
) -> Result<u64, StoreError> {
    if jobs.is_empty() {
        return Ok(0);
    }
    let mut objects = Vec::with_capacity(jobs.len());
    let mut kinds = Vec::with_capacity(jobs.len());
    let mut keys = Vec::with_capacity(jobs.len());
    let mut payloads = Vec::with_capacity(jobs.len());
    let mut priorities = Vec::with_capacity(jobs.len());
    let mut max_attempts = Vec::with_capacity(jobs.len());
    for job in jobs {
        if job.kind.is_empty() || job.dedupe_key.is_empty() {
            return Err(StoreError::InvalidInput(
                "a job needs a kind and a dedupe key (hint: e.g. `prepare_object/<object id>`)"
                    .into(),
            ));
        }
        let attempts = job.max_attempts.map_or(inherited.max_attempts, |m| m.clamp(1, 1000) as i32);
        objects.push(job.object_id.or(inherited.object_id));
        kinds.push(job.kind.as_str());
        keys.push(job.dedupe_key.as_str());
        payloads.push(job.payload.to_string());
        priorities.push(job.priority.unwrap_or(inherited.priority));
        max_attempts.push(attempts);
    }
    let done = sqlx::query(
        "INSERT INTO jobs (batch_id, object_id, kind, dedupe_key, payload, priority, max_attempts,
                           parent_job_id, state, finished_at)
         SELECT $1, t.o, t.k, t.d, t.p::jsonb, t.pr, t.m, $8, b.st,
                CASE WHEN b.st = 'cancelled' THEN now() END
         FROM UNNEST($2::uuid[], $3::text[], $4::text[], $5::text[], $6::int[], $7::int[])
              AS t(o, k, d, p, pr, m)
         CROSS JOIN (SELECT CASE WHEN state = 'cancelled' THEN 'cancelled' ELSE 'available' END
                     AS st FROM batches WHERE id = $1) AS b
         ON CONFLICT (dedupe_key) DO NOTHING",
    )
    .bind(inherited.batch_id)
    .bind(&objects)
    .bind(&kinds)
    .bind(&keys)
    .bind(&payloads)
    .bind(&priorities)
    .bind(&max_attempts)
    .bind(inherited.parent)
    .execute(&mut *conn)
    .await?;
    Ok(done.rows_affected())
}
