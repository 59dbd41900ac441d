//! End-to-end suites live in `tests/tests/*.rs`; this library holds their shared helpers:
//! the `dexgrasp` binary's location, coordinator and worker processes, and polling with
//! deadlines, and the check of answers against the OpenAPI document ([`openapi`]).
//!
//! **Which binary.** `env!("CARGO_BIN_EXE_dexgrasp")` only exists inside the CLI's own package,
//! so the suites look for the binary next to their own executable (`<target>/<profile>/dexgrasp`,
//! the test binary being `<target>/<profile>/deps/…`), or take `DEXGRASP_BIN`. `scripts/test`
//! builds it first (`cargo build -p dexgrasp-cli --bin dexgrasp`); a missing binary fails the
//! suite with that hint.

pub mod openapi;

use std::io::{BufRead as _, BufReader};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The worker token every suite uses.
pub const TOKEN: &str = "e2e-worker-token";

/// The `dexgrasp` binary to run.
pub fn dexgrasp_binary() -> PathBuf {
    if let Some(path) = std::env::var_os("DEXGRASP_BIN") {
        return PathBuf::from(path);
    }
    let exe = std::env::current_exe().expect("the test binary knows its path");
    let profile_dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("test binary lives in <target>/<profile>/deps");
    let binary = profile_dir.join(format!("dexgrasp{}", std::env::consts::EXE_SUFFIX));
    assert!(
        binary.exists(),
        "{} does not exist (hint: run `cargo build -p dexgrasp-cli --bin dexgrasp` with the same target dir first, or set DEXGRASP_BIN)",
        binary.display()
    );
    binary
}

