//! The shared store suite on PostgreSQL (a fresh database per test), plus checks of what only
//! the PostgreSQL schema shows: the filterable grasp columns.

use std::sync::Arc;

use dexgrasp_store::test_suite::{fixtures, Backend, RETRY_POLICY};
use dexgrasp_store::testing::TestDatabase;
use dexgrasp_store::{CompleteOutcome, Completion, PgStore, PgStoreConfig, RecordStorage, Store};
use sqlx::Row;

async fn postgres() -> Backend {
    let db = TestDatabase::create(8).await.expect("test database (hint: is PostgreSQL running?)");
    let config = PgStoreConfig { retry: RETRY_POLICY, ..PgStoreConfig::default() };
    let store = PgStore::new(db.pool().clone(), config);
    Backend::new(Arc::new(store), async move {
        db.drop_database().await.expect("drop test database");
    })
}

dexgrasp_store::store_test_suite!(postgres);

/// The grasp row's columns are taken from the record (and the object's category when the record
/// names none), so the REST filters see what the JSON says, and the record is stored packed and
/// served byte for byte as ingested. Checked on both ingestion paths: a completion of new
/// candidates (binary `COPY`) and one that repeats a stored candidate (`INSERT … ON CONFLICT DO
/// NOTHING` after the copy's unique violation).
#[tokio::test]
async fn grasp_columns_mirror_the_record() {
    columns_mirror_the_record(RecordStorage::Packed).await;
}

/// The same with records stored as JSON text.
#[tokio::test]
async fn grasp_columns_mirror_the_record_stored_as_text() {
    columns_mirror_the_record(RecordStorage::Text).await;
}

async fn columns_mirror_the_record(records: RecordStorage) {
    let db = TestDatabase::create(4).await.expect("test database");
    let store =
        PgStore::new(db.pool().clone(), PgStoreConfig { records, ..PgStoreConfig::default() });
    let batch = fixtures::batch(1, 0, 3);
    store.create_batch(batch.clone()).await.expect("create");
    let shard = |first: u64| {
        let mut named = fixtures::grasp("handle", "pinch", 3, first);
        named.object = "teapot".into();
        let mut unnamed = fixtures::grasp("body", "wrap", 3, first + 1);
        unnamed.object = String::new();
        if let Some(v) = unnamed.validation.as_mut() {
            v.contact_fingers.clear();
            v.valid = false;
        }
        let mut bare = fixtures::grasp("body", "wrap", 3, first + 2);
        bare.validation = None;
        vec![named, unnamed, bare]
    };

    let first = shard(11);
    let job = fixtures::claim(&store, "w", 1).await.remove(0);
    let follow = dexgrasp_store::NewJob::new("noop", "second", serde_json::json!({}));
    let completion = Completion {
        grasps: fixtures::packed(&first),
        follow_ups: vec![follow],
        ..Completion::default()
    };
    let done = store.complete(job.lease, completion).await.expect("complete");
    assert!(matches!(done, CompleteOutcome::Completed { grasps_inserted: 3, .. }), "{done:?}");
    let object = batch.objects[0].id;
    check_grasp_rows(&db, records, 11, &first, object, batch.id, job.lease.job_id).await;

    // The second shard repeats the first shard's `bare` candidate: the copy fails on the unique
    // key and the whole shard takes the general path, skipping only the repeat.
    let second_job = fixtures::claim(&store, "w", 1).await.remove(0);
    let mut second = shard(21);
    second.push(first[2].clone());
    let completion = Completion { grasps: fixtures::packed(&second), ..Completion::default() };
    let done = store.complete(second_job.lease, completion).await.expect("complete");
    assert!(
        matches!(done, CompleteOutcome::Completed { grasps_inserted: 3, grasps_existing: 1, .. }),
        "{done:?}"
    );
    check_grasp_rows(&db, records, 21, &second[..3], object, batch.id, second_job.lease.job_id)
        .await;
    let total: i64 = sqlx::query_scalar("SELECT count(*) FROM grasps")
        .fetch_one(db.pool())
        .await
        .expect("count");
    assert_eq!(total, 6);
    json_pages_equal_the_rows(&db, 6).await;
    totals_match_the_rows(&db).await;
    // Migration 0008's backfill builds the same totals from the rows.
    let migration = include_str!("../../../migrations/0008_grasp_totals.sql");
    let backfill = &migration[migration.find("INSERT INTO grasp_totals").expect("backfill")..];
    sqlx::query("DELETE FROM grasp_totals").execute(db.pool()).await.expect("clear");
    sqlx::query(backfill).execute(db.pool()).await.expect("backfill");
    totals_match_the_rows(&db).await;
    // A row as stored before migration 0009 (inserted behind the totals' back) reads as before.
    legacy_text_rows_read_as_before(&db, &store, batch.objects[0].id, batch.id).await;
    json_pages_equal_the_rows(&db, 7).await;
    drop(store);
    db.drop_database().await.expect("drop");
}

