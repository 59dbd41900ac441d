//! The one-machine CLI end to end, as a user runs it: `dexgrasp inspect`, `hand`, `synth` and
//! `validate` on the bundled example objects, their outputs checked against facts known without
//! running them, and their bad-input paths (clear message, non-zero exit, no panic, nothing
//! written).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use dexgrasp_e2e::dexgrasp_binary;
use serde_json::Value;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ sits in the repository").into()
}

fn example(name: &str) -> PathBuf {
    repo().join("examples/objects").join(name).join("object.toml")
}

/// `dexgrasp synth` arguments for `inits` pinches of the example hammer's handle at `iters`
/// iterations, then `rest`.
fn hammer_handle_pinches<'a>(
    hammer: &'a Path,
    inits: &'a str,
    iters: &'a str,
    rest: &[&'a str],
) -> Vec<&'a str> {
    let mut args = vec![
        "synth",
        path(hammer),
        "--part",
        "handle",
        "--style",
        "pinch",
        "--inits",
        inits,
        "--iters",
        iters,
    ];
    args.extend_from_slice(rest);
    args
}

fn run(args: &[&str], stdin: Option<&str>) -> Output {
    let mut command = Command::new(dexgrasp_binary());
    command.args(args).stdout(Stdio::piped()).stderr(Stdio::piped());
    command.stdin(if stdin.is_some() { Stdio::piped() } else { Stdio::null() });
    let mut child = command.spawn().expect("dexgrasp runs");
    if let Some(input) = stdin {
        use std::io::Write as _;
        child.stdin.take().expect("stdin").write_all(input.as_bytes()).expect("stdin written");
    }
    child.wait_with_output().expect("dexgrasp finishes")
}

