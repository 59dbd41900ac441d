//! Grasps by filter, in id order, one keyset page at a time; one grasp by id.
//!
//! A record is stored packed ([`crate::packed`], migration 0009) and served as the JSON text
//! serde_json writes for it; rows stored before that migration hold the text itself, which is
//! handed on unparsed. Pages and exports splice the grasp's keys into that text (see
//! [`GraspRow::api_json`]), and [`grasp_page_json`] writes them straight from the result rows
//! into the response bytes, packed records' JSON included.

use futures::TryStreamExt;
use sqlx::postgres::PgArguments;
use sqlx::query::Query;
use sqlx::{PgPool, Postgres, Row};
use uuid::Uuid;

use super::capped;
use crate::{packed, StoreError};

/// Which grasps to return; every field narrows the selection (all are `AND`ed).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GraspFilter {
    /// Grasps of this object.
    pub object_id: Option<Uuid>,
    /// Grasps of this batch.
    pub batch_id: Option<Uuid>,
    /// Object category (e.g. `mug`).
    pub category: Option<String>,
    /// Part name.
    pub part: Option<String>,
    /// Style (`wrap`, `pinch`).
    pub style: Option<String>,
    /// The contacting fingers must include all of these.
    pub fingers: Vec<String>,
    /// Ferrari–Canny ε at least this (dimensionless, as stored).
    pub min_q1: Option<f64>,
    /// Penetration depth at most this, millimetres.
    pub max_pen_mm: Option<f64>,
    /// Only valid (or only invalid) grasps.
    pub valid: Option<bool>,
}

/// One grasp as stored: keys plus the record's JSON text (`dexgrasp_format::GraspRecord`).
#[derive(Debug, Clone, PartialEq)]
pub struct GraspRow {
    /// Row id; increases with insertion order and is the keyset cursor.
    pub id: i64,
    /// Object.
    pub object_id: Uuid,
    /// Batch.
    pub batch_id: Uuid,
    /// The record as JSON text (an object).
    pub record_json: String,
}

impl GraspRow {
    /// The record's JSON object with `id`, `object_id` and `batch_id` added in front, so that the
    /// API's grasps carry the JSON Lines field names of `GraspRecord` plus their keys. Built by
    /// splicing text: the record JSON is not parsed.
    pub fn api_json(&self) -> String {
        let mut out = String::with_capacity(self.record_json.len() + 100);
        write_api_keys(&mut out, self.id, self.object_id, self.batch_id);
        write_record_members(&mut out, &self.record_json);
        out
    }
}

/// Where the API JSON of a grasp is written: the response text of one grasp, or the bytes of a
/// page (which packed records are written into directly).
trait JsonSink {
    fn put(&mut self, text: &str);
}

impl JsonSink for String {
    fn put(&mut self, text: &str) {
        self.push_str(text);
    }
}

impl JsonSink for Vec<u8> {
    fn put(&mut self, text: &str) {
        self.extend_from_slice(text.as_bytes());
    }
}

/// Appends the opening of a grasp's API object, `{"id":…,"object_id":"…","batch_id":"…"`
/// (no closing brace: the record's members follow).
fn write_api_keys(out: &mut impl JsonSink, id: i64, object_id: Uuid, batch_id: Uuid) {
    let mut uuid = Uuid::encode_buffer();
    out.put("{\"id\":");
    out.put(itoa::Buffer::new().format(id));
    out.put(",\"object_id\":\"");
    out.put(object_id.hyphenated().encode_lower(&mut uuid));
    out.put("\",\"batch_id\":\"");
    out.put(batch_id.hyphenated().encode_lower(&mut uuid));
    out.put("\"");
}

/// Appends the members of the record object `record` (its JSON text, closing brace included)
/// after the keys of [`write_api_keys`]: the record is spliced, not parsed.
fn write_record_members(out: &mut impl JsonSink, record: &str) {
    let body = record.trim_start();
    let rest = body.strip_prefix('{').unwrap_or(body).trim_start();
    if !rest.starts_with('}') {
        out.put(",");
    }
    out.put(rest);
}

