//! Bulk grasp ingestion, idempotent on `(object, part, style, seed, init_index)`.
//!
//! The rows are streamed with `COPY grasps … FROM STDIN (FORMAT binary)`: no SQL parse of
//! per-row values and no text parse of numbers or arrays. Each run of rows sharing category,
//! part, style and seed takes contiguous ids and one row of `grasp_blocks` per [`BLOCK_ROWS`]
//! rows (migration 0010): the filtered reads find grasps through their blocks, so a grasp row
//! carries no index entry but its primary key, and the candidate key is checked against the
//! blocks of the same object, part, style and seed before the copy (a re-ingested shard,
//! overlapping shards) instead of by a unique index. The grasps commit with the rest of the
//! completion. They arrive packed ([`PackedGrasp`], the form workers send) with their column
//! values read out; the record is stored as those bytes (migration 0009: ~1 kB instead of
//! ~3 kB of JSON for a validated record) or as the JSON text serde_json writes for it, as
//! [`RecordStorage`] says; PostgreSQL never parses it. The same transaction adds the inserted
//! rows to the per object, part and style running totals the dataset table reads
//! (`grasp_totals`, migration 0008).

use std::collections::{BTreeMap, HashSet};

use dexgrasp_format::packed::PackedGrasp;
use sqlx::postgres::PgCopyIn;
use sqlx::{PgConnection, Row as _};
use uuid::Uuid;

use super::RecordStorage;
use crate::{JobId, StoreError};

/// Type oid of `text`, for the element type of binary `text[]` values.
const TEXT_OID: i32 = 25;

/// The columns a completion writes, in this order.
const COLUMNS: &str =
    "id, object_id, batch_id, job_id, category, part, style, q1, pen_mm, spen_mm, \
                       contact_fingers, caption, seed, init_index, valid, packed, record";

/// One grasp's column values, borrowed from its [`PackedGrasp`].
struct Row<'a> {
    grasp: &'a PackedGrasp,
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
}

impl Row<'_> {
    fn candidate(&self) -> Candidate<'_> {
        (self.part, self.style, self.seed, self.index)
    }
}

/// The column values of `grasps`; a record without an object category takes `default_category`.
fn rows_of<'a>(
    grasps: &'a [PackedGrasp],
    default_category: &'a str,
) -> Result<Vec<Row<'a>>, StoreError> {
    grasps.iter().map(|g| row_of(g, default_category)).collect()
}

/// The column values of `grasp`.
fn row_of<'a>(grasp: &'a PackedGrasp, default_category: &'a str) -> Result<Row<'a>, StoreError> {
    let to_i64 = |v: u64, what: &str| {
        i64::try_from(v).map_err(|_| {
            StoreError::InvalidInput(format!(
                "grasp {what} {v} does not fit a signed 64-bit column"
            ))
        })
    };
    let g = grasp.keys();
    let v = g.validation.as_ref();
    Ok(Row {
        grasp,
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
    })
}

/// Rows per block at most: the increment of migration 0010's `grasp_ids` sequence, which hands
/// out one id base per block. Bounds what a filtered page reads past its end (the rest of the
/// last block it touches).
const BLOCK_ROWS: usize = 256;

/// The candidate key of a grasp: part, style, seed, initial-pose index.
type Candidate<'a> = (&'a str, &'a str, i64, i64);

/// One run of new rows with one object, category, part, style and seed, and contiguous ids
/// from `first_id` (a row of `grasp_blocks`).
struct Block<'r> {
    first_id: i64,
    rows: Vec<&'r Row<'r>>,
}

