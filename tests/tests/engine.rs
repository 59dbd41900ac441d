//! The engine end to end: PostgreSQL, a `dexgrasp coordinator` process and `dexgrasp worker`
//! processes (issue 6's checks). Completion and determinism run real example objects through the
//! real pipeline (prepare → synthesize → validate) with tiny settings; the fault-injection tests
//! use the engine's deterministic `echo` jobs, whose length and failures are set by their payload.
//!
//! Each test makes its own database. Tests run one at a time (a shared lock): each starts
//! several processes, and on a 2-core machine running them side by side would only make the
//! lease timings flaky.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dexgrasp_coordinator::submit::{
    echo_batch, folder_batch, local_inputs, object_batch, read_object_folder, wait_for_batch,
    EchoObject,
};
use dexgrasp_e2e::{
    eventually, signal, wait_exit, CoordinatorOptions, CoordinatorProcess, WorkerProcess, TOKEN,
};
use dexgrasp_format::GraspRecord;
use dexgrasp_pipeline::echo::{self, EchoInput};
use dexgrasp_pipeline::{local, ArtifactSet, JobKind};
use dexgrasp_proto::auth::BearerToken;
use dexgrasp_proto::v1::worker_service_client::WorkerServiceClient;
use dexgrasp_proto::v1::{CompleteRequest, LeaseRef, LeaseRequest};
use dexgrasp_store::testing::TestDatabase;
use dexgrasp_store::{
    AttemptOutcome, BatchOptions, JobState, NewBatch, PartYield, PgStore, PgStoreConfig, Store,
};
use uuid::Uuid;

static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

const WAIT: Duration = Duration::from_secs(90);

/// A small object DAG: a root that emits an artifact larger than one gRPC chunk (so the
/// artifact is streamed in pieces and cached), then `shards` children that read it and emit
/// grasps.
fn tree(object: &str, seed: u64, shards: u64, work: u32) -> EchoInput {
    EchoInput {
        key: format!("{object}/root"),
        object: object.into(),
        part: "body".into(),
        style: "wrap".into(),
        seed,
        artifact_bytes: 1_500_000,
        work: 1000,
        children: (0..shards)
            .map(|i| EchoInput {
                key: format!("{object}/shard{i}"),
                object: object.into(),
                part: "handle".into(),
                style: if i % 2 == 0 { "wrap" } else { "pinch" }.into(),
                seed,
                first_index: i * 20,
                grasps: 20,
                work,
                ..EchoInput::default()
            })
            .collect(),
        ..EchoInput::default()
    }
}

fn sorted(mut grasps: Vec<GraspRecord>) -> Vec<serde_json::Value> {
    grasps.sort_by(|a, b| {
        (&a.part, &a.style, a.seed, a.index).cmp(&(&b.part, &b.style, b.seed, b.index))
    });
    grasps.iter().map(|g| serde_json::to_value(g).expect("records serialise")).collect()
}

/// The grasps a single-process run of the same jobs produces.
fn local_grasps(jobs: &[EchoInput]) -> Vec<serde_json::Value> {
    let run = local::run_to_completion(jobs.iter().map(echo::job).collect(), ArtifactSet::new());
    assert!(run.failed.is_empty(), "local run failed: {:?}", run.failed);
    sorted(run.grasps)
}

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/objects").join(name)
}

/// Real objects with settings small enough for two cores: 2 styles × 4 initial poses in shards
/// of 2, a coarse grid, few optimiser iterations, short gravity pushes.
fn real_options(inits_per_part: u32) -> BatchOptions {
    BatchOptions {
        styles: vec!["wrap".into(), "pinch".into()],
        inits_per_part,
        shard_size: 2,
        seed: 13,
        config: serde_json::json!({
            "prepare": {"samples_per_part": 256, "sdf_spacing": 0.005, "sdf_exact_band": 0.01,
                        "vhacd_resolution": 16},
            "synth": {"optim": {"iterations": 20}},
            "validate": {"sim": {"push_duration_s": 0.5}},
        }),
        ..options()
    }
}