/// Appends the API object of the grasp in `row` (selected with [`SELECTED`]) to `out`: a packed
/// record's JSON is written straight into `out`, its opening brace then turned into the comma
/// after the keys; a record stored as text is spliced in.
fn write_row_json(
    out: &mut Vec<u8>,
    row: &sqlx::postgres::PgRow,
    id: i64,
) -> Result<(), StoreError> {
    write_api_keys(out, id, row.try_get(1)?, row.try_get(2)?);
    match stored_record(row, id)? {
        StoredRecord::Packed(packed) => {
            let at = out.len();
            write_packed_json(out, packed, id)?;
            splice_record_at(out, at)
                .map_err(|detail| StoreError::Corrupt(format!("grasp {id}: {detail}")))?;
        }
        StoredRecord::Text(text) => write_record_members(out, text),
    }
    Ok(())
}

/// Joins the record object written at `out[at..]` to the keys before it: its opening brace
/// becomes the comma after them (or goes, for an empty record).
fn splice_record_at(out: &mut Vec<u8>, at: usize) -> Result<(), &'static str> {
    match out.get(at..at + 2) {
        // An empty record: the keys' object closes at once.
        Some(b"{}") => {
            out.remove(at);
        }
        Some([b'{', _]) => out[at] = b',',
        _ => return Err("its record's JSON is not an object"),
    }
    Ok(())
}

/// How [`grasp_page_json`] lays out the grasps it writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JsonLayout {
    /// Separated by commas, as the elements of a JSON array.
    Array,
    /// Each followed by a newline (JSON Lines).
    Lines,
}

/// What [`grasp_page_json`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JsonPage {
    /// Grasps written.
    pub count: usize,
    /// Id of the last one (the next page's `after`).
    pub last_id: Option<i64>,
}

/// The columns every grasp read selects, in this order: [`stored_record`] reads the last two.
const SELECTED: &str = "SELECT id, object_id, batch_id, record, packed FROM grasps";

/// A grasp's record as its row holds it.
enum StoredRecord<'r> {
    /// Packed bytes (migration 0009 on).
    Packed(&'r [u8]),
    /// JSON text, as rows from before migration 0009 hold it.
    Text(&'r str),
}

/// The record of grasp `id` in a row selected with [`SELECTED`].
fn stored_record(row: &sqlx::postgres::PgRow, id: i64) -> Result<StoredRecord<'_>, StoreError> {
    if let Some(packed) = row.try_get::<Option<&[u8]>, _>(4)? {
        return Ok(StoredRecord::Packed(packed));
    }
    row.try_get::<Option<&str>, _>(3)?
        .map(StoredRecord::Text)
        .ok_or_else(|| StoreError::Corrupt(format!("grasp {id} has no record")))
}

/// Appends the JSON of the packed record of grasp `id` to `out`.
fn write_packed_json(out: &mut Vec<u8>, packed: &[u8], id: i64) -> Result<(), StoreError> {
    packed::write_json(packed, out).map_err(|e| StoreError::Corrupt(format!("grasp {id}: {e}")))
}

/// The record's JSON text of a row selected with [`SELECTED`]: its packed form written as JSON
/// into `scratch` (cleared first), or the stored text of a row from before migration 0009.
fn record_json<'r>(
    row: &'r sqlx::postgres::PgRow,
    scratch: &'r mut Vec<u8>,
) -> Result<&'r str, StoreError> {
    let id = row.try_get::<i64, _>(0).unwrap_or_default();
    match stored_record(row, id)? {
        StoredRecord::Packed(packed) => {
            scratch.clear();
            write_packed_json(scratch, packed, id)?;
            std::str::from_utf8(scratch)
                .map_err(|e| StoreError::Corrupt(format!("grasp {id} JSON: {e}")))
        }
        StoredRecord::Text(text) => Ok(text),
    }
}

fn row_of(row: &sqlx::postgres::PgRow) -> Result<GraspRow, StoreError> {
    let mut scratch = Vec::new();
    Ok(GraspRow {
        id: row.try_get(0)?,
        object_id: row.try_get(1)?,
        batch_id: row.try_get(2)?,
        record_json: record_json(row, &mut scratch)?.to_owned(),
    })
}

/// Up to `limit` (capped at [`MAX_PAGE_SIZE`](super::MAX_PAGE_SIZE)) grasps matching `filter`
/// with `id > after`, in id order. A page shorter than `limit` is the last one.
pub async fn grasp_page(
    pool: &PgPool,
    filter: &GraspFilter,
    after: Option<i64>,
    limit: u32,
) -> Result<Vec<GraspRow>, StoreError> {
    let page = PageQuery::new(filter, after, capped(limit));
    let rows = page.query().fetch_all(pool).await?;
    rows.iter().map(row_of).collect()
}

