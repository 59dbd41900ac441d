//! The shared store suite on PostgreSQL (a fresh database per test), plus checks of what only
//! the PostgreSQL schema shows: the filterable grasp columns.

use std::sync::Arc;

use dexgrasp_store::test_suite::{fixtures, Backend, RETRY_POLICY};
use dexgrasp_store::testing::TestDatabase;
use dexgrasp_store::{Completion, PgStore, PgStoreConfig, Store};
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
/// names none), so the REST filters see what the JSON says.
#[tokio::test]
async fn grasp_columns_mirror_the_record() {
    let db = TestDatabase::create(4).await.expect("test database");
    let store = PgStore::new(db.pool().clone(), PgStoreConfig::default());
    let batch = fixtures::batch(1, 0, 3);
    store.create_batch(batch.clone()).await.expect("create");
    let job = fixtures::claim(&store, "w", 1).await.remove(0);
    let mut named = fixtures::grasp("handle", "pinch", 3, 11);
    named.object = "teapot".into();
    let mut unnamed = fixtures::grasp("body", "wrap", 3, 12);
    unnamed.object = String::new();
    if let Some(v) = unnamed.validation.as_mut() {
        v.contact_fingers.clear();
        v.valid = false;
    }
    let mut bare = fixtures::grasp("body", "wrap", 3, 13);
    bare.validation = None;
    let completion =
        Completion { grasps: vec![named.clone(), unnamed, bare], ..Completion::default() };
    store.complete(job.lease, completion).await.expect("complete");

    let rows = sqlx::query(
        "SELECT category, part, style, q1, pen_mm, spen_mm, contact_fingers, caption, seed,
                init_index, valid, record::jsonb->>'part', object_id, batch_id, job_id
         FROM grasps ORDER BY init_index",
    )
    .fetch_all(db.pool())
    .await
    .expect("rows");
    assert_eq!(rows.len(), 3);
    let v = named.validation.as_ref().expect("validated");
    let r = &rows[0];
    assert_eq!(r.get::<String, _>(0), "teapot");
    assert_eq!((r.get::<String, _>(1), r.get::<String, _>(2)), ("handle".into(), "pinch".into()));
    assert_eq!(r.get::<Option<f64>, _>(3), Some(v.q1));
    assert_eq!(r.get::<Option<f64>, _>(4), Some(1.25));
    assert_eq!(r.get::<Option<f64>, _>(5), Some(0.5));
    assert_eq!(r.get::<Vec<String>, _>(6), ["thumb", "index", "palm"]);
    assert_eq!(r.get::<String, _>(7), v.caption);
    assert_eq!((r.get::<i64, _>(8), r.get::<i64, _>(9)), (3, 11));
    assert!(r.get::<bool, _>(10));
    assert_eq!(r.get::<String, _>(11), "handle");
    assert_eq!(r.get::<uuid::Uuid, _>(12), batch.objects[0].id);
    assert_eq!(r.get::<uuid::Uuid, _>(13), batch.id);
    assert_eq!(r.get::<Option<i64>, _>(14), Some(job.lease.job_id));

    let unnamed_row = &rows[1];
    assert_eq!(unnamed_row.get::<String, _>(0), "mug", "falls back to the object's category");
    assert!(unnamed_row.get::<Vec<String>, _>(6).is_empty());
    assert!(!unnamed_row.get::<bool, _>(10));
    let bare_row = &rows[2];
    assert_eq!(bare_row.get::<Option<f64>, _>(3), None);
    assert!(!bare_row.get::<bool, _>(10));
    drop(store);
    db.drop_database().await.expect("drop");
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