/// Polls `check` every 50 ms until it returns `Some`, or panics with `what` after `timeout`.
pub async fn eventually<T, F, Fut>(what: &str, timeout: Duration, mut check: F) -> T
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Option<T>>,
{
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(value) = check().await {
            return value;
        }
        assert!(Instant::now() < deadline, "timed out after {timeout:?} waiting for {what}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// Sends a signal by name (`TERM`, `KILL`, …) to a process.
pub fn signal(pid: u32, name: &str) {
    let status = Command::new("kill")
        .arg(format!("-{name}"))
        .arg(pid.to_string())
        .status()
        .expect("`kill` runs");
    assert!(status.success(), "kill -{name} {pid} failed");
}

/// Waits for a child to exit, polling, for at most `timeout`.
pub fn wait_exit(child: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        if Instant::now() >= deadline {
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Options of a coordinator process.
#[derive(Debug, Clone)]
pub struct CoordinatorOptions {
    /// Lease duration, seconds.
    pub lease_seconds: f64,
    /// Rescue interval, seconds.
    pub rescue_seconds: f64,
    /// First retry delay, seconds.
    pub retry_base_seconds: f64,
    /// gRPC port; 0 picks one.
    pub grpc_port: u16,
    /// REST port; 0 picks one.
    pub rest_port: u16,
    /// Operator token of the REST API (batch upload); `None` refuses uploads.
    pub operator_token: Option<String>,
    /// `--grasp-records` (`packed` or `text`); `None` leaves the default.
    pub grasp_records: Option<&'static str>,
}

impl Default for CoordinatorOptions {
    fn default() -> Self {
        Self {
            lease_seconds: 3.0,
            rescue_seconds: 0.2,
            retry_base_seconds: 0.1,
            grpc_port: 0,
            rest_port: 0,
            operator_token: None,
            grasp_records: None,
        }
    }
}

/// A `dexgrasp coordinator` process.
#[derive(Debug)]
pub struct CoordinatorProcess {
    /// The process.
    pub child: Child,
    /// Its gRPC address.
    pub grpc: SocketAddr,
    /// Its REST address.
    pub rest: SocketAddr,
}

impl CoordinatorProcess {
    /// Starts a coordinator on `database_url` and waits (≤ 30 s) until both ports are bound.
    pub fn spawn(database_url: &str, options: &CoordinatorOptions) -> Self {
        let mut command = Command::new(dexgrasp_binary());
        command.arg("coordinator");
        if let Some(token) = &options.operator_token {
            command.args(["--operator-token", token]);
        }
        if let Some(records) = options.grasp_records {
            command.args(["--grasp-records", records]);
        }
        let mut child = command
            .args(["--database-url", database_url])
            .args(["--listen", &format!("127.0.0.1:{}", options.rest_port)])
            .args(["--grpc-listen", &format!("127.0.0.1:{}", options.grpc_port)])
            .args(["--worker-token", TOKEN])
            .args(["--lease-seconds", &options.lease_seconds.to_string()])
            .args(["--rescue-interval-seconds", &options.rescue_seconds.to_string()])
            .args(["--retry-base-seconds", &options.retry_base_seconds.to_string()])
            .args(["--drain-timeout-seconds", "5"])
            .env(
                "DEXGRASP_LOG",
                std::env::var("DEXGRASP_E2E_LOG").unwrap_or_else(|_| "warn".into()),
            )
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("the coordinator starts");
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut line = String::new();
            let _ = BufReader::new(stdout).read_line(&mut line);
            let _ = tx.send(line);
        });
        let line = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("the coordinator prints its addresses within 30 s");
        let addrs: serde_json::Value = serde_json::from_str(&line)
            .unwrap_or_else(|e| panic!("bad address line {line:?}: {e}"));
        let addr =
            |key: &str| addrs[key].as_str().and_then(|s| s.parse().ok()).expect("an address");
        Self { grpc: addr("grpc"), rest: addr("rest"), child }
    }

    /// The URL workers connect to.
    pub fn grpc_url(&self) -> String {
        format!("http://{}", self.grpc)
    }

    /// SIGKILL and reap.
    pub fn kill(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for CoordinatorProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A `dexgrasp worker` process.
#[derive(Debug)]
pub struct WorkerProcess {
    /// The process.
    pub child: Child,
    /// Its worker id.
    pub id: String,
}

impl WorkerProcess {
    /// Starts a worker of `coordinator_url` with the given id, concurrency, token and grace.
    pub fn spawn(
        coordinator_url: &str,
        id: &str,
        concurrency: usize,
        token: &str,
        grace_seconds: f64,
    ) -> Self {
        let child = Command::new(dexgrasp_binary())
            .arg("worker")
            .args(["--coordinator", coordinator_url])
            .args(["--token", token])
            .args(["--worker-id", id])
            .args(["--concurrency", &concurrency.to_string()])
            .args(["--grace-seconds", &grace_seconds.to_string()])
            .env(
                "DEXGRASP_LOG",
                std::env::var("DEXGRASP_E2E_LOG").unwrap_or_else(|_| "warn".into()),
            )
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("the worker starts");
        Self { child, id: id.to_owned() }
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }
}

impl Drop for WorkerProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A batch upload sent over a raw connection that is slow to arrive: its headers and half its
/// body now, the rest when [`SlowUpload::finish`] is called. Until then the server is receiving
/// it (and holds one of its upload places).
pub struct SlowUpload {
    stream: tokio::net::TcpStream,
    rest_of_body: Vec<u8>,
}

impl SlowUpload {
    /// Starts `POST /v1/batches` to `address` with `token`: one object `name` whose mesh file
    /// `mesh_name` holds `mesh`.
    pub async fn start(
        address: SocketAddr,
        token: &str,
        name: &str,
        mesh_name: &str,
        mesh: &str,
    ) -> SlowUpload {
        use tokio::io::AsyncWriteExt as _;
        let boundary = "dexgrasp-slow-upload";
        let manifest = serde_json::json!({"objects": [{"name": name, "mesh": mesh_name}]});
        let body = format!(
            "--{boundary}\r\nContent-Disposition: form-data; name=\"manifest\"\r\n\r\n{manifest}\r\n\
             --{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"{mesh_name}\"\r\n\
             Content-Type: application/octet-stream\r\n\r\n{mesh}\r\n--{boundary}--\r\n"
        );
        let head = format!(
            "POST /v1/batches HTTP/1.1\r\nHost: {address}\r\nAuthorization: Bearer {token}\r\n\
             Content-Type: multipart/form-data; boundary={boundary}\r\nContent-Length: {}\r\n\
             Connection: close\r\n\r\n",
            body.len()
        );
        let mut stream = tokio::net::TcpStream::connect(address).await.expect("connect");
        let (now, later) = body.as_bytes().split_at(body.len() / 2);
        stream.write_all(head.as_bytes()).await.expect("headers sent");
        stream.write_all(now).await.expect("half the body sent");
        SlowUpload { stream, rest_of_body: later.to_vec() }
    }

    /// Sends the rest of the body and returns the whole response as text.
    pub async fn finish(mut self) -> String {
        use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
        self.stream.write_all(&self.rest_of_body).await.expect("rest of the body sent");
        let mut response = String::new();
        self.stream.read_to_string(&mut response).await.expect("response read");
        response
    }
}

/// What a server busy receiving uploads answers another: sends a malformed upload to `base`
/// (`http://HOST:PORT`) until it is refused with 503, and returns that answer's `Retry-After`
/// and body. A malformed upload is a 400 while the server still has a place for it, so no
/// attempt stores anything; panics after 2 s of 400s.
pub async fn busy_answer(base: &str, token: &str) -> (Option<String>, serde_json::Value) {
    let client = reqwest::Client::new();
    for _ in 0..200 {
        let form = reqwest::multipart::Form::new().text("manifest", "{}");
        let response = client
            .post(format!("{base}/v1/batches"))
            .bearer_auth(token)
            .multipart(form)
            .send()
            .await
            .expect("POST /v1/batches");
        let status = response.status().as_u16();
        let retry_after =
            response.headers().get("retry-after").and_then(|v| v.to_str().ok()).map(str::to_owned);
        let body = response.json().await.unwrap_or(serde_json::Value::Null);
        if status == 503 {
            return (retry_after, body);
        }
        assert_eq!(status, 400, "{body}");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    panic!("the server did not refuse an upload as busy");
}
