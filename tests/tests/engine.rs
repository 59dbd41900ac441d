//! The engine end to end: PostgreSQL, a `dexgrasp coordinator` process and `dexgrasp worker`
//! processes, on the engine's deterministic `echo` jobs (issue 6's checks).
//!
//! Each test makes its own database. Tests run one at a time (a shared lock): each starts
//! several processes, and on a 2-core machine running them side by side would only make the
//! lease timings flaky.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use dexgrasp_coordinator::submit::{echo_batch, wait_for_batch, EchoObject};
use dexgrasp_e2e::{
    eventually, signal, wait_exit, CoordinatorOptions, CoordinatorProcess, WorkerProcess, TOKEN,
};
use dexgrasp_format::GraspRecord;
use dexgrasp_pipeline::echo::{self, EchoFailure, EchoInput};
use dexgrasp_pipeline::{local, ArtifactSet, JobKind};
use dexgrasp_proto::auth::BearerToken;
use dexgrasp_proto::v1::worker_service_client::WorkerServiceClient;
use dexgrasp_proto::v1::{CompleteRequest, LeaseRef, LeaseRequest};
use dexgrasp_store::testing::TestDatabase;
use dexgrasp_store::{AttemptOutcome, BatchOptions, JobState, PgStore, PgStoreConfig, Store};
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
    let mug = tree("mug", 11, 4, 20_000);
    let kettle = tree("kettle", 12, 3, 20_000);
    let (batch, ids) = submit(
        &env.store,
        vec![
            EchoObject { name: "mug".into(), jobs: vec![mug.clone()] },
            EchoObject { name: "kettle".into(), jobs: vec![kettle.clone()] },
        ],
    )
    .await;
    let _workers = [
        WorkerProcess::spawn(&coordinator.grpc_url(), "w1", 2, TOKEN, 5.0),
        WorkerProcess::spawn(&coordinator.grpc_url(), "w2", 2, TOKEN, 5.0),
    ];
    let progress = wait_for_batch(&env.store, batch, WAIT, Duration::from_millis(100))
        .await
        .expect("batch finishes");
    assert_eq!(progress.count(JobState::Completed), 2 + 4 + 3, "{progress:?}");
    assert_eq!(progress.total(), 9, "expansion created each job once: {progress:?}");
    for (id, job) in ids.iter().zip([&mug, &kettle]) {
        let expected = local_grasps(std::slice::from_ref(job));
        assert_eq!(expected.len(), job.children.len() * 20);
        assert_eq!(stored_grasps(&env.store, *id).await, expected);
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
    let message = "cannot parse mesh `broken.obj`: unexpected token at line 1";
    let broken = EchoInput {
        key: "broken/root".into(),
        fail: Some(EchoFailure { message: message.into(), retryable: false }),
        ..Default::default()
    };
    let good = tree("pan", 21, 2, 10_000);
    let (batch, ids) = submit(
        &env.store,
        vec![
            EchoObject { name: "broken".into(), jobs: vec![broken] },
            EchoObject { name: "pan".into(), jobs: vec![good.clone()] },
        ],
    )
    .await;
    let _worker = WorkerProcess::spawn(&coordinator.grpc_url(), "w", 2, TOKEN, 5.0);
    let progress = wait_for_batch(&env.store, batch, WAIT, Duration::from_millis(100))
        .await
        .expect("batch finishes");
    assert_eq!(progress.count(JobState::Dead), 1, "{progress:?}");
    assert_eq!(progress.count(JobState::Completed), 3, "{progress:?}");
    let jobs = env.store.batch_jobs(batch).await.unwrap();
    let dead = jobs.iter().find(|j| j.state == JobState::Dead).unwrap();
    assert_eq!(dead.object_id, Some(ids[0]));
    assert_eq!(dead.last_error.as_deref(), Some(message));
    let attempts = env.store.job_attempts(dead.id).await.unwrap();
    assert_eq!(attempts.len(), 1, "a non-retryable error is not retried: {attempts:?}");
    assert_eq!(attempts[0].outcome, AttemptOutcome::Failed);
    assert_eq!(stored_grasps(&env.store, ids[1]).await, local_grasps(&[good]));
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
    // Same ports, so that the workers (which keep retrying) find it again.
    let restarted = CoordinatorProcess::spawn(
        env.db.url(),
        &CoordinatorOptions { grpc_port: grpc.port(), rest_port: rest.port(), ..options },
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
