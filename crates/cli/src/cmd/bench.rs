//! `dexgrasp bench`: the per-part pipeline's throughput on the example objects.
//!
//! Each row (object, part, style) reads its example object from the files bundled in
//! `examples/objects` (written out from the copy built into the binary, so the command runs
//! anywhere) and prepares it once, synthesizes `--inits` candidates (initial poses `0..inits` of
//! `--seed`) and validates them, at the default settings or those of `--config` and
//! `--validate-config`, timing both stages: a row's grasps are those of `dexgrasp synth
//! examples/objects/OBJECT/object.toml --part PART --style STYLE --inits N --seed S --validate`
//! with the same configuration files, so one command measures a configuration on every part.
//! The table gives candidates per second for each stage, the candidates that pass the quick
//! quality check before validation (`quick`), the valid grasps and their mean penetration; the
//! last line sums the rows. The default rows are those of the results table in
//! `docs/validation.md`, so one command gives its speed figures on any machine; `--all` runs
//! every part of every example in both styles. The valid grasps are a function of the rows,
//! `--inits`, `--seed` and the configurations alone; the times are this machine's, and the host
//! line says which machine that is.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context as _};
use dexgrasp_hand::{HandModel, Style};
use dexgrasp_mesh::{examples, prepare, LoadOptions, PrepareConfig, PreparedObject};
use dexgrasp_synth::quality::{assess, QualityCounts};
use dexgrasp_synth::{candidate_record, synthesize, SynthConfig};
use dexgrasp_validate::{validate_records, ObjectGeometry, Report, ValidateConfig};
use rayon::prelude::*;
use serde::Serialize;

/// The rows of `docs/validation.md`'s results table.
pub const DEFAULT_ROWS: [&str; 7] = [
    "hammer/handle/wrap",
    "hammer/handle/pinch",
    "bottle/body/wrap",
    "bottle/body/pinch",
    "pan/handle/wrap",
    "mug/body/wrap",
    "mug/handle/pinch",
];

/// Most candidates one row may ask for: a benchmark that runs for days is a typo.
const MAX_INITS: u64 = 100_000;

/// Arguments of `dexgrasp bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Candidates per row (initial poses `0..N` of the seed).
    #[arg(long, default_value_t = 96)]
    pub inits: u64,
    /// Seed of every row's initial poses.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: all cores). The valid grasps do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// A row to run, as OBJECT/PART/STYLE (e.g. `mug/handle/pinch`); repeat for several.
    /// Default: the seven rows of the results table in `docs/validation.md`.
    #[arg(long = "row", conflicts_with = "all")]
    pub rows: Vec<String>,
    /// Run every part of every example object in both styles (objects by name, parts in their
    /// object's order, wrap before pinch) instead of the default rows.
    #[arg(long)]
    pub all: bool,
    /// Also write the figures as JSON to this file (with both configurations).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Synthesis configuration, as `dexgrasp synth --config` (JSON or TOML `SynthConfig`;
    /// absent fields take their defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Validation configuration, as `dexgrasp validate --config`.
    #[arg(long)]
    pub validate_config: Option<PathBuf>,
}

/// One row of the benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct RowFigures {
    pub object: String,
    pub part: String,
    pub style: String,
    pub candidates: usize,
    /// Seconds spent synthesizing the candidates (the synthesis set-up included).
    pub synth_s: f64,
    /// Seconds spent validating them (the validator's set-up included).
    pub validate_s: f64,
    pub valid: usize,
    /// The quick quality check before validation (`dexgrasp_synth::quality`), as `dexgrasp
    /// synth` reports it.
    pub quick_quality: QualityCounts,
    /// Mean penetration of the valid grasps, mm.
    pub mean_pen_mm: Option<f64>,
    /// Mean self-penetration of the valid grasps, mm.
    pub mean_spen_mm: Option<f64>,
    /// Rejection counts by reason code, as the validation report gives them.
    pub rejections: BTreeMap<String, usize>,
}

impl RowFigures {
    fn synth_rate(&self) -> f64 {
        rate(self.candidates, self.synth_s)
    }

    fn validate_rate(&self) -> f64 {
        rate(self.candidates, self.validate_s)
    }
}

/// What `--json` writes.
#[derive(Debug, Serialize)]
struct Figures<'a> {
    host: &'a str,
    threads: usize,
    inits: u64,
    seed: u64,
    /// `SynthConfig::config_hash` of `synth_config`, as the candidates' records carry it.
    config_hash: String,
    synth_config: &'a SynthConfig,
    validate_config: &'a ValidateConfig,
    rows: &'a [RowFigures],
    total: RowFigures,
    synthesized_per_s: f64,
    validated_per_s: f64,
    valid_per_s: f64,
}

