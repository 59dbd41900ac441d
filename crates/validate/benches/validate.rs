//! Validation throughput on the analytic gripper scene (static checks alone, and everything
//! including the six-direction simulation). Run short:
//! `cargo bench -p dexgrasp-validate --bench validate -- --warm-up-time 1 --measurement-time 3`

use criterion::{criterion_group, criterion_main, Criterion};
use dexgrasp_validate::fixtures::holding_scene;
use dexgrasp_validate::{ValidateConfig, Validator};

fn bench_gripper(c: &mut Criterion) {
    let (object, hand, palm) = holding_scene();

    let mut static_only = ValidateConfig::default();
    static_only.sim.enabled = false;
    let validator = Validator::new(&object, hand.clone(), static_only).unwrap();
    c.bench_function("gripper_static_checks", |b| {
        b.iter(|| validator.validate(1, &palm, &[0.0; 4]))
    });

    let validator = Validator::new(&object, hand, ValidateConfig::default()).unwrap();
    c.bench_function("gripper_full_validation", |b| {
        b.iter(|| validator.validate(1, &palm, &[0.0; 4]))
    });
}

criterion_group!(benches, bench_gripper);
criterion_main!(benches);
