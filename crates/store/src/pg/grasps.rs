//! Bulk grasp ingestion, idempotent on `(object, part, style, seed, init_index)`.
//!
//! The fast path streams the rows with `COPY grasps … FROM STDIN (FORMAT binary)` inside a
//! savepoint: no SQL parse of per-row values, no text parse of numbers or arrays, and no
//! `UNNEST` of twelve parameter arrays. `COPY` cannot skip conflicting rows, so when a candidate
//! is stored already (a re-ingested shard, overlapping shards) the unique key rejects the copy,
//! the savepoint is rolled back and the rows go through the general path, one
//! `INSERT … SELECT FROM UNNEST(arrays) … ON CONFLICT DO NOTHING`. Either way the grasps commit
//! with the rest of the completion. The record is stored packed ([`crate::packed`], migration
//! 0009: ~1 kB instead of ~3 kB of JSON for a validated record) or as the JSON text serde_json
//! writes, as [`RecordStorage`] says; PostgreSQL never parses it. The same transaction adds the
//! inserted rows to the per object, part and style running totals the dataset table reads
//! (`grasp_totals`, migration 0008).

use dexgrasp_format::GraspRecord;
use sqlx::{PgConnection, Row as _};
use uuid::Uuid;

use super::RecordStorage;
use crate::{JobId, StoreError};

/// Separates contact finger names inside one array element of the general path; PostgreSQL
/// arrays must be rectangular, so each row's fingers travel as one string split back with
/// `string_to_array`.
const FINGER_SEPARATOR: char = '\u{1f}';

/// PostgreSQL's `unique_violation`.
const UNIQUE_VIOLATION: &str = "23505";

/// Type oid of `text`, for the element type of binary `text[]` values.
const TEXT_OID: i32 = 25;

/// The columns both paths write, in this order.
const COLUMNS: &str = "object_id, batch_id, job_id, category, part, style, q1, pen_mm, spen_mm, \
                       contact_fingers, caption, seed, init_index, valid, packed, record";

/// One grasp's column values, as both paths bind them.
struct Row<'a> {
    category: &'a str,
    part: &'a str,
    style: &'a str,
    q1: Option<f64>,
    pen_mm: Option<f64>,
    spen_mm: Option<f64>,
    fingers: &'a [String],
    caption: &'a str,
    seed: i64,
    index: i64,
    valid: bool,
    record: Stored,
}

/// The record as it is stored: one of the `packed` and `record` columns, the other NULL.
enum Stored {
    Packed(Vec<u8>),
    Text(String),
}

impl Stored {
    fn packed(&self) -> Option<&[u8]> {
        match self {
            Self::Packed(bytes) => Some(bytes),
            Self::Text(_) => None,
        }
    }

    fn text(&self) -> Option<&str> {
        match self {
            Self::Packed(_) => None,
            Self::Text(text) => Some(text),
        }
    }

    fn len(&self) -> usize {
        match self {
            Self::Packed(bytes) => bytes.len(),
            Self::Text(text) => text.len(),
        }
    }
}

/// The column values of `grasps`; a record without an object category takes `default_category`.
fn rows_of<'a>(
    grasps: &'a [GraspRecord],
    default_category: &'a str,
    storage: RecordStorage,
) -> Result<Vec<Row<'a>>, StoreError> {
    let to_i64 = |v: u64, what: &str| {
        i64::try_from(v).map_err(|_| {
            StoreError::InvalidInput(format!(
                "grasp {what} {v} does not fit a signed 64-bit column"
            ))
        })
    };
    grasps
        .iter()
        .map(|g| {
            let v = g.validation.as_ref();
            Ok(Row {
                category: if g.object.is_empty() { default_category } else { &g.object },
                part: g.part.as_str(),
                style: g.style.as_str(),
                q1: v.map(|v| v.q1),
                pen_mm: v.map(|v| v.pen_mm),
                spen_mm: v.map(|v| v.spen_mm),
                fingers: v.map(|v| v.contact_fingers.as_slice()).unwrap_or_default(),
                caption: v.map(|v| v.caption.as_str()).unwrap_or(""),
                seed: to_i64(g.seed, "seed")?,
                index: to_i64(g.index, "index")?,
                valid: v.is_some_and(|v| v.valid),
                record: match storage {
                    RecordStorage::Packed => Stored::Packed(crate::packed::pack(g)?),
                    RecordStorage::Text => Stored::Text(
                        serde_json::to_string(g)
                            .map_err(|e| StoreError::InvalidInput(format!("grasp record: {e}")))?,
                    ),
                },
            })
        })
        .collect()
}

