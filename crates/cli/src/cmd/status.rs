//! `dexgrasp status BATCH`: a batch's progress, read from the coordinator's REST API.
//!
//! This file also holds what the REST client commands (`submit`, `status`, `grasps`, `export`)
//! share: the server/token arguments and the decoding of the API's error shape.

use std::time::Duration;

use anyhow::Context as _;
use serde_json::Value;

/// Where the coordinator's REST API is and how to authenticate (flags, then environment).
#[derive(Debug, Clone, clap::Args)]
pub struct ServerArgs {
    /// Base URL of the coordinator's REST API.
    #[arg(long, env = "DEXGRASP_SERVER", default_value = "http://127.0.0.1:8080")]
    pub server: String,
    /// Bearer token (operator token for `submit`; read token when reads are gated).
    #[arg(long, env = "DEXGRASP_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Per-request timeout in seconds (streams such as `export` are not limited by it).
    #[arg(long, default_value_t = 120)]
    pub timeout_secs: u64,
}

impl ServerArgs {
    /// A blocking HTTP client with the configured timeout.
    pub fn client(&self, with_timeout: bool) -> anyhow::Result<reqwest::blocking::Client> {
        let mut builder = reqwest::blocking::Client::builder()
            .user_agent(concat!("dexgrasp/", env!("CARGO_PKG_VERSION")))
            .connect_timeout(Duration::from_secs(10));
        builder = if with_timeout {
            builder.timeout(Duration::from_secs(self.timeout_secs))
        } else {
            builder.timeout(None)
        };
        builder.build().context("cannot build the HTTP client")
    }

    /// `server` joined with `path` (which starts with `/`).
    pub fn url(&self, path: &str) -> String {
        format!("{}{}", self.server.trim_end_matches('/'), path)
    }

    /// Adds the bearer token, when one is configured.
    pub fn authorize(
        &self,
        request: reqwest::blocking::RequestBuilder,
    ) -> reqwest::blocking::RequestBuilder {
        match &self.token {
            Some(token) if !token.is_empty() => request.bearer_auth(token),
            _ => request,
        }
    }
}

/// Sends `request`; on a non-success status turns the API's `{"error": {"code", "message"}}`
/// body into an error that names the status, the code and the message.
pub fn send(
    request: reqwest::blocking::RequestBuilder,
    what: &str,
) -> anyhow::Result<reqwest::blocking::Response> {
    check_response(send_unchecked(request, what)?, what)
}

/// Sends `request`, whatever the status of the answer (an error only when the server cannot be
/// reached).
pub fn send_unchecked(
    request: reqwest::blocking::RequestBuilder,
    what: &str,
) -> anyhow::Result<reqwest::blocking::Response> {
    request.send().with_context(|| {
        format!("{what}: cannot reach the server (hint: check --server / DEXGRASP_SERVER)")
    })
}

/// `response` if its status is a success, else an error naming `what` with the API error's
/// code and message.
pub fn check_response(
    response: reqwest::blocking::Response,
    what: &str,
) -> anyhow::Result<reqwest::blocking::Response> {
    if response.status().is_success() {
        return Ok(response);
    }
    let status = response.status();
    let body = response.text().unwrap_or_default();
    let detail = match serde_json::from_str::<Value>(&body) {
        Ok(json) => describe_api_error(&json).unwrap_or(body),
        Err(_) => body,
    };
    let hint = match status.as_u16() {
        401 | 403 => " (hint: pass a valid --token or set DEXGRASP_TOKEN)",
        _ => "",
    };
    anyhow::bail!("{what}: server answered {status}: {detail}{hint}")
}

/// `code: message`, then one indented line per entry of `error.details` when present.
fn describe_api_error(json: &Value) -> Option<String> {
    let error = json.get("error")?;
    let code = error.get("code")?.as_str()?;
    let message = error.get("message")?.as_str()?;
    let mut out = format!("{code}: {message}");
    if let Some(details) = error.get("details").and_then(Value::as_array) {
        for detail in details {
            let object = detail.get("object").and_then(Value::as_str).unwrap_or("?");
            let why = detail.get("error").and_then(Value::as_str).unwrap_or("?");
            out.push_str(&format!("\n  {object}: {why}"));
        }
    }
    Some(out)
}

/// Arguments of `dexgrasp status`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Batch id, as printed by `dexgrasp submit`.
    pub batch: String,
    /// Print the server's JSON document instead of a summary.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub server: ServerArgs,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let batch = fetch_batch(&args.server, &args.batch)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&batch)?);
    } else {
        print!("{}", summarize(&batch));
    }
    Ok(())
}

/// `GET /v1/batches/{id}`.
pub fn fetch_batch(server: &ServerArgs, batch: &str) -> anyhow::Result<Value> {
    let client = server.client(true)?;
    let request = server.authorize(client.get(server.url(&format!("/v1/batches/{batch}"))));
    let response = send(request, "status")?;
    response.json().context("status: the server's answer is not JSON")
}

/// Progress counts of a batch document: (finished jobs, all jobs).
pub fn job_progress(batch: &Value) -> (u64, u64) {
    let jobs = &batch["jobs"];
    let count = |state: &str| jobs[state].as_u64().unwrap_or(0);
    let total = jobs["total"].as_u64().unwrap_or(0);
    let finished = count("completed") + count("dead") + count("cancelled");
    (finished, total)
}

/// Whether the batch has reached a state it will not leave by itself.
pub fn is_terminal(batch: &Value) -> bool {
    matches!(batch["state"].as_str(), Some("completed" | "completed_with_errors" | "cancelled"))
}

/// A human summary of a batch document.
pub fn summarize(batch: &Value) -> String {
    let mut out = String::new();
    let text = |v: &Value| v.as_str().map(str::to_owned).unwrap_or_else(|| v.to_string());
    out.push_str(&format!(
        "batch {} ({}): {}\n",
        text(&batch["id"]),
        text(&batch["name"]),
        text(&batch["state"])
    ));
    let (finished, total) = job_progress(batch);
    out.push_str(&format!("jobs: {finished}/{total} finished"));
    if let Some(jobs) = batch["jobs"].as_object() {
        let states: Vec<String> = jobs
            .iter()
            .filter(|(k, _)| k.as_str() != "total")
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        out.push_str(&format!(" ({})", states.join(", ")));
    }
    out.push('\n');
    if let Some(objects) = batch["objects"].as_object() {
        let states: Vec<String> = objects.iter().map(|(k, v)| format!("{k} {v}")).collect();
        out.push_str(&format!("objects: {}\n", states.join(", ")));
    }
    out.push_str(&format!("grasps: {}\n", batch["grasps"].as_u64().unwrap_or(0)));
    if let Some(failures) = batch["failures"].as_array() {
        for failure in failures {
            out.push_str(&format!(
                "failed: {} {} on {}: {}\n",
                text(&failure["kind"]),
                text(&failure["job_id"]),
                text(&failure["object"]),
                text(&failure["error"])
            ));
        }
    }
    out
}