fn rate(count: usize, seconds: f64) -> f64 {
    if seconds > 0.0 {
        count as f64 / seconds
    } else {
        0.0
    }
}

/// A row's object, part and style, checked against the examples before any work.
struct Row {
    object: &'static str,
    part: String,
    style: Style,
}

fn parse_row(text: &str) -> anyhow::Result<Row> {
    let fields: Vec<&str> = text.split('/').collect();
    let [object, part, style] = fields[..] else {
        bail!("--row `{text}`: expected OBJECT/PART/STYLE, e.g. `mug/handle/pinch`");
    };
    let names: Vec<&'static str> = examples::all().into_iter().map(|(name, _)| name).collect();
    let Some(object) = names.iter().copied().find(|name| *name == object) else {
        bail!("--row `{text}`: no example object `{object}` (hint: one of {})", names.join(", "));
    };
    let style: Style = style.parse().map_err(|_| {
        anyhow::anyhow!("--row `{text}`: unknown style `{style}` (hint: use `wrap` or `pinch`)")
    })?;
    Ok(Row { object, part: part.to_owned(), style })
}

/// The host's processor, from `/proc/cpuinfo` where there is one.
fn host_description() -> String {
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |key: &str| {
        info.lines()
            .find(|line| line.split(':').next().is_some_and(|k| k.trim() == key))
            .and_then(|line| line.split_once(':'))
            .map(|(_, value)| value.trim().to_owned())
    };
    match (field("model name"), field("cpu family")) {
        (Some(model), Some(family)) => format!("{model} (CPU family {family}), {cores} cores"),
        (Some(model), None) => format!("{model}, {cores} cores"),
        _ => format!("{} ({cores} cores)", std::env::consts::ARCH),
    }
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.inits == 0 || args.inits > MAX_INITS {
        bail!("--inits must be between 1 and {MAX_INITS}, not {}", args.inits);
    }
    // With `--all` the rows come from the prepared objects' parts, below.
    let texts: Vec<&str> = if args.all {
        Vec::new()
    } else if args.rows.is_empty() {
        DEFAULT_ROWS.to_vec()
    } else {
        args.rows.iter().map(String::as_str).collect()
    };
    let mut rows = texts.into_iter().map(parse_row).collect::<anyhow::Result<Vec<_>>>()?;
    let synth_config = super::synth::config_or_default(args.config.as_deref())?;
    synth_config.validate()?;
    let validate_config = super::validate::config_or_default(args.validate_config.as_deref())?;
    // Refuse an output that cannot be written before the minutes of work, not after them.
    if let Some(dir) = args.json.as_deref().and_then(|p| p.parent()) {
        if !dir.as_os_str().is_empty() && !dir.is_dir() {
            bail!("--json: no directory {} (hint: create it first)", dir.display());
        }
    }
    let pool = super::thread_pool(args.threads)?;
    let hand = HandModel::builtin("shadow_right").context("the built-in Shadow hand")?;
    // Every object prepared and every part found before the first row runs. The objects are
    // read as `dexgrasp synth` reads the bundled ones: written out as their OBJ and manifest
    // (the files in `examples/objects`, which a test keeps equal to these) and loaded back.
    let files = tempfile::tempdir().context("a temporary directory for the example objects")?;
    examples::write_examples(files.path()).context("writing the example objects")?;
    let mut names: Vec<&'static str> = if args.all {
        examples::all().into_iter().map(|(name, _)| name).collect()
    } else {
        rows.iter().map(|row| row.object).collect()
    };
    names.sort_unstable();
    names.dedup();
    let mut prepared: BTreeMap<&str, PreparedObject> = BTreeMap::new();
    for name in names {
        let manifest = files.path().join(name).join("object.toml");
        let loaded = super::load_object(&manifest, &LoadOptions::default())?;
        let object = prepare(loaded, &PrepareConfig::default())
            .with_context(|| format!("preparing the example {name}"))?;
        prepared.insert(name, object);
    }
    if args.all {
        for (&object, prepared) in &prepared {
            for part in &prepared.parts {
                for style in [Style::Wrap, Style::Pinch] {
                    rows.push(Row { object, part: part.name.clone(), style });
                }
            }
        }
    }
    let parts = rows
        .iter()
        .map(|row| {
            let object = &prepared[row.object];
            object.part_index(&row.part).with_context(|| {
                format!(
                    "the example {} has no part `{}` (hint: one of {})",
                    row.object,
                    row.part,
                    ObjectGeometry::part_list(object)
                )
            })
        })
        .collect::<anyhow::Result<Vec<usize>>>()?;
    let host = host_description();
    println!(
        "host: {host}; {} threads; {} candidates per row, seed {}; synthesis config {}{}",
        pool.current_num_threads(),
        args.inits,
        args.seed,
        synth_config.config_hash(),
        if synth_config == SynthConfig::default() { " (defaults)" } else { "" }
    );
    println!(
        "{:<8} {:<8} {:<6} {:>6} {:>8} {:>9} {:>6} {:>6} {:>7} {:>11} {:>12}",
        "object",
        "part",
        "style",
        "cands",
        "synth s",
        "synth/s",
        "quick",
        "valid",
        "pen_mm",
        "validate s",
        "validated/s"
    );
    let mut figures = Vec::new();
    let mut all_records = Vec::new();
    for (row, &part) in rows.iter().zip(&parts) {
        let object = &prepared[row.object];
        let began = Instant::now();
        let candidates = pool.install(|| {
            synthesize(object, &hand, part, row.style, 0..args.inits, args.seed, &synth_config)
        })?;
        let synth_s = began.elapsed().as_secs_f64();
        // Not timed: the quick check is a report, not a stage of the pipeline.
        let checks: Vec<_> = pool.install(|| {
            candidates.par_iter().map(|c| assess(object, &hand, part, row.style, &c.pose)).collect()
        });
        let mut records: Vec<_> = candidates
            .iter()
            .map(|c| candidate_record(object, &hand, part, row.style, args.seed, &synth_config, c))
            .collect();
        let began = Instant::now();
        let report =
            pool.install(|| validate_records(object, &hand, &mut records, &validate_config))?;
        let validate_s = began.elapsed().as_secs_f64();
        let figure = RowFigures {
            object: row.object.to_owned(),
            part: row.part.clone(),
            style: row.style.to_string(),
            candidates: records.len(),
            synth_s,
            validate_s,
            valid: report.total.valid,
            quick_quality: QualityCounts::of(&checks),
            mean_pen_mm: report.total.mean_pen_mm,
            mean_spen_mm: report.total.mean_spen_mm,
            rejections: report.total.rejections,
        };
        println!("{}", table_line(&figure));
        figures.push(figure);
        all_records.extend(records);
    }
    let summed = Report::from_records(&all_records).total;
    let total = RowFigures {
        object: "all".into(),
        part: "all".into(),
        style: "all".into(),
        candidates: summed.candidates,
        synth_s: figures.iter().map(|f| f.synth_s).sum(),
        validate_s: figures.iter().map(|f| f.validate_s).sum(),
        valid: summed.valid,
        quick_quality: figures.iter().map(|f| f.quick_quality).sum(),
        mean_pen_mm: summed.mean_pen_mm,
        mean_spen_mm: summed.mean_spen_mm,
        rejections: summed.rejections,
    };
    println!("{}", table_line(&total));
    let valid_per_s = rate(total.valid, total.validate_s);
    println!(
        "{:.1} candidates synthesized/s, {:.1} validated/s, {:.1} valid grasps per second of validation",
        total.synth_rate(),
        total.validate_rate(),
        valid_per_s
    );
    if let Some(path) = &args.json {
        let out = Figures {
            host: &host,
            threads: pool.current_num_threads(),
            inits: args.inits,
            seed: args.seed,
            config_hash: synth_config.config_hash(),
            synth_config: &synth_config,
            validate_config: &validate_config,
            rows: &figures,
            synthesized_per_s: total.synth_rate(),
            validated_per_s: total.validate_rate(),
            valid_per_s,
            total,
        };
        let text = serde_json::to_string_pretty(&out).context("the figures as JSON")?;
        std::fs::write(path, text + "\n")
            .with_context(|| format!("writing the figures to {}", path.display()))?;
    }
    Ok(())
}

fn table_line(f: &RowFigures) -> String {
    let pen = f.mean_pen_mm.map_or_else(|| "-".to_owned(), |p| format!("{p:.2}"));
    format!(
        "{:<8} {:<8} {:<6} {:>6} {:>8.2} {:>9.1} {:>6} {:>6} {:>7} {:>11.2} {:>12.1}",
        f.object,
        f.part,
        f.style,
        f.candidates,
        f.synth_s,
        f.synth_rate(),
        f.quick_quality.pass,
        f.valid,
        pen,
        f.validate_s,
        f.validate_rate()
    )
}
