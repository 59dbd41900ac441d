//! `dexgrasp export [filters] --out FILE`: stream `GET /v1/export` (JSON Lines) into a file.
//!
//! The download goes to `FILE.jsonl.tmp` first and is renamed when complete, so a
//! broken connection never leaves a truncated file under the requested name.

use std::io::Write as _;
use std::path::PathBuf;

use anyhow::Context as _;

use super::grasps::GraspFilterArgs;
use super::status::{send, ServerArgs};

/// Arguments of `dexgrasp export`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub filters: GraspFilterArgs,
    /// Output file (JSON Lines); `-` for stdout.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub server: ServerArgs,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    // No overall timeout: an export of millions of grasps takes as long as it takes.
    let client = args.server.client(false)?;
    let request = args
        .server
        .authorize(client.get(args.server.url("/v1/export")).query(&args.filters.query_pairs()));
    let mut response = send(request, "export")?;

    if args.out.as_os_str() == "-" {
        let stdout = std::io::stdout();
        let mut out = stdout.lock();
        response.copy_to(&mut out).context("export: the download broke off")?;
        out.flush()?;
        return Ok(());
    }

    let mut tmp_name = args.out.clone().into_os_string();
    tmp_name.push(".jsonl.tmp");
    let tmp = PathBuf::from(tmp_name);
    let file = std::fs::File::create(&tmp)
        .with_context(|| format!("export: cannot create {}", tmp.display()))?;
    let mut writer = std::io::BufWriter::new(file);
    let bytes = response.copy_to(&mut writer).context("export: the download broke off")?;
    writer.flush()?;
    drop(writer);
    std::fs::rename(&tmp, &args.out)
        .with_context(|| format!("export: cannot move the file to {}", args.out.display()))?;
    let lines = count_lines(&args.out)?;
    eprintln!("exported {lines} grasps ({bytes} bytes) to {}", args.out.display());
    Ok(())
}

fn count_lines(path: &std::path::Path) -> anyhow::Result<u64> {
    use std::io::BufRead as _;
    let file = std::fs::File::open(path)?;
    let mut count = 0;
    for line in std::io::BufReader::new(file).split(b'\n') {
        if !line?.is_empty() {
            count += 1;
        }
    }
    Ok(count)
}
