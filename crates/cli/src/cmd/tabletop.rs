//! `dexgrasp tabletop`: an object's stable poses on a table, which of its grasps each pose
//! leaves clear of the table, and single-view RGB-D renders with point clouds of every pose.
//!
//! Everything is written into a new directory (`--out`), built beside it under a temporary name
//! and renamed into place once complete, so an existing directory is never overwritten and a
//! reader never sees half a scene. `docs/tabletop.md` describes the files.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context as _};
use dexgrasp_hand::{HandModel, HandPose};
use dexgrasp_mesh::{prepare, LoadOptions, PrepareConfig, PreparedObject};
use dexgrasp_scene::{
    point_cloud, render, stable_poses, table_safe, view_cameras, write_depth_png, write_label_png,
    write_ply, write_rgb_png, PosedObject, StablePoses, TabletopConfig, LABEL_BACKGROUND,
    LABEL_TABLE,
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
    /// Render only the this many most probable poses (default: all).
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
         ({:.0} drops/s); {} views rendered; {:.1} s in all; wrote {}",
        found.poses.len(),
        c.drops,
        c.settled,
        c.unsettled,
        c.fell,
        c.unstable,
        drop_seconds,
        f64::from(c.drops) / drop_seconds.max(1e-9),
        frames,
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
    let ours = &object.transform;
    records
        .iter()
        .enumerate()
        .map(|(i, record)| {
            let line = || format!("record on line {} of {}", i + 1, path.display());
            if let Some(theirs) = &record.object_transform {
                let same_scale = (theirs.scale - ours.scale).abs() <= 1e-9 * ours.scale.abs();
                let same_shift = theirs
                    .translation
                    .iter()
                    .zip(ours.translation.iter())
                    .all(|(a, b)| (a - b).abs() <= 1e-9);
                if !(same_scale && same_shift) {
                    bail!(
                        "{} was made for an object normalised by scale {} and translation {:?},                          this one by scale {} and translation {:?} (hint: pass the object the                          grasps were synthesized for)",
                        line(),
                        theirs.scale,
                        theirs.translation,
                        ours.scale,
                        ours.translation.as_slice()
                    );
                }
            }
            let (palm, joints) =
                record_pose(&spec, record).map_err(|message| anyhow::anyhow!("{}: {message}", line()))?;
            Ok(HandPose::new(palm, joints))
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
                let frame = render(&posed, config.render.table_half_extent_m, camera);
                let stream = (index as u64) << 32 | v as u64;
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
