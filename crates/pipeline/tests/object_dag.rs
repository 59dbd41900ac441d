//! A real object through the whole DAG in one process: the example mug, prepared, synthesized
//! and validated with tiny settings. Checks the DAG's shape, that expansion is idempotent, that
//! two runs (on one thread and on two) are byte-identical, that the yields add up, and that bad
//! input fails with a clear, correctly classified error.

mod common;

use std::sync::Arc;

use common::{mug_job, pointers, INITS, MUG_ID, SHARD, STYLES};
use dexgrasp_pipeline::synthesize::SynthesizeInput;
use dexgrasp_pipeline::{expand, local, run_job, ArtifactSet, FollowUp, JobKind};
use serde_json::json;

fn keys(jobs: &[FollowUp]) -> Vec<String> {
    jobs.iter().map(|j| j.dedupe_key.clone()).collect()
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

#[test]
fn the_mug_runs_through_the_whole_dag_deterministically() {
    let (job, inputs) = mug_job();

    // Expansion of the prepare job: one synthesis shard per part × style × shard, twice the same.
    let output = run_job(job.kind, &job.payload, &inputs).expect("the mug prepares");
    assert_eq!(output.artifacts.len(), 1);
    let first = expand(job.kind, &job.payload, &output.result, Vec::new()).unwrap();
    // Again from the JSON text a worker sends, as the coordinator expands it.
    let text = serde_json::to_vec(&output.result).unwrap();
    let again = expand(job.kind, &job.payload, text.as_slice(), Vec::new()).unwrap();
    assert_eq!(first, again, "expansion is pure, from a Value or from the text");
    let object = first.object.as_ref().expect("prepare reports its findings");
    let parts: Vec<&str> = object.parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(parts, ["body", "handle"]);
    assert!(object.parts.iter().all(|p| p.obb.is_some() && !p.category.is_empty()));
    assert!(object.info["convex_pieces"].as_u64().unwrap() >= 1);
    assert_eq!(object.transform.as_ref().unwrap()["scale"], output.result["transform"]["scale"]);
    let shards = (INITS / SHARD) as usize;
    assert_eq!(first.follow_ups.len(), parts.len() * STYLES * shards);
    let id = MUG_ID;
    assert!(keys(&first.follow_ups).contains(&format!("synthesize_part/{id}/handle/pinch/2")));
    for follow_up in &first.follow_ups {
        assert_eq!(follow_up.kind, JobKind::SynthesizePart);
        let input: SynthesizeInput = serde_json::from_value(follow_up.payload.clone()).unwrap();
        assert_eq!(input.count, u64::from(SHARD));
        assert_eq!(input.prepared, output.artifacts[0].digest);
        assert_eq!(input.config.synth.optim.iterations, 20, "the batch config reaches the jobs");
    }

    // The whole DAG, on one thread and on two: the same jobs, artifacts and grasps.
    let one = in_pool(1, || local::run_to_completion(vec![job.clone()], inputs.clone()));
    let two = in_pool(2, || local::run_to_completion(vec![job.clone()], inputs.clone()));
    assert!(one.failed.is_empty(), "{:?}", one.failed);
    let n = parts.len() * STYLES * shards;
    assert_eq!(one.completed.len(), 1 + 2 * n, "{:?}", one.completed);
    assert_eq!(one.completed[0], job.dedupe_key);
    assert!(one.completed[1..=n].iter().all(|k| k.starts_with("synthesize_part/")));
    assert!(one.completed[n + 1..].iter().all(|k| k.starts_with("validate_part/")));
    assert_eq!(one.completed, two.completed);
    assert_eq!(one.artifacts.digests(), two.artifacts.digests(), "byte-identical artifacts");
    assert_eq!(one.artifacts.digests().len(), 1 + 1 + n, "mesh, prepared object, candidates");
    let json = |run: &local::LocalRun| serde_json::to_string(&run.grasps).unwrap();
    assert_eq!(json(&one), json(&two), "byte-identical grasps");
    assert_eq!(one.yields, two.yields);
    assert_eq!(one.objects, two.objects);

    // Yields add up, whatever the valid fraction.
    assert_eq!(one.yields.len(), n);
    let candidates: u64 = one.yields.iter().map(|y| y.candidates).sum();
    let valid: u64 = one.yields.iter().map(|y| y.valid).sum();
    assert_eq!(candidates, u64::from(INITS) * (parts.len() * STYLES) as u64);
    assert_eq!(valid, one.grasps.len() as u64);
    for y in &one.yields {
        let rejected = y.candidates - y.valid;
        let reasons: u64 = y.rejections.values().sum();
        assert!(reasons >= rejected, "{y:?}");
        assert!(y.rejections.values().all(|&c| c <= rejected), "{y:?}");
    }
    for grasp in &one.grasps {
        let v = grasp.validation.as_ref().expect("stored grasps are validated");
        assert!(v.valid && v.reasons.is_empty());
        assert!(v.caption.contains("mug"), "{}", v.caption);
        assert_eq!(v.pregrasp.len(), grasp.joints.len());
        assert_eq!((grasp.object.as_str(), grasp.seed), ("mug", 7));
        assert!(!grasp.config_hash.is_empty());
    }

    // A synthesis job naming a part the object lacks fails permanently, naming the real parts.
    let mut bad: SynthesizeInput =
        serde_json::from_value(first.follow_ups[0].payload.clone()).unwrap();
    bad.part = "spout".into();
    let err =
        run_job(JobKind::SynthesizePart, &serde_json::to_value(&bad).unwrap(), &one.artifacts)
            .unwrap_err();
    assert!(!err.retryable);
    assert!(err.message.contains("spout") && err.message.contains("handle"), "{err}");
    // A corrupt prepared object is permanent too; a missing one is worth retrying.
    let mut corrupt = ArtifactSet::new();
    corrupt.insert(bad.prepared.clone(), Arc::new(b"not postcard".to_vec()));
    let payload = first.follow_ups[0].payload.clone();
    let err = run_job(JobKind::SynthesizePart, &payload, &corrupt).unwrap_err();
    assert!(!err.retryable, "{err}");
    let err = run_job(JobKind::SynthesizePart, &payload, &ArtifactSet::new()).unwrap_err();
    assert!(err.retryable, "{err}");
}

#[test]
fn garbage_mesh_bytes_are_a_permanent_error_naming_the_uploaded_file() {
    let (job, _) = mug_job();
    let garbage = b"v 0 0 0\nf 1 2 9\nthis is not a mesh\n".to_vec();
    let digest = dexgrasp_pipeline::digest_hex(&garbage);
    let mut artifacts = ArtifactSet::new();
    artifacts.insert(digest.clone(), Arc::new(garbage));
    let mut payload = job.payload.clone();
    payload["mesh"] = json!(digest);
    payload["mesh_file"] = json!("junk.obj");
    payload["name"] = json!("junk");
    let err = run_job(JobKind::PrepareObject, &payload, &artifacts).unwrap_err();
    assert!(!err.retryable, "{err}");
    assert!(err.message.contains("junk.obj") && err.message.contains("object `junk`"), "{err}");
    assert!(!err.message.contains("dexgrasp-prepare-"), "no temporary paths: {err}");
    let run = local::run_to_completion(vec![FollowUp { payload, ..job }], artifacts);
    assert_eq!(run.failed.len(), 1);
    assert!(run.completed.is_empty() && run.grasps.is_empty());
}

#[test]
fn malformed_payloads_and_configs_are_permanent_errors() {
    let (job, artifacts) = mug_job();
    for (kind, payload) in [
        (JobKind::PrepareObject, json!({"object_id": "not a uuid"})),
        (JobKind::PrepareObject, json!([1, 2, 3])),
        (JobKind::SynthesizePart, json!({"part": "handle"})),
        (JobKind::ValidatePart, json!(null)),
    ] {
        let err = run_job(kind, &payload, &artifacts).unwrap_err();
        assert!(!err.retryable, "{kind} {payload}: {err}");
        assert!(err.message.contains(&format!("malformed `{kind}` payload")), "{err}");
    }
    for (field, value) in [
        ("config", json!({"synth": {"optim": {"iters": 3}}})),
        ("styles", json!(["grab"])),
        ("shard_size", json!(0)),
    ] {
        let mut payload = job.payload.clone();
        payload["options"][field] = value;
        let err = run_job(JobKind::PrepareObject, &payload, &artifacts).unwrap_err();
        assert!(!err.retryable, "{field}: {err}");
    }
    // A mesh that was never fetched is worth retrying.
    let err = run_job(JobKind::PrepareObject, &job.payload, &ArtifactSet::new()).unwrap_err();
    assert!(err.retryable, "{err}");
}

/// A worker's report is input the coordinator must not trust: the result of a real job of each
/// kind (the mug's preparation, its first synthesis shard, that shard's validation) with every
/// value inside it replaced in turn by each hostile value, or removed, expands to effects or an
/// error, never a panic.
#[test]
fn hostile_job_results_expand_to_effects_or_errors_never_panics() {
    let (mut job, mut artifacts) = mug_job();
    let mut reports = Vec::new();
    loop {
        let output = run_job(job.kind, &job.payload, &artifacts).expect("the job runs");
        for artifact in &output.artifacts {
            artifacts.insert(artifact.digest.clone(), Arc::new(artifact.data.clone()));
        }
        let grasps = dexgrasp_pipeline::pack_grasps(&output.grasps).unwrap();
        let effects = expand(job.kind, &job.payload, &output.result, grasps.clone()).unwrap();
        reports.push((job.kind, job.payload.clone(), output.result, grasps));
        match effects.follow_ups.into_iter().next() {
            Some(next) => job = next,
            None => break,
        }
    }
    let kinds: Vec<JobKind> = reports.iter().map(|r| r.0).collect();
    assert_eq!(kinds, [JobKind::PrepareObject, JobKind::SynthesizePart, JobKind::ValidatePart]);
    let hostile = [
        serde_json::Value::Null,
        json!(-1),
        json!(1e308),
        json!(-1e308),
        json!(u64::MAX),
        json!(0.5),
        json!(""),
        json!("nan"),
        json!("x".repeat(10_000)),
        json!([]),
        json!({}),
        json!(true),
    ];
    let (mut changed, mut refused) = (0, 0);
    for (kind, payload, result, grasps) in &reports {
        for pointer in pointers(result) {
            let (parent, last) = pointer.rsplit_once('/').expect("a pointer below the root");
            let removed = {
                let mut bad = result.clone();
                let holder =
                    if parent.is_empty() { Some(&mut bad) } else { bad.pointer_mut(parent) };
                if let Some(map) = holder.and_then(|h| h.as_object_mut()) {
                    map.remove(&last.replace("~1", "/").replace("~0", "~"));
                }
                bad
            };
            let replaced = hostile.iter().map(|value| {
                let mut bad = result.clone();
                *bad.pointer_mut(&pointer).expect("the pointer resolves") = value.clone();
                bad
            });
            for bad in std::iter::once(removed).chain(replaced) {
                let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    expand(*kind, payload, &bad, grasps.clone())
                }));
                match outcome {
                    Ok(Ok(_)) => changed += 1,
                    Ok(Err(e)) => {
                        assert!(!e.message.is_empty(), "{kind} {pointer}: an empty error");
                        refused += 1;
                    }
                    Err(_) => panic!("{kind}: the result with {pointer} changed panicked: {bad}"),
                }
            }
        }
    }
    // Both outcomes occur: some values are free (a summary's counts), most are checked.
    assert!(changed > 0 && refused > 0, "{changed} expanded, {refused} refused");
    eprintln!("hostile results: {changed} expanded, {refused} refused");
}

