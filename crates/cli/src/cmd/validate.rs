//! `dexgrasp validate`: check candidate grasps physically and write each record back with its
//! `validation` object (metrics, caption, pregrasp, squeeze), then print the report table.
//!
//! Records may come from elsewhere with only `wrist` and `joints`: their part is then taken from
//! `--part`, and their object category from the object. The output is written to a temporary
//! file beside `--out` and renamed into place, so a reader never sees half a file.

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context as _};
use dexgrasp_format::GraspRecord;
use dexgrasp_hand::HandModel;
use dexgrasp_mesh::{prepare, LoadOptions, PrepareConfig, PreparedObject};
use dexgrasp_validate::{validate_records, Report, ValidateConfig};

/// Arguments of `dexgrasp validate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The object the grasps were made for: a mesh, an object manifest (JSON/TOML) or an object
    /// folder.
    pub object: PathBuf,
    /// Candidate grasps, JSON Lines (the synth schema, or records with only `wrist` + `joints`).
    #[arg(long)]
    pub grasps: PathBuf,
    /// Output file: every record with its `validation` object added.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the report (per part and style) as JSON to this file.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Target part for records that do not name one.
    #[arg(long)]
    pub part: Option<String>,
    /// Object category used in captions (default: the manifest's, else the file stem).
    #[arg(long = "name")]
    pub name: Option<String>,
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Validation configuration, JSON (TOML when the name ends in `.toml`): any subset of the
    /// fields of `ValidateConfig`, the rest at their defaults (`docs/validation.md`). E.g.
    /// `{"sim":{"solver_iterations":32}}`, the converged solver budget recommended for grasps
    /// from elsewhere.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The grasps' wrists are in the table frame of a stable pose of this scene (a directory
    /// `dexgrasp tabletop` wrote), as a model that sees the scene's point clouds predicts them:
    /// they are mapped into the object's frame and validated, and those whose hand goes through
    /// the table are refused too (reason `table`). Records are written in the object's frame.
    #[arg(long)]
    pub tabletop: Option<PathBuf>,
    /// The stable pose of `--tabletop` the grasps were made in (its index in `poses`).
    #[arg(long, default_value_t = 0, requires = "tabletop")]
    pub pose: usize,
    /// The grasps are in the camera frame (OpenCV axes: x right, y down, z forward) of this
    /// view of the pose, rather than in its table frame.
    #[arg(long, requires = "tabletop")]
    pub view: Option<usize>,
}

/// The `--config` file's validation configuration, checked (before any other work, so a bad
/// file costs nothing), or the defaults without one. Shared with `dexgrasp synth --validate`.
pub fn config_or_default(path: Option<&Path>) -> anyhow::Result<ValidateConfig> {
    let Some(path) = path else { return Ok(ValidateConfig::default()) };
    let config: ValidateConfig = super::read_config_file(path, "validation config")?;
    config.check().with_context(|| format!("in validation config {}", path.display()))?;
    Ok(config)
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let pool = super::thread_pool(args.threads)?;
    let config = config_or_default(args.config.as_deref())?;
    let opts = LoadOptions { category: args.name.clone(), ..LoadOptions::default() };
    let object = prepare(super::load_object(&args.object, &opts)?, &PrepareConfig::default())
        .with_context(|| format!("preparing {}", args.object.display()))?;
    let hand = HandModel::builtin("shadow_right")?;
    let scene = match &args.tabletop {
        Some(dir) => Some(super::tabletop::read_scene_pose(dir, args.pose, args.view, &object)?),
        None => None,
    };
    let mut records = read_records(&args.grasps)?;
    if let Some(scene) = &scene {
        super::tabletop::to_object_frame(scene, &hand, &mut records)?;
    }
    for (line, record) in records.iter_mut().enumerate() {
        if record.part.is_empty() {
            match &args.part {
                Some(part) => record.part = part.clone(),
                None => bail!(
                    "record on line {} of {} names no part (hint: pass --part NAME)",
                    line + 1,
                    args.grasps.display()
                ),
            }
        }
        if record.object.is_empty() {
            record.object = object.category.clone();
        }
    }
    let validated = pool.install(|| {
        validate_and_write(
            &object,
            &hand,
            &mut records,
            &config,
            scene.as_ref(),
            &args.out,
            args.report.as_deref(),
        )
    })?;
    print_report(&validated, &args.out);
    Ok(())
}