/// A row stored before migration 0009 holds its record as JSON text and no packed form: it is
/// served as that text, byte for byte, and read back as the record. A row with neither is
/// refused.
async fn legacy_text_rows_read_as_before(
    db: &TestDatabase,
    store: &PgStore,
    object: uuid::Uuid,
    batch: uuid::Uuid,
) {
    let mut record = fixtures::grasp("body", "pinch", 9, 1);
    record.object = "mug".into();
    // Text as serde_json wrote it before, with spacing no serialiser of today would produce.
    let text = serde_json::to_string_pretty(&record).expect("serialise");
    let insert = "INSERT INTO grasps (object_id, batch_id, category, part, style, seed,                   init_index, record, packed)                   VALUES ($1, $2, 'mug', 'body', 'pinch', 9, $3, $4, NULL) RETURNING id";
    let id: i64 = sqlx::query_scalar(insert)
        .bind(object)
        .bind(batch)
        .bind(1_i64)
        .bind(&text)
        .fetch_one(db.pool())
        .await
        .expect("legacy row");
    // Rows written with plain SQL join the filtered reads once their blocks are rebuilt.
    sqlx::query("SELECT rebuild_grasp_blocks()").execute(db.pool()).await.expect("blocks");
    let row = dexgrasp_store::read::grasp_by_id(db.pool(), id).await.expect("read").expect("row");
    assert_eq!(row.record_json, text);
    let stored = store.object_grasps(object).await.expect("object grasps");
    let legacy = stored.iter().find(|g| g.id == id).expect("legacy grasp listed");
    assert_eq!(legacy.record, record);
    let neither = sqlx::query_scalar::<_, i64>(insert)
        .bind(object)
        .bind(batch)
        .bind(2_i64)
        .bind(None::<String>)
        .fetch_one(db.pool())
        .await;
    let err = neither.expect_err("a row without a record");
    assert!(err.to_string().contains("grasps_record_present"), "{err}");
}

/// The running totals (`grasp_totals`) hold, per object, part and style, the count of the
/// stored grasps and the count and sum of each metric they have, and nothing else.
async fn totals_match_the_rows(db: &TestDatabase) {
    let totals: i64 = sqlx::query_scalar("SELECT count(*) FROM grasp_totals")
        .fetch_one(db.pool())
        .await
        .expect("totals");
    assert!(totals > 0, "grasps were stored, so totals were kept");
    let mismatches: Vec<String> = sqlx::query_scalar(
        "WITH a AS (SELECT object_id, part, style, count(*) AS n, \
                           count(pen_mm) AS pen_n, coalesce(sum(pen_mm), 0) AS pen_sum, \
                           count(spen_mm) AS spen_n, coalesce(sum(spen_mm), 0) AS spen_sum, \
                           count(q1) AS q1_n, coalesce(sum(q1), 0) AS q1_sum \
                    FROM grasps GROUP BY object_id, part, style) \
         SELECT format('%s %s: rows %s', coalesce(a.part, t.part), coalesce(a.style, t.style), \
                       row(a.n, a.pen_n, a.pen_sum, a.spen_n, a.spen_sum, a.q1_n, a.q1_sum)::text) \
                || format(' totals %s', row(t.grasps, t.pen_n, t.pen_sum, t.spen_n, t.spen_sum, \
                                            t.q1_n, t.q1_sum)::text) \
         FROM a FULL JOIN grasp_totals t USING (object_id, part, style) \
         WHERE a.n IS DISTINCT FROM t.grasps OR a.pen_n IS DISTINCT FROM t.pen_n \
            OR a.spen_n IS DISTINCT FROM t.spen_n OR a.q1_n IS DISTINCT FROM t.q1_n \
            OR NOT abs(a.pen_sum - t.pen_sum) < 1e-9 OR NOT abs(a.spen_sum - t.spen_sum) < 1e-9 \
            OR NOT abs(a.q1_sum - t.q1_sum) < 1e-9",
    )
    .fetch_all(db.pool())
    .await
    .expect("compare");
    assert!(mismatches.is_empty(), "{mismatches:#?}");
}

