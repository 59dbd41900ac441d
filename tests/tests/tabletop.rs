//! `dexgrasp tabletop` end to end on the bundled mug, as a user runs it: grasps from
//! `dexgrasp synth`, stable poses, table-safe grasps per pose, renders and clouds on disk, the
//! same output whatever the thread count, grasps given in a scene's table frame judged by
//! `dexgrasp validate --tabletop`, and the bad-input paths (clear message, non-zero exit, nothing
//! written, an existing directory left alone).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use dexgrasp_e2e::dexgrasp_binary;
use serde_json::Value;

fn mug() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/objects/mug/object.toml")
}

fn run(args: &[&str]) -> Output {
    Command::new(dexgrasp_binary()).args(args).stdin(Stdio::null()).output().expect("dexgrasp runs")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// Twelve wrap candidates on the mug's body (60 iterations: quick, not good), in `dir`.
fn mug_wraps(dir: &Path) -> PathBuf {
    let grasps = dir.join("grasps.jsonl");
    let out = run(&[
        "synth",
        s(&mug()),
        "--part",
        "body",
        "--style",
        "wrap",
        "--inits",
        "12",
        "--iters",
        "60",
        "--out",
        s(&grasps),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    grasps
}

fn records(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn write_jsonl(path: &Path, records: impl Iterator<Item = Value>) {
    let text: String = records.map(|r| r.to_string() + "\n").collect();
    std::fs::write(path, text).unwrap();
}

/// A JSON `wrist` moved by `by`.
fn moved(by: &nalgebra::Isometry3<f64>, wrist: &Value) -> Value {
    let palm = by * iso(&wrist["translation"], &wrist["quat_wxyz"]);
    let (q, t) = (palm.rotation.quaternion(), palm.translation.vector);
    serde_json::json!({"translation": [t.x, t.y, t.z], "quat_wxyz": [q.w, q.i, q.j, q.k]})
}

/// `dexgrasp validate OBJECT --grasps GRASPS --tabletop SCENE --pose POSE [extra] --out OUT`.
fn judge(
    object: &Path,
    grasps: &Path,
    scene: &Path,
    pose: &str,
    extra: &[&str],
    out: &Path,
) -> Output {
    let mut args = vec!["validate", s(object), "--grasps", s(grasps), "--tabletop", s(scene)];
    args.extend(["--pose", pose]);
    args.extend_from_slice(extra);
    args.extend(["--out", s(out)]);
    run(&args)
}

/// The two records' wrists agree to 1e-9.
fn assert_same_wrist(a: &Value, b: &Value, what: &str) {
    for key in ["translation", "quat_wxyz"] {
        for (x, y) in numbers(&a["wrist"][key]).iter().zip(numbers(&b["wrist"][key])) {
            assert!((x - y).abs() < 1e-9, "{what}, {key}: {x} vs {y}");
        }
    }
}

/// The pose of a JSON `translation` and `quat_wxyz` (or `rotation_wxyz`).
fn iso(translation: &Value, quat_wxyz: &Value) -> nalgebra::Isometry3<f64> {
    let (t, q) = (numbers(translation), numbers(quat_wxyz));
    nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(t[0], t[1], t[2]),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[0], q[1], q[2], q[3],
        )),
    )
}

/// A small render (320 × 180, the default's field of view) so the suite stays fast, with depth
/// noise (so that it too is checked to be the same on any thread count).
const SMALL: &str = r#"{"render":{"width":320,"height":180,"fx":231.25,"fy":231.25,"cx":160,"cy":90,
    "depth_noise_at_1m_m":0.001}}"#;

fn png_size(path: &Path) -> (u32, u32, png::BitDepth) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let reader = decoder.read_info().unwrap();
    let info = reader.info();
    (info.width, info.height, info.bit_depth)
}

