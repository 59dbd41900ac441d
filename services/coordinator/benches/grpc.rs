//! No-op jobs through the real worker path: a coordinator started in-process on a fresh
//! database of the test server (`DEXGRASP_TEST_DATABASE_URL`), its gRPC port on loopback, and
//! `CLIENTS` worker clients each looping lease → run → complete over tonic with the bearer token,
//! as `dexgrasp worker` does (without heartbeats: leases outlive the run). The jobs are `echo`
//! jobs without grasps or children, so the figure is the engine's per-job overhead: two gRPC
//! calls amortised over a lease of `LEASE_BATCH`, the coordinator's job lookup and the store's
//! claim and fenced completion. Throughput is jobs/s.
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
use dexgrasp_store::testing::bench_store;
use dexgrasp_store::{BatchOptions, Store};

/// Jobs per measured iteration.
const JOBS: usize = 2000;
/// Concurrent worker clients.
const CLIENTS: usize = 8;
/// Jobs per lease call.
const LEASE_BATCH: u32 = 32;
const TOKEN: &str = "bench-worker-token";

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
    let channel = tonic::transport::Endpoint::from_shared(url)
        .expect("url")
        .tcp_nodelay(true)
        .connect()
        .await
        .expect("connects");
    let mut client =
        WorkerServiceClient::with_interceptor(channel, BearerToken::new(TOKEN).expect("token"));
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
                artifacts: Vec::new(),
                duration_ms: 0,
            };
            let reply = client.complete(complete).await.expect("complete").into_inner();
            assert!(reply.accepted, "no lease is stale in this run");
            done += 1;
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
    group.finish();
    runtime.block_on(coordinator.shutdown()).expect("shutdown");
    drop(store);
    runtime.block_on(db.drop_database()).expect("drop");
}

criterion_group!(grpc_benches, benches);
criterion_main!(grpc_benches);