/// Pages written as text straight from the result rows (`read::grasp_page_json`, both layouts)
/// equal the rows' own API JSON, page after page, on a read pool (generic plans), unfiltered
/// and under the quality filters the page indexes answer.
async fn json_pages_equal_the_rows(db: &TestDatabase, stored: usize) {
    use dexgrasp_store::read::{self, GraspFilter, JsonLayout};
    let reads = dexgrasp_store::connect_reads(db.url(), 2).await.expect("read pool");
    let quality = GraspFilter {
        style: Some("wrap".into()),
        part: Some("body".into()),
        min_q1: Some(-1.0),
        max_pen_mm: Some(1e9),
        ..GraspFilter::default()
    };
    let with_quality: i64 = sqlx::query_scalar(
        "SELECT count(*) FROM grasps WHERE style = 'wrap' AND part = 'body' AND q1 IS NOT NULL \
         AND pen_mm IS NOT NULL",
    )
    .fetch_one(db.pool())
    .await
    .expect("count");
    assert!(with_quality > 0, "the fixtures hold body wraps with metrics");
    for (filter, expected_total) in
        [(GraspFilter::default(), stored), (quality, with_quality as usize)]
    {
        let (mut after, mut seen) = (None, 0);
        loop {
            let rows = read::grasp_page(&reads, &filter, after, 2).await.expect("page");
            let expected: Vec<String> = rows.iter().map(|r| r.api_json()).collect();
            for json in &expected {
                let value: serde_json::Value = serde_json::from_str(json).expect("valid JSON");
                assert!(value["id"].is_i64() && value["batch_id"].is_string(), "{json}");
            }
            let mut array = b"[".to_vec();
            let page = read::grasp_page_json(
                &reads,
                &filter,
                after,
                2,
                true,
                JsonLayout::Array,
                &mut array,
            )
            .await
            .expect("JSON page");
            let array = String::from_utf8(array).expect("a page is UTF-8");
            assert_eq!(array, format!("[{}", expected.join(",")));
            let mut lines = Vec::new();
            let same = read::grasp_page_json(
                &reads,
                &filter,
                after,
                2,
                false,
                JsonLayout::Lines,
                &mut lines,
            )
            .await
            .expect("JSON lines");
            let lines = String::from_utf8(lines).expect("JSON lines are UTF-8");
            assert_eq!(lines, expected.iter().map(|e| format!("{e}\n")).collect::<String>());
            assert_eq!((page.count, page.last_id), (rows.len(), rows.last().map(|r| r.id)));
            assert_eq!(same, page);
            seen += rows.len();
            if rows.len() < 2 {
                break;
            }
            after = page.last_id;
        }
        assert_eq!(seen, expected_total, "{filter:?}");
    }
    reads.close().await;
}

/// The rows `init_index` `first..first + 3` hold the columns of `shard` (named, unnamed, bare).
async fn check_grasp_rows(
    db: &TestDatabase,
    records: RecordStorage,
    first: i64,
    shard: &[dexgrasp_format::GraspRecord],
    object: uuid::Uuid,
    batch: uuid::Uuid,
    job: i64,
) {
    let rows = sqlx::query(
        "SELECT category, part, style, q1, pen_mm, spen_mm, contact_fingers, caption, seed,
                init_index, valid, record IS NULL, object_id, batch_id, job_id, packed, record
         FROM grasps WHERE init_index BETWEEN $1 AND $1 + 2 ORDER BY init_index",
    )
    .bind(first)
    .fetch_all(db.pool())
    .await
    .expect("rows");
    assert_eq!(rows.len(), 3);
    let named = &shard[0];
    let v = named.validation.as_ref().expect("validated");
    let r = &rows[0];
    assert_eq!(r.get::<String, _>(0), "teapot");
    assert_eq!((r.get::<String, _>(1), r.get::<String, _>(2)), ("handle".into(), "pinch".into()));
    assert_eq!(r.get::<Option<f64>, _>(3), Some(v.q1));
    assert_eq!(r.get::<Option<f64>, _>(4), Some(1.25));
    assert_eq!(r.get::<Option<f64>, _>(5), Some(0.5));
    assert_eq!(r.get::<Vec<String>, _>(6), ["thumb", "index", "palm"]);
    assert_eq!(r.get::<String, _>(7), v.caption);
    assert_eq!((r.get::<i64, _>(8), r.get::<i64, _>(9)), (3, first));
    assert!(r.get::<bool, _>(10));
    assert_eq!(r.get::<bool, _>(11), records == RecordStorage::Packed, "one of the two forms");
    assert_eq!(r.get::<uuid::Uuid, _>(12), object);
    assert_eq!(r.get::<uuid::Uuid, _>(13), batch);
    assert_eq!(r.get::<Option<i64>, _>(14), Some(job));
    for (row, record) in rows.iter().zip(shard) {
        let text = serde_json::to_string(record).expect("serialise");
        let (packed, stored_text): (Option<Vec<u8>>, Option<String>) = (row.get(15), row.get(16));
        match records {
            RecordStorage::Packed => {
                assert_eq!(stored_text, None);
                let packed = packed.expect("packed record");
                assert_eq!(&dexgrasp_store::packed::unpack(&packed).expect("unpack"), record);
                let mut json = Vec::new();
                dexgrasp_store::packed::write_json(&packed, &mut json).expect("JSON");
                assert_eq!(String::from_utf8(json).unwrap(), text, "served as ingested");
            }
            RecordStorage::Text => {
                assert_eq!(packed, None);
                assert_eq!(stored_text, Some(text), "stored byte for byte");
            }
        }
    }

    let unnamed_row = &rows[1];
    assert_eq!(unnamed_row.get::<String, _>(0), "mug", "falls back to the object's category");
    assert!(unnamed_row.get::<Vec<String>, _>(6).is_empty());
    assert!(!unnamed_row.get::<bool, _>(10));
    let bare_row = &rows[2];
    assert_eq!(bare_row.get::<Option<f64>, _>(3), None);
    assert_eq!(bare_row.get::<Option<f64>, _>(5), None);
    assert_eq!(bare_row.get::<String, _>(7), "");
    assert!(!bare_row.get::<bool, _>(10));
}

