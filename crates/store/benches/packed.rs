//! Cost per grasp record of the packed form (`dexgrasp_format::packed`), no database needed:
//!
//! - `pack`: what a worker does to each record it sends;
//! - `from_packed`: what the coordinator does to each packed record it receives (checks the
//!   bytes as strictly as reading them back, and reads the column values out:
//!   `PackedGrasp::from_bytes`, copying the bytes from a buffer as the gRPC decoder does);
//! - `write_json`: what each served record costs, and each record stored as text (the JSON
//!   written straight from the packed bytes);
//! - `serde_json`: the record's JSON serialisation by serde_json, for comparison;
//! - `from_json`: parsing the record from that JSON, what the coordinator did to every grasp of
//!   a completion before grasps travelled packed;
//! - `from_json_value`: parsing it into a `serde_json::Value` and the record from that, what it
//!   did before it parsed outputs from their text;
//! - `check_json`: the syntax check the coordinator makes of a completion's output before
//!   parsing it (`IgnoredAny`: nothing is built).
//!
//! `cargo bench -p dexgrasp-store --bench packed`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use dexgrasp_format::packed;
use dexgrasp_store::test_suite::fixtures;

fn records(c: &mut Criterion) {
    let record = fixtures::grasp("handle", "wrap", 3, 4711);
    let bytes = packed::pack(&record).expect("pack");
    let json = serde_json::to_string(&record).expect("JSON");
    eprintln!("record: {} bytes as JSON, {} bytes packed", json.len(), bytes.len());
    let mut group = c.benchmark_group("record");
    group.throughput(Throughput::Elements(1));
    group.bench_function("pack", |b| b.iter(|| packed::pack(black_box(&record)).unwrap()));
    group.bench_function("from_packed", |b| {
        b.iter(|| packed::PackedGrasp::from_bytes(black_box(&bytes).clone()).unwrap())
    });
    let mut out = Vec::with_capacity(4096);
    group.bench_function("write_json", |b| {
        b.iter(|| {
            out.clear();
            packed::write_json(black_box(&bytes), &mut out).unwrap();
            out.len()
        })
    });
    group.bench_function("serde_json", |b| {
        b.iter(|| serde_json::to_string(black_box(&record)).unwrap())
    });
    group.bench_function("from_json", |b| {
        b.iter(|| serde_json::from_str::<dexgrasp_format::GraspRecord>(black_box(&json)).unwrap())
    });
    group.bench_function("check_json", |b| {
        b.iter(|| serde_json::from_str::<serde::de::IgnoredAny>(black_box(&json)).unwrap())
    });
    group.bench_function("from_json_value", |b| {
        b.iter(|| {
            let value: serde_json::Value = serde_json::from_str(black_box(&json)).unwrap();
            <dexgrasp_format::GraspRecord as serde::Deserialize>::deserialize(&value).unwrap()
        })
    });
    group.finish();

    // A page as `GET /v1/grasps` writes it: 100 records into a buffer of its own, allocated for
    // the page (sized for candidate records, so it grows), then dropped.
    let mut group = c.benchmark_group("page");
    group.throughput(Throughput::Elements(PAGE as u64));
    group.bench_function("write_json_100", |b| {
        b.iter(|| {
            let mut page = Vec::with_capacity(64 + PAGE * 512);
            for _ in 0..PAGE {
                packed::write_json(black_box(&bytes), &mut page).unwrap();
                page.push(b',');
            }
            page.len()
        })
    });
    group.finish();
}

/// Records per page in the `page` group (the API's default page size).
const PAGE: usize = 100;

criterion_group!(benches, records);
criterion_main!(benches);
