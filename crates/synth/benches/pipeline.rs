//! The whole per-part pipeline on an example part, per candidate: synthesis at the default
//! budget, and physical validation (static checks + the six-direction rapier gravity test) of
//! the synthesized candidates. Criterion reports the time of a batch of 8; divide by 8 for the
//! per-candidate time, or take 8 / time as candidates per second (single thread: the batch is
//! run inside a one-thread rayon pool so the figure is per core).
//!
//! `cargo bench -p dexgrasp-synth --bench pipeline -- --warm-up-time 1 --measurement-time 10`

use criterion::{criterion_group, criterion_main, Criterion};
use dexgrasp_hand::{HandModel, Style};
use dexgrasp_mesh::{examples, prepare, LoadedObject, PrepareConfig};
use dexgrasp_synth::{candidate_record, synthesize, SynthConfig};
use dexgrasp_validate::{validate_records, ValidateConfig};

const BATCH: u64 = 8;

fn bench_pipeline(c: &mut Criterion) {
    let loaded = LoadedObject::in_memory("hammer", examples::hammer());
    let object = prepare(loaded, &PrepareConfig::default()).expect("the example hammer prepares");
    let hand = HandModel::builtin("shadow_right").expect("built-in hand");
    let part = object.part_index("handle").expect("the hammer has a handle");
    let config = SynthConfig::default();
    let one_thread = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let mut group = c.benchmark_group("hammer_handle_wrap");
    group.sample_size(10);
    group.bench_function("synthesize_8", |b| {
        b.iter(|| {
            one_thread.install(|| {
                synthesize(&object, &hand, part, Style::Wrap, 0..BATCH, 1, &config).expect("synth")
            })
        })
    });
    let candidates =
        synthesize(&object, &hand, part, Style::Wrap, 0..BATCH, 1, &config).expect("synthesis");
    let records: Vec<_> = candidates
        .iter()
        .map(|c| candidate_record(&object, &hand, part, Style::Wrap, 1, &config, c))
        .collect();
    let validate = ValidateConfig::default();
    group.bench_function("validate_8", |b| {
        b.iter(|| {
            let mut batch = records.clone();
            one_thread.install(|| {
                validate_records(&object, &hand, &mut batch, &validate).expect("validation")
            })
        })
    });
    group.finish();
}

criterion_group!(benches, bench_pipeline);
criterion_main!(benches);