/// Applying the migrations twice is harmless (every coordinator replica applies them at start).
#[tokio::test]
async fn migrations_are_idempotent() {
    let db = TestDatabase::create(2).await.expect("test database");
    dexgrasp_store::migrate(db.pool()).await.expect("second migrate");
    let tables: i64 = sqlx::query_scalar(
        "SELECT count(*) FROM information_schema.tables WHERE table_schema = 'public'
         AND table_name IN ('batches', 'objects', 'parts', 'jobs', 'job_attempts', 'artifacts',
                            'grasps', 'part_yields', 'rejection_counts')",
    )
    .fetch_one(db.pool())
    .await
    .expect("count");
    assert_eq!(tables, 9);
    db.drop_database().await.expect("drop");
}

/// Every filtered grasp page is read in id order from an index, never by collecting every
/// matching row and sorting them: a keyset page must cost the page, not the selection. Checked on the generic plans the read pool uses, for each filter the API
/// offers and their combinations, on 50 000 grasps whose finger sets are as common as real ones
/// (the case a GIN index on `contact_fingers` got wrong, see migration 0007) and whose columns
/// are correlated as real ones are (an object has one category), which misleads the estimates of
/// combined filters.
#[tokio::test]
async fn every_filtered_page_is_read_in_id_order() {
    use dexgrasp_store::read::{grasp_page_sql, GraspFilter};
    let db = TestDatabase::create(2).await.expect("test database");
    let objects: Vec<uuid::Uuid> = (0..4).map(|_| uuid::Uuid::new_v4()).collect();
    let batch = uuid::Uuid::new_v4();
    sqlx::query(
        "INSERT INTO grasps (object_id, batch_id, category, part, style, q1, pen_mm, spen_mm, \
                             contact_fingers, seed, init_index, valid, record) \
         SELECT ($1::uuid[])[r % 4 + 1], $2, (ARRAY['mug','bottle','knife','bowl'])[r % 4 + 1], \
                (ARRAY['body','handle'])[r / 4 % 2 + 1], \
                CASE WHEN r / 8 % 2 = 0 THEN 'wrap' ELSE 'pinch' END, \
                (g % 100) / 1000.0, (g % 50) / 10.0, 0.0, \
                CASE WHEN r / 8 % 2 = 0 THEN ARRAY['thumb','index','middle','ring','little','palm'] \
                     WHEN g % 7 = 0 THEN ARRAY['thumb','index','little'] \
                     ELSE ARRAY['thumb','index','middle'] END, \
                1, g, g % 3 > 0, '{}' \
         FROM generate_series(0, 49999) AS g, LATERAL (SELECT g / 64 AS r) AS run",
    )
    .bind(&objects)
    .bind(batch)
    .execute(db.pool())
    .await
    .expect("insert grasps");
    sqlx::query("SELECT rebuild_grasp_blocks()").execute(db.pool()).await.expect("blocks");
    sqlx::query("ANALYZE grasps, grasp_blocks").execute(db.pool()).await.expect("analyze");

    let fingers = |f: &[&str]| f.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let cases = [
        GraspFilter { fingers: fingers(&["thumb"]), ..GraspFilter::default() },
        GraspFilter { fingers: fingers(&["little"]), ..GraspFilter::default() },
        GraspFilter {
            category: Some("mug".into()),
            fingers: fingers(&["thumb", "index"]),
            ..GraspFilter::default()
        },
        GraspFilter {
            part: Some("handle".into()),
            style: Some("pinch".into()),
            fingers: fingers(&["middle"]),
            min_q1: Some(0.05),
            ..GraspFilter::default()
        },
        GraspFilter {
            category: Some("bowl".into()),
            style: Some("wrap".into()),
            min_q1: Some(0.05),
            max_pen_mm: Some(2.0),
            ..GraspFilter::default()
        },
        GraspFilter { batch_id: Some(batch), valid: Some(true), ..GraspFilter::default() },
        GraspFilter {
            object_id: Some(objects[1]),
            fingers: fingers(&["thumb", "index", "little"]),
            ..GraspFilter::default()
        },
        GraspFilter {
            object_id: Some(objects[2]),
            batch_id: Some(batch),
            category: Some("knife".into()),
            part: Some("body".into()),
            style: Some("wrap".into()),
            fingers: fingers(&["ring"]),
            min_q1: Some(0.01),
            max_pen_mm: Some(4.0),
            valid: Some(true),
        },
    ];
    // A session of the read pool, with its planner settings.
    let reads = dexgrasp_store::connect_reads(db.url(), 1).await.expect("read pool");
    let mut conn = reads.acquire().await.expect("connection");
    for (k, filter) in cases.iter().enumerate() {
        for after in [None, Some(20_000)] {
            // The values in the order `grasp_page_sql` binds them.
            let quote = |s: &str| format!("'{s}'");
            let mut args: Vec<String> = Vec::new();
            args.extend(filter.object_id.map(|o| quote(&o.to_string())));
            args.extend(filter.batch_id.map(|b| quote(&b.to_string())));
            args.extend(filter.category.as_deref().map(quote));
            args.extend(filter.part.as_deref().map(quote));
            args.extend(filter.style.as_deref().map(quote));
            if !filter.fingers.is_empty() {
                args.push(quote(&format!("{{{}}}", filter.fingers.join(","))));
            }
            args.extend(filter.min_q1.map(|q| q.to_string()));
            args.extend(filter.max_pen_mm.map(|p| p.to_string()));
            args.extend(filter.valid.map(|v| v.to_string()));
            args.extend(after.map(|a: i64| a.to_string()));
            args.push("100".into());
            let name = format!("page_{k}_{}", after.is_some());
            let sql = grasp_page_sql(filter, after);
            sqlx::query(&format!("PREPARE {name} AS {sql}"))
                .execute(&mut *conn)
                .await
                .expect("prepare");
            let plan: serde_json::Value = sqlx::query_scalar(&format!(
                "EXPLAIN (FORMAT JSON) EXECUTE {name}({})",
                args.join(", ")
            ))
            .fetch_one(&mut *conn)
            .await
            .expect("explain");
            let text = plan.to_string();
            for node in ["\"Sort\"", "\"Bitmap Heap Scan\"", "\"Seq Scan\""] {
                assert!(!text.contains(node), "{filter:?} after {after:?}: {node} in {plan:#}");
            }
            assert!(text.contains("Index Scan"), "{filter:?}: {plan:#}");
        }
    }
    drop(conn);
    reads.close().await;
    db.drop_database().await.expect("drop");
}