/// The SQL text of a page's query (placeholders `$1`, `$2`, … for the filter's values in this
/// order: object, batch, category, part, style, fingers, min Q1, max penetration, valid, then
/// `after` and the limit), for inspecting its plan.
pub fn grasp_page_sql(filter: &GraspFilter, after: Option<i64>) -> String {
    PageQuery::new(filter, after, 1).sql
}

/// A page's query: its SQL text and the values it binds.
///
/// A filter on the object, batch, category, part or style (the keys a grasp shares with the rest
/// of its block, migration 0010) walks the matching blocks of `grasp_blocks` in id order and
/// reads each block's rows by primary key, testing the other filters on the rows; the blocks'
/// id ranges are disjoint, so ordering by (block, id) is id order, and the sort only orders the
/// rows of one block at a time (an incremental sort on the blocks' order). Each block gives at
/// most `limit` rows, so a page reads at most the rest of its last block past its end. Without
/// such a filter the page walks the primary key.
struct PageQuery<'f> {
    sql: String,
    filter: &'f GraspFilter,
    after: Option<i64>,
    limit: i64,
}

impl<'f> PageQuery<'f> {
    fn new(filter: &'f GraspFilter, after: Option<i64>, limit: i64) -> Self {
        let mut placeholders = 0;
        let mut next = || {
            placeholders += 1;
            format!("${placeholders}")
        };
        let f = filter;
        let mut block = String::new();
        for (column, present) in [
            ("object_id", f.object_id.is_some()),
            ("batch_id", f.batch_id.is_some()),
            ("category", f.category.is_some()),
            ("part", f.part.is_some()),
            ("style", f.style.is_some()),
        ] {
            if present {
                block.push_str(&format!(" AND b.{column} = {}", next()));
            }
        }
        let mut row = String::new();
        for (condition, present) in [
            ("contact_fingers @>", !f.fingers.is_empty()),
            ("q1 >=", f.min_q1.is_some()),
            ("pen_mm <=", f.max_pen_mm.is_some()),
            ("valid =", f.valid.is_some()),
        ] {
            if present {
                row.push_str(&format!(" AND {condition} {}", next()));
            }
        }
        let by_blocks = !block.is_empty();
        if after.is_some() {
            let after = next();
            row.push_str(&format!(" AND id > {after}"));
            block.push_str(&format!(" AND b.last_id > {after}"));
        }
        let limit_at = next();
        let sql = if by_blocks {
            format!(
                "SELECT g.id, g.object_id, g.batch_id, g.record, g.packed FROM grasp_blocks b \
                 CROSS JOIN LATERAL ({SELECTED} WHERE id BETWEEN b.first_id AND b.last_id{row} \
                 ORDER BY id LIMIT {limit_at}) AS g \
                 WHERE true{block} ORDER BY b.last_id, g.id LIMIT {limit_at}"
            )
        } else {
            format!("{SELECTED} WHERE true{row} ORDER BY id LIMIT {limit_at}")
        };
        Self { sql, filter, after, limit }
    }

    /// The query with its values bound in placeholder order.
    fn query(&self) -> Query<'_, Postgres, PgArguments> {
        let f = self.filter;
        let mut query = sqlx::query(&self.sql);
        if let Some(object) = f.object_id {
            query = query.bind(object);
        }
        if let Some(batch) = f.batch_id {
            query = query.bind(batch);
        }
        for text in [&f.category, &f.part, &f.style].into_iter().flatten() {
            query = query.bind(text.as_str());
        }
        if !f.fingers.is_empty() {
            query = query.bind(f.fingers.as_slice());
        }
        for value in [f.min_q1, f.max_pen_mm].into_iter().flatten() {
            query = query.bind(value);
        }
        if let Some(valid) = f.valid {
            query = query.bind(valid);
        }
        if let Some(after) = self.after {
            query = query.bind(after);
        }
        query.bind(self.limit)
    }
}

