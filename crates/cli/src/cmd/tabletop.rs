//! `dexgrasp tabletop`: an object's stable poses on a table, which of its grasps each pose
//! leaves clear of the table, and single-view RGB-D renders with point clouds of every pose.
//!
//! Everything is written into a new directory (`--out`), built beside it under a temporary name
//! and renamed into place once complete, so an existing directory is never overwritten and a
//! reader never sees half a scene. `docs/tabletop.md` describes the files.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context as _};
use dexgrasp_format::GraspRecord;
use dexgrasp_hand::nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use dexgrasp_hand::{HandModel, HandPose};
use dexgrasp_mesh::{prepare, LoadOptions, PrepareConfig, PreparedObject};
use dexgrasp_scene::{
    add_depth_noise, point_cloud, render, stable_poses, table_safe, view_cameras, write_depth_png,
    write_label_png, write_ply, write_rgb_png, PosedObject, StablePose, StablePoses,
    TabletopConfig, LABEL_BACKGROUND, LABEL_TABLE,
};
use dexgrasp_validate::{record_pose, HandSpec};
use serde_json::{json, Value};

/// Arguments of `dexgrasp tabletop`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The object: a mesh, an object manifest (JSON/TOML) or an object folder.
    pub object: PathBuf,
    /// Output directory; must not exist yet.
    #[arg(long)]
    pub out: PathBuf,
    /// Grasps of the object (JSON Lines, as `dexgrasp synth` / `validate` write them): each
    /// pose lists the ones that stay clear of the table.
    #[arg(long)]
    pub grasps: Option<PathBuf>,
    /// Drops from random orientations (default 1000).
    #[arg(long)]
    pub drops: Option<u32>,
    /// Views per stable pose (default 8).
    #[arg(long)]
    pub views: Option<u32>,
    /// Points per view's cloud (default 10 000).
    #[arg(long)]
    pub points: Option<u32>,
    /// Render only this many most probable poses (default: all).
    #[arg(long)]
    pub max_poses: Option<usize>,
    /// Find the stable poses (and table-safe grasps) without rendering.
    #[arg(long)]
    pub no_render: bool,
    /// Seed of the drops and of the clouds' sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Tabletop configuration, JSON (TOML when the name ends in `.toml`): any subset of the
    /// fields of `TabletopConfig` (`docs/tabletop.md`); the flags above override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Object category (default: the manifest's, else the file stem).
    #[arg(long = "name")]
    pub name: Option<String>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut config: TabletopConfig = match &args.config {
        Some(path) => super::read_config_file(path, "tabletop config")?,
        None => TabletopConfig::default(),
    };
    if let Some(drops) = args.drops {
        config.drops.drops = drops;
    }
    if let Some(views) = args.views {
        config.render.views = views;
    }
    if let Some(points) = args.points {
        config.render.points = points;
    }
    config.validate()?;
    if args.out.exists() {
        bail!(
            "{} already exists (hint: remove it or pass another --out; a scene is never written \
             over an existing one)",
            args.out.display()
        );
    }
    let pool = super::thread_pool(args.threads)?;
    let opts = LoadOptions { category: args.name.clone(), ..LoadOptions::default() };
    let object = prepare(super::load_object(&args.object, &opts)?, &PrepareConfig::default())
        .with_context(|| format!("preparing {}", args.object.display()))?;
    let hand = HandModel::builtin("shadow_right")?;
    let grasps = match &args.grasps {
        Some(path) => read_grasps(path, &hand, &object)?,
        None => Vec::new(),
    };

    let began = Instant::now();
    let found = pool.install(|| stable_poses(&object, &config.drops, args.seed))?;
    let drop_seconds = began.elapsed().as_secs_f64();
    if found.poses.is_empty() {
        bail!(
            "no stable pose: of {} drops {} settled, {} were still moving after {} s, {} fell off \
             the table, {} ended in poses that tipped over (hint: raise drops.settle_s or drops)",
            found.counts.drops,
            found.counts.settled,
            found.counts.unsettled,
            config.drops.settle_s,
            found.counts.fell,
            found.counts.unstable
        );
    }

    let name = args.out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let staging = args.out.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::create_dir_all(&staging)
        .with_context(|| format!("cannot create {} (hint: check the path)", staging.display()))?;
    let written =
        pool.install(|| write_scene(&staging, &object, &hand, &grasps, &found, &config, &args));
    let (summary, frames) = match written {
        Ok(done) => done,
        Err(err) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(err);
        }
    };
    if let Err(err) = std::fs::rename(&staging, &args.out) {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(err)
            .with_context(|| format!("cannot move the scene to {}", args.out.display()));
    }
    let seconds = began.elapsed().as_secs_f64();
    let c = found.counts;
    eprintln!(
        "{} stable poses from {} drops ({} settled, {} unsettled, {} fell, {} unstable) in {:.1} s \
         ({:.0} drops/s); {} view{} rendered; {:.1} s in all; wrote {}",
        found.poses.len(),
        c.drops,
        c.settled,
        c.unsettled,
        c.fell,
        c.unstable,
        drop_seconds,
        f64::from(c.drops) / drop_seconds.max(1e-9),
        frames,
        if frames == 1 { "" } else { "s" },
        seconds,
        args.out.join("tabletop.json").display()
    );
    for pose in summary["poses"].as_array().into_iter().flatten() {
        eprintln!(
            "  pose {}: probability {:.3}, down {}{}",
            pose["index"],
            pose["probability"].as_f64().unwrap_or(0.0),
            pose["down_in_object"],
            match pose.get("table_safe_grasps").and_then(Value::as_array) {
                Some(safe) => format!(", {} of {} grasps table-safe", safe.len(), grasps.len()),
                None => String::new(),
            }
        );
    }
    Ok(())
}

