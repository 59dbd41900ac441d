//! The real worker path: a coordinator started in-process on a fresh database of the test server
//! (`DEXGRASP_TEST_DATABASE_URL`), its gRPC port on loopback, worker clients over tonic with the
//! bearer token, as `dexgrasp worker` talks to it (without heartbeats: leases outlive the run).
//!
//! - `noop_jobs`: `CLIENTS` clients each looping lease → run → complete. The jobs are `echo`
//!   jobs without grasps or children, so the figure is the engine's per-job overhead: two gRPC
//!   calls amortised over a lease of `LEASE_BATCH`, the coordinator's job lookup and the store's
//!   claim and fenced completion. Throughput is jobs/s.
//! - `grasp_completions`, `grasp_completions_2_concurrent`: completions of `GRASPS` whole
//!   validated grasp records each (the store's fixture, ~3.2 kB as JSON, ~1 kB packed), sent
//!   packed as `dexgrasp worker` sends them, one or two in flight. Timed from sending the
//!   requests to their replies: the transfer, the coordinator checking every packed record and
//!   reading its keys, expansion and the store's transaction (blocks, COPY, totals, commit). The
//!   leases are taken and the requests built (the worker's side: packing) before the clock
//!   starts. Throughput is grasp rows stored per second.
//!
//! Short run: `cargo bench -p dexgrasp-coordinator --bench grpc -- --warm-up-time 1 --measurement-time 5`

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use dexgrasp_coordinator::submit::{echo_batch, EchoObject};
use dexgrasp_coordinator::{AppState, Coordinator, CoordinatorConfig};
use dexgrasp_pipeline::echo::EchoInput;
use dexgrasp_pipeline::{ArtifactSet, JobKind};
use dexgrasp_proto::auth::BearerToken;
use dexgrasp_proto::v1::worker_service_client::WorkerServiceClient;
use dexgrasp_proto::v1::{CompleteRequest, LeaseRequest};
use dexgrasp_store::test_suite::fixtures;
use dexgrasp_store::testing::bench_store;
use dexgrasp_store::{BatchOptions, Store};

/// Jobs per measured iteration.
const JOBS: usize = 2000;
/// Concurrent worker clients.
const CLIENTS: usize = 8;
/// Jobs per lease call.
const LEASE_BATCH: u32 = 32;
const TOKEN: &str = "bench-worker-token";
/// Grasp records per completion of `grasp_completions` (a validation shard of this size is the
/// engine's large case).
const GRASPS: u64 = 5000;
/// Completions per measured iteration of `grasp_completions`.
const COMPLETIONS: usize = 4;

async fn connect(url: String) -> Client {
    let channel = tonic::transport::Endpoint::from_shared(url)
        .expect("url")
        .tcp_nodelay(true)
        .connect()
        .await
        .expect("connects");
    WorkerServiceClient::with_interceptor(channel, BearerToken::new(TOKEN).expect("token"))
        .max_decoding_message_size(dexgrasp_proto::MAX_MESSAGE_BYTES)
        .max_encoding_message_size(dexgrasp_proto::MAX_MESSAGE_BYTES)
}

type Client = WorkerServiceClient<
    tonic::service::interceptor::InterceptedService<tonic::transport::Channel, BearerToken>,
>;

fn noop_jobs(iteration: u64) -> Vec<EchoInput> {
    (0..JOBS)
        .map(|i| EchoInput {
            key: format!("bench/{iteration}/{i}"),
            object: "bench".into(),
            part: "body".into(),
            style: "wrap".into(),
            ..EchoInput::default()
        })
        .collect()
}

/// One worker client: leases until the queue is empty, running and completing every job.
async fn work(url: String, worker: usize) -> u64 {
    let mut client = connect(url).await;
    let worker_id = format!("bench-{worker}");
    let mut done = 0;
    loop {
        let request = LeaseRequest {
            worker_id: worker_id.clone(),
            kinds: vec![JobKind::Echo.as_str().into()],
            max: LEASE_BATCH,
        };
        let jobs = client.lease(request).await.expect("lease").into_inner().jobs;
        if jobs.is_empty() {
            return done;
        }
        for job in jobs {
            let payload: serde_json::Value = serde_json::from_slice(&job.payload).expect("JSON");
            let output = dexgrasp_pipeline::run_job(JobKind::Echo, &payload, &ArtifactSet::new())
                .expect("echo runs");
            let complete = CompleteRequest {
                worker_id: worker_id.clone(),
                lease: job.lease,
                result: serde_json::to_vec(&output.result).expect("result"),
                grasps: Vec::new(),
                artifacts: Vec::new(),
                duration_ms: 0,
            };
            let reply = client.complete(complete).await.expect("complete").into_inner();
            assert!(reply.accepted, "no lease is stale in this run");
            done += 1;
        }
    }
}

