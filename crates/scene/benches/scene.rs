//! The tabletop stage's hot paths on the bundled mug: one drop simulated to rest, and one view
//! rendered at the D415's 1280 × 720 with its 10 000-point cloud.
//!
//! ```sh
//! cargo bench -p dexgrasp-scene --bench scene
//! ```

use criterion::{criterion_group, criterion_main, Criterion};
use dexgrasp_mesh::{examples, prepare, LoadedObject, PrepareConfig};
use dexgrasp_scene::{
    point_cloud, render, stable_poses, view_cameras, DropConfig, PosedObject, RenderConfig,
};

fn bench(c: &mut Criterion) {
    let object =
        prepare(LoadedObject::in_memory("mug", examples::mug()), &PrepareConfig::default())
            .expect("the example mug");
    let one_drop = DropConfig { drops: 1, check_s: 0.0, ..DropConfig::default() };
    let mut seed = 0;
    c.bench_function("drop/mug", |b| {
        b.iter(|| {
            seed += 1;
            stable_poses(&object, &one_drop, seed).expect("a drop")
        })
    });
    let poses = stable_poses(&object, &DropConfig { drops: 64, ..DropConfig::default() }, 0)
        .expect("stable poses");
    let posed = PosedObject::new(&object, &poses.poses[0]).expect("posed");
    let config = RenderConfig::default();
    let camera = view_cameras(&config, posed.center())[0];
    let mut group = c.benchmark_group("view");
    group.sample_size(20);
    group.bench_function("render_1280x720/mug", |b| {
        b.iter(|| render(&posed, config.table_half_extent_m, &camera))
    });
    let frame = render(&posed, config.table_half_extent_m, &camera);
    group.bench_function("cloud_10000/mug", |b| {
        b.iter(|| point_cloud(&frame, &camera, 10_000, false, 0, 0))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