#[test]
fn tabletop_writes_poses_safe_grasps_renders_and_clouds_the_same_on_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = mug_wraps(dir.path());
    let config = dir.path().join("small.json");
    std::fs::write(&config, SMALL).unwrap();

    let scene = |name: &str, threads: &str| {
        let target = dir.path().join(name);
        let out = run(&[
            "tabletop",
            s(&mug()),
            "--grasps",
            s(&grasps),
            "--drops",
            "48",
            "--views",
            "2",
            "--points",
            "400",
            "--config",
            s(&config),
            "--threads",
            threads,
            "--out",
            s(&target),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(stderr.contains("stable poses from 48 drops"), "{stderr}");
        target
    };
    let one = scene("one", "1");
    let two = scene("two", "2");
    let text = std::fs::read_to_string(one.join("tabletop.json")).unwrap();
    assert_eq!(text, std::fs::read_to_string(two.join("tabletop.json")).unwrap());

    let summary: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(summary["schema"], 1);
    assert_eq!(summary["object"], "mug");
    assert_eq!(summary["labels"]["2"], "body");
    assert_eq!(summary["labels"]["3"], "handle");
    assert_eq!(summary["drops"]["drops"], 48);
    let poses = summary["poses"].as_array().unwrap();
    assert!(!poses.is_empty());
    let total: f64 = poses.iter().map(|p| p["probability"].as_f64().unwrap()).sum();
    assert!(total > 0.5 && total <= 1.0 + 1e-9, "{total}");
    let (mut some_safe, mut some_unsafe) = (false, false);
    for pose in poses {
        let safe = pose["table_safe_grasps"].as_array().unwrap();
        assert!(safe.iter().all(|i| i.as_u64().unwrap() < 12));
        some_safe |= !safe.is_empty();
        some_unsafe |= safe.len() < 12;
        let views = pose["views"].as_array().unwrap();
        assert_eq!(views.len(), 2);
        for view in views {
            assert_eq!(view["points"], 400);
            assert_eq!(
                png_size(&one.join(view["depth"].as_str().unwrap())),
                (320, 180, png::BitDepth::Sixteen)
            );
            assert_eq!(
                png_size(&one.join(view["rgb"].as_str().unwrap())),
                (320, 180, png::BitDepth::Eight)
            );
            assert_eq!(
                png_size(&one.join(view["label"].as_str().unwrap())),
                (320, 180, png::BitDepth::Eight)
            );
            let cloud = std::fs::read(one.join(view["cloud"].as_str().unwrap())).unwrap();
            let header_end = cloud.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
            assert_eq!(cloud.len() - header_end, 400 * 16, "400 points of 16 bytes");
            for kind in ["depth", "rgb", "label", "cloud"] {
                let a = std::fs::read(one.join(view[kind].as_str().unwrap())).unwrap();
                let b = std::fs::read(two.join(view[kind].as_str().unwrap())).unwrap();
                assert!(a == b, "{kind} of {view} differs between thread counts");
            }
        }
    }
    // Grasps round the mug's body stay clear of the table in some pose and go through it in
    // another (lying on its side, the table is where some of the hands are).
    assert!(some_safe && some_unsafe, "{poses:?}");
}

#[test]
fn tabletop_refuses_bad_input_and_never_writes_over_a_directory() {
    let dir = tempfile::tempdir().unwrap();
    let existing = dir.path().join("existing");
    std::fs::create_dir(&existing).unwrap();
    std::fs::write(existing.join("keep.txt"), "mine").unwrap();
    let out = run(&["tabletop", s(&mug()), "--drops", "4", "--out", s(&existing)]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("already exists"));
    assert_eq!(std::fs::read_to_string(existing.join("keep.txt")).unwrap(), "mine");
    assert_eq!(std::fs::read_dir(&existing).unwrap().count(), 1);

    let bad_config = dir.path().join("bad.json");
    let garbage = dir.path().join("garbage.jsonl");
    std::fs::write(&garbage, "{\"wrist\": 3}\n").unwrap();
    // A grasp made for another object (here: one normalised by another scale).
    let foreign = dir.path().join("foreign.jsonl");
    std::fs::write(
        &foreign,
        r#"{"object_transform":{"scale":2.5,"translation":[0,0,0]},"wrist":{"translation":[0,0,0.2],"quat_wxyz":[1,0,0,0]},"joints":{}}"#,
    )
    .unwrap();
    let target = dir.path().join("scene");
    let mug = mug();
    for (config, extra, expected) in [
        (r#"{"drops":{"drops":0}}"#, vec![], "drops.drops"),
        (r#"{"render":{"views":0}}"#, vec![], "render.views"),
        (r#"{"render":{"colour":1}}"#, vec![], "invalid JSON tabletop config"),
        ("{}", vec!["--drops", "0"], "drops.drops"),
        ("{}", vec!["--grasps", s(&garbage)], "line 1"),
        ("{}", vec!["--grasps", s(&foreign)], "made for an object normalised by scale 2.5"),
        ("{}", vec!["--threads", "0"], "--threads"),
    ] {
        std::fs::write(&bad_config, config).unwrap();
        let mut args = vec!["tabletop", s(&mug), "--config", s(&bad_config), "--out", s(&target)];
        args.extend(extra);
        let out = run(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{config} {args:?}");
        assert!(stderr.contains(expected), "{expected}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!target.exists(), "nothing is written for {config}");
    }
    let out = run(&["tabletop", s(&dir.path().join("none.obj")), "--out", s(&target)]);
    assert!(!out.status.success() && !target.exists());
    // No staging directory is left behind either.
    let names: Vec<_> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(names.iter().all(|n| !n.to_string_lossy().contains(".tmp-")), "{names:?}");
}

#[test]
fn grasps_in_a_scenes_table_frame_are_validated_in_the_objects_and_refused_through_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = mug_wraps(dir.path());
    let scene = dir.path().join("scene");
    let config = dir.path().join("small.json");
    std::fs::write(&config, SMALL).unwrap();
    let out = run(&[
        "tabletop",
        s(&mug()),
        "--grasps",
        s(&grasps),
        "--drops",
        "48",
        "--views",
        "2",
        "--points",
        "50",
        "--config",
        s(&config),
        "--out",
        s(&scene),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(scene.join("tabletop.json")).unwrap())
            .unwrap();
    // The pose that leaves the fewest of the grasps clear of the table.
    let poses = summary["poses"].as_array().unwrap();
    let (k, pose) = poses
        .iter()
        .enumerate()
        .min_by_key(|(_, p)| p["table_safe_grasps"].as_array().unwrap().len())
        .unwrap();
    let safe: Vec<u64> =
        pose["table_safe_grasps"].as_array().unwrap().iter().map(|i| i.as_u64().unwrap()).collect();
    assert!(safe.len() < 12, "some grasp goes through the table in pose {k}: {pose}");

    // The grasps as a model that sees this pose's clouds would give them: in the table frame.
    let to_table = iso(&pose["translation"], &pose["rotation_wxyz"]);
    let originals = records(&grasps);
    let predicted = dir.path().join("predicted.jsonl");
    write_jsonl(
        &predicted,
        originals.iter().map(|record| {
            serde_json::json!({
                "part": "body",
                "wrist": moved(&to_table, &record["wrist"]),
                "joints": record["joints"],
            })
        }),
    );

    let judged = dir.path().join("judged.jsonl");
    let pose_arg = k.to_string();
    let out = judge(&mug(), &predicted, &scene, &pose_arg, &[], &judged);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // The same grasps given in the object's frame (the judged records' own wrists, so the
    // simulation sees bit-identical input) and validated without the scene.
    let converted = dir.path().join("converted.jsonl");
    write_jsonl(
        &converted,
        records(&judged).into_iter().map(|mut record| {
            record.as_object_mut().unwrap().remove("validation");
            record
        }),
    );
    let direct = dir.path().join("direct.jsonl");
    let out = run(&["validate", s(&mug()), "--grasps", s(&converted), "--out", s(&direct)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    let (direct, judged) = (records(&direct), records(&judged));
    assert_eq!(judged.len(), 12);
    for (i, ((d, j), o)) in direct.iter().zip(&judged).zip(&originals).enumerate() {
        // Back in the object's frame...
        assert_same_wrist(j, o, &format!("grasp {i}"));
        // ...judged as the grasp itself is, plus the table.
        let (dv, jv) = (&d["validation"], &j["validation"]);
        let mut reasons = dv["reasons"].as_array().unwrap().clone();
        if safe.contains(&(i as u64)) {
            assert_eq!(jv["valid"], dv["valid"], "grasp {i}");
        } else {
            reasons.push(Value::from("table"));
            assert_eq!(jv["valid"], false, "grasp {i} goes through the table");
        }
        assert_eq!(jv["reasons"].as_array().unwrap(), &reasons, "grasp {i}");
        assert_eq!(jv["pen_mm"], dv["pen_mm"], "grasp {i}");
        assert_eq!(jv["gravity"], dv["gravity"], "grasp {i}");
    }

    // The same grasps given in the camera frame of the pose's second view.
    let camera = iso(
        &pose["views"][1]["camera_in_table"]["translation"],
        &pose["views"][1]["camera_in_table"]["quat_wxyz"],
    );
    let in_camera = dir.path().join("in_camera.jsonl");
    write_jsonl(
        &in_camera,
        records(&predicted).into_iter().map(|mut record| {
            record["wrist"] = moved(&camera.inverse(), &record["wrist"]);
            record
        }),
    );
    let from_camera = dir.path().join("from_camera.jsonl");
    let out = judge(&mug(), &in_camera, &scene, &pose_arg, &["--view", "1"], &from_camera);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for (i, (c, o)) in records(&from_camera).iter().zip(&originals).enumerate() {
        assert_same_wrist(c, o, &format!("grasp {i} from the camera"));
        let through =
            c["validation"]["reasons"].as_array().unwrap().contains(&Value::from("table"));
        assert_eq!(through, !safe.contains(&(i as u64)), "grasp {i} from the camera");
    }
    let z = dir.path().join("z.jsonl");
    let out = judge(&mug(), &in_camera, &scene, &pose_arg, &["--view", "5"], &z);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("has 2 rendered views"), "{stderr}");

    // A pose the scene does not have, and a scene of another object.
    let out = judge(&mug(), &predicted, &scene, "99", &[], &dir.path().join("x.jsonl"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("--pose 99"), "{stderr}");
    let bottle =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/objects/bottle/object.toml");
    let y = dir.path().join("y.jsonl");
    let out = judge(&bottle, &predicted, &scene, "0", &["--part", "body"], &y);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("was made for an object"), "{stderr}");
    for name in ["x.jsonl", "y.jsonl", "z.jsonl"] {
        assert!(!dir.path().join(name).exists(), "{name} was written");
    }
}