fn ok_json(args: &[&str], stdin: Option<&str>) -> Value {
    let out = run(args, stdin);
    assert!(out.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

/// A failed run: non-zero exit, no panic, and the stderr message for the caller to check.
fn failure(args: &[&str]) -> String {
    let out = run(args, None);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{args:?} should fail");
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "{args:?} should give one error line: {stderr}");
    stderr
}

fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

fn path(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}

#[test]
fn inspect_finds_the_example_parts_and_their_categories() {
    let expected = [
        ("mug", &[("body", "shaft-like"), ("handle", "l-shaped")][..]),
        ("hammer", &[("handle", "shaft-like"), ("head", "shaft-like")][..]),
        ("pan", &[("bottom", "disk-like"), ("handle", "shaft-like")][..]),
        ("pot", &[("body", "shaft-like"), ("lid", "lid-like"), ("knob", "lid-like")][..]),
    ];
    for (name, parts) in expected {
        let report = ok_json(&["inspect", path(&example(name))], None);
        assert_eq!(report["object"]["category"], name);
        assert_eq!(report["object"]["watertight"], true, "{name}");
        assert!(report["object"]["convex_pieces"].as_u64().unwrap_or(0) >= 1, "{name}");
        let found: Vec<(String, String)> = report["parts"]
            .as_array()
            .expect("parts")
            .iter()
            .map(|p| {
                (
                    p["name"].as_str().unwrap_or_default().to_owned(),
                    p["category"].as_str().unwrap_or_default().to_owned(),
                )
            })
            .collect();
        for (part, category) in parts {
            assert!(
                found.iter().any(|(n, c)| n == part && c == category),
                "{name}: expected {part} {category}, found {found:?}"
            );
        }
    }
    // The hammer's handle is the 30 cm × 3 cm × 2.2 cm box the generator wrote (already within
    // the normalised size range, so the scale is 1).
    let hammer = ok_json(&["inspect", path(&example("hammer"))], None);
    assert_eq!(hammer["object"]["transform"]["scale"], 1.0);
    let handle = &hammer["parts"][0];
    let extents: Vec<f64> =
        handle["obb"]["extents"].as_array().unwrap().iter().filter_map(Value::as_f64).collect();
    for (got, want) in extents.iter().zip([0.30, 0.03, 0.022]) {
        assert!((got - want).abs() < 1e-6, "extents {extents:?}");
    }
}

#[test]
fn inspect_refuses_bad_meshes_with_a_clear_error() {
    let dir = tempfile::tempdir().expect("temp dir");
    let cases: [(&str, &[u8]); 4] = [
        ("empty.obj", b""),
        ("garbage.obj", b"this is not a mesh\n\x00\x01\x02"),
        ("nan.obj", b"v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n"),
        // Binary STL behind an .obj extension: the content decides, and it disagrees.
        ("liar.obj", &[0u8; 84]),
    ];
    for (name, bytes) in cases {
        let file = dir.path().join(name);
        std::fs::write(&file, bytes).expect("written");
        let stderr = failure(&["inspect", path(&file)]);
        assert!(stderr.contains(name), "{name}: the error should name the file: {stderr}");
    }
    let missing = dir.path().join("missing.obj");
    failure(&["inspect", path(&missing)]);
}

#[test]
fn an_object_folder_stands_for_its_manifest_and_errors_name_their_cause_once() {
    let folder = repo().join("examples/objects/mug");
    assert_eq!(
        ok_json(&["inspect", path(&folder)], None),
        ok_json(&["inspect", path(&example("mug"))], None)
    );
    let dir = tempfile::tempdir().expect("temp dir");
    let stderr = failure(&["inspect", path(dir.path())]);
    assert!(stderr.contains("object.toml"), "the hint names the manifest: {stderr}");
    // An I/O error other than "not found" (a path through a regular file) is named once, not
    // again by the printed error chain.
    let file = dir.path().join("mesh.obj");
    std::fs::write(&file, b"v 0 0 0\n").expect("written");
    let stderr = failure(&["inspect", path(&file.join("inner.obj"))]);
    assert_eq!(stderr.matches("os error").count(), 1, "{stderr}");
}

#[test]
fn hand_fk_puts_the_middle_phalanx_where_the_proximal_joint_turns_it() {
    // rh_FFJ3 turns the index proximal phalanx (45 mm long, knuckle at (33, 0, 95) mm in the
    // palm frame) about the palm's x axis; the middle phalanx's origin is at its far end:
    // (0.033, −0.045·sin 0.5, 0.095 + 0.045·cos 0.5).
    let fk = ok_json(&["hand", "fk"], Some(r#"{"joints": {"rh_FFJ3": 0.5}}"#));
    let middle = fk["bodies"]
        .as_array()
        .expect("bodies")
        .iter()
        .find(|b| b["name"] == "rh_ffmiddle")
        .expect("the index middle phalanx");
    let pos: Vec<f64> =
        middle["pos"].as_array().unwrap().iter().filter_map(Value::as_f64).collect();
    let want = [0.033, -0.045 * 0.5f64.sin(), 0.095 + 0.045 * 0.5f64.cos()];
    for (got, want) in pos.iter().zip(want) {
        assert!((got - want).abs() < 1e-9, "rh_ffmiddle at {pos:?}, expected {want:?}");
    }
    let describe = ok_json(&["hand", "describe"], None);
    assert_eq!(describe["num_joints"], 22);
    assert_eq!(describe["joints"].as_array().map(Vec::len), Some(22));

    let out = run(&["hand", "fk"], Some(r#"{"joints": {"rh_bogus": 0.5}}"#));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("rh_bogus") && stderr.contains("rh_FFJ3"), "{stderr}");
}

#[test]
fn synth_errors_name_the_problem_and_write_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out.jsonl");
    let hammer = example("hammer");
    let base = ["synth", path(&hammer), "--inits", "2", "--iters", "5", "--out", path(&out)];

    let mut args = base.to_vec();
    args.extend(["--part", "blade", "--style", "wrap"]);
    let stderr = failure(&args);
    assert!(
        stderr.contains("blade") && stderr.contains("handle") && stderr.contains("head"),
        "{stderr}"
    );

    let mut args = base.to_vec();
    args.extend(["--part", "handle", "--style", "claw"]);
    let stderr = failure(&args);
    assert!(stderr.contains("claw"), "{stderr}");
    assert!(!out.exists(), "a refused run wrote {}", out.display());

    let unwritable = dir.path().join("no/such/dir/out.jsonl");
    let stderr = failure(&[
        "synth",
        path(&hammer),
        "--part",
        "handle",
        "--style",
        "wrap",
        "--inits",
        "2",
        "--iters",
        "5",
        "--out",
        path(&unwritable),
    ]);
    assert!(stderr.contains("out.jsonl"), "{stderr}");
}

#[test]
fn a_huge_inits_count_streams_instead_of_asking_for_its_memory_up_front() {
    // 10^14 candidates would need petabytes at once; the run must start and write candidates
    // chunk by chunk (it is stopped here once it has).
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out.jsonl");
    let hammer = example("hammer");
    let args = hammer_handle_pinches(&hammer, "100000000000000", "2", &["--out", path(&out)]);
    let mut child = Command::new(dexgrasp_binary())
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("dexgrasp runs");
    let temp = dir.path().join(format!(".out.jsonl.tmp-{}", child.id()));
    let began = std::time::Instant::now();
    let written = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            let mut stderr = String::new();
            use std::io::Read as _;
            child.stderr.take().expect("stderr").read_to_string(&mut stderr).ok();
            panic!("the run ended ({status}) instead of streaming: {stderr}");
        }
        let size = std::fs::metadata(&temp).map(|m| m.len()).unwrap_or(0);
        if size > 0 || began.elapsed() > std::time::Duration::from_secs(120) {
            break size;
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    };
    child.kill().expect("stopped");
    child.wait().expect("reaped");
    assert!(written > 0, "no candidate written within two minutes");
    assert!(!out.exists(), "an unfinished run left no output in place");
}

#[test]
fn synth_is_byte_identical_across_thread_counts_and_validate_reads_its_output() {
    let dir = tempfile::tempdir().expect("temp dir");
    let hammer = example("hammer");
    let mut outputs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("t{threads}.jsonl"));
        let args = hammer_handle_pinches(
            &hammer,
            "4",
            "30",
            &["--seed", "11", "--threads", threads, "--out", path(&out)],
        );
        let result = run(&args, None);
        assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
        outputs.push(std::fs::read(&out).expect("output written"));
        // The summary counts the quick check's criteria one by one: the candidates passing
        // all three pass each one.
        let summary: Value = serde_json::from_slice(&result.stdout).expect("JSON summary");
        let quality = &summary["quick_quality"];
        assert_eq!(quality["candidates"], 4, "{summary}");
        assert_eq!(quality["pass"], summary["quick_quality_pass"], "{summary}");
        let pass = quality["pass"].as_u64().expect("a count");
        for criterion in ["tips", "penetration", "no_other_part"] {
            let n = quality[criterion].as_u64().expect("a count");
            assert!(pass <= n && n <= 4, "{criterion}: {summary}");
        }
    }
    assert_eq!(outputs[0], outputs[1], "thread count changed the output");
    let text = String::from_utf8(outputs[0].clone()).expect("UTF-8");
    let records: Vec<Value> =
        text.lines().map(|l| serde_json::from_str(l).expect("JSON line")).collect();
    assert_eq!(records.len(), 4);
    for (i, r) in records.iter().enumerate() {
        assert_eq!(r["schema"], 1);
        assert_eq!(r["part"], "handle");
        assert_eq!(r["style"], "pinch");
        assert_eq!(r["seed"], 11);
        assert_eq!(r["index"], i as u64);
        assert_eq!(r["joints"].as_object().map(|j| j.len()), Some(22));
        assert!(r["energy"]["total"].as_f64().is_some_and(f64::is_finite));
    }

    let validated = dir.path().join("validated.jsonl");
    let report = dir.path().join("report.json");
    let result = run(
        &[
            "validate",
            path(&hammer),
            "--grasps",
            path(&dir.path().join("t1.jsonl")),
            "--out",
            path(&validated),
            "--report",
            path(&report),
            "--threads",
            "1",
        ],
        None,
    );
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(stdout.contains("candidates/s on 1 thread)"), "{stdout}");
    let lines: Vec<Value> = std::fs::read_to_string(&validated)
        .expect("validated output")
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON line"))
        .collect();
    assert_eq!(lines.len(), 4);
    let mut rejected = 0;
    for line in &lines {
        let v = &line["validation"];
        let valid = v["valid"].as_bool().expect("valid flag");
        let reasons = v["reasons"].as_array().expect("reasons");
        assert_eq!(valid, reasons.is_empty(), "{v}");
        rejected += usize::from(!valid);
        assert!(v["caption"]
            .as_str()
            .is_some_and(|c| c.starts_with("Grasp the handle of the hammer")));
    }
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("JSON");
    let text = report.to_string();
    assert!(text.contains("handle") && text.contains("pinch"), "{text}");
    // Every rejected candidate is counted under at least one reason.
    assert!(rejected == 0 || text.contains("rejections") || text.contains("reasons"), "{text}");
}

#[test]
fn synth_with_validate_validates_on_the_threads_it_is_given() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("one_thread.jsonl");
    let hammer = example("hammer");
    let args = hammer_handle_pinches(
        &hammer,
        "2",
        "10",
        &["--threads", "1", "--validate", "--out", path(&out)],
    );
    let result = run(&args, None);
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    assert!(stdout.contains("candidates/s on 1 thread)"), "{stdout}");
}