/// Completions keep `grasp_blocks` (migration 0010) exact: every stored grasp lies in exactly
/// one block, of at most 256 contiguous ids, whose keys are the row's; a candidate is stored
/// once however often it is ingested (repeated in one completion, re-ingested later, or sent by
/// two completions at the same time); and filtered pages read through the blocks return the
/// rows a filter applied to the whole table selects, in id order.
#[tokio::test]
async fn completions_keep_every_grasp_in_one_block_of_its_keys() {
    use dexgrasp_store::read::{self, GraspFilter};
    const RACES: usize = 4;
    let db = TestDatabase::create(6).await.expect("test database");
    let store = Arc::new(PgStore::new(db.pool().clone(), PgStoreConfig::default()));
    let batch = fixtures::batch(2, 0, 3);
    store.create_batch(batch.clone()).await.expect("create");
    let grasps = |part: &str, style: &str, seed: u64, range: std::ops::Range<u64>| {
        range.map(|i| fixtures::grasp(part, style, seed, i)).collect::<Vec<_>>()
    };
    let complete = |lease, grasps: Vec<dexgrasp_format::GraspRecord>, follow_ups| {
        let store = store.clone();
        async move {
            let completion = Completion {
                grasps: fixtures::packed(&grasps),
                follow_ups,
                ..Completion::default()
            };
            match store.complete(lease, completion).await.expect("complete") {
                CompleteOutcome::Completed { grasps_inserted, grasps_existing, .. } => {
                    (grasps_inserted, grasps_existing)
                }
                other => panic!("{other:?}"),
            }
        }
    };
    let jobs = fixtures::claim(store.as_ref(), "w", 2).await;
    let (a, b) = (&jobs[0], &jobs[1]);
    // Object A: 600 wraps of the handle (three blocks) with 10 body pinches and 3 handle wraps of
    // another seed among them, and one wrap repeated.
    let mut first = grasps("handle", "wrap", 1, 0..600);
    for (k, extra) in grasps("body", "pinch", 1, 0..10).into_iter().enumerate() {
        first.insert(k * 50, extra);
    }
    first.extend(grasps("handle", "wrap", 2, 0..3));
    first.push(fixtures::grasp("handle", "wrap", 1, 5));
    let follow_ups = (0..1 + 2 * RACES)
        .map(|k| dexgrasp_store::NewJob::new("noop", format!("again/{k}"), serde_json::json!({})))
        .collect();
    assert_eq!(complete(a.lease, first, follow_ups).await, (613, 1));
    assert_eq!(complete(b.lease, grasps("body", "wrap", 1, 0..50), Vec::new()).await, (50, 0));
    // A's follow-ups: a shard overlapping the first, then pairs at once with the same
    // candidates (a race the check may lose without its lock: repeated to catch it).
    let again = fixtures::claim(store.as_ref(), "w", 1 + 2 * RACES as u32).await;
    assert_eq!(again.len(), 1 + 2 * RACES);
    let overlap = complete(again[0].lease, grasps("handle", "wrap", 1, 500..700), Vec::new());
    assert_eq!(overlap.await, (100, 100));
    // Open the connections first, so neither completion waits for one while the other runs.
    let warm: Vec<_> = futures::future::join_all((0..4).map(|_| db.pool().acquire())).await;
    drop(warm);
    for (race, pair) in again[1..].chunks(2).enumerate() {
        let racing = grasps("handle", "pinch", 3 + race as u64, 0..300);
        let (x, y) = tokio::join!(
            complete(pair[0].lease, racing.clone(), Vec::new()),
            complete(pair[1].lease, racing, Vec::new())
        );
        assert_eq!((x.0 + y.0, x.1 + y.1), (300, 300), "race {race}: {x:?} {y:?}");
    }

    let raced = 300 * RACES as i64;
    assert_eq!(count_of(&db, "SELECT count(*) FROM grasps").await, 613 + 50 + 100 + raced);
    assert_eq!(
        count_of(
            &db,
            "SELECT count(*) FROM (SELECT 1 FROM grasps \
             GROUP BY object_id, part, style, seed, init_index HAVING count(*) > 1) AS d"
        )
        .await,
        0,
        "a candidate stored twice"
    );
    blocks_cover_the_rows(&db).await;
    assert_eq!(
        count_of(
            &db,
            "SELECT count(*) FROM grasp_blocks b WHERE last_id - first_id + 1 > 256 \
                OR last_id - first_id + 1 <> (SELECT count(*) FROM grasps g \
                                              WHERE g.id BETWEEN b.first_id AND b.last_id)"
        )
        .await,
        0,
        "a block over 256 ids or with gaps"
    );
    // 600 + 100 wraps of seed 1 in blocks of 256 at most: one completion's 600 (3 blocks) and the
    // next one's 100 (1); each race's 300 pinches take 2; the other runs a block each.
    let blocks = 3 + 1 + 1 + 1 + 1 + 2 * RACES as i64;
    assert_eq!(count_of(&db, "SELECT count(*) FROM grasp_blocks").await, blocks);

    // Pages of 7 through the blocks against the filter applied to every row.
    let rows = sqlx::query(
        "SELECT id, object_id, batch_id, category, part, style, q1, contact_fingers, valid \
         FROM grasps ORDER BY id",
    )
    .fetch_all(db.pool())
    .await
    .expect("rows");
    let objects = [batch.objects[0].id, batch.objects[1].id];
    let q1s: Vec<f64> = rows.iter().filter_map(|r| r.get::<Option<f64>, _>(6)).collect();
    let median_q1 = {
        let mut q = q1s.clone();
        q.sort_by(f64::total_cmp);
        q[q.len() / 2]
    };
    let filters = [
        GraspFilter { object_id: Some(objects[0]), ..GraspFilter::default() },
        GraspFilter { object_id: Some(objects[1]), ..GraspFilter::default() },
        GraspFilter { batch_id: Some(batch.id), min_q1: Some(median_q1), ..GraspFilter::default() },
        GraspFilter {
            part: Some("handle".into()),
            style: Some("wrap".into()),
            ..GraspFilter::default()
        },
        GraspFilter {
            category: Some("mug".into()),
            style: Some("pinch".into()),
            fingers: vec!["thumb".into()],
            ..GraspFilter::default()
        },
        GraspFilter { part: Some("body".into()), ..GraspFilter::default() },
    ];
    let reads = dexgrasp_store::connect_reads(db.url(), 2).await.expect("read pool");
    let all_filters = filters.iter().chain(&filters);
    for (k, filter) in all_filters.enumerate() {
        if k == filters.len() {
            // The same pages once the blocks are rebuilt from the rows (migration 0010's
            // backfill), which merges adjacent runs of one key into longer blocks.
            let rebuilt: i64 = sqlx::query_scalar("SELECT rebuild_grasp_blocks()")
                .fetch_one(db.pool())
                .await
                .expect("rebuild");
            assert!(rebuilt > 0 && rebuilt <= blocks, "{rebuilt} blocks rebuilt of {blocks}");
            blocks_cover_the_rows(&db).await;
        }
        let expected: Vec<i64> = rows
            .iter()
            .filter(|r| {
                let q1: Option<f64> = r.get(6);
                let fingers: Vec<String> = r.get(7);
                filter.object_id.is_none_or(|o| r.get::<uuid::Uuid, _>(1) == o)
                    && filter.batch_id.is_none_or(|b| r.get::<uuid::Uuid, _>(2) == b)
                    && filter.category.as_ref().is_none_or(|c| &r.get::<String, _>(3) == c)
                    && filter.part.as_ref().is_none_or(|p| &r.get::<String, _>(4) == p)
                    && filter.style.as_ref().is_none_or(|s| &r.get::<String, _>(5) == s)
                    && filter.min_q1.is_none_or(|m| q1.is_some_and(|q| q >= m))
                    && filter.fingers.iter().all(|f| fingers.contains(f))
            })
            .map(|r| r.get(0))
            .collect();
        assert!(!expected.is_empty(), "{filter:?} selects some grasps");
        let (mut after, mut seen) = (None, Vec::new());
        loop {
            let page = read::grasp_page(&reads, filter, after, 7).await.expect("page");
            seen.extend(page.iter().map(|r| r.id));
            if page.len() < 7 {
                break;
            }
            after = page.last().map(|r| r.id);
        }
        assert_eq!(seen, expected, "{filter:?}");
    }
    let a_grasps = store.object_grasps(objects[0]).await.expect("object grasps");
    assert_eq!(a_grasps.len(), 613 + 100 + 300 * RACES);
    assert!(a_grasps.windows(2).all(|w| w[0].id < w[1].id), "in id order");
    reads.close().await;
    drop(store);
    db.drop_database().await.expect("drop");
}

