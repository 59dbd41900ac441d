//! The cost of the engine's test job itself, so that engine throughput figures can subtract it.

use criterion::{criterion_group, criterion_main, Criterion};
use dexgrasp_pipeline::echo::{self, EchoInput};
use dexgrasp_pipeline::{run_job, ArtifactSet, JobKind};

fn bench(c: &mut Criterion) {
    let noop = echo::job(&EchoInput { key: "noop".into(), ..Default::default() });
    let artifacts = ArtifactSet::new();
    c.bench_function("echo_noop", |b| b.iter(|| run_job(JobKind::Echo, &noop.payload, &artifacts)));
    let rows = echo::job(&EchoInput { key: "rows".into(), grasps: 1000, ..Default::default() });
    c.bench_function("echo_1000_grasps", |b| {
        b.iter(|| run_job(JobKind::Echo, &rows.payload, &artifacts))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