/// Reads grasp records and their hand poses. A record that names the transform of the object it
/// was made for must name this object's: its wrist is in that object's frame.
fn read_grasps(
    path: &Path,
    hand: &HandModel,
    object: &PreparedObject,
) -> anyhow::Result<Vec<HandPose>> {
    let records = super::validate::read_records(path)?;
    let spec = HandSpec::from_model(hand)?;
    records
        .iter()
        .enumerate()
        .map(|(i, record)| {
            let line = || format!("record on line {} of {}", i + 1, path.display());
            if let Some(theirs) = &record.object_transform {
                if !same_transform(theirs.scale, &theirs.translation, object) {
                    bail!(
                        "{} was made for an object normalised by scale {} and translation {:?}, \
                         this one by scale {} and translation {:?} (hint: pass the object the \
                         grasps were synthesized for)",
                        line(),
                        theirs.scale,
                        theirs.translation,
                        object.transform.scale,
                        object.transform.translation.as_slice()
                    );
                }
            }
            hand_pose(&spec, record).map_err(|message| anyhow::anyhow!("{}: {message}", line()))
        })
        .collect()
}

/// Writes `tabletop.json` and every pose's renders into `dir`; returns the summary and the
/// number of views rendered.
fn write_scene(
    dir: &Path,
    object: &PreparedObject,
    hand: &HandModel,
    grasps: &[HandPose],
    found: &StablePoses,
    config: &TabletopConfig,
    args: &Args,
) -> anyhow::Result<(Value, usize)> {
    let mut labels = serde_json::Map::new();
    labels.insert(LABEL_BACKGROUND.to_string(), json!("background"));
    labels.insert(LABEL_TABLE.to_string(), json!("table"));
    for (k, part) in object.parts.iter().enumerate() {
        labels.insert((k + 2).to_string(), json!(part.name));
    }
    let rendered = if args.no_render { 0 } else { args.max_poses.unwrap_or(usize::MAX) };
    let mut frames = 0;
    let mut poses = Vec::new();
    for (index, pose) in found.poses.iter().enumerate() {
        let q = pose.rotation.quaternion();
        let mut entry = json!({
            "index": index,
            "probability": pose.probability,
            "drops": pose.drops,
            "rotation_wxyz": [q.w, q.i, q.j, q.k],
            "translation": pose.translation.as_slice(),
            "down_in_object": pose.down_in_object.as_slice(),
            "check_tilt_deg": pose.check_tilt_deg,
        });
        if args.grasps.is_some() {
            let safe: Vec<usize> = grasps
                .iter()
                .enumerate()
                .filter(|(_, g)| table_safe(hand, pose, g, config.table_clearance_m).safe)
                .map(|(i, _)| i)
                .collect();
            entry["table_safe_grasps"] = json!(safe);
        }
        if index < rendered {
            let folder = format!("pose_{index:02}");
            std::fs::create_dir_all(dir.join(&folder))
                .with_context(|| format!("creating {}", dir.join(&folder).display()))?;
            let posed = PosedObject::new(object, pose)?;
            let mut views = Vec::new();
            for (v, camera) in view_cameras(&config.render, posed.center()).iter().enumerate() {
                let mut frame = render(&posed, config.render.table_half_extent_m, camera);
                let stream = (index as u64) << 32 | v as u64;
                add_depth_noise(&mut frame, config.render.depth_noise_at_1m_m, args.seed, stream);
                let cloud = point_cloud(
                    &frame,
                    camera,
                    config.render.points as usize,
                    config.render.cloud_includes_table,
                    args.seed,
                    stream,
                );
                let file = |kind: &str| format!("{folder}/view_{v}_{kind}");
                write_rgb_png(&dir.join(file("rgb.png")), &frame)?;
                write_depth_png(&dir.join(file("depth.png")), &frame)?;
                write_label_png(&dir.join(file("label.png")), &frame)?;
                write_ply(&dir.join(file("cloud.ply")), &cloud)?;
                let c = camera.camera_in_world;
                let cq = c.rotation.quaternion();
                views.push(json!({
                    "view": v,
                    "rgb": file("rgb.png"),
                    "depth": file("depth.png"),
                    "label": file("label.png"),
                    "cloud": file("cloud.ply"),
                    "points": cloud.len(),
                    "intrinsics": camera.intrinsics,
                    "camera_in_table": {
                        "translation": c.translation.vector.as_slice(),
                        "quat_wxyz": [cq.w, cq.i, cq.j, cq.k],
                    },
                }));
                frames += 1;
            }
            entry["views"] = json!(views);
        }
        poses.push(entry);
    }
    let summary = json!({
        "schema": 1,
        "object": object.category,
        "object_transform": {
            "scale": object.transform.scale,
            "translation": object.transform.translation.as_slice(),
        },
        "seed": args.seed,
        "config": config,
        "config_hash": config.config_hash(),
        "depth_scale_m": 0.001,
        "labels": labels,
        "drops": found.counts,
        "grasps": args.grasps.as_ref().map(|p| p.display().to_string()),
        "poses": poses,
    });
    let path = dir.join("tabletop.json");
    let text = serde_json::to_string_pretty(&summary).context("serialising the summary")?;
    std::fs::write(&path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    Ok((summary, frames))
}

/// One stable pose of a scene `dexgrasp tabletop` wrote, for judging grasps given in its table
/// frame (`dexgrasp validate --tabletop DIR --pose K`).
pub(crate) struct ScenePose {
    /// The pose (object frame → table frame).
    pub pose: StablePose,
    /// The scene's `table_clearance_m`.
    pub clearance_m: f64,
    /// From the frame the grasps are given in (the table's, or a view's camera) to the table's.
    pub grasps_to_table: Isometry3<f64>,
}

/// Reads pose `index` of the scene in `dir` (its `tabletop.json`), which must have been made for
/// `object` (the same normalisation); with `view`, grasps are in that view's camera frame.
pub(crate) fn read_scene_pose(
    dir: &Path,
    index: usize,
    view: Option<usize>,
    object: &PreparedObject,
) -> anyhow::Result<ScenePose> {
    let path = if dir.is_dir() { dir.join("tabletop.json") } else { dir.to_path_buf() };
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "cannot read {} (hint: pass the directory `dexgrasp tabletop --out` wrote)",
            path.display()
        )
    })?;
    let summary: Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a tabletop summary", path.display()))?;
    let bad = |what: &str| anyhow::anyhow!("{}: {what}", path.display());
    if summary["schema"] != 1 {
        return Err(bad("not a schema-1 tabletop summary"));
    }
    let numbers = |v: &Value, n: usize| -> Option<Vec<f64>> {
        let values: Vec<f64> = v.as_array()?.iter().filter_map(Value::as_f64).collect();
        (values.len() == n && values.iter().all(|x| x.is_finite())).then_some(values)
    };
    let transform = &summary["object_transform"];
    let scale = transform["scale"].as_f64().ok_or_else(|| bad("no object_transform.scale"))?;
    let shift = numbers(&transform["translation"], 3)
        .ok_or_else(|| bad("no object_transform.translation"))?;
    if !same_transform(scale, &[shift[0], shift[1], shift[2]], object) {
        bail!(
            "{} was made for an object normalised by scale {scale} and translation {shift:?}, this \
             one by scale {} and translation {:?} (hint: pass the object the scene was made for)",
            path.display(),
            object.transform.scale,
            object.transform.translation.as_slice()
        );
    }
    let poses = summary["poses"].as_array().ok_or_else(|| bad("no poses"))?;
    let entry = poses.get(index).ok_or_else(|| {
        anyhow::anyhow!(
            "--pose {index}: {} has {} stable poses (hint: pick 0 to {})",
            path.display(),
            poses.len(),
            poses.len().saturating_sub(1)
        )
    })?;
    let q = numbers(&entry["rotation_wxyz"], 4).ok_or_else(|| bad("pose without rotation_wxyz"))?;
    let t = numbers(&entry["translation"], 3).ok_or_else(|| bad("pose without translation"))?;
    let down = numbers(&entry["down_in_object"], 3).unwrap_or_else(|| vec![0.0, 0.0, -1.0]);
    if (Quaternion::new(q[0], q[1], q[2], q[3]).norm() - 1.0).abs() > 1e-6 {
        return Err(bad("pose rotation is not a unit quaternion"));
    }
    let clearance_m = summary["config"]["table_clearance_m"].as_f64().unwrap_or(0.0);
    let grasps_to_table = match view {
        None => Isometry3::identity(),
        Some(v) => {
            let views = entry["views"].as_array().map_or(0, Vec::len);
            let camera =
                entry["views"].get(v).map(|view| &view["camera_in_table"]).ok_or_else(|| {
                    anyhow::anyhow!(
                        "--view {v}: pose {index} of {} has {views} rendered views (hint: a scene \
                     written with --no-render or --max-poses has none for some poses)",
                        path.display()
                    )
                })?;
            let t = numbers(&camera["translation"], 3)
                .ok_or_else(|| bad("view without camera_in_table.translation"))?;
            let q = numbers(&camera["quat_wxyz"], 4)
                .ok_or_else(|| bad("view without camera_in_table.quat_wxyz"))?;
            isometry(&t, &q)
        }
    };
    let pose = isometry(&t, &q);
    Ok(ScenePose {
        pose: StablePose {
            rotation: pose.rotation,
            translation: pose.translation.vector,
            down_in_object: Vector3::new(down[0], down[1], down[2]),
            probability: entry["probability"].as_f64().unwrap_or(0.0),
            drops: entry["drops"].as_u64().unwrap_or(0) as u32,
            check_tilt_deg: entry["check_tilt_deg"].as_f64().unwrap_or(0.0),
        },
        clearance_m,
        grasps_to_table,
    })
}