/// Inserts `grasps` for `object_id`; returns how many rows were new. Nothing is inserted when the
/// object does not exist. A record without an object category takes the object's.
pub(super) async fn insert_grasps(
    conn: &mut PgConnection,
    object_id: Uuid,
    batch_id: Uuid,
    job_id: JobId,
    grasps: &[GraspRecord],
    storage: RecordStorage,
) -> Result<u64, StoreError> {
    if grasps.is_empty() {
        return Ok(0);
    }
    let category: Option<String> = sqlx::query_scalar("SELECT category FROM objects WHERE id = $1")
        .bind(object_id)
        .fetch_optional(&mut *conn)
        .await?;
    let Some(category) = category else {
        // Still refuse records that do not fit the columns.
        rows_of(grasps, "", storage)?;
        return Ok(0);
    };
    let rows = rows_of(grasps, &category, storage)?;

    sqlx::query("SAVEPOINT grasp_copy").execute(&mut *conn).await?;
    let data = copy_data(object_id, batch_id, job_id, &rows)?;
    let mut totals = Totals::default();
    let inserted = match copy_in(conn, &data).await {
        Ok(n) => {
            sqlx::query("RELEASE SAVEPOINT grasp_copy").execute(&mut *conn).await?;
            for row in &rows {
                totals.add(row.part, row.style, row.q1, row.pen_mm, row.spen_mm);
            }
            n
        }
        Err(sqlx::Error::Database(e)) if e.code().as_deref() == Some(UNIQUE_VIOLATION) => {
            sqlx::query("ROLLBACK TO SAVEPOINT grasp_copy").execute(&mut *conn).await?;
            sqlx::query("RELEASE SAVEPOINT grasp_copy").execute(&mut *conn).await?;
            insert_skipping_existing(conn, object_id, batch_id, job_id, &rows, &mut totals).await?
        }
        Err(e) => return Err(e.into()),
    };
    add_totals(conn, object_id, batch_id, &totals).await?;
    Ok(inserted)
}

/// Count and metric sums of one part and style's inserted grasps.
#[derive(Debug, Default)]
struct Sums {
    grasps: i64,
    pen_n: i64,
    pen_sum: f64,
    spen_n: i64,
    spen_sum: f64,
    q1_n: i64,
    q1_sum: f64,
}

/// The inserted grasps' [`Sums`] by (part, style), in the order first seen and summed in row
/// order (a completion holds one or a few part/style pairs, so a list is searched).
#[derive(Debug, Default)]
struct Totals(Vec<((String, String), Sums)>);

impl Totals {
    fn add(
        &mut self,
        part: &str,
        style: &str,
        q1: Option<f64>,
        pen: Option<f64>,
        spen: Option<f64>,
    ) {
        let at = match self.0.iter().position(|((p, s), _)| p == part && s == style) {
            Some(at) => at,
            None => {
                self.0.push(((part.to_owned(), style.to_owned()), Sums::default()));
                self.0.len() - 1
            }
        };
        let sums = &mut self.0[at].1;
        sums.grasps += 1;
        for (value, n, sum) in [
            (pen, &mut sums.pen_n, &mut sums.pen_sum),
            (spen, &mut sums.spen_n, &mut sums.spen_sum),
            (q1, &mut sums.q1_n, &mut sums.q1_sum),
        ] {
            if let Some(v) = value {
                *n += 1;
                *sum += v;
            }
        }
    }
}

