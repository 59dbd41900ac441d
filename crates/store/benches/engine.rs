//! Store throughput on a fresh database of the test server (`DEXGRASP_TEST_DATABASE_URL`):
//!
//! - `noop_jobs`: no-op jobs through claim → complete, several claimers at once (jobs/s);
//! - `grasp_ingest`: grasp rows ingested by completions, one at a time (rows/s);
//! - `grasp_ingest_2_concurrent`: the same with two completions in flight (rows/s);
//! - `grasp_ingest_text`: `grasp_ingest` with records stored as JSON text (`RecordStorage::Text`);
//! - `grasp_ingest_sync`, `grasp_ingest_sync_2_concurrent`: the first two with completions
//!   committing synchronously (`GraspCommit::Synchronous`; the default is asynchronous).
//!
//! Short run: `cargo bench -p dexgrasp-store --bench engine -- --warm-up-time 1 --measurement-time 5`

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use dexgrasp_store::test_suite::fixtures;
use dexgrasp_store::testing::bench_store;
use dexgrasp_store::{
    ClaimRequest, Completion, GraspCommit, NewBatch, NewJob, PgStore, PgStoreConfig, RecordStorage,
    Store,
};

/// Jobs per measured iteration of `noop_jobs`.
const JOBS: usize = 2000;
/// Concurrent claimers (as worker-facing coordinator tasks would be).
const CLAIMERS: usize = 8;
/// Jobs per claim.
const CLAIM_BATCH: u32 = 32;
/// Grasps per completion in `grasp_ingest`.
const GRASPS: u64 = 5000;

fn noop_batch(jobs: usize) -> NewBatch {
    let mut batch = fixtures::batch(1, 0, 3);
    let object = batch.objects[0].id;
    batch.jobs = (0..jobs)
        .map(|i| {
            let mut job = NewJob::new(
                fixtures::NOOP,
                format!("bench/{}/{i}", batch.id),
                serde_json::json!({ "i": i }),
            );
            job.object_id = Some(object);
            job
        })
        .collect();
    batch
}

async fn drain(store: Arc<PgStore>) -> u64 {
    let mut tasks = Vec::new();
    for worker in 0..CLAIMERS {
        let store = store.clone();
        tasks.push(tokio::spawn(async move {
            let request = ClaimRequest {
                worker_id: format!("bench-{worker}"),
                kinds: vec![fixtures::NOOP.into()],
                limit: CLAIM_BATCH,
                lease_duration: Duration::from_secs(60),
            };
            let mut done = 0u64;
            loop {
                let jobs = store.claim(&request).await.expect("claim");
                if jobs.is_empty() {
                    return done;
                }
                for job in jobs {
                    store.complete(job.lease, Completion::default()).await.expect("complete");
                    done += 1;
                }
            }
        }));
    }
    let mut total = 0;
    for t in tasks {
        total += t.await.expect("task");
    }
    total
}

/// Completes `concurrent` fresh jobs at once, each with `GRASPS` new grasps; returns how long
/// the completions took (setup excluded).
async fn ingest(store: &Arc<PgStore>, next_seed: &AtomicU64, concurrent: usize) -> Duration {
    store.create_batch(noop_batch(concurrent)).await.expect("create");
    let jobs = fixtures::claim(store.as_ref(), "bench", concurrent as u32).await;
    assert_eq!(jobs.len(), concurrent);
    let completions: Vec<_> = jobs
        .into_iter()
        .map(|job| {
            let seed = next_seed.fetch_add(1, Ordering::Relaxed);
            let grasps: Vec<_> =
                (0..GRASPS).map(|i| fixtures::grasp("handle", "wrap", seed, i)).collect();
            let grasps = fixtures::packed(&grasps);
            (job.lease, Completion { grasps, ..Completion::default() })
        })
        .collect();
    let start = Instant::now();
    let tasks: Vec<_> = completions
        .into_iter()
        .map(|(lease, completion)| {
            let store = store.clone();
            tokio::spawn(async move { store.complete(lease, completion).await })
        })
        .collect();
    for task in tasks {
        task.await.expect("task").expect("complete");
    }
    start.elapsed()
}

fn benches(c: &mut Criterion) {
    let (runtime, db, store) = bench_store(CLAIMERS as u32 + 4);

    let mut group = c.benchmark_group("store");
    group.sample_size(10);
    group.throughput(Throughput::Elements(JOBS as u64));
    group.bench_function("noop_jobs", |b| {
        b.iter_custom(|iters| {
            runtime.block_on(async {
                let mut elapsed = Duration::ZERO;
                for _ in 0..iters {
                    store.create_batch(noop_batch(JOBS)).await.expect("create");
                    let start = Instant::now();
                    let done = drain(store.clone()).await;
                    elapsed += start.elapsed();
                    assert_eq!(done, JOBS as u64);
                }
                elapsed
            })
        })
    });

    let next_seed = AtomicU64::new(0);
    // Completions arrive from many workers at once; two at a time (this machine's cores) shows
    // how far concurrent completions add up.
    let text = Arc::new(PgStore::new(
        store.pool().clone(),
        PgStoreConfig { records: RecordStorage::Text, ..*store.config() },
    ));
    let sync = Arc::new(PgStore::new(
        store.pool().clone(),
        PgStoreConfig { grasp_commit: GraspCommit::Synchronous, ..*store.config() },
    ));
    for (name, concurrent, store) in [
        ("grasp_ingest", 1, &store),
        ("grasp_ingest_2_concurrent", 2, &store),
        ("grasp_ingest_text", 1, &text),
        ("grasp_ingest_sync", 1, &sync),
        ("grasp_ingest_sync_2_concurrent", 2, &sync),
    ] {
        group.throughput(Throughput::Elements(concurrent as u64 * GRASPS));
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                runtime.block_on(async {
                    let mut elapsed = Duration::ZERO;
                    for _ in 0..iters {
                        elapsed += ingest(store, &next_seed, concurrent).await;
                    }
                    elapsed
                })
            })
        });
    }
    group.finish();
    drop((store, text, sync));
    runtime.block_on(db.drop_database()).expect("drop");
}

criterion_group!(store_benches, benches);
criterion_main!(store_benches);