/// Inserts `grasps` for `object_id`; returns how many rows were new. A candidate that is stored
/// already (or repeats an earlier one of `grasps`) is skipped. Nothing is inserted when the
/// object does not exist. A record without an object category takes the object's.
///
/// The rows go in runs of one category, part, style and seed, each run in blocks of up to
/// [`BLOCK_ROWS`] contiguous ids, recorded in `grasp_blocks` (migration 0010): the grasp rows
/// carry no index entries but their primary key.
pub(super) async fn insert_grasps(
    conn: &mut PgConnection,
    object_id: Uuid,
    batch_id: Uuid,
    job_id: JobId,
    grasps: &[PackedGrasp],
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
        rows_of(grasps, "")?;
        return Ok(0);
    };
    let rows = rows_of(grasps, &category)?;

    let stored = stored_candidates(conn, object_id, &rows).await?;
    let mut seen = HashSet::with_capacity(rows.len());
    let fresh =
        rows.iter().filter(|r| !stored.contains(&r.candidate()) && seen.insert(r.candidate()));
    let blocks = blocks_of(conn, fresh).await?;
    if blocks.is_empty() {
        return Ok(0);
    }
    insert_blocks(conn, object_id, batch_id, &blocks).await?;
    let mut totals = Totals::default();
    for row in blocks.iter().flat_map(|b| &b.rows) {
        totals.add(row.part, row.style, row.q1, row.pen_mm, row.spen_mm);
    }
    let copy = send_rows(conn, object_id, batch_id, job_id, &blocks, storage);
    let inserted = copy.await?.finish().await?;
    add_totals(conn, object_id, batch_id, &totals).await?;
    Ok(inserted)
}

/// The candidates of `rows` that are stored for `object_id` already. First takes a
/// transaction-scoped advisory lock per (object, part, style, seed) of `rows`, in a fixed order,
/// so two completions holding the same candidates run this check one after the other and the
/// second sees what the first stored (no unique index on the rows does it for them).
async fn stored_candidates<'a>(
    conn: &mut PgConnection,
    object_id: Uuid,
    rows: &'a [Row<'_>],
) -> Result<HashSet<Candidate<'a>>, StoreError> {
    // Per part, style and seed: the range of initial-pose indices asked for.
    let mut ranges: BTreeMap<(&str, &str, i64), (i64, i64)> = BTreeMap::new();
    for r in rows {
        let range = ranges.entry((r.part, r.style, r.seed)).or_insert((r.index, r.index));
        *range = (range.0.min(r.index), range.1.max(r.index));
    }
    let locks: Vec<String> = ranges
        .keys()
        .map(|(part, style, seed)| format!("{object_id}\u{1f}{part}\u{1f}{style}\u{1f}{seed}"))
        .collect();
    // `unnest` yields in array order, so every completion takes its locks in the keys' order.
    sqlx::query(
        "SELECT pg_advisory_xact_lock(hashtextextended(k, 0)) FROM unnest($1::text[]) AS k",
    )
    .bind(&locks)
    .execute(&mut *conn)
    .await?;
    let (mut parts, mut styles, mut seeds, mut first, mut last) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (&(part, style, seed), &(lo, hi)) in &ranges {
        parts.push(part);
        styles.push(style);
        seeds.push(seed);
        first.push(lo);
        last.push(hi);
    }
    let existing = sqlx::query(
        "SELECT k.part, k.style, k.seed, g.init_index
         FROM unnest($2::text[], $3::text[], $4::int8[], $5::int8[], $6::int8[])
              AS k(part, style, seed, lo, hi)
         JOIN grasp_blocks b ON b.object_id = $1 AND b.part = k.part AND b.style = k.style
                            AND b.seed = k.seed AND b.first_index <= k.hi AND b.last_index >= k.lo
         JOIN grasps g ON g.id BETWEEN b.first_id AND b.last_id
                      AND g.init_index BETWEEN k.lo AND k.hi",
    )
    .bind(object_id)
    .bind(&parts)
    .bind(&styles)
    .bind(&seeds)
    .bind(&first)
    .bind(&last)
    .fetch_all(&mut *conn)
    .await?;
    let mut stored = HashSet::with_capacity(existing.len());
    for row in &existing {
        let (part, style): (&str, &str) = (row.try_get(0)?, row.try_get(1)?);
        // The same strings as the rows' own, so the set borrows from `rows`.
        if let Some(key) = ranges.keys().find(|k| k.0 == part && k.1 == style) {
            stored.insert((key.0, key.1, row.try_get(2)?, row.try_get(3)?));
        }
    }
    Ok(stored)
}

