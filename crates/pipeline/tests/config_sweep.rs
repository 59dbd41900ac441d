//! Hostile pipeline configurations. A batch's `options.config` comes from the operator who
//! submits it and is copied into every job the batch makes, so it is input like any other: every
//! value of the resolved configuration, replaced in turn by each hostile value (and every
//! section given an unknown key), is either refused by [`PipelineConfig::from_json`], as upload
//! refuses it, with a message, or runs the stage it configures on the example mug to an output
//! or a clear error, never a panic. An output is one the coordinator accepts, and every grasp it
//! records has finite numbers (a non-finite one has no JSON form, so the record could be stored
//! but never served).
//!
//! The runs use the tiny settings of `object_dag.rs`; `DEXGRASP_CONFIG_SWEEP_RUNS=N` runs at most
//! N of each section's accepted configurations (a seeded choice), default all, and
//! `DEXGRASP_CONFIG_SWEEP_ONLY=/prepare` only those whose mutation starts so; a run longer than
//! 5 s is named on stderr.

mod common;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Arc;

use common::{mug_job, pointers, tiny_config};
use dexgrasp_format::GraspRecord;
use dexgrasp_pipeline::{expand, run_job, ArtifactSet, FollowUp, JobKind, PipelineConfig};
use serde_json::{json, Value};

fn hostile_values() -> Vec<Value> {
    vec![
        Value::Null,
        json!(-1),
        json!(0),
        json!(-0.0),
        json!(1e-300),
        json!(1e300),
        json!(-1e300),
        json!(u64::MAX),
        json!(i64::MIN),
        json!(0.5),
        json!(3),
        json!(1e6),
        json!(4096),
        json!(""),
        json!("x"),
        json!([]),
        json!({}),
        json!(true),
    ]
}

/// The jobs of the mug's first synthesis shard, run once with the tiny settings.
#[derive(Clone)]
struct Base {
    artifacts: ArtifactSet,
    prepare: FollowUp,
    synthesize: FollowUp,
    validate: FollowUp,
}

fn run(job: &FollowUp, artifacts: &mut ArtifactSet) -> Vec<FollowUp> {
    let output = run_job(job.kind, &job.payload, artifacts).expect("the job runs");
    for artifact in &output.artifacts {
        artifacts.insert(artifact.digest.clone(), Arc::new(artifact.data.clone()));
    }
    let grasps = dexgrasp_pipeline::pack_grasps(&output.grasps).unwrap();
    expand(job.kind, &job.payload, &output.result, grasps).expect("the output expands").follow_ups
}

fn base() -> Base {
    let (prepare, mut artifacts) = mug_job();
    let synthesize = run(&prepare, &mut artifacts).swap_remove(0);
    let validate = run(&synthesize, &mut artifacts).swap_remove(0);
    assert_eq!((synthesize.kind, validate.kind), (JobKind::SynthesizePart, JobKind::ValidatePart));
    Base { artifacts, prepare, synthesize, validate }
}

/// The first non-finite number of a grasp record, by field.
fn non_finite(record: &GraspRecord) -> Option<String> {
    let mut numbers: Vec<(String, f64)> = Vec::new();
    let wrist = &record.wrist;
    numbers.extend(wrist.translation.iter().map(|v| ("wrist.translation".to_owned(), *v)));
    numbers.extend(wrist.quat_wxyz.iter().map(|v| ("wrist.quat_wxyz".to_owned(), *v)));
    numbers.extend(record.joints.iter().map(|(k, v)| (format!("joints.{k}"), *v)));
    numbers.extend(record.energy.iter().map(|(k, v)| (format!("energy.{k}"), *v)));
    if let Some(t) = &record.object_transform {
        numbers.push(("object_transform.scale".to_owned(), t.scale));
        numbers.extend(t.translation.iter().map(|v| ("object_transform.translation".into(), *v)));
    }
    if let Some(v) = &record.validation {
        numbers.extend(
            [("pen_mm", v.pen_mm), ("spen_mm", v.spen_mm), ("q1", v.q1)]
                .map(|(k, x)| (format!("validation.{k}"), x)),
        );
        for (direction, g) in &v.gravity {
            numbers
                .push((format!("validation.gravity.{direction}.translation_mm"), g.translation_mm));
            numbers.push((format!("validation.gravity.{direction}.rotation_deg"), g.rotation_deg));
        }
        numbers.extend(v.pregrasp.iter().map(|(k, x)| (format!("validation.pregrasp.{k}"), *x)));
        numbers.extend(v.squeeze.iter().map(|(k, x)| (format!("validation.squeeze.{k}"), *x)));
    }
    numbers.into_iter().find(|(_, v)| !v.is_finite()).map(|(k, v)| format!("{k} = {v}"))
}

