//! Bulk grasp ingestion: one `INSERT … SELECT FROM UNNEST(arrays)` per completion, idempotent
//! on `(object, part, style, seed, init_index)`. The record is stored as the text serde_json
//! wrote (migration 0003): no server-side JSON parse on the ingest path.

use dexgrasp_format::GraspRecord;
use sqlx::PgConnection;
use uuid::Uuid;

use crate::{JobId, StoreError};

/// Separates contact finger names inside one array element; PostgreSQL arrays must be
/// rectangular, so each row's fingers travel as one string split back with `string_to_array`.
const FINGER_SEPARATOR: char = '\u{1f}';

/// Inserts `grasps` for `object_id`; returns how many rows were new.
pub(super) async fn insert_grasps(
    conn: &mut PgConnection,
    object_id: Uuid,
    batch_id: Uuid,
    job_id: JobId,
    grasps: &[GraspRecord],
) -> Result<u64, StoreError> {
    if grasps.is_empty() {
        return Ok(0);
    }
    let n = grasps.len();
    let mut category = Vec::with_capacity(n);
    let mut part = Vec::with_capacity(n);
    let mut style = Vec::with_capacity(n);
    let mut q1 = Vec::with_capacity(n);
    let mut pen = Vec::with_capacity(n);
    let mut spen = Vec::with_capacity(n);
    let mut fingers = Vec::with_capacity(n);
    let mut caption = Vec::with_capacity(n);
    let mut seed = Vec::with_capacity(n);
    let mut index = Vec::with_capacity(n);
    let mut valid = Vec::with_capacity(n);
    let mut record = Vec::with_capacity(n);
    for g in grasps {
        let to_i64 = |v: u64, what: &str| {
            i64::try_from(v).map_err(|_| {
                StoreError::InvalidInput(format!(
                    "grasp {what} {v} does not fit a signed 64-bit column"
                ))
            })
        };
        seed.push(to_i64(g.seed, "seed")?);
        index.push(to_i64(g.index, "index")?);
        category.push(g.object.as_str());
        part.push(g.part.as_str());
        style.push(g.style.as_str());
        let v = g.validation.as_ref();
        q1.push(v.map(|v| v.q1));
        pen.push(v.map(|v| v.pen_mm));
        spen.push(v.map(|v| v.spen_mm));
        let joined =
            v.map(|v| v.contact_fingers.join(&FINGER_SEPARATOR.to_string())).unwrap_or_default();
        fingers.push(joined);
        caption.push(v.map(|v| v.caption.as_str()).unwrap_or(""));
        valid.push(v.is_some_and(|v| v.valid));
        record.push(
            serde_json::to_string(g)
                .map_err(|e| StoreError::InvalidInput(format!("grasp record: {e}")))?,
        );
    }
    let done = sqlx::query(
        "INSERT INTO grasps (object_id, batch_id, job_id, category, part, style, q1, pen_mm, spen_mm,
                             contact_fingers, caption, seed, init_index, valid, record)
         SELECT $1, $2, $3,
                COALESCE(NULLIF(t.c, ''), o.category), t.p, t.s, t.q, t.pe, t.sp,
                string_to_array(t.f, E'\\x1f'), t.cap, t.sd, t.ix, t.v, t.r
         FROM UNNEST($4::text[], $5::text[], $6::text[], $7::float8[], $8::float8[], $9::float8[],
                     $10::text[], $11::text[], $12::bigint[], $13::bigint[], $14::bool[], $15::text[])
              AS t(c, p, s, q, pe, sp, f, cap, sd, ix, v, r)
         CROSS JOIN (SELECT category FROM objects WHERE id = $1) AS o
         ON CONFLICT ON CONSTRAINT grasps_candidate_key DO NOTHING",
    )
    .bind(object_id)
    .bind(batch_id)
    .bind(job_id)
    .bind(&category)
    .bind(&part)
    .bind(&style)
    .bind(&q1)
    .bind(&pen)
    .bind(&spen)
    .bind(&fingers)
    .bind(&caption)
    .bind(&seed)
    .bind(&index)
    .bind(&valid)
    .bind(&record)
    .execute(&mut *conn)
    .await?;
    Ok(done.rows_affected())
}
