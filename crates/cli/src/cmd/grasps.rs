//! `dexgrasp grasps [filters] [--limit N]`: query grasps through the REST API and print them as
//! JSON Lines on stdout (the field names of `dexgrasp_format::GraspRecord`, plus `id`,
//! `object_id` and `batch_id`). Pages through `GET /v1/grasps` with its opaque cursor.

use std::io::Write as _;

use anyhow::Context as _;
use serde_json::Value;

use super::status::{send, ServerArgs};

/// The grasp filters shared by `grasps` and `export` (query parameters of `/v1/grasps`).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct GraspFilterArgs {
    /// Only grasps of this object (id).
    #[arg(long)]
    pub object: Option<String>,
    /// Only grasps of this batch (id).
    #[arg(long)]
    pub batch: Option<String>,
    /// Only grasps of objects of this category (e.g. `mug`).
    #[arg(long)]
    pub category: Option<String>,
    /// Only grasps of this part name (e.g. `handle`).
    #[arg(long)]
    pub part: Option<String>,
    /// Only grasps of this style (`wrap` or `pinch`).
    #[arg(long)]
    pub style: Option<String>,
    /// Only grasps whose contacting fingers include this one (`thumb`, `index`, … as in the
    /// records); repeat to require several.
    #[arg(long = "finger")]
    pub fingers: Vec<String>,
    /// Minimum Ferrari–Canny ε (Q1).
    #[arg(long)]
    pub min_q1: Option<f64>,
    /// Maximum penetration depth, millimetres.
    #[arg(long)]
    pub max_pen_mm: Option<f64>,
}

impl GraspFilterArgs {
    /// The filters as query pairs, in the API's parameter names.
    pub fn query_pairs(&self) -> Vec<(&'static str, String)> {
        let mut pairs = Vec::new();
        let mut push = |key: &'static str, value: &Option<String>| {
            if let Some(value) = value {
                pairs.push((key, value.clone()));
            }
        };
        push("object", &self.object);
        push("batch", &self.batch);
        push("category", &self.category);
        push("part", &self.part);
        push("style", &self.style);
        for finger in &self.fingers {
            pairs.push(("finger", finger.clone()));
        }
        if let Some(q1) = self.min_q1 {
            pairs.push(("min_q1", q1.to_string()));
        }
        if let Some(pen) = self.max_pen_mm {
            pairs.push(("max_pen_mm", pen.to_string()));
        }
        pairs
    }
}

/// Arguments of `dexgrasp grasps`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub filters: GraspFilterArgs,
    /// Print at most this many grasps (all matching grasps when absent).
    #[arg(long)]
    pub limit: Option<u64>,
    /// Grasps per request (the server caps it).
    #[arg(long, default_value_t = 500)]
    pub page_size: u64,
    #[command(flatten)]
    pub server: ServerArgs,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let client = args.server.client(true)?;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let mut printed = 0u64;
    let mut cursor: Option<String> = None;
    loop {
        let remaining = args.limit.map(|limit| limit - printed);
        if remaining == Some(0) {
            break;
        }
        let page = remaining.map_or(args.page_size, |r| r.min(args.page_size)).max(1);
        let mut query = args.filters.query_pairs();
        query.push(("limit", page.to_string()));
        if let Some(cursor) = &cursor {
            query.push(("cursor", cursor.clone()));
        }
        let request =
            args.server.authorize(client.get(args.server.url("/v1/grasps")).query(&query));
        let body: Value =
            send(request, "grasps")?.json().context("grasps: the server's answer is not JSON")?;
        let items = body["items"].as_array().context("grasps: answer without `items`")?;
        for item in items {
            serde_json::to_writer(&mut out, item)?;
            out.write_all(b"\n")?;
            printed += 1;
        }
        match body["next_cursor"].as_str() {
            Some(next) if !items.is_empty() => cursor = Some(next.to_owned()),
            _ => break,
        }
    }
    out.flush()?;
    tracing::info!(printed, "grasps printed");
    Ok(())
}
