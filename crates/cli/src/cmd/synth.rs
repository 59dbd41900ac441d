//! `dexgrasp synth`: synthesize candidate grasps for one part of one object with one style and
//! write them as JSON Lines (schema version 1, see `docs/formats.md`).
//!
//! The output is written to a temporary file beside `--out` and renamed into place at the end, so
//! a reader never sees a half-written file. A progress bar is drawn on stderr when it is a
//! terminal; a JSON summary (counts, rate, energy distribution, quick quality) goes to stdout.

use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context as _};
use dexgrasp_hand::{HandModel, Style};
use dexgrasp_mesh::{prepare, LoadOptions, PrepareConfig};
use dexgrasp_synth::quality::{assess, QualityCounts};
use dexgrasp_synth::{
    candidate_record, Candidate, SynthConfig, SynthError, SynthSetup, DEFAULT_INITS,
};
use rayon::prelude::*;
use serde_json::json;

/// Initial poses optimised between two progress updates / writes.
const CHUNK: u64 = 256;

/// Arguments of `dexgrasp synth`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The object: a mesh (OBJ, STL, PLY, glTF, GLB), an object manifest (JSON/TOML) or an
    /// object folder (holding `object.toml` or `object.json`).
    pub object: PathBuf,
    /// Name of the target part (see `dexgrasp inspect`).
    #[arg(long)]
    pub part: String,
    /// Grasp style: `wrap` or `pinch`.
    #[arg(long)]
    pub style: String,
    /// Number of initial poses (one candidate each).
    #[arg(long, default_value_t = DEFAULT_INITS)]
    pub inits: u64,
    /// Index of the first initial pose (for running one shard of a larger run).
    #[arg(long, default_value_t = 0)]
    pub first_index: u64,
    /// Optimiser iterations per candidate (default: the configuration's, 700).
    #[arg(long)]
    pub iters: Option<u32>,
    /// Seed of the run: with the index, it fixes each initial pose.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Synthesis configuration (JSON or TOML `SynthConfig`; absent fields take their defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Object category used in records (default: the manifest's, else the file stem).
    #[arg(long = "name")]
    pub name: Option<String>,
    /// Output file (JSON Lines, one candidate per line).
    #[arg(long)]
    pub out: PathBuf,
    /// Validate the candidates physically too: `--out` then holds every record with its
    /// `validation` object, and the report table is printed.
    #[arg(long)]
    pub validate: bool,
    /// With `--validate`: also write the report as JSON to this file.
    #[arg(long, requires = "validate")]
    pub report: Option<PathBuf>,
    /// With `--validate`: the validation configuration, as `dexgrasp validate --config`.
    #[arg(long, requires = "validate")]
    pub validate_config: Option<PathBuf>,
}