/// The pose of a translation and a `[w, x, y, z]` quaternion (normalised).
fn isometry(translation: &[f64], quat_wxyz: &[f64]) -> Isometry3<f64> {
    let (t, q) = (translation, quat_wxyz);
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])),
    )
}

/// A record's hand pose, the wrist and joints checked as validation checks them.
fn hand_pose(spec: &HandSpec, record: &GraspRecord) -> Result<HandPose, String> {
    record_pose(spec, record).map(|(palm, joints)| HandPose::new(palm, joints))
}

/// Whether a record's or a scene's object transform is `object`'s.
fn same_transform(scale: f64, translation: &[f64; 3], object: &PreparedObject) -> bool {
    let ours = &object.transform;
    (scale - ours.scale).abs() <= 1e-9 * ours.scale.abs()
        && translation.iter().zip(ours.translation.iter()).all(|(a, b)| (a - b).abs() <= 1e-9)
}

/// Maps every record's wrist from the frame the grasps are given in (the scene pose's table
/// frame, or a view's camera frame) into the object's frame. Records whose wrist or joints
/// validation would refuse are left as they are: validation reports them.
pub(crate) fn to_object_frame(
    scene: &ScenePose,
    hand: &HandModel,
    records: &mut [GraspRecord],
) -> anyhow::Result<()> {
    let spec = HandSpec::from_model(hand)?;
    let to_object = scene.pose.isometry().inverse() * scene.grasps_to_table;
    for record in records {
        let Ok(given) = hand_pose(&spec, record) else { continue };
        let in_object = to_object * given.palm_in_object;
        let q = in_object.rotation.quaternion();
        // One hemisphere for the quaternion (w ≥ 0), as synthesis writes them.
        let sign = if q.w < 0.0 { -1.0 } else { 1.0 };
        record.wrist.translation = in_object.translation.vector.into();
        record.wrist.quat_wxyz = [sign * q.w, sign * q.i, sign * q.j, sign * q.k];
    }
    Ok(())
}

/// Refuses (reason `table`) every validated record whose hand goes through the table of the
/// scene pose; returns how many.
pub(crate) fn judge_on_table(
    scene: &ScenePose,
    hand: &HandModel,
    records: &mut [GraspRecord],
) -> anyhow::Result<usize> {
    let spec = HandSpec::from_model(hand)?;
    let mut refused = 0;
    for record in records {
        let Ok(grasp) = hand_pose(&spec, record) else { continue };
        let Some(validation) = record.validation.as_mut() else { continue };
        if !table_safe(hand, &scene.pose, &grasp, scene.clearance_m).safe {
            validation.valid = false;
            validation.reasons.push("table".to_owned());
            refused += 1;
        }
    }
    Ok(refused)
}