/// Adds `totals` to the object's running totals (a completion commits once, so adding is exact).
async fn add_totals(
    conn: &mut PgConnection,
    object_id: Uuid,
    batch_id: Uuid,
    totals: &Totals,
) -> Result<(), StoreError> {
    if totals.0.is_empty() {
        return Ok(());
    }
    let key =
        |f: fn(&(String, String)) -> &str| totals.0.iter().map(|(k, _)| f(k)).collect::<Vec<_>>();
    let column = |f: fn(&Sums) -> i64| totals.0.iter().map(|(_, s)| f(s)).collect::<Vec<_>>();
    let float = |f: fn(&Sums) -> f64| totals.0.iter().map(|(_, s)| f(s)).collect::<Vec<_>>();
    sqlx::query(
        "INSERT INTO grasp_totals (object_id, batch_id, part, style, grasps, pen_n, pen_sum, \
                                   spen_n, spen_sum, q1_n, q1_sum) \
         SELECT $1, $2, t.* FROM UNNEST($3::text[], $4::text[], $5::int8[], $6::int8[], \
                                        $7::float8[], $8::int8[], $9::float8[], $10::int8[], \
                                        $11::float8[]) AS t \
         ON CONFLICT (object_id, part, style) DO UPDATE SET \
           grasps = grasp_totals.grasps + EXCLUDED.grasps, \
           pen_n = grasp_totals.pen_n + EXCLUDED.pen_n, \
           pen_sum = grasp_totals.pen_sum + EXCLUDED.pen_sum, \
           spen_n = grasp_totals.spen_n + EXCLUDED.spen_n, \
           spen_sum = grasp_totals.spen_sum + EXCLUDED.spen_sum, \
           q1_n = grasp_totals.q1_n + EXCLUDED.q1_n, \
           q1_sum = grasp_totals.q1_sum + EXCLUDED.q1_sum",
    )
    .bind(object_id)
    .bind(batch_id)
    .bind(key(|k| &k.0))
    .bind(key(|k| &k.1))
    .bind(column(|s| s.grasps))
    .bind(column(|s| s.pen_n))
    .bind(float(|s| s.pen_sum))
    .bind(column(|s| s.spen_n))
    .bind(float(|s| s.spen_sum))
    .bind(column(|s| s.q1_n))
    .bind(float(|s| s.q1_sum))
    .execute(&mut *conn)
    .await?;
    Ok(())
}

async fn copy_in(conn: &mut PgConnection, data: &[u8]) -> Result<u64, sqlx::Error> {
    let mut copy =
        conn.copy_in_raw(&format!("COPY grasps ({COLUMNS}) FROM STDIN (FORMAT binary)")).await?;
    copy.send(data).await?;
    copy.finish().await
}