/// [`grasp_page`] written straight into `out` as API JSON objects ([`GraspRow::api_json`]) in
/// `layout`, row by row as they arrive: no per-row `GraspRow` is built, and packed records are
/// written as JSON into `out` itself. What is written is UTF-8 (JSON text). With `cap` false
/// the page cap does not apply (exports stream chunk after chunk). On an error `out` may hold
/// part of the page.
pub async fn grasp_page_json(
    pool: &PgPool,
    filter: &GraspFilter,
    after: Option<i64>,
    limit: u32,
    cap: bool,
    layout: JsonLayout,
    out: &mut Vec<u8>,
) -> Result<JsonPage, StoreError> {
    let limit = if cap { capped(limit) } else { i64::from(limit.max(1)) };
    let page = PageQuery::new(filter, after, limit);
    let mut rows = page.query().fetch(pool);
    let mut page = JsonPage { count: 0, last_id: None };
    while let Some(row) = rows.try_next().await? {
        let id: i64 = row.try_get(0)?;
        if layout == JsonLayout::Array && page.count > 0 {
            out.push(b',');
        }
        let before = out.len();
        write_row_json(out, &row, id)?;
        if layout == JsonLayout::Lines {
            out.push(b'\n');
        }
        if page.count == 0 {
            // Room for the rest of the page at the first grasp's size (plus a little), so a page
            // of large records is not copied again at every doubling of the buffer.
            let rest = usize::try_from(limit - 1).unwrap_or(0);
            out.reserve(rest.saturating_mul((out.len() - before) * 9 / 8 + 1));
        }
        page.count += 1;
        page.last_id = Some(id);
    }
    Ok(page)
}

/// The grasp with this id, if stored.
pub async fn grasp_by_id(pool: &PgPool, id: i64) -> Result<Option<GraspRow>, StoreError> {
    let row =
        sqlx::query(&format!("{SELECTED} WHERE id = $1")).bind(id).fetch_optional(pool).await?;
    row.as_ref().map(row_of).transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(record: &str) -> GraspRow {
        GraspRow {
            id: 7,
            object_id: Uuid::nil(),
            batch_id: Uuid::max(),
            record_json: record.into(),
        }
    }

    #[test]
    fn api_json_adds_keys_to_the_record_object() {
        let json: serde_json::Value =
            serde_json::from_str(&row(r#"{"part": "handle", "q": [1, 2]}"#).api_json()).unwrap();
        assert_eq!(json["id"], 7);
        assert_eq!(json["object_id"], Uuid::nil().to_string());
        assert_eq!(json["batch_id"], Uuid::max().to_string());
        assert_eq!(json["part"], "handle");
        assert_eq!(json["q"], serde_json::json!([1, 2]));
    }

    /// A packed record written into the page after its keys reads back as the API JSON that
    /// splicing the record's serde_json text gives; an empty record and a non-object are handled.
    #[test]
    fn packed_records_spliced_in_place_match_the_text_splice() {
        let record: dexgrasp_format::GraspRecord = serde_json::from_value(serde_json::json!({
            "schema": 1, "object": "mug", "part": "handle", "style": "wrap", "seed": 3,
            "index": 4711, "hand": "shadow_right",
            "wrist": {"translation": [0.01, -0.02, 0.3], "quat_wxyz": [0.5, -0.5, 0.5, 0.5]},
            "joints": {"rh_FFJ1": 0.1, "rh_THJ5": -0.25, "custom_joint": 1e-17},
            "energy": {"total": 1.5, "pen": 0.0},
            "config_hash": "9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08"
        }))
        .unwrap();
        let bytes = packed::pack(&record).unwrap();
        let text = serde_json::to_string(&record).unwrap();
        let (id, object, batch) = (7, Uuid::nil(), Uuid::max());
        let mut page = Vec::new();
        write_api_keys(&mut page, id, object, batch);
        let at = page.len();
        packed::write_json(&bytes, &mut page).unwrap();
        splice_record_at(&mut page, at).unwrap();
        let expected = GraspRow { id, object_id: object, batch_id: batch, record_json: text };
        assert_eq!(String::from_utf8(page).unwrap(), expected.api_json());

        let mut empty = Vec::new();
        write_api_keys(&mut empty, id, object, batch);
        let at = empty.len();
        empty.extend_from_slice(b"{}");
        splice_record_at(&mut empty, at).unwrap();
        let json: serde_json::Value = serde_json::from_slice(&empty).unwrap();
        assert_eq!(json.as_object().map(|o| o.len()), Some(3));

        let mut array = b"{\"id\":1".to_vec();
        array.extend_from_slice(b"[1]");
        assert!(splice_record_at(&mut array, 7).is_err());
        assert!(splice_record_at(&mut array, 100).is_err(), "nothing written there");
    }

    #[test]
    fn api_json_of_an_empty_record_is_valid_json() {
        let json: serde_json::Value = serde_json::from_str(&row("{}").api_json()).unwrap();
        assert_eq!(json.as_object().map(|o| o.len()), Some(3));
    }
}