/// Findings no preparation produces are a malformed output, before anything is recorded or any
/// synthesis job made from them.
#[test]
fn a_prepare_result_with_impossible_findings_is_a_permanent_error() {
    let (job, inputs) = mug_job();
    let output = run_job(job.kind, &job.payload, &inputs).expect("the mug prepares");
    let first = output.result["parts"][0]["name"].clone();
    let edits: [(&str, serde_json::Value); 10] = [
        ("/transform/scale", json!(-1.0)),
        ("/parts", json!([])),
        ("/parts/1/name", first),
        ("/parts/0/name", json!("a\u{0}b")),
        ("/parts/0/name", json!(" ")),
        ("/parts/0/category", json!("round")),
        ("/parts/0/obb/extents/0", json!(-0.1)),
        ("/parts/0/obb/axes/0", json!([2.0, 0.0, 0.0])),
        ("/parts/0/principal_direction", json!([0.0, 0.0, 0.0])),
        ("/parts/0/area", json!(-1.0)),
    ];
    for (pointer, value) in edits {
        let mut bad = output.result.clone();
        *bad.pointer_mut(pointer).expect("the pointer resolves") = value;
        let err = expand(job.kind, &job.payload, &bad, Vec::new()).unwrap_err();
        assert!(!err.retryable, "{pointer}: {err}");
        assert!(err.message.starts_with("malformed `prepare_object` output: "), "{pointer}: {err}");
    }
}