/// Every grasp lies in exactly one block of `grasp_blocks`, and that block's keys are the row's.
async fn blocks_cover_the_rows(db: &TestDatabase) {
    assert_eq!(
        count_of(
            db,
            "SELECT count(*) FROM grasps g WHERE (SELECT count(*) FROM grasp_blocks b \
             WHERE g.id BETWEEN b.first_id AND b.last_id) <> 1"
        )
        .await,
        0,
        "a grasp outside every block, or in two"
    );
    assert_eq!(
        count_of(
            db,
            "SELECT count(*) FROM grasps g JOIN grasp_blocks b \
               ON g.id BETWEEN b.first_id AND b.last_id \
             WHERE (g.object_id, g.batch_id, g.category, g.part, g.style, g.seed) \
                   IS DISTINCT FROM (b.object_id, b.batch_id, b.category, b.part, b.style, b.seed) \
                OR g.init_index NOT BETWEEN b.first_index AND b.last_index"
        )
        .await,
        0,
        "a grasp in a block of other keys"
    );
}

/// The one `bigint` that `sql` selects.
async fn count_of(db: &TestDatabase, sql: &str) -> i64 {
    sqlx::query_scalar(sql).fetch_one(db.pool()).await.expect(sql)
}

/// Migration 0010 on a database that holds grasps: the schema of migrations 0001–0009 (in a
/// schema of its own, from the same files), grasps inserted there as before (identity ids,
/// objects interleaved), then 0010: every grasp lies in one block of its keys, the candidate key
/// and the per-row filter indexes are gone, and new ids continue above the stored ones.
#[tokio::test]
async fn migration_0010_gives_stored_grasps_their_blocks() {
    let db = TestDatabase::create(2).await.expect("test database");
    let mut conn = db.pool().acquire().await.expect("connection");
    sqlx::raw_sql("CREATE SCHEMA before_blocks; SET search_path = before_blocks")
        .execute(&mut *conn)
        .await
        .expect("schema");
    let migrations = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../migrations");
    let mut files: Vec<_> = std::fs::read_dir(&migrations)
        .expect("migrations")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "sql"))
        .collect();
    files.sort();
    let (last, earlier) = files.split_last().expect("migrations");
    assert!(last.ends_with("0010_grasp_blocks.sql"), "{last:?}: extend this test to the new one");
    for file in earlier {
        let sql = std::fs::read_to_string(file).expect("read");
        sqlx::raw_sql(&sql).execute(&mut *conn).await.unwrap_or_else(|e| panic!("{file:?}: {e}"));
    }
    let objects: Vec<uuid::Uuid> = (0..3).map(|_| uuid::Uuid::new_v4()).collect();
    sqlx::query(
        "INSERT INTO grasps (object_id, batch_id, category, part, style, seed, init_index, record) \
         SELECT ($1::uuid[])[g / 5 % 3 + 1], $2, 'mug', (ARRAY['body','handle'])[g / 15 % 2 + 1], \
                'wrap', 1, g, '{}' \
         FROM generate_series(0, 99) AS g",
    )
    .bind(&objects)
    .bind(uuid::Uuid::new_v4())
    .execute(&mut *conn)
    .await
    .expect("grasps as stored before 0010");
    let sql = std::fs::read_to_string(last).expect("read");
    sqlx::raw_sql(&sql).execute(&mut *conn).await.expect("migration 0010");

    let scalar = |sql: &'static str| sqlx::query_scalar::<_, i64>(sql);
    let uncovered = scalar(
        "SELECT count(*) FROM grasps g WHERE (SELECT count(*) FROM grasp_blocks b \
         WHERE g.id BETWEEN b.first_id AND b.last_id AND b.object_id = g.object_id \
           AND b.part = g.part AND g.init_index BETWEEN b.first_index AND b.last_index) <> 1",
    );
    assert_eq!(uncovered.fetch_one(&mut *conn).await.expect("cover"), 0);
    // Runs of 5 rows per object, so 20 blocks.
    let blocks = scalar("SELECT count(*) FROM grasp_blocks").fetch_one(&mut *conn).await;
    assert_eq!(blocks.expect("blocks"), 20);
    let indexes = scalar(
        "SELECT count(*) FROM pg_indexes WHERE schemaname = 'before_blocks' AND tablename = 'grasps'",
    );
    assert_eq!(indexes.fetch_one(&mut *conn).await.expect("indexes"), 1, "the primary key only");
    let next = scalar("SELECT nextval('grasp_ids')").fetch_one(&mut *conn).await.expect("next");
    let max = scalar("SELECT max(id) FROM grasps").fetch_one(&mut *conn).await.expect("max");
    assert!(next > max, "new ids {next} continue above the stored {max}");
    drop(conn);
    db.drop_database().await.expect("drop");
}