#[test]
fn synth_with_validate_prints_the_report_table_as_the_readme_shows() {
    // The README's main command, with a small budget.
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("hammer_handle_wrap.jsonl");
    let report = dir.path().join("report.json");
    let hammer = example("hammer");
    let result = run(
        &[
            "synth",
            path(&hammer),
            "--part",
            "handle",
            "--style",
            "wrap",
            "--inits",
            "3",
            "--iters",
            "20",
            "--seed",
            "1",
            "--validate",
            "--report",
            path(&report),
            "--out",
            path(&out),
        ],
        None,
    );
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    assert!(stdout.contains("yield") && stdout.contains("hammer"), "no report table: {stdout}");
    assert!(stdout.contains(path(&out)), "the output path is not named: {stdout}");
    // The validation rate: "validated 3 candidates in S s (R candidates/s on T threads)".
    let rate = stdout
        .lines()
        .find_map(|l| l.strip_prefix("validated 3 candidates in "))
        .and_then(|rest| rest.split(" (").nth(1))
        .and_then(|rest| rest.split(' ').next())
        .and_then(|r| r.parse::<f64>().ok());
    assert!(rate.is_some_and(|r| r > 0.0), "no validation rate: {stdout}");
    let lines = std::fs::read_to_string(&out).expect("records written");
    assert_eq!(lines.lines().count(), 3);
    for line in lines.lines() {
        let record: Value = serde_json::from_str(line).expect("JSON line");
        assert!(record["validation"]["valid"].is_boolean(), "{record}");
        assert!(record["validation"]["pregrasp"].as_object().is_some_and(|m| m.len() == 22));
        assert!(record["validation"]["squeeze"].as_object().is_some_and(|m| m.len() == 22));
    }
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("JSON");
    assert!(report.to_string().contains("handle"), "{report}");
}

