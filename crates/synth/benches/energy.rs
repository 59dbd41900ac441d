//! Hot paths of synthesis: one energy + gradient evaluation of a wrap grasp on the example mug's
//! handle (FK, all terms, pull-back), and the force QP (active set vs clarabel).
//!
//! An evaluation is timed as the optimiser makes it: along the states of a real optimisation of
//! one initial pose (the default budget's iterates, replayed in order and then from the start),
//! with the force QP re-solved on every call. The problem remembers where it last evaluated the
//! object field (its exact culls skip spheres known to be clear), so a benchmark repeating one
//! state would time a case optimisation never sees; `energy_and_gradient_wrap_cold` times the
//! other extreme, sixteen initial poses in turn, where little remembered helps (the force QP's
//! warm start too: it starts each solve where the last ended).
//!
//! `cargo bench -p dexgrasp-synth --bench energy -- --warm-up-time 1 --measurement-time 3`
//!
//! On a 2-core AMD EPYC of CPU family 26 (Zen 5): `energy_and_gradient_wrap` 8.8 µs (13.1 µs
//! with every force QP started cold, 9.5 µs before the palm's self-collision rows were skipped
//! in chunks), `_cold` 6.0 µs, `_pinch` 5.5 µs, `_tips_on_the_grid` 9.5 µs; the 7-contact QP
//! 1.93 µs cold, 0.77 µs warm (`force_qp_active_set_7_warm`), clarabel 216 µs. A 2-core EPYC of
//! family 25 ran the wrap evaluation at 26–29 µs before both, 18.7 µs after them, and 15.4 µs
//! once the fingertips' barrier queries went through neighbour lists (`_cold` 11.6 → 12.0 µs,
//! `_pinch` 10.5 → 9.8 µs, within that host's drift).
//!
//! On a host whose timings drift by more than a change moves them, count instructions instead:
//! `valgrind --tool=callgrind --toggle-collect='*GraspProblem*terms*' target/debug/dexgrasp
//! synth examples/objects/mug/object.toml --part handle --style wrap --inits 4 --threads 1
//! --out /tmp/x.jsonl` counts what the evaluations of four optimisations execute (deterministic;
//! its output must stay byte-identical for a change that claims the same values). It counted
//! 632.6 M, then 587.9 M once the barrier took one logarithm per sample and the evaluation
//! stopped allocating, then 522.1 M with the force QP warm-started (its output changes: the
//! QP's forces round differently), then 478.6 M with the self-collision rows skipped in chunks
//! (the same output), then 435.9 M with the fingertips' barrier samples kept in neighbour lists
//! between evaluations (`BarrierField::eval_near`; the same output).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dexgrasp_hand::{HandModel, Style};
use dexgrasp_mesh::{examples, prepare, LoadedObject, PrepareConfig};
use dexgrasp_synth::energy::fc::wrench_columns;
use dexgrasp_synth::energy::fc_clarabel::solve_forces_clarabel;
use dexgrasp_synth::energy::fc_qp::{solve_forces, solve_forces_warm, WarmStart};
use dexgrasp_synth::optim::{minimise, Objective, PoseState};
use dexgrasp_synth::{to_state, GraspProblem, ObjectField, SynthConfig, SynthSetup};
use nalgebra::{Point3, Vector3};

/// The objective of a run, recording every state the optimiser evaluates.
struct Recorder<'p, O> {
    inner: &'p mut O,
    states: Vec<PoseState>,
}

impl<O: Objective> Objective for Recorder<'_, O> {
    fn evaluate(&mut self, state: &PoseState, iteration: u32, grad: &mut [f64]) -> f64 {
        self.states.push(state.clone());
        self.inner.evaluate(state, iteration, grad)
    }
}

/// Times one energy + gradient evaluation (force QP re-solved) at `states` in turn, in order.
fn bench_cycle<F: ObjectField>(
    c: &mut Criterion,
    name: &str,
    problem: &mut GraspProblem<'_, F>,
    states: &[PoseState],
) {
    let mut grad = vec![0.0; states[0].dim()];
    let mut next = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            let state = &states[next % states.len()];
            next += 1;
            grad.iter_mut().for_each(|g| *g = 0.0);
            black_box(problem.terms(black_box(state), true, Some(&mut grad)))
        })
    });
}

fn bench_energy(c: &mut Criterion) {
    let loaded = LoadedObject::in_memory("mug", examples::mug());
    let object = prepare(loaded, &PrepareConfig::default()).expect("the example mug prepares");
    let hand = HandModel::builtin("shadow_right").expect("built-in hand");
    let part = object.part_index("handle").expect("the mug has a handle");
    let mut to_object = SynthConfig::default();
    to_object.energy.tips_to_part = false;
    // The defaults (fingertips measured to the part's exact surface), and the wrap with the
    // fingertips measured on the object's distance grid instead.
    for (style, config, label) in [
        (Style::Wrap, SynthConfig::default(), ""),
        (Style::Pinch, SynthConfig::default(), ""),
        (Style::Wrap, to_object, "_tips_on_the_grid"),
    ] {
        let setup = SynthSetup::new(&object, &hand, part, style, &config).expect("setup");
        let start = to_state(&setup.initial_pose(0, 3));
        let mut problem = setup.problem().expect("problem");
        let mut recorder = Recorder { inner: &mut problem, states: Vec::new() };
        minimise(start.clone(), &mut recorder, hand.joint_limits(), &config.optim);
        let states = recorder.states;
        bench_cycle(c, &format!("energy_and_gradient_{style}{label}"), &mut problem, &states);
        if label.is_empty() && style == Style::Wrap {
            // Sixteen initial poses in turn: each call starts from a pose the problem has not
            // seen for fifteen calls, centimetres away.
            let cold: Vec<PoseState> =
                (0..16).map(|index| to_state(&setup.initial_pose(0, index))).collect();
            bench_cycle(c, "energy_and_gradient_wrap_cold", &mut problem, &cold);
        }
    }
    // A 7-contact set like a wrap grasp's, around a 3 cm cylinder.
    let points: Vec<Point3<f64>> = (0..7)
        .map(|i| {
            let a = i as f64 * 0.9;
            Point3::new(0.03 * a.cos(), 0.03 * a.sin(), 0.01 * i as f64)
        })
        .collect();
    let normals: Vec<Vector3<f64>> =
        points.iter().map(|p| -Vector3::new(p.x, p.y, 0.2 * p.z).normalize()).collect();
    let (cols, n) = wrench_columns(&points, &normals, &Point3::origin());
    c.bench_function("force_qp_active_set_7", |b| {
        b.iter(|| black_box(solve_forces(black_box(&cols[..n]))))
    });
    // The same set and one whose contacts moved by about a millimetre, in turn, each solve
    // started where the last ended (as consecutive optimiser steps solve it).
    let mut moved = cols;
    for (i, column) in moved[..n].iter_mut().enumerate() {
        column.iter_mut().enumerate().for_each(|(j, x)| *x += 1e-3 * ((i + j) as f64).sin());
    }
    let mut warm = WarmStart::default();
    let mut turn = false;
    c.bench_function("force_qp_active_set_7_warm", |b| {
        b.iter(|| {
            turn = !turn;
            let columns = if turn { &moved[..n] } else { &cols[..n] };
            black_box(solve_forces_warm(black_box(columns), &mut warm))
        })
    });
    c.bench_function("force_qp_clarabel_7", |b| {
        b.iter(|| black_box(solve_forces_clarabel(black_box(&cols[..n]))))
    });
}

criterion_group!(benches, bench_energy);
criterion_main!(benches);