/// What a single-process run of the batch's jobs for object `index` produces: its grasps
/// (sorted) and its yields summed per part and style, as the store sums them.
fn local_object_run(batch: &NewBatch, index: usize) -> (Vec<serde_json::Value>, Vec<PartYield>) {
    let (jobs, inputs) = local_inputs(batch).expect("the batch's jobs are pipeline jobs");
    let run = local::run_to_completion(vec![jobs[index].clone()], inputs);
    assert!(run.failed.is_empty(), "local run failed: {:?}", run.failed);
    let mut yields: BTreeMap<(String, String), PartYield> = BTreeMap::new();
    for y in run.yields {
        let sum = yields.entry((y.part.clone(), y.style.clone())).or_insert_with(|| PartYield {
            part: y.part.clone(),
            style: y.style.clone(),
            ..PartYield::default()
        });
        sum.candidates += y.candidates;
        sum.valid += y.valid;
        for (reason, n) in y.rejections {
            *sum.rejections.entry(reason).or_default() += n;
        }
    }
    (sorted(run.grasps), yields.into_values().collect())
}

async fn stored_grasps(store: &PgStore, object: Uuid) -> Vec<serde_json::Value> {
    sorted(
        store
            .object_grasps(object)
            .await
            .expect("grasps readable")
            .into_iter()
            .map(|g| g.record)
            .collect(),
    )
}

fn options() -> BatchOptions {
    BatchOptions { max_attempts: 5, ..BatchOptions::default() }
}

struct Env {
    db: TestDatabase,
    store: PgStore,
}

async fn env() -> Env {
    let db = TestDatabase::create(4).await.expect("a fresh test database (is PostgreSQL running?)");
    let store = PgStore::new(db.pool().clone(), PgStoreConfig::default());
    Env { db, store }
}

async fn submit(store: &PgStore, objects: Vec<EchoObject>) -> (Uuid, Vec<Uuid>) {
    let (batch, ids) = echo_batch("e2e", options(), objects);
    let id = batch.id;
    store.create_batch(batch).await.expect("batch stored");
    (id, ids)
}