#[test]
fn validate_takes_a_configuration_file_and_refuses_a_bad_one_before_any_work() {
    let dir = tempfile::tempdir().expect("temp dir");
    let bottle = example("bottle");
    let grasps = dir.path().join("pinches.jsonl");
    let synth = [
        "synth",
        path(&bottle),
        "--part",
        "body",
        "--style",
        "pinch",
        "--inits",
        "6",
        "--seed",
        "3",
        "--out",
        path(&grasps),
    ];
    ok_json(&synth, None);
    let validate = |config: Option<&Path>, out: &Path| {
        let mut args =
            vec!["validate", path(&bottle), "--grasps", path(&grasps), "--out", path(out)];
        if let Some(config) = config {
            args.extend_from_slice(&["--config", path(config)]);
        }
        args.iter().map(|a| a.to_string()).collect::<Vec<String>>()
    };
    let simulated = |out: &Path| -> usize {
        std::fs::read_to_string(out)
            .expect("validated output")
            .lines()
            .map(|l| serde_json::from_str::<Value>(l).expect("JSON line"))
            .filter(|r| r["validation"]["gravity"].as_object().is_some_and(|g| !g.is_empty()))
            .count()
    };

    // With the defaults, bottle-body pinches pass the static checks and are simulated.
    let default_out = dir.path().join("default.jsonl");
    let out = run(&strs(&validate(None, &default_out)), None);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(simulated(&default_out) > 0, "no pinch reached the simulation");

    // A configuration that turns the simulation off is applied: nothing is simulated.
    let static_only = dir.path().join("static.json");
    std::fs::write(&static_only, r#"{"sim":{"enabled":false}}"#).expect("config written");
    let static_out = dir.path().join("static.jsonl");
    let out = run(&strs(&validate(Some(&static_only), &static_out)), None);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(simulated(&static_out), 0);
    // `synth --validate` takes the same file.
    let synth_out = dir.path().join("synth_static.jsonl");
    let mut args: Vec<&str> = synth.to_vec();
    *args.last_mut().expect("--out value") = path(&synth_out);
    args.extend_from_slice(&["--validate", "--validate-config", path(&static_only)]);
    let out = run(&args, None);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(simulated(&synth_out), 0);
    assert_eq!(
        std::fs::read_to_string(&synth_out).expect("synth output").lines().count(),
        6,
        "every candidate written, validated without the simulation"
    );

    // Bad configurations: a clear error naming the file, and no output written.
    for (name, text, expected) in [
        ("unknown.json", r#"{"sim":{"solver_iteration":32}}"#, "solver_iteration"),
        ("negative.json", r#"{"max_penetration_mm":-1}"#, "max_penetration_mm"),
        ("garbage.json", "not json", "invalid JSON validation config"),
    ] {
        let config = dir.path().join(name);
        std::fs::write(&config, text).expect("config written");
        let out = dir.path().join(format!("{name}.jsonl"));
        let stderr = failure(&strs(&validate(Some(&config), &out)));
        assert!(stderr.contains(name) && stderr.contains(expected), "{name}: {stderr}");
        assert!(!out.exists(), "{name}: output written");
    }
    let missing = dir.path().join("missing.json");
    let stderr = failure(&strs(&validate(Some(&missing), &dir.path().join("m.jsonl"))));
    assert!(stderr.contains("missing.json"), "{stderr}");
}

/// `dexgrasp bench` runs the same pipeline as `dexgrasp synth --validate` at default settings:
/// its valid grasps per row are those of `synth --validate` on the bundled manifest of the same
/// object with the same seed and initial poses, whatever the thread count, and its figures add
/// up. Bad rows fail before any work and write nothing.
#[test]
fn bench_times_the_pipeline_that_synth_with_validate_runs() {
    let dir = tempfile::tempdir().expect("temp dir");
    let figures = |threads: &str| -> Value {
        let json = dir.path().join(format!("bench_{threads}.json"));
        let args = [
            "bench",
            "--inits",
            "4",
            "--seed",
            "3",
            "--threads",
            threads,
            "--row",
            "bottle/body/pinch",
            "--row",
            "hammer/handle/wrap",
            "--json",
            path(&json),
        ];
        let out = run(&args, None);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert!(stdout.contains("validated/s") && stdout.lines().count() == 6, "{stdout}");
        serde_json::from_str(&std::fs::read_to_string(&json).expect("figures")).expect("JSON")
    };
    let two = figures("2");
    let one = figures("1");
    assert_eq!(two["threads"], 2);
    assert_eq!(one["threads"], 1);
    let rows = two["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 2);
    let mut valid_sum = 0;
    for (row, single) in rows.iter().zip(one["rows"].as_array().expect("rows")) {
        assert_eq!(row["candidates"], 4, "{row}");
        assert_eq!(row["valid"], single["valid"], "thread count changed the grasps: {row}");
        assert_eq!(row["mean_pen_mm"], single["mean_pen_mm"]);
        assert!(row["synth_s"].as_f64().is_some_and(|s| s > 0.0), "{row}");
        assert!(row["validate_s"].as_f64().is_some_and(|s| s > 0.0), "{row}");
        // Every candidate is valid or rejected for at least one reason.
        let rejected: u64 = row["rejections"]
            .as_object()
            .expect("rejections")
            .values()
            .map(|n| n.as_u64().expect("count"))
            .sum();
        assert!(rejected + row["valid"].as_u64().unwrap() >= 4, "{row}");
        valid_sum += row["valid"].as_u64().expect("valid count");
        let quick = &row["quick_quality"];
        assert_eq!(quick["candidates"], 4, "{row}");
        let pass = quick["pass"].as_u64().expect("quick pass");
        for criterion in ["tips", "penetration", "no_other_part"] {
            assert!(quick[criterion].as_u64().expect(criterion) >= pass, "{row}");
        }

        // The same row through `synth --validate` on the bundled manifest.
        let (object, part, style) = (
            row["object"].as_str().unwrap(),
            row["part"].as_str().unwrap(),
            row["style"].as_str().unwrap(),
        );
        let out = dir.path().join(format!("{object}_{part}_{style}.jsonl"));
        let manifest = example(object);
        let quick = dir.path().join("quick.jsonl");
        let synth = |rest: &[&'static str], out: &std::path::Path| -> Vec<String> {
            let args = ["synth", path(&manifest), "--part", part, "--style", style];
            let args =
                args.into_iter().chain(["--inits", "4", "--seed", "3"]).chain(rest.iter().copied());
            args.chain(["--out", path(out)]).map(str::to_owned).collect()
        };
        let validated = synth(&["--validate"], &out);
        let result = run(&validated.iter().map(String::as_str).collect::<Vec<_>>(), None);
        assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
        let pens: Vec<f64> = std::fs::read_to_string(&out)
            .expect("records")
            .lines()
            .map(|l| serde_json::from_str::<Value>(l).expect("record"))
            .filter(|r| r["validation"]["valid"] == true)
            .map(|r| r["validation"]["pen_mm"].as_f64().expect("pen_mm"))
            .collect();
        assert_eq!(row["valid"], pens.len(), "{object} {part} {style}: bench and synth --validate");
        // The quick check of the same candidates, as `synth` (without `--validate`) reports it.
        let plain = synth(&[], &quick);
        let summary = ok_json(&plain.iter().map(String::as_str).collect::<Vec<_>>(), None);
        assert_eq!(row["quick_quality"], summary["quick_quality"], "{object} {part} {style}");
        if let Some(mean) = row["mean_pen_mm"].as_f64() {
            let expected = pens.iter().sum::<f64>() / pens.len() as f64;
            assert!(
                (mean - expected).abs() < 1e-9,
                "{object} {part} {style}: {mean} vs {expected}"
            );
        }
    }
    assert!(valid_sum > 0, "no valid grasp in either row: {two}");
    assert_eq!(two["total"]["candidates"], 8);
    assert_eq!(two["total"]["valid"], valid_sum);
    let quick_sum: u64 = rows.iter().map(|r| r["quick_quality"]["pass"].as_u64().unwrap()).sum();
    assert_eq!(two["total"]["quick_quality"]["pass"], quick_sum);
    assert_eq!(two["total"]["quick_quality"]["candidates"], 8);
    let total_s = two["total"]["validate_s"].as_f64().unwrap();
    let rate = two["validated_per_s"].as_f64().unwrap();
    assert!((rate * total_s - 8.0).abs() < 1e-6, "{rate}/s over {total_s} s for 8 candidates");

    let json = dir.path().join("refused.json");
    for (row, message) in [
        ("cup/body/wrap", "no example object `cup`"),
        ("mug/lid/wrap", "has no part `lid`"),
        ("mug/body/grab", "unknown style `grab`"),
        ("mug", "expected OBJECT/PART/STYLE"),
    ] {
        let stderr = failure(&["bench", "--row", row, "--json", path(&json)]);
        assert!(stderr.contains(message), "{row}: {stderr}");
        assert!(!json.exists(), "{row}: a refused run wrote figures");
    }
    let stderr = failure(&["bench", "--inits", "0"]);
    assert!(stderr.contains("--inits must be between 1"), "{stderr}");
}

/// `dexgrasp bench --config` and `--validate-config` run the row with those configurations, as
/// `dexgrasp synth --config` does (the figures record both and the records' hash); a bad
/// configuration fails before any work and writes nothing.
#[test]
fn bench_runs_the_configurations_it_is_given() {
    let dir = tempfile::tempdir().expect("temp dir");
    let write = |name: &str, text: &str| {
        let file = dir.path().join(name);
        std::fs::write(&file, text).expect("config file");
        file
    };
    let one_step = write("one_step.json", r#"{"optim": {"iterations": 1}}"#);
    let strict = write("strict.json", r#"{"max_penetration_mm": 0.01}"#);
    let bench = |extra: &[&str]| -> Value {
        let json = dir.path().join("figures.json");
        let _ = std::fs::remove_file(&json);
        let mut args = vec!["bench", "--row", "hammer/handle/wrap", "--inits", "4"];
        args.extend_from_slice(extra);
        args.extend(["--json", path(&json)]);
        let out = run(&args, None);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_str(&std::fs::read_to_string(&json).expect("figures")).expect("JSON")
    };
    let defaults = bench(&[]);
    let stepped = bench(&["--config", path(&one_step)]);
    let strict_run = bench(&["--validate-config", path(&strict)]);
    assert_eq!(defaults["synth_config"]["optim"]["iterations"], 700);
    assert_eq!(stepped["synth_config"]["optim"]["iterations"], 1);
    assert_eq!(strict_run["validate_config"]["max_penetration_mm"], 0.01);
    // The default run keeps grasps and brings fingertips to the handle; one optimiser step
    // leaves every candidate at its initial pose, and a 0.01 mm limit rejects the valid ones.
    let (row, row_stepped, row_strict) =
        (&defaults["rows"][0], &stepped["rows"][0], &strict_run["rows"][0]);
    assert!(row["valid"].as_u64().expect("valid") > 0, "{row}");
    assert!(row["quick_quality"]["tips"].as_u64().expect("tips") > 0, "{row}");
    assert_eq!(row_stepped["quick_quality"]["tips"], 0, "{row_stepped}");
    assert_eq!(row_strict["quick_quality"], row["quick_quality"], "same candidates");
    assert_eq!(row_strict["valid"], 0, "{row_strict}");
    assert!(row_strict["rejections"]["penetration"].as_u64().is_some_and(|n| n > 0));
    // The hash is the one `dexgrasp synth --config` writes into its records.
    let records = dir.path().join("one_step.jsonl");
    let synth = run(
        &[
            "synth",
            path(&example("hammer")),
            "--part",
            "handle",
            "--style",
            "wrap",
            "--inits",
            "1",
            "--config",
            path(&one_step),
            "--out",
            path(&records),
        ],
        None,
    );
    assert!(synth.status.success(), "{}", String::from_utf8_lossy(&synth.stderr));
    let line = std::fs::read_to_string(&records).expect("records");
    let record: Value = serde_json::from_str(line.lines().next().expect("a record")).unwrap();
    assert_eq!(stepped["config_hash"], record["config_hash"]);
    assert_ne!(stepped["config_hash"], defaults["config_hash"]);

    let json = dir.path().join("refused.json");
    let unknown = write("unknown.json", r#"{"optim": {"iterations": 1, "bogus": 2}}"#);
    let negative = write("negative.json", r#"{"energy": {"w_fc": -1}}"#);
    for (flag, file, message) in [
        ("--config", &unknown, "unknown field `bogus`"),
        ("--config", &negative, "energy.w_fc"),
        ("--validate-config", &unknown, "unknown field `optim`"),
        ("--config", &dir.path().join("missing.json"), "cannot read synthesis config"),
    ] {
        let stderr = failure(&["bench", "--inits", "1", flag, path(file), "--json", path(&json)]);
        assert!(stderr.contains(message), "{flag} {}: {stderr}", file.display());
        assert!(!json.exists(), "a refused run wrote figures");
    }
}

/// `dexgrasp bench --all` runs every part that `dexgrasp inspect` lists for every bundled
/// example, in both styles, each once; it cannot be combined with `--row`.
#[test]
fn bench_all_runs_every_part_of_every_example_in_both_styles() {
    let dir = tempfile::tempdir().expect("temp dir");
    let json = dir.path().join("all.json");
    let out = run(&["bench", "--all", "--inits", "1", "--json", path(&json)], None);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let figures: Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("figures")).expect("JSON");
    let mut ran: Vec<String> = figures["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| format!("{}/{}/{}", r["object"], r["part"], r["style"]).replace('"', ""))
        .collect();
    let mut expected = Vec::new();
    let objects = std::fs::read_dir(repo().join("examples/objects")).expect("examples");
    for entry in objects {
        let name = entry.expect("entry").file_name().to_string_lossy().into_owned();
        let report = ok_json(&["inspect", path(&example(&name))], None);
        for part in report["parts"].as_array().expect("parts") {
            for style in ["wrap", "pinch"] {
                expected.push(format!("{name}/{}/{style}", part["name"].as_str().unwrap()));
            }
        }
    }
    assert!(expected.len() >= 20, "{expected:?}");
    assert_eq!(ran.len(), expected.len(), "{ran:?}");
    ran.sort();
    expected.sort();
    assert_eq!(ran, expected);
    assert_eq!(figures["total"]["candidates"], expected.len());

    let stderr = failure(&["bench", "--all", "--row", "mug/body/wrap"]);
    assert!(stderr.contains("cannot be used with"), "{stderr}");
}