/// Runs `job` with `config` in place of its configuration (where the prepare job keeps it in
/// its options, the others at the top of the payload) and, for a synthesis, the validation of
/// its candidates. `Err` is a finding: a panic, an output the coordinator refuses, or a grasp
/// with a non-finite number.
fn run_with_config(
    base: &Base,
    job: &FollowUp,
    config: &Value,
    then_validate: bool,
) -> Result<&'static str, String> {
    let mut payload = job.payload.clone();
    match job.kind {
        JobKind::PrepareObject => payload["options"]["config"] = config.clone(),
        _ => payload["config"] = config.clone(),
    }
    let mut artifacts = base.artifacts.clone();
    let outcome = catch_unwind(AssertUnwindSafe(|| run_job(job.kind, &payload, &artifacts)))
        .map_err(|panic| {
            let message = panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("a panic without a message");
            format!("{} panicked: {message}", job.kind)
        })?;
    let output = match outcome {
        Ok(output) => output,
        Err(e) if e.message.trim().is_empty() => {
            return Err(format!("{}: an empty error", job.kind))
        }
        Err(_) => return Ok("a job error"),
    };
    if let Some((index, what)) =
        output.grasps.iter().enumerate().find_map(|(i, g)| non_finite(g).map(|w| (i, w)))
    {
        return Err(format!("{} recorded grasp {index} with {what}", job.kind));
    }
    let grasps = dexgrasp_pipeline::pack_grasps(&output.grasps)
        .map_err(|e| format!("{}: grasps not packable: {e}", job.kind))?;
    let effects = expand(job.kind, &payload, &output.result, grasps)
        .map_err(|e| format!("{}: the coordinator refuses its output: {e}", job.kind))?;
    if !then_validate {
        return Ok("an output");
    }
    for artifact in output.artifacts {
        artifacts.insert(artifact.digest, Arc::new(artifact.data));
    }
    let validate = effects
        .follow_ups
        .into_iter()
        .find(|f| f.kind == JobKind::ValidatePart)
        .ok_or_else(|| format!("{}: no validation follows", job.kind))?;
    let with_candidates = Base { artifacts, ..base.clone() };
    run_with_config(&with_candidates, &validate, config, false)
}