/// Leases the `COMPLETIONS` echo jobs of a fresh batch and builds their completions, each with
/// `GRASPS` packed records of its own seed.
async fn grasp_requests(
    store: &dexgrasp_store::PgStore,
    client: &mut Client,
    iteration: u64,
) -> Vec<CompleteRequest> {
    let jobs = (0..COMPLETIONS)
        .map(|i| EchoInput {
            key: format!("ingest/{iteration}/{i}"),
            object: "bench".into(),
            part: "handle".into(),
            style: "wrap".into(),
            ..EchoInput::default()
        })
        .collect();
    let (batch, _) = echo_batch(
        "ingest",
        BatchOptions::default(),
        vec![EchoObject { name: "bench".into(), jobs }],
    );
    store.create_batch(batch).await.expect("create");
    let request = LeaseRequest {
        worker_id: "bench-ingest".into(),
        kinds: vec![JobKind::Echo.as_str().into()],
        max: COMPLETIONS as u32,
    };
    let jobs = client.lease(request).await.expect("lease").into_inner().jobs;
    assert_eq!(jobs.len(), COMPLETIONS);
    jobs.into_iter()
        .enumerate()
        .map(|(i, job)| {
            let seed = iteration * COMPLETIONS as u64 + i as u64;
            let payload: serde_json::Value = serde_json::from_slice(&job.payload).expect("JSON");
            let output = dexgrasp_pipeline::run_job(JobKind::Echo, &payload, &ArtifactSet::new())
                .expect("echo runs");
            let grasps = (0..GRASPS)
                .map(|g| {
                    let record = fixtures::grasp("handle", "wrap", seed, g);
                    dexgrasp_format::packed::pack(&record).expect("packs")
                })
                .collect();
            CompleteRequest {
                worker_id: "bench-ingest".into(),
                lease: job.lease,
                result: serde_json::to_vec(&output.result).expect("result"),
                grasps,
                artifacts: Vec::new(),
                duration_ms: 0,
            }
        })
        .collect()
}

/// Sends `requests`, `concurrent` at a time; returns the time from the first send to the last
/// reply.
async fn send_completions(
    client: &Client,
    requests: Vec<CompleteRequest>,
    concurrent: usize,
) -> Duration {
    let start = Instant::now();
    let mut requests = requests.into_iter();
    loop {
        let wave: Vec<_> = requests
            .by_ref()
            .take(concurrent)
            .map(|request| {
                let mut client = client.clone();
                tokio::spawn(async move { client.complete(request).await })
            })
            .collect();
        if wave.is_empty() {
            return start.elapsed();
        }
        for reply in wave {
            let reply = reply.await.expect("task").expect("complete").into_inner();
            assert!(reply.accepted && reply.grasps_stored == GRASPS, "{reply:?}");
        }
    }
}

fn benches(c: &mut Criterion) {
    // The coordinator's database pool: `DEXGRASP_BENCH_POOL` sessions (default CLIENTS + 4).
    let pool = std::env::var("DEXGRASP_BENCH_POOL")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(CLIENTS as u32 + 4);
    let (runtime, db, store) = bench_store(pool);
    let loopback: SocketAddr = "127.0.0.1:0".parse().expect("address");
    let config = CoordinatorConfig::new(loopback, loopback, TOKEN)
        .with_lease_duration(Duration::from_secs(600));
    let coordinator = runtime
        .block_on(Coordinator::start(AppState::new(store.clone(), db.pool().clone(), config)))
        .expect("coordinator starts");
    let url = format!("http://{}", coordinator.grpc_addr());

    let mut group = c.benchmark_group("grpc");
    group.sample_size(10);
    group.throughput(Throughput::Elements(JOBS as u64));
    let mut iteration = 0;
    group.bench_function("noop_jobs", |b| {
        b.iter_custom(|iters| {
            runtime.block_on(async {
                let mut elapsed = Duration::ZERO;
                for _ in 0..iters {
                    iteration += 1;
                    let object = EchoObject { name: "bench".into(), jobs: noop_jobs(iteration) };
                    let (batch, _) = echo_batch("bench", BatchOptions::default(), vec![object]);
                    store.create_batch(batch).await.expect("create");
                    let start = Instant::now();
                    let tasks: Vec<_> =
                        (0..CLIENTS).map(|w| tokio::spawn(work(url.clone(), w))).collect();
                    let mut done = 0;
                    for task in tasks {
                        done += task.await.expect("client");
                    }
                    elapsed += start.elapsed();
                    assert_eq!(done, JOBS as u64);
                }
                elapsed
            })
        })
    });
    group.throughput(Throughput::Elements(GRASPS * COMPLETIONS as u64));
    let mut client = runtime.block_on(connect(url.clone()));
    for (name, concurrent) in [("grasp_completions", 1), ("grasp_completions_2_concurrent", 2)] {
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                runtime.block_on(async {
                    let mut elapsed = Duration::ZERO;
                    for _ in 0..iters {
                        iteration += 1;
                        let requests = grasp_requests(&store, &mut client, iteration).await;
                        elapsed += send_completions(&client, requests, concurrent).await;
                    }
                    elapsed
                })
            })
        });
    }
    group.finish();
    runtime.block_on(coordinator.shutdown()).expect("shutdown");
    drop(store);
    runtime.block_on(db.drop_database()).expect("drop");
}

criterion_group!(grpc_benches, benches);
criterion_main!(grpc_benches);