/// `rows` in blocks: runs of one category, part, style and seed in the order first seen (each
/// run's rows in input order), cut every [`BLOCK_ROWS`] rows, each block numbered from its own
/// base taken from `grasp_ids` (ascending in block order).
async fn blocks_of<'r>(
    conn: &mut PgConnection,
    rows: impl Iterator<Item = &'r Row<'r>>,
) -> Result<Vec<Block<'r>>, StoreError> {
    let mut runs: Vec<Vec<&Row<'_>>> = Vec::new();
    for row in rows {
        let same = |r: &Row<'_>| {
            (r.category, r.part, r.style, r.seed) == (row.category, row.part, row.style, row.seed)
        };
        match runs.iter_mut().find(|run| same(run[0])) {
            Some(run) => run.push(row),
            None => runs.push(vec![row]),
        }
    }
    let chunks: Vec<Vec<&Row<'_>>> =
        runs.iter().flat_map(|run| run.chunks(BLOCK_ROWS).map(<[_]>::to_vec)).collect();
    if chunks.is_empty() {
        return Ok(Vec::new());
    }
    let bases: Vec<i64> =
        sqlx::query_scalar("SELECT nextval('grasp_ids') FROM generate_series(1, $1) ORDER BY 1")
            .bind(chunks.len() as i64)
            .fetch_all(&mut *conn)
            .await?;
    if bases.len() != chunks.len() {
        return Err(StoreError::Corrupt(format!(
            "asked for {} grasp id bases, got {}",
            chunks.len(),
            bases.len()
        )));
    }
    Ok(bases.into_iter().zip(chunks).map(|(first_id, rows)| Block { first_id, rows }).collect())
}

/// Records `blocks` in `grasp_blocks`.
async fn insert_blocks(
    conn: &mut PgConnection,
    object_id: Uuid,
    batch_id: Uuid,
    blocks: &[Block<'_>],
) -> Result<(), StoreError> {
    let text = |f: for<'x> fn(&'x Row<'x>) -> &'x str| {
        blocks.iter().map(|b| f(b.rows[0])).collect::<Vec<_>>()
    };
    let index = |pick: fn(i64, i64) -> i64| {
        blocks
            .iter()
            .map(|b| b.rows.iter().map(|r| r.index).reduce(pick).unwrap_or_default())
            .collect::<Vec<_>>()
    };
    sqlx::query(
        "INSERT INTO grasp_blocks (first_id, last_id, object_id, batch_id, category, part, style,
                                   seed, first_index, last_index)
         SELECT t.f, t.l, $1, $2, t.c, t.p, t.s, t.sd, t.fi, t.li
         FROM UNNEST($3::int8[], $4::int8[], $5::text[], $6::text[], $7::text[], $8::int8[],
                     $9::int8[], $10::int8[]) AS t(f, l, c, p, s, sd, fi, li)",
    )
    .bind(object_id)
    .bind(batch_id)
    .bind(blocks.iter().map(|b| b.first_id).collect::<Vec<_>>())
    .bind(blocks.iter().map(|b| b.first_id + b.rows.len() as i64 - 1).collect::<Vec<_>>())
    .bind(text(|r| r.category))
    .bind(text(|r| r.part))
    .bind(text(|r| r.style))
    .bind(blocks.iter().map(|b| b.rows[0].seed).collect::<Vec<_>>())
    .bind(index(i64::min))
    .bind(index(i64::max))
    .execute(&mut *conn)
    .await?;
    Ok(())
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

/// Bytes of `COPY` data sent at a time: the rows are encoded chunk by chunk while PostgreSQL
/// stores the chunks already sent.
const COPY_CHUNK: usize = 256 * 1024;

/// Streams the rows of `blocks` (each block's ids counting up from its first) with
/// `COPY … FROM STDIN` in PostgreSQL's binary format (header, one tuple per row, trailer), each
/// record stored as `storage` says; returns the copy, all sent, for the caller to finish. A row
/// that cannot be encoded aborts the copy with its error.
async fn send_rows<'c>(
    conn: &'c mut PgConnection,
    object_id: Uuid,
    batch_id: Uuid,
    job_id: JobId,
    blocks: &[Block<'_>],
    storage: RecordStorage,
) -> Result<PgCopyIn<&'c mut PgConnection>, StoreError> {
    let mut copy =
        conn.copy_in_raw(&format!("COPY grasps ({COLUMNS}) FROM STDIN (FORMAT binary)")).await?;
    let mut out = CopyWriter(Vec::with_capacity(COPY_CHUNK + 16 * 1024));
    out.0.extend_from_slice(b"PGCOPY\n\xff\r\n\0");
    out.i32(0); // flags: no oids
    out.i32(0); // header extension length
    let ids = blocks.iter().flat_map(|b| (b.first_id..).zip(&b.rows));
    for (id, row) in ids {
        if let Err(e) = out.row(id, object_id, batch_id, job_id, row, storage) {
            copy.abort(e.to_string()).await?;
            return Err(e);
        }
        if out.0.len() >= COPY_CHUNK {
            copy.send(out.0.as_slice()).await?;
            out.0.clear();
        }
    }
    out.i16(-1);
    copy.send(out.0.as_slice()).await?;
    Ok(copy)
}

