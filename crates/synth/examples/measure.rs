//! Measures synthesis on the bundled example objects: candidates per second at the default
//! budget, the quick quality fraction (`dexgrasp_synth::quality`), and the time of one energy +
//! gradient evaluation.
//!
//! `cargo run --release -p dexgrasp-synth --example measure -- [INITS] [THREADS]`

use std::time::Instant;

use dexgrasp_hand::{HandModel, Style};
use dexgrasp_mesh::{examples, prepare, LoadedObject, PrepareConfig};
use dexgrasp_synth::quality::{assess, QualityCounts};
use dexgrasp_synth::{synthesize, to_state, SynthConfig, SynthSetup};

fn main() {
    let mut args = std::env::args().skip(1);
    let inits: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(100);
    let threads: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(2);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
    let hand = HandModel::builtin("shadow_right").expect("built-in hand");
    let config = SynthConfig::default();
    let targets = [
        ("mug", "handle"),
        ("hammer", "handle"),
        ("bottle", "cap"),
        ("pan", "handle"),
        ("pot", "knob"),
    ];
    for (name, mesh) in examples::all() {
        let Some(&(_, part_name)) = targets.iter().find(|(n, _)| *n == name) else { continue };
        let loaded = LoadedObject::in_memory(name, mesh);
        let object = prepare(loaded, &PrepareConfig::default()).expect("example prepares");
        let Some(part) = object.part_index(part_name) else { continue };
        for style in [Style::Wrap, Style::Pinch] {
            let setup = SynthSetup::new(&object, &hand, part, style, &config).expect("setup");
            let state = to_state(&setup.initial_pose(0, 1));
            let mut problem = setup.problem().expect("problem");
            let mut grad = vec![0.0; state.dim()];
            let reps = 20_000;
            let began = Instant::now();
            for _ in 0..reps {
                grad.iter_mut().for_each(|g| *g = 0.0);
                std::hint::black_box(problem.terms(
                    std::hint::black_box(&state),
                    true,
                    Some(&mut grad),
                ));
            }
            let eval_us = began.elapsed().as_secs_f64() / reps as f64 * 1e6;
            let began = Instant::now();
            let candidates = pool
                .install(|| synthesize(&object, &hand, part, style, 0..inits, 0, &config))
                .expect("synthesis");
            let seconds = began.elapsed().as_secs_f64();
            let checks: Vec<_> =
                candidates.iter().map(|c| assess(&object, &hand, part, style, &c.pose)).collect();
            let counts = QualityCounts::of(&checks);
            println!(
                "{name}/{part_name} ({}) {style}: eval {eval_us:.2} us; {inits} candidates in {seconds:.2} s = {:.1}/s on {threads} threads; {counts}",
                object.parts[part].category.as_str(),
                inits as f64 / seconds
            );
        }
    }
}
