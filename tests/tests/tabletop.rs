//! `dexgrasp tabletop` end to end on the bundled mug, as a user runs it: grasps from
//! `dexgrasp synth`, stable poses, table-safe grasps per pose, renders and clouds on disk, the
//! same output whatever the thread count, and its bad-input paths (clear message, non-zero exit,
//! nothing written, an existing directory left alone).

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

/// A small render (320 × 180, the default's field of view) so the suite stays fast.
const SMALL: &str =
    r#"{"render":{"width":320,"height":180,"fx":231.25,"fy":231.25,"cx":160,"cy":90}}"#;

fn png_size(path: &Path) -> (u32, u32, png::BitDepth) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let reader = decoder.read_info().unwrap();
    let info = reader.info();
    (info.width, info.height, info.bit_depth)
}

#[test]
fn tabletop_writes_poses_safe_grasps_renders_and_clouds_the_same_on_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = dir.path().join("grasps.jsonl");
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