/// A completion that stores grasps commits asynchronously by default and synchronously when
/// configured; either way its rows are stored, and the setting stays inside its transaction:
/// the pooled session it ran on commits synchronously afterwards.
#[tokio::test]
async fn the_asynchronous_grasp_commit_stays_in_its_transaction() {
    use dexgrasp_store::GraspCommit;
    let db = TestDatabase::create(1).await.expect("test database");
    let batch = fixtures::batch(2, 0, 3);
    let asynchronous = PgStore::new(db.pool().clone(), PgStoreConfig::default());
    assert_eq!(asynchronous.config().grasp_commit, GraspCommit::Asynchronous);
    asynchronous.create_batch(batch.clone()).await.expect("create");
    let synchronous = PgStore::new(
        db.pool().clone(),
        PgStoreConfig { grasp_commit: GraspCommit::Synchronous, ..PgStoreConfig::default() },
    );
    let jobs = fixtures::claim(&asynchronous, "w", 2).await;
    for (job, store) in jobs.iter().zip([&asynchronous, &synchronous]) {
        let grasps = (0..20).map(|i| fixtures::grasp("handle", "wrap", 1, i)).collect::<Vec<_>>();
        let done = store
            .complete(
                job.lease,
                Completion { grasps: fixtures::packed(&grasps), ..Completion::default() },
            )
            .await
            .expect("complete");
        assert!(matches!(done, CompleteOutcome::Completed { grasps_inserted: 20, .. }), "{done:?}");
        let setting: String = sqlx::query_scalar("SHOW synchronous_commit")
            .fetch_one(db.pool())
            .await
            .expect("setting");
        assert_eq!(setting, "on", "the pool's one session after {:?}", store.config().grasp_commit);
    }
    for object in &batch.objects {
        assert_eq!(asynchronous.object_grasps(object.id).await.expect("grasps").len(), 20);
    }
    drop((asynchronous, synchronous));
    db.drop_database().await.expect("drop");
}