/// What [`validate_and_write`] did: the report, and how many records it validated in how long.
pub struct Validated {
    /// The report table.
    pub report: Report,
    /// Records validated.
    pub records: usize,
    /// Wall-clock seconds of the validation alone (not reading or writing the records).
    pub seconds: f64,
    /// Threads it ran on (the rayon pool it was called in).
    pub threads: usize,
}

/// Validates `records` in place (and, with `scene`, refuses those whose hand goes through its
/// table), writes them to `out` (atomically) and the report to `report_path` if given. Shared
/// with `dexgrasp synth --validate`.
pub fn validate_and_write(
    object: &PreparedObject,
    hand: &HandModel,
    records: &mut [GraspRecord],
    config: &ValidateConfig,
    scene: Option<&super::tabletop::ScenePose>,
    out: &Path,
    report_path: Option<&Path>,
) -> anyhow::Result<Validated> {
    let began = Instant::now();
    let mut report = validate_records(object, hand, records, config)?;
    if let Some(scene) = scene {
        let refused = super::tabletop::judge_on_table(scene, hand, records)?;
        tracing::info!(refused, "grasps through the table refused");
        report = Report::from_records(records);
    }
    let seconds = began.elapsed().as_secs_f64();
    tracing::info!(
        records = records.len(),
        seconds,
        per_second = records.len() as f64 / seconds.max(1e-9),
        "validated"
    );
    write_records(out, records)?;
    if let Some(path) = report_path {
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(path, text)
            .with_context(|| format!("cannot write the report to {}", path.display()))?;
    }
    Ok(Validated { report, records: records.len(), seconds, threads: rayon::current_num_threads() })
}

/// Prints the report table, the validation rate and where the grasps went.
pub fn print_report(validated: &Validated, out: &Path) {
    println!("{}", validated.report);
    println!(
        "validated {} candidates in {:.2} s ({:.1} candidates/s on {} thread{})",
        validated.records,
        validated.seconds,
        validated.records as f64 / validated.seconds.max(1e-9),
        validated.threads,
        if validated.threads == 1 { "" } else { "s" }
    );
    println!(
        "validated grasps written to {} (keep records whose validation.valid is true)",
        out.display()
    );
}

pub(crate) fn read_records(path: &Path) -> anyhow::Result<Vec<GraspRecord>> {
    let file = File::open(path)
        .with_context(|| format!("cannot read grasps {} (hint: check the path)", path.display()))?;
    let mut records = Vec::new();
    for (number, line) in BufReader::new(file).lines().enumerate() {
        let line = line.with_context(|| format!("reading {}", path.display()))?;
        if line.trim().is_empty() {
            continue;
        }
        let record: GraspRecord = serde_json::from_str(&line).with_context(|| {
            format!(
                "line {} of {} is not a grasp record (hint: one JSON object per line with at \
                 least `wrist` and `joints`)",
                number + 1,
                path.display()
            )
        })?;
        records.push(record);
    }
    Ok(records)
}

/// Writes records as JSON Lines to a temporary file beside `out`, then renames it into place.
pub fn write_records(out: &Path, records: &[GraspRecord]) -> anyhow::Result<()> {
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = out.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let write = || -> anyhow::Result<()> {
        let file = File::create(&tmp).with_context(|| {
            format!(
                "cannot write output {} (hint: check that its directory exists and is writable)",
                out.display()
            )
        })?;
        let mut writer = BufWriter::new(file);
        for record in records {
            serde_json::to_writer(&mut writer, record)?;
            writer.write_all(b"\n")?;
        }
        writer.flush()?;
        writer.get_ref().sync_all()?;
        Ok(())
    };
    if let Err(err) = write() {
        let _ = std::fs::remove_file(&tmp);
        return Err(err);
    }
    std::fs::rename(&tmp, out)
        .with_context(|| format!("cannot move the output into place at {}", out.display()))
}
