//! Benchmarks of the hot paths: exact and grid signed distance (per query), OBB fit of a
//! 10k-face part, and load + prepare of a 100k-face mesh.
//!
//! `cargo bench -p dexgrasp-mesh --bench mesh -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use dexgrasp_mesh::shapes::sphere;
use dexgrasp_mesh::{
    examples, load_object, obb::fit_obb, prepare, LoadOptions, LoadedObject, PrepareConfig,
};
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn loaded(mesh: dexgrasp_mesh::RawMesh) -> LoadedObject {
    LoadedObject::in_memory("bench", mesh)
}

fn queries(n: usize) -> Vec<Point3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (0..n)
        .map(|_| {
            Point3::new(
                rng.gen_range(-0.12..0.12),
                rng.gen_range(-0.12..0.12),
                rng.gen_range(-0.12..0.12),
            )
        })
        .collect()
}

fn sdf(c: &mut Criterion) {
    let mug = examples::mug();
    let obj = prepare(loaded(mug), &PrepareConfig::default()).expect("mug prepares");
    let points = queries(1024);
    let mut i = 0;
    c.bench_function("sdf_exact_mug_query", |b| {
        b.iter(|| {
            i = (i + 1) % points.len();
            black_box(obj.signed_distance(&points[i]))
        })
    });
    c.bench_function("sdf_grid_mug_query_with_gradient", |b| {
        b.iter(|| {
            i = (i + 1) % points.len();
            black_box(obj.sdf_grid().eval_with_gradient(&points[i]))
        })
    });
}

fn obb(c: &mut Criterion) {
    // A sphere with 50 stacks × 100 segments: 9 900 faces.
    let part = sphere("ball", Point3::origin(), 0.1, 50, 100);
    assert!(part.faces.len() >= 9_800);
    c.bench_function("obb_fit_10k_face_part", |b| b.iter(|| black_box(fit_obb(&part.vertices))));
}

fn load_prepare(c: &mut Criterion) {
    // A sphere with 224 stacks × 224 segments: ~100k faces, written as OBJ.
    let ball = sphere("ball", Point3::origin(), 0.1, 224, 224);
    assert!(ball.faces.len() >= 99_000);
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("ball.obj");
    std::fs::write(&path, examples::to_obj(&ball)).expect("write OBJ");
    let mut group = c.benchmark_group("load_prepare");
    group.sample_size(10);
    group.bench_function("load_and_prepare_100k_faces", |b| {
        b.iter(|| {
            let obj = load_object(&path, &LoadOptions::default()).expect("loads");
            black_box(prepare(obj, &PrepareConfig::default()).expect("prepares"))
        })
    });
    group.finish();
}

criterion_group!(benches, sdf, obb, load_prepare);
criterion_main!(benches);