/// The synthesis configuration in `path` (JSON or TOML; absent fields take their defaults), or
/// the defaults without one. Not yet range-checked: callers adjust it, then call
/// `SynthConfig::validate`.
pub fn config_or_default(path: Option<&Path>) -> anyhow::Result<SynthConfig> {
    match path {
        Some(path) => super::read_config_file(path, "synthesis config"),
        None => Ok(SynthConfig::default()),
    }
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let style: Style = args.style.parse().map_err(|_| {
        anyhow::anyhow!("unknown style `{}` (hint: use `wrap` or `pinch`)", args.style)
    })?;
    let mut config = config_or_default(args.config.as_deref())?;
    if let Some(iters) = args.iters {
        config.optim.iterations = iters;
    }
    config.validate()?;
    let validate_config = super::validate::config_or_default(args.validate_config.as_deref())?;
    let end = args
        .first_index
        .checked_add(args.inits)
        .context("--first-index + --inits overflows (hint: use smaller values)")?;

    let opts = LoadOptions { category: args.name.clone(), ..LoadOptions::default() };
    let loaded = super::load_object(&args.object, &opts)?;
    let object = prepare(loaded, &PrepareConfig::default())
        .with_context(|| format!("preparing {}", args.object.display()))?;
    let Some(part) = object.part_index(&args.part) else {
        let names: Vec<&str> = object.parts.iter().map(|p| p.name.as_str()).collect();
        bail!(
            "unknown part `{}`; the object's parts are: {} (hint: pass one of them to --part)",
            args.part,
            names.join(", ")
        );
    };
    let hand = HandModel::builtin("shadow_right")?;
    // One pool for the synthesis and, with --validate, the validation.
    let pool = super::thread_pool(args.threads)?;

    // Open the temporary output first, so an unwritable destination fails before any work.
    let tmp_path = temp_path(&args.out);
    let file = File::create(&tmp_path).with_context(|| {
        format!(
            "cannot write output {} (hint: check that its directory exists and is writable)",
            args.out.display()
        )
    })?;
    let result = synthesize_to(&args, &config, &object, &hand, part, style, end, &pool, file);
    match result {
        Ok(summary) => {
            std::fs::rename(&tmp_path, &args.out).with_context(|| {
                format!("cannot move the output into place at {}", args.out.display())
            })?;
            if args.validate {
                // Summary on stderr so stdout carries the report table alone.
                eprintln!("{}", serde_json::to_string_pretty(&summary)?);
                let mut records = read_back(&args.out)?;
                let validated = pool.install(|| {
                    super::validate::validate_and_write(
                        &object,
                        &hand,
                        &mut records,
                        &validate_config,
                        None,
                        &args.out,
                        args.report.as_deref(),
                    )
                })?;
                super::validate::print_report(&validated, &args.out);
            } else {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            }
            Ok(())
        }
        Err(err) => {
            let _ = std::fs::remove_file(&tmp_path);
            Err(err)
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn synthesize_to(
    args: &Args,
    config: &SynthConfig,
    object: &dexgrasp_mesh::PreparedObject,
    hand: &HandModel,
    part: usize,
    style: Style,
    end: u64,
    pool: &rayon::ThreadPool,
    file: File,
) -> anyhow::Result<serde_json::Value> {
    let setup = SynthSetup::new(object, hand, part, style, config)?;
    let progress = if std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(args.inits);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} candidates ({per_sec}, eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Some(bar)
    } else {
        None
    };

    let mut out = BufWriter::new(file);
    // Room for a run of the usual size up front; a larger one grows as it goes (a huge `--inits`
    // must not ask for all of its memory before the first candidate).
    let expected = usize::try_from(args.inits).unwrap_or(usize::MAX).min(1 << 16);
    let mut energies = Vec::with_capacity(expected);
    let mut checks = Vec::with_capacity(expected);
    let mut synth_seconds = 0.0;
    let mut start = args.first_index;
    while start < end {
        let stop = end.min(start.saturating_add(CHUNK));
        let began = Instant::now();
        let chunk: Vec<Candidate> = pool.install(|| {
            (start..stop)
                .into_par_iter()
                .map(|i| setup.run_one(args.seed, i))
                .collect::<Result<Vec<Candidate>, SynthError>>()
        })?;
        synth_seconds += began.elapsed().as_secs_f64();
        let assessed: Vec<_> = pool.install(|| {
            chunk.par_iter().map(|c| assess(object, hand, part, style, &c.pose)).collect()
        });
        checks.extend(assessed);
        for candidate in &chunk {
            let record = candidate_record(object, hand, part, style, args.seed, config, candidate);
            serde_json::to_writer(&mut out, &record)?;
            out.write_all(b"\n")?;
            energies.push(candidate.energy.total);
        }
        if let Some(bar) = &progress {
            bar.inc(stop - start);
        }
        start = stop;
    }
    out.flush().context("writing the output")?;
    out.get_ref().sync_all().context("writing the output")?;
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }

    energies.sort_by(f64::total_cmp);
    let quantile = |q: f64| -> f64 {
        if energies.is_empty() {
            return f64::NAN;
        }
        energies[((energies.len() - 1) as f64 * q).round() as usize]
    };
    let count = energies.len() as u64;
    let quality = QualityCounts::of(&checks);
    Ok(json!({
        "out": args.out.display().to_string(),
        "object": object.category,
        "part": object.parts[part].name,
        "category": object.parts[part].category.as_str(),
        "style": style.as_str(),
        "seed": args.seed,
        "candidates": count,
        "iterations": config.optim.iterations,
        "threads": pool.current_num_threads(),
        "seconds": synth_seconds,
        "candidates_per_second": if synth_seconds > 0.0 { count as f64 / synth_seconds } else { 0.0 },
        "energy_total": {
            "min": quantile(0.0),
            "p10": quantile(0.1),
            "median": quantile(0.5),
            "p90": quantile(0.9),
            "max": quantile(1.0),
        },
        "quick_quality_pass": quality.pass,
        "quick_quality_fraction": if count > 0 { quality.pass as f64 / count as f64 } else { 0.0 },
        // How many meet each criterion of the quick check on its own (`dexgrasp_synth::quality`).
        "quick_quality": quality,
        "config_hash": config.config_hash(),
    }))
}

/// Reads back the candidates just written (they are the exact records on disk, so validating
/// them is the same as running `dexgrasp validate` on the file).
fn read_back(path: &Path) -> anyhow::Result<Vec<dexgrasp_format::GraspRecord>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading back {}", path.display()))?;
    text.lines()
        .filter(|line| !line.trim().is_empty())
        .map(|line| serde_json::from_str(line).context("reading back a candidate record"))
        .collect()
}

/// A temporary file beside `out` (same directory, so the final rename is atomic).
fn temp_path(out: &Path) -> PathBuf {
    let name =
        out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    out.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}