async fn running_job_of(store: &PgStore, batch: Uuid, worker: &str) -> Option<i64> {
    let jobs = store.batch_jobs(batch).await.ok()?;
    jobs.into_iter()
        .find(|j| j.state == JobState::Running && j.worker_id.as_deref() == Some(worker))
        .map(|j| j.id)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn batch_completes_and_equals_a_local_run_with_the_same_seeds() {
    let _serial = SERIAL.lock().await;
    let env = env().await;
    let coordinator = CoordinatorProcess::spawn(env.db.url(), &CoordinatorOptions::default());
    let (batch, ids) = folder_batch("e2e", real_options(4), &[&example("mug"), &example("hammer")])
        .expect("the example objects load");
    let batch_id = batch.id;
    env.store.create_batch(batch.clone()).await.expect("batch stored");
    let _workers = [
        WorkerProcess::spawn(&coordinator.grpc_url(), "w1", 1, TOKEN, 5.0),
        WorkerProcess::spawn(&coordinator.grpc_url(), "w2", 1, TOKEN, 5.0),
    ];
    let progress = wait_for_batch(&env.store, batch_id, WAIT, Duration::from_millis(100))
        .await
        .expect("batch finishes");
    // Per object: 1 prepare + 2 parts × 2 styles × 2 shards, each shard synthesized then validated.
    let per_object = 1 + 2 * (2 * 2 * 2);
    assert_eq!(progress.count(JobState::Completed), 2 * per_object, "{progress:?}");
    assert_eq!(progress.total(), 2 * per_object, "expansion created each job once: {progress:?}");
    drop(_workers);
    for (index, id) in ids.iter().enumerate() {
        let (grasps, yields) = local_object_run(&batch, index);
        assert_eq!(stored_grasps(&env.store, *id).await, grasps, "object {index}");
        assert_eq!(env.store.object_yields(*id).await.unwrap(), yields, "object {index}");
        let candidates: u64 = yields.iter().map(|y| y.candidates).sum();
        assert_eq!(candidates, 2 * 2 * 4, "every initial pose was validated once");
        let object = env.store.object(*id).await.unwrap().expect("object stored");
        assert!(object.prepared.is_some() && object.transform.is_some(), "{object:?}");
        assert!(object.parts.iter().all(|p| !p.category.is_empty() && p.obb.is_some()));
    }
    drop(coordinator);
    env.db.drop_database().await.expect("test database dropped");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_worker_killed_mid_job_loses_its_lease_and_another_redoes_the_job() {
    let _serial = SERIAL.lock().await;
    let env = env().await;
    let coordinator = CoordinatorProcess::spawn(
        env.db.url(),
        &CoordinatorOptions { lease_seconds: 1.5, ..Default::default() },
    );
    // One long job (a few seconds of hashing) that the first worker will be killed in.
    let long = EchoInput {
        key: "long".into(),
        object: "bowl".into(),
        part: "rim".into(),
        style: "pinch".into(),
        seed: 5,
        grasps: 30,
        work: 6_000_000,
        ..Default::default()
    };
    let (batch, ids) =
        submit(&env.store, vec![EchoObject { name: "bowl".into(), jobs: vec![long.clone()] }])
            .await;
    let mut doomed = WorkerProcess::spawn(&coordinator.grpc_url(), "doomed", 1, TOKEN, 5.0);
    let job = eventually("the first worker to lease the job", WAIT, || {
        running_job_of(&env.store, batch, "doomed")
    })
    .await;
    signal(doomed.pid(), "KILL");
    wait_exit(&mut doomed.child, Duration::from_secs(5)).expect("killed worker exits");
    let _rescuer = WorkerProcess::spawn(&coordinator.grpc_url(), "rescuer", 1, TOKEN, 5.0);
    wait_for_batch(&env.store, batch, WAIT, Duration::from_millis(100))
        .await
        .expect("batch finishes");
    let info = env.store.job(job).await.unwrap().expect("job exists");
    assert_eq!(info.state, JobState::Completed);
    assert_eq!(info.worker_id.as_deref(), Some("rescuer"));
    let attempts = env.store.job_attempts(job).await.unwrap();
    assert_eq!(attempts[0].outcome, AttemptOutcome::LeaseExpired, "{attempts:?}");
    assert_eq!(attempts[0].worker_id.as_deref(), Some("doomed"));
    assert_eq!(
        stored_grasps(&env.store, ids[0]).await,
        local_grasps(&[long]),
        "identical grasps, no duplicates"
    );
    drop(coordinator);
    env.db.drop_database().await.expect("test database dropped");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stale_completion_is_rejected_and_changes_nothing() {
    let _serial = SERIAL.lock().await;
    let env = env().await;
    let coordinator = CoordinatorProcess::spawn(
        env.db.url(),
        &CoordinatorOptions { lease_seconds: 0.5, ..Default::default() },
    );
    let input = EchoInput {
        key: "stale".into(),
        object: "cup".into(),
        part: "handle".into(),
        style: "wrap".into(),
        seed: 3,
        grasps: 10,
        ..Default::default()
    };
    let (_batch, ids) =
        submit(&env.store, vec![EchoObject { name: "cup".into(), jobs: vec![input.clone()] }])
            .await;
    let channel = tonic::transport::Endpoint::from_shared(coordinator.grpc_url())
        .unwrap()
        .connect()
        .await
        .expect("connects");
    let mut client =
        WorkerServiceClient::with_interceptor(channel, BearerToken::new(TOKEN).unwrap());
    let lease = |worker: &str| LeaseRequest {
        worker_id: worker.into(),
        kinds: vec![JobKind::Echo.as_str().into()],
        max: 1,
    };
    let first = client.lease(lease("slow")).await.unwrap().into_inner().jobs.remove(0);
    let old = first.lease.unwrap();
    // The slow worker never heartbeats: its lease expires, is rescued, and another worker gets attempt 2.
    let second = eventually("the job to be leased again", WAIT, || {
        let mut client = client.clone();
        let request = lease("fast");
        async move {
            client.lease(request).await.ok().and_then(|r| r.into_inner().jobs.into_iter().next())
        }
    })
    .await;
    let current = second.lease.unwrap();
    assert_eq!((current.job_id, current.attempt), (old.job_id, old.attempt + 1));
    let output =
        dexgrasp_pipeline::run_job(JobKind::Echo, &echo::job(&input).payload, &ArtifactSet::new())
            .unwrap();
    let complete = |lease: LeaseRef| CompleteRequest {
        worker_id: "any".into(),
        lease: Some(lease),
        result: serde_json::to_vec(&output.result).unwrap(),
        grasps: output.grasps.iter().map(|g| dexgrasp_format::packed::pack(g).unwrap()).collect(),
        artifacts: Vec::new(),
        duration_ms: 1,
    };
    let stale = client.complete(complete(old)).await.unwrap().into_inner();
    assert!(!stale.accepted);
    assert!(
        env.store.object_grasps(ids[0]).await.unwrap().is_empty(),
        "a stale completion stores nothing"
    );
    let job = env.store.job(old.job_id).await.unwrap().unwrap();
    assert_eq!(
        (job.state, job.attempt),
        (JobState::Running, current.attempt),
        "the current lease is untouched"
    );
    // A result that is not JSON is refused as the request's fault and changes nothing.
    let mut garbage = complete(current);
    garbage.result.truncate(garbage.result.len() / 2);
    let refused = client.complete(garbage).await.expect_err("a truncated result");
    assert_eq!(refused.code(), tonic::Code::InvalidArgument, "{refused:?}");
    assert!(refused.message().contains("result is not JSON"), "{refused:?}");
    let job = env.store.job(old.job_id).await.unwrap().unwrap();
    assert_eq!((job.state, job.attempt), (JobState::Running, current.attempt));
    // So is a grasp that is not a packed record.
    let mut garbage = complete(current);
    let last = garbage.grasps[3].len() - 1;
    garbage.grasps[3].truncate(last);
    let refused = client.complete(garbage).await.expect_err("a truncated grasp");
    assert_eq!(refused.code(), tonic::Code::InvalidArgument, "{refused:?}");
    assert!(refused.message().contains("grasp 3: packed grasp record"), "{refused:?}");
    let job = env.store.job(old.job_id).await.unwrap().unwrap();
    assert_eq!((job.state, job.attempt), (JobState::Running, current.attempt));
    assert!(env.store.object_grasps(ids[0]).await.unwrap().is_empty());
    let fresh = client.complete(complete(current)).await.unwrap().into_inner();
    assert!(fresh.accepted);
    assert_eq!(fresh.grasps_stored, 10);
    let again = client.complete(complete(current)).await.unwrap().into_inner();
    assert!(!again.accepted, "completing the same attempt twice changes nothing");
    assert_eq!(stored_grasps(&env.store, ids[0]).await, local_grasps(&[input]));
    drop(coordinator);
    env.db.drop_database().await.expect("test database dropped");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unparseable_object_goes_dead_with_its_error_and_the_rest_completes() {
    let _serial = SERIAL.lock().await;
    let env = env().await;
    let coordinator = CoordinatorProcess::spawn(env.db.url(), &CoordinatorOptions::default());
    // The upload refuses such a mesh; the library path takes it, so the prepare job meets it.
    let hammer = read_object_folder(&example("hammer")).expect("the example hammer loads");
    let mut broken = hammer.clone();
    broken.name = "broken".into();
    broken.mesh_file = "broken.obj".into();
    broken.mesh = b"v 0 0 0\nf 1 2 9\nthis is not a mesh\n".to_vec();
    let (batch, ids) = object_batch(Uuid::new_v4(), "e2e", real_options(2), vec![broken, hammer]);
    let batch_id = batch.id;
    env.store.create_batch(batch.clone()).await.expect("batch stored");
    let worker = WorkerProcess::spawn(&coordinator.grpc_url(), "w", 2, TOKEN, 5.0);
    let progress = wait_for_batch(&env.store, batch_id, WAIT, Duration::from_millis(100))
        .await
        .expect("batch finishes");
    drop(worker);
    assert_eq!(progress.count(JobState::Dead), 1, "{progress:?}");
    assert_eq!(progress.count(JobState::Completed), 1 + 2 * 2 * 2, "{progress:?}");
    let jobs = env.store.batch_jobs(batch_id).await.unwrap();
    let dead = jobs.iter().find(|j| j.state == JobState::Dead).unwrap();
    assert_eq!(dead.object_id, Some(ids[0]));
    let error = dead.last_error.as_deref().unwrap_or_default();
    assert!(error.contains("cannot load object `broken` (broken.obj)"), "{error}");
    let attempts = env.store.job_attempts(dead.id).await.unwrap();
    assert_eq!(attempts.len(), 1, "a non-retryable error is not retried: {attempts:?}");
    assert_eq!(attempts[0].outcome, AttemptOutcome::Failed);
    let (grasps, _) = local_object_run(&batch, 1);
    assert_eq!(stored_grasps(&env.store, ids[1]).await, grasps);
    drop(coordinator);
    env.db.drop_database().await.expect("test database dropped");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_coordinator_killed_and_restarted_mid_batch_still_completes_it() {
    let _serial = SERIAL.lock().await;
    let env = env().await;
    let options = CoordinatorOptions::default();
    let coordinator = CoordinatorProcess::spawn(env.db.url(), &options);
    let (grpc, rest) = (coordinator.grpc, coordinator.rest);
    let jobs = tree("vase", 31, 12, 600_000);
    let (batch, ids) =
        submit(&env.store, vec![EchoObject { name: "vase".into(), jobs: vec![jobs.clone()] }])
            .await;
    let _workers = [
        WorkerProcess::spawn(&coordinator.grpc_url(), "w1", 1, TOKEN, 5.0),
        WorkerProcess::spawn(&coordinator.grpc_url(), "w2", 1, TOKEN, 5.0),
    ];
    eventually("a few jobs to complete", WAIT, || async {
        let p = dexgrasp_coordinator::submit::progress(&env.store, batch).await.ok()?;
        (p.count(JobState::Completed) >= 3).then_some(())
    })
    .await;
    let before = dexgrasp_coordinator::submit::progress(&env.store, batch).await.unwrap();
    assert!(
        !before.is_finished(),
        "the batch must still be running when the coordinator dies: {before:?}"
    );
    coordinator.kill();
    // Same ports, so that the workers (which keep retrying) find it again. The new one stores
    // records as text where the first packed them: a batch's rows may be of both kinds.
    let restarted = CoordinatorProcess::spawn(
        env.db.url(),
        &CoordinatorOptions {
            grpc_port: grpc.port(),
            rest_port: rest.port(),
            grasp_records: Some("text"),
            ..options
        },
    );
    let progress = wait_for_batch(&env.store, batch, WAIT, Duration::from_millis(100))
        .await
        .expect("batch finishes");
    assert_eq!(progress.count(JobState::Completed), 13, "{progress:?}");
    assert_eq!(
        stored_grasps(&env.store, ids[0]).await,
        local_grasps(&[jobs]),
        "nothing lost, nothing doubled"
    );
    let text_rows: i64 = sqlx::query_scalar("SELECT count(*) FROM grasps WHERE record IS NOT NULL")
        .fetch_one(env.db.pool())
        .await
        .expect("count");
    assert!(text_rows > 0, "the restarted coordinator stored records as text");
    drop(restarted);
    env.db.drop_database().await.expect("test database dropped");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_drains_the_worker_and_releases_its_lease_without_waiting_for_expiry() {
    let _serial = SERIAL.lock().await;
    let env = env().await;
    // Leases far longer than the test: only a release can free the job early.
    let coordinator = CoordinatorProcess::spawn(
        env.db.url(),
        &CoordinatorOptions { lease_seconds: 120.0, ..Default::default() },
    );
    let long = EchoInput {
        key: "drain".into(),
        object: "jar".into(),
        part: "lid".into(),
        style: "wrap".into(),
        seed: 9,
        grasps: 5,
        work: 6_000_000,
        ..Default::default()
    };
    let (batch, ids) =
        submit(&env.store, vec![EchoObject { name: "jar".into(), jobs: vec![long.clone()] }]).await;
    let mut draining = WorkerProcess::spawn(&coordinator.grpc_url(), "draining", 1, TOKEN, 0.2);
    let job = eventually("the worker to lease the job", WAIT, || {
        running_job_of(&env.store, batch, "draining")
    })
    .await;
    let signalled = Instant::now();
    signal(draining.pid(), "TERM");
    let status = wait_exit(&mut draining.child, Duration::from_secs(10))
        .expect("the worker exits within its grace period");
    assert!(status.success(), "a drained worker exits cleanly: {status:?}");
    let attempts = env.store.job_attempts(job).await.unwrap();
    assert_eq!(attempts.last().map(|a| a.outcome), Some(AttemptOutcome::Released), "{attempts:?}");
    let _next = WorkerProcess::spawn(&coordinator.grpc_url(), "next", 1, TOKEN, 5.0);
    wait_for_batch(&env.store, batch, WAIT, Duration::from_millis(100))
        .await
        .expect("batch finishes");
    assert!(
        signalled.elapsed() < Duration::from_secs(100),
        "finished long before the 120 s lease could expire"
    );
    let info = env.store.job(job).await.unwrap().unwrap();
    assert_eq!(info.worker_id.as_deref(), Some("next"));
    assert_eq!(stored_grasps(&env.store, ids[0]).await, local_grasps(&[long]));
    drop(coordinator);
    env.db.drop_database().await.expect("test database dropped");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_worker_with_a_wrong_token_is_refused_and_claims_nothing() {
    let _serial = SERIAL.lock().await;
    let env = env().await;
    let coordinator = CoordinatorProcess::spawn(env.db.url(), &CoordinatorOptions::default());
    let input = EchoInput { key: "guarded".into(), grasps: 1, ..Default::default() };
    let (batch, _ids) =
        submit(&env.store, vec![EchoObject { name: "guarded".into(), jobs: vec![input] }]).await;
    let channel = tonic::transport::Endpoint::from_shared(coordinator.grpc_url())
        .unwrap()
        .connect()
        .await
        .unwrap();
    for token in [Some("not-the-token"), None] {
        let request =
            LeaseRequest { worker_id: "intruder".into(), kinds: vec!["echo".into()], max: 1 };
        let status = match token {
            Some(t) => {
                WorkerServiceClient::with_interceptor(channel.clone(), BearerToken::new(t).unwrap())
                    .lease(request)
                    .await
            }
            None => WorkerServiceClient::new(channel.clone()).lease(request).await,
        }
        .unwrap_err();
        assert_eq!(status.code(), tonic::Code::Unauthenticated, "{token:?}");
    }
    let mut worker =
        WorkerProcess::spawn(&coordinator.grpc_url(), "intruder", 1, "not-the-token", 1.0);
    let status =
        wait_exit(&mut worker.child, Duration::from_secs(30)).expect("a refused worker exits");
    assert!(!status.success());
    let mut stderr = String::new();
    std::io::Read::read_to_string(worker.child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(stderr.contains("refused the worker token"), "{stderr}");
    let jobs = env.store.batch_jobs(batch).await.unwrap();
    let states: BTreeMap<i64, (JobState, i32)> =
        jobs.iter().map(|j| (j.id, (j.state, j.attempt))).collect();
    assert!(states.values().all(|&(s, a)| s == JobState::Available && a == 0), "{states:?}");
    drop(coordinator);
    env.db.drop_database().await.expect("test database dropped");
}