/// A pooled connection that the server closed while it sat idle is not handed out again: the
/// pool pings connections idle for [`dexgrasp_store::PING_IDLE_AFTER`] and replaces a dead one,
/// so the next query succeeds on a new session. Connections in steady use are not pinged; a
/// dead one among them fails its query as unavailable, and the pool replaces it.
#[tokio::test]
async fn a_connection_closed_while_idle_is_replaced_before_a_query_uses_it() {
    let db = TestDatabase::create(2).await.expect("test database");
    let pool = dexgrasp_store::connect_reads(db.url(), 1).await.expect("read pool");
    let backend = |pool: sqlx::PgPool| async move {
        sqlx::query_scalar::<_, i32>("SELECT pg_backend_pid()").fetch_one(&pool).await
    };
    let first = backend(pool.clone()).await.expect("first query");
    let used = std::time::Instant::now();
    // sqlx returns a connection to the pool in a task of its own, pinging it on the way; a
    // session terminated before that ping would be dropped there, not handed out.
    wait_until_idle(&pool).await;
    terminate_session(db.pool(), first).await;

    // Used again at once, the dead connection is not pinged: the query fails as a transient
    // error and the pool drops the connection. (Unless the machine was so slow that the
    // connection has been idle long enough to be pinged after all.)
    let at_once = backend(pool.clone()).await.map_err(dexgrasp_store::StoreError::from);
    if used.elapsed() < dexgrasp_store::PING_IDLE_AFTER {
        assert!(
            matches!(&at_once, Err(e) if e.is_transient()),
            "a query on a connection closed by the server: {at_once:?}"
        );
    }
    let second = backend(pool.clone()).await.expect("query on a replacement connection");
    assert_ne!(second, first);

    // Idle long enough, a dead connection is pinged and replaced before the query runs.
    wait_until_idle(&pool).await;
    terminate_session(db.pool(), second).await;
    tokio::time::sleep(dexgrasp_store::PING_IDLE_AFTER + std::time::Duration::from_millis(200))
        .await;
    let third = backend(pool.clone()).await.expect("query after the idle connection died");
    assert_ne!(third, second);
    pool.close().await;
    db.drop_database().await.expect("drop test database");
}

/// Waits until the pool's one connection is back in it, idle.
async fn wait_until_idle(pool: &sqlx::PgPool) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while pool.num_idle() == 0 {
        assert!(std::time::Instant::now() < deadline, "the connection never came back idle");
        tokio::time::sleep(std::time::Duration::from_millis(1)).await;
    }
}

/// Closes session `pid` from the server side, as a restart or an idle-connection reaper does,
/// and waits until it is gone.
async fn terminate_session(admin: &sqlx::PgPool, pid: i32) {
    let sent: bool = sqlx::query_scalar("SELECT pg_terminate_backend($1)")
        .bind(pid)
        .fetch_one(admin)
        .await
        .expect("terminate");
    assert!(sent, "no session {pid}");
    for _ in 0..500 {
        let alive: bool =
            sqlx::query_scalar("SELECT EXISTS (SELECT 1 FROM pg_stat_activity WHERE pid = $1)")
                .bind(pid)
                .fetch_one(admin)
                .await
                .expect("pg_stat_activity");
        if !alive {
            return;
        }
        tokio::time::sleep(std::time::Duration::from_millis(2)).await;
    }
    panic!("session {pid} still alive a second after pg_terminate_backend");
}