struct CopyWriter(Vec<u8>);

impl CopyWriter {
    /// One tuple: the row's columns in [`COLUMNS`] order, its record stored as `storage` says
    /// in its column and NULL in the other.
    fn row(
        &mut self,
        id: i64,
        object_id: Uuid,
        batch_id: Uuid,
        job_id: JobId,
        row: &Row<'_>,
        storage: RecordStorage,
    ) -> Result<(), StoreError> {
        self.i16(17);
        self.field(&id.to_be_bytes())?;
        self.field(object_id.as_bytes())?;
        self.field(batch_id.as_bytes())?;
        self.field(&job_id.to_be_bytes())?;
        self.field(row.category.as_bytes())?;
        self.field(row.part.as_bytes())?;
        self.field(row.style.as_bytes())?;
        for value in [row.q1, row.pen_mm, row.spen_mm] {
            match value {
                Some(v) => self.field(&v.to_bits().to_be_bytes())?,
                None => self.i32(-1),
            }
        }
        self.text_array(row.fingers)?;
        self.field(row.caption.as_bytes())?;
        self.field(&row.seed.to_be_bytes())?;
        self.field(&row.index.to_be_bytes())?;
        self.field(&[u8::from(row.valid)])?;
        if storage == RecordStorage::Text {
            self.i32(-1);
        }
        self.record(row.grasp, storage)?;
        if storage == RecordStorage::Packed {
            self.i32(-1);
        }
        Ok(())
    }

    /// `grasp`'s record as one field: its packed bytes, or the JSON text serde_json writes for
    /// it, written straight from them. On an error nothing of it stays written.
    fn record(&mut self, grasp: &PackedGrasp, storage: RecordStorage) -> Result<(), StoreError> {
        let at = self.0.len();
        self.i32(0); // the length, patched below
        let written = match storage {
            RecordStorage::Packed => {
                self.0.extend_from_slice(grasp.bytes());
                Ok(())
            }
            RecordStorage::Text => grasp.write_json(&mut self.0).map_err(StoreError::from),
        };
        let length = written.and_then(|()| Self::len(self.0.len() - at - 4));
        match length {
            Ok(n) => {
                self.0[at..at + 4].copy_from_slice(&n.to_be_bytes());
                Ok(())
            }
            Err(e) => {
                self.0.truncate(at);
                Err(e)
            }
        }
    }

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