/// SplitMix64: a seeded choice of runs without a dependency.
fn split_mix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[test]
fn hostile_configurations_are_refused_or_run_to_an_output_or_a_clear_error() {
    let base = base();
    let resolved =
        serde_json::to_value(PipelineConfig::from_json(&tiny_config()).unwrap()).unwrap();

    // Every mutation: each value replaced by each hostile value, each section given an unknown
    // key; each with the name of the setting a refusal must name.
    let mut mutations: Vec<(String, String, Value)> = Vec::new();
    for pointer in pointers(&resolved) {
        let target = resolved.pointer(&pointer).expect("the pointer resolves");
        if target.is_object() {
            let mut bad = resolved.clone();
            bad.pointer_mut(&pointer).unwrap()["no_such_setting"] = json!(1);
            mutations.push((format!("{pointer}/no_such_setting"), "no_such_setting".into(), bad));
        }
        let name = pointer.rsplit('/').next().unwrap_or_default().to_owned();
        for value in hostile_values() {
            let mut bad = resolved.clone();
            *bad.pointer_mut(&pointer).unwrap() = value.clone();
            mutations.push((format!("{pointer} = {value}"), name.clone(), bad));
        }
    }

    let (mut refused, mut accepted, mut unnamed) = (0usize, Vec::new(), Vec::new());
    for (what, name, bad) in mutations {
        match catch_unwind(AssertUnwindSafe(|| PipelineConfig::from_json(&bad))) {
            Err(_) => panic!("{what}: reading the configuration panicked"),
            Ok(Err(e)) => {
                assert!(!e.retryable && !e.message.trim().is_empty(), "{what}: {e}");
                if !e.message.contains(&name) {
                    unnamed.push(format!("{what}: {e}"));
                }
                // A hostile number is shown so that one can read it (1e300, not 301 digits).
                let longest_digits =
                    e.message.split(|c: char| !c.is_ascii_digit()).map(str::len).max().unwrap_or(0);
                assert!(longest_digits <= 24, "{what}: a number of {longest_digits} digits: {e}");
                refused += 1;
            }
            Ok(Ok(config)) => {
                if what.ends_with("no_such_setting") {
                    panic!("{what}: an unknown setting was accepted");
                }
                accepted.push((what, serde_json::to_value(config).unwrap()));
            }
        }
    }
    assert!(refused > 0 && !accepted.is_empty(), "{refused} refused, {} accepted", accepted.len());
    assert!(unnamed.is_empty(), "refusals that do not name the setting:\n{}", unnamed.join("\n"));

    // A seeded choice of at most N accepted configurations of each section, when asked for.
    let runs = std::env::var("DEXGRASP_CONFIG_SWEEP_RUNS")
        .ok()
        .map(|n| n.parse::<usize>().expect("DEXGRASP_CONFIG_SWEEP_RUNS is a count"));
    let section_of = |what: &str| {
        what.trim_start_matches('/').split(['/', ' ']).next().unwrap_or_default().to_owned()
    };
    if let Some(n) = runs {
        let mut by_section = std::collections::BTreeMap::<String, Vec<(String, Value)>>::new();
        for (what, config) in accepted.drain(..) {
            by_section.entry(section_of(&what)).or_default().push((what, config));
        }
        let mut state = 0x00c0_ff1e;
        for (_, mut these) in by_section {
            while these.len() > n {
                let at = (split_mix(&mut state) % these.len() as u64) as usize;
                these.swap_remove(at);
            }
            accepted.extend(these);
        }
        accepted.sort_by(|a, b| a.0.cmp(&b.0));
    }

    let mut outcomes = std::collections::BTreeMap::<&str, usize>::new();
    let mut findings = Vec::new();
    let only = std::env::var("DEXGRASP_CONFIG_SWEEP_ONLY").unwrap_or_default();
    for (what, config) in accepted.iter().filter(|(what, _)| what.starts_with(&only)) {
        let started = std::time::Instant::now();
        let result = match section_of(what).as_str() {
            "prepare" | "hand" => run_with_config(&base, &base.prepare, config, false),
            "synth" => run_with_config(&base, &base.synthesize, config, true),
            "validate" => run_with_config(&base, &base.validate, config, false),
            other => panic!("{what}: a configuration section this sweep does not know: {other}"),
        };
        if started.elapsed() > std::time::Duration::from_secs(5) {
            eprintln!("{what}: {:.1?}", started.elapsed());
        }
        match result {
            Ok(outcome) => *outcomes.entry(outcome).or_default() += 1,
            Err(finding) => findings.push(format!("{what}: {finding}")),
        }
    }
    eprintln!(
        "hostile configurations: {refused} refused, {} run: {outcomes:?}, {} findings",
        accepted.len(),
        findings.len()
    );
    assert!(findings.is_empty(), "{}", findings.join("\n"));
}