/// The rows in PostgreSQL's binary `COPY` format (header, one tuple per row, trailer).
fn copy_data(
    object_id: Uuid,
    batch_id: Uuid,
    job_id: JobId,
    rows: &[Row<'_>],
) -> Result<Vec<u8>, StoreError> {
    let estimate: usize = rows.iter().map(|r| r.record.len() + r.caption.len() + 256).sum();
    let mut out = CopyWriter(Vec::with_capacity(estimate + 32));
    out.0.extend_from_slice(b"PGCOPY\n\xff\r\n\0");
    out.i32(0); // flags: no oids
    out.i32(0); // header extension length
    for row in rows {
        out.i16(16);
        out.field(object_id.as_bytes())?;
        out.field(batch_id.as_bytes())?;
        out.field(&job_id.to_be_bytes())?;
        out.field(row.category.as_bytes())?;
        out.field(row.part.as_bytes())?;
        out.field(row.style.as_bytes())?;
        for value in [row.q1, row.pen_mm, row.spen_mm] {
            match value {
                Some(v) => out.field(&v.to_bits().to_be_bytes())?,
                None => out.i32(-1),
            }
        }
        out.text_array(row.fingers)?;
        out.field(row.caption.as_bytes())?;
        out.field(&row.seed.to_be_bytes())?;
        out.field(&row.index.to_be_bytes())?;
        out.field(&[u8::from(row.valid)])?;
        for value in [row.record.packed(), row.record.text().map(str::as_bytes)] {
            match value {
                Some(bytes) => out.field(bytes)?,
                None => out.i32(-1),
            }
        }
    }
    out.i16(-1);
    Ok(out.0)
}

struct CopyWriter(Vec<u8>);

impl CopyWriter {
    fn i16(&mut self, v: i16) {
        self.0.extend_from_slice(&v.to_be_bytes());
    }

    fn i32(&mut self, v: i32) {
        self.0.extend_from_slice(&v.to_be_bytes());
    }

    fn len(n: usize) -> Result<i32, StoreError> {
        i32::try_from(n).map_err(|_| {
            StoreError::InvalidInput(format!("grasp field of {n} bytes exceeds the 1 GiB limit"))
        })
    }

    fn field(&mut self, bytes: &[u8]) -> Result<(), StoreError> {
        self.i32(Self::len(bytes.len())?);
        self.0.extend_from_slice(bytes);
        Ok(())
    }

    /// A one-dimensional `text[]` (zero dimensions when empty, as PostgreSQL writes `'{}'`).
    fn text_array(&mut self, items: &[String]) -> Result<(), StoreError> {
        let body: usize = items.iter().map(|s| 4 + s.len()).sum();
        let header = if items.is_empty() { 12 } else { 20 };
        self.i32(Self::len(header + body)?);
        self.i32(i32::from(!items.is_empty())); // dimensions
        self.i32(0); // no nulls
        self.i32(TEXT_OID);
        if !items.is_empty() {
            self.i32(Self::len(items.len())?);
            self.i32(1); // lower bound
        }
        for item in items {
            self.field(item.as_bytes())?;
        }
        Ok(())
    }
}

/// The general path: rows whose candidate is stored already are skipped.
async fn insert_skipping_existing(
    conn: &mut PgConnection,
    object_id: Uuid,
    batch_id: Uuid,
    job_id: JobId,
    rows: &[Row<'_>],
    totals: &mut Totals,
) -> Result<u64, StoreError> {
    let separator = FINGER_SEPARATOR.to_string();
    let category: Vec<&str> = rows.iter().map(|r| r.category).collect();
    let part: Vec<&str> = rows.iter().map(|r| r.part).collect();
    let style: Vec<&str> = rows.iter().map(|r| r.style).collect();
    let q1: Vec<Option<f64>> = rows.iter().map(|r| r.q1).collect();
    let pen: Vec<Option<f64>> = rows.iter().map(|r| r.pen_mm).collect();
    let spen: Vec<Option<f64>> = rows.iter().map(|r| r.spen_mm).collect();
    let fingers: Vec<String> = rows.iter().map(|r| r.fingers.join(&separator)).collect();
    let caption: Vec<&str> = rows.iter().map(|r| r.caption).collect();
    let seed: Vec<i64> = rows.iter().map(|r| r.seed).collect();
    let index: Vec<i64> = rows.iter().map(|r| r.index).collect();
    let valid: Vec<bool> = rows.iter().map(|r| r.valid).collect();
    let packed: Vec<Option<&[u8]>> = rows.iter().map(|r| r.record.packed()).collect();
    let record: Vec<Option<&str>> = rows.iter().map(|r| r.record.text()).collect();
    let done = sqlx::query(&format!(
        "INSERT INTO grasps ({COLUMNS})
         SELECT $1, $2, $3, t.c, t.p, t.s, t.q, t.pe, t.sp,
                string_to_array(t.f, E'\\x1f'), t.cap, t.sd, t.ix, t.v, t.b, t.r
         FROM UNNEST($4::text[], $5::text[], $6::text[], $7::float8[], $8::float8[], $9::float8[],
                     $10::text[], $11::text[], $12::bigint[], $13::bigint[], $14::bool[], $15::bytea[],
                     $16::text[])
              AS t(c, p, s, q, pe, sp, f, cap, sd, ix, v, b, r)
         ON CONFLICT ON CONSTRAINT grasps_candidate_key DO NOTHING
         RETURNING part, style, q1, pen_mm, spen_mm"
    ))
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
    .bind(&packed)
    .bind(&record)
    .fetch_all(&mut *conn)
    .await?;
    for row in &done {
        totals.add(
            row.try_get(0)?,
            row.try_get(1)?,
            row.try_get(2)?,
            row.try_get(3)?,
            row.try_get(4)?,
        );
    }
    Ok(done.len() as u64)
}
