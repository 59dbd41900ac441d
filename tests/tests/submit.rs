//! `dexgrasp submit` end to end: example object folders uploaded by the CLI to a `dexgrasp
//! coordinator` process, finished by a real worker, then read back with `dexgrasp status` and
//! `dexgrasp grasps`; and a folder with one broken object refused as a whole with a per-object
//! message. Settings are tiny (one style, two initial poses, a coarse grid, few iterations) so
//! the suite stays within seconds on two cores.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dexgrasp_e2e::{
    busy_answer, dexgrasp_binary, CoordinatorOptions, CoordinatorProcess, SlowUpload,
    WorkerProcess, TOKEN,
};
use dexgrasp_store::testing::TestDatabase;
use serde_json::Value;

const OPERATOR: &str = "submit-operator";

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/objects").join(name)
}

/// Copies an example object folder to `dest`, optionally replacing its `object.toml`.
fn copy_example(name: &str, dest: &Path, manifest: Option<&str>) {
    std::fs::create_dir_all(dest).unwrap();
    for entry in std::fs::read_dir(example(name)).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, dest.join(path.file_name().unwrap())).unwrap();
    }
    if let Some(manifest) = manifest {
        std::fs::write(dest.join("object.toml"), manifest).unwrap();
    }
}

/// Appends comment lines to an OBJ file until it holds at least `bytes`: an upload that large is
/// still being sent when the server answers before reading it (a 401, 413 or 503).
fn pad_obj(path: &Path, bytes: usize) {
    let mut obj = std::fs::read_to_string(path).unwrap();
    let line = "# padding that the server answers before it reads\n";
    obj.reserve(bytes);
    while obj.len() < bytes {
        obj.push_str(line);
    }
    std::fs::write(path, obj).unwrap();
}

/// Runs `dexgrasp ARGS --server URL --token OPERATOR`.
fn dexgrasp(rest: &str, args: &[&str]) -> Output {
    dexgrasp_with_token(rest, OPERATOR, args)
}

/// Runs `dexgrasp ARGS --server URL --token TOKEN`.
fn dexgrasp_with_token(rest: &str, token: &str, args: &[&str]) -> Output {
    Command::new(dexgrasp_binary())
        .args(args)
        .args(["--server", rest, "--token", token])
        .env("DEXGRASP_LOG", "warn")
        .output()
        .expect("dexgrasp runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

async fn get(rest: &str, path: &str) -> Value {
    let response = reqwest::get(format!("{rest}{path}")).await.expect("GET");
    assert_eq!(response.status(), 200, "{path}");
    response.json().await.expect("JSON")
}

/// A fresh database and a `dexgrasp coordinator` on it that takes `OPERATOR`, with its REST URL.
async fn coordinator() -> (TestDatabase, CoordinatorProcess, String) {
    let db = TestDatabase::create(4).await.expect("fresh test database");
    let coordinator = CoordinatorProcess::spawn(
        db.url(),
        &CoordinatorOptions { operator_token: Some(OPERATOR.into()), ..Default::default() },
    );
    let rest = format!("http://{}", coordinator.rest);
    (db, coordinator, rest)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn submit_uploads_object_folders_waits_and_refuses_a_broken_folder() {
    let (db, coordinator, rest) = coordinator().await;
    let _worker = WorkerProcess::spawn(&coordinator.grpc_url(), "submit-worker", 2, TOKEN, 5.0);

    // Two example objects as object folders: the mug with its OBJ groups, the hammer as one
    // part (`source = "single"`).
    let dir = tempfile::tempdir().unwrap();
    let objects = dir.path().join("objects");
    copy_example("mug", &objects.join("mug"), None);
    copy_example(
        "hammer",
        &objects.join("hammer"),
        Some("category = \"hammer\"\nmesh = \"hammer.obj\"\n[parts]\nsource = \"single\"\nname = \"whole\"\n"),
    );
    let config = dir.path().join("tiny.json");
    std::fs::write(
        &config,
        r#"{"prepare": {"samples_per_part": 256, "sdf_spacing": 0.005, "sdf_exact_band": 0.01,
                        "vhacd_resolution": 16},
            "synth": {"optim": {"iterations": 10}},
            "validate": {"sim": {"push_duration_s": 0.3}}}"#,
    )
    .unwrap();
    let submitted = dexgrasp(
        &rest,
        &[
            "submit",
            objects.to_str().unwrap(),
            "--styles",
            "wrap",
            "--inits",
            "2",
            "--shard-size",
            "2",
            "--seed",
            "3",
            "--priority",
            "1",
            "--config",
            config.to_str().unwrap(),
            "--wait",
            "--poll-secs",
            "1",
        ],
    );
    let (stdout, stderr) = (text(&submitted.stdout), text(&submitted.stderr));
    assert!(submitted.status.success(), "submit failed:\n{stdout}\n{stderr}");
    let id = stdout.trim().to_owned();
    assert!(stderr.contains("2 objects"), "{stderr}");

    // The batch as the API reports it: every job completed, options as given.
    let batch = get(&rest, &format!("/v1/batches/{id}")).await;
    assert_eq!(batch["state"], "completed", "{batch}");
    assert_eq!(batch["name"], "objects", "{batch}");
    assert_eq!(batch["priority"], 1, "{batch}");
    assert_eq!(batch["options"]["styles"], serde_json::json!(["wrap"]), "{batch}");
    assert_eq!(batch["options"]["config"]["synth"]["optim"]["iterations"], 10, "{batch}");
    // mug: 1 prepare + 2 parts × (1 synthesis + 1 validation); hammer: 1 + 1 × 2.
    assert_eq!(batch["jobs"]["completed"], 5 + 3, "{batch}");
    let listed = get(&rest, &format!("/v1/objects?batch={id}")).await;
    let mut parts = Vec::new();
    for object in listed["items"].as_array().unwrap() {
        let detail = get(&rest, &format!("/v1/objects/{}", object["id"].as_str().unwrap())).await;
        let names: Vec<String> = detail["parts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p["name"].as_str().unwrap().to_owned())
            .collect();
        parts.push((object["name"].as_str().unwrap().to_owned(), names));
    }
    parts.sort();
    assert_eq!(
        parts,
        [
            ("hammer".to_owned(), vec!["whole".to_owned()]),
            ("mug".to_owned(), vec!["body".to_owned(), "handle".to_owned()])
        ],
        "{listed}"
    );

    // `dexgrasp status` and `dexgrasp grasps` against the same server.
    let status = dexgrasp(&rest, &["status", &id]);
    assert!(status.status.success(), "{}", text(&status.stderr));
    assert!(text(&status.stdout).contains("completed"), "{}", text(&status.stdout));
    let grasps = dexgrasp(&rest, &["grasps", "--batch", &id]);
    assert!(grasps.status.success(), "{}", text(&grasps.stderr));
    let lines: Vec<Value> = text(&grasps.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON record per line"))
        .collect();
    assert_eq!(lines.len() as u64, batch["grasps"].as_u64().unwrap(), "{batch}");
    for line in &lines {
        assert_eq!(line["batch_id"], id.as_str(), "{line}");
        assert_eq!(line["style"], "wrap", "{line}");
        assert_eq!(line["seed"], 3, "{line}");
    }

    // A folder whose second object is garbage: refused as a whole, the bad object named.
    let bad = dir.path().join("bad");
    copy_example("bottle", &bad.join("bottle"), None);
    std::fs::create_dir_all(bad.join("broken")).unwrap();
    std::fs::write(bad.join("broken/object.toml"), "mesh = \"broken.obj\"\n").unwrap();
    std::fs::write(bad.join("broken/broken.obj"), "v 0 0 zero\nf 1 2 banana\n").unwrap();
    let refused = dexgrasp(&rest, &["submit", bad.to_str().unwrap(), "--wait"]);
    let stderr = text(&refused.stderr);
    assert!(!refused.status.success(), "a broken object must fail the upload: {stderr}");
    assert!(stderr.contains("invalid_objects"), "{stderr}");
    assert!(stderr.contains("nothing was stored"), "{stderr}");
    assert!(stderr.lines().any(|l| l.trim_start().starts_with("broken:")), "{stderr}");
    assert!(!stderr.lines().any(|l| l.trim_start().starts_with("bottle:")), "{stderr}");
    assert!(refused.stdout.is_empty(), "no batch id is printed");
    let batches = get(&rest, "/v1/batches").await;
    assert_eq!(batches["items"].as_array().unwrap().len(), 1, "nothing stored: {batches}");

    // A folder that is neither: a clear message before anything is sent.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let nothing = dexgrasp(&rest, &["submit", empty.to_str().unwrap()]);
    assert!(!nothing.status.success());
    assert!(text(&nothing.stderr).contains("no object folders"), "{}", text(&nothing.stderr));

    drop(coordinator);
    db.drop_database().await.expect("drop test database");
}

/// A pipe where an object folder's mesh should be is refused at once, not read without end
/// (no server is needed: the upload is refused before any request).
#[cfg(unix)]
#[test]
fn submit_refuses_a_pipe_in_an_object_folder_instead_of_waiting_on_it() {
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("piped");
    std::fs::create_dir(&folder).unwrap();
    std::fs::write(folder.join("object.toml"), "mesh = \"mesh.obj\"\n").unwrap();
    let made = Command::new("mkfifo").arg(folder.join("mesh.obj")).status().expect("mkfifo runs");
    assert!(made.success());
    let mut child = Command::new(dexgrasp_binary())
        .args(["submit", dir.path().to_str().unwrap(), "--server", "http://127.0.0.1:9"])
        .args(["--token", OPERATOR])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("dexgrasp runs");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while child.try_wait().unwrap().is_none() {
        if std::time::Instant::now() > deadline {
            child.kill().unwrap();
            panic!("submit still waits on the pipe after 30 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let output = child.wait_with_output().unwrap();
    let stderr = text(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains("mesh.obj is not a regular file"), "{stderr}");
    assert!(stderr.contains("hint: a pipe, device or socket cannot be uploaded"), "{stderr}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn submit_waits_out_a_server_busy_with_other_uploads() {
    let (db, coordinator, rest) = coordinator().await;
    // The coordinator receives two uploads at once (`RestConfig::max_concurrent_uploads`): hold
    // both places with uploads that are slow to arrive, until a third is refused with 503.
    let mesh = std::fs::read_to_string(example("mug").join("mug.obj")).unwrap();
    let address = coordinator.rest;
    let slow = [
        SlowUpload::start(address, OPERATOR, "mug", "mug.obj", &mesh).await,
        SlowUpload::start(address, OPERATOR, "mug", "mug.obj", &mesh).await,
    ];
    busy_answer(&rest, OPERATOR).await;

    // `dexgrasp submit` now meets a 503, waits its Retry-After and sends again; one slow upload
    // finishes meanwhile, so a later attempt is received.
    let folder = tempfile::tempdir().unwrap();
    copy_example("hammer", &folder.path().join("hammer"), None);
    let path = folder.path().join("hammer");
    // Large enough that the 503 arrives while the upload is still being sent.
    pad_obj(&path.join("hammer.obj"), 8 << 20);
    let mut child = Command::new(dexgrasp_binary())
        .args(["submit", path.to_str().unwrap(), "--server", &rest, "--token", OPERATOR])
        .env("DEXGRASP_LOG", "warn")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("dexgrasp runs");
    // Its stderr is read as it comes: the slow upload finishes once submit says it is waiting.
    let (waiting_tx, waiting_rx) = std::sync::mpsc::channel();
    let stderr = child.stderr.take().expect("stderr");
    let reader = std::thread::spawn(move || {
        use std::io::BufRead as _;
        let mut all = String::new();
        for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
            if line.contains("retrying") {
                let _ = waiting_tx.send(());
            }
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    let waited = tokio::task::spawn_blocking(move || {
        waiting_rx.recv_timeout(std::time::Duration::from_secs(60))
    })
    .await
    .unwrap();
    let [first, second] = slow;
    assert!(first.finish().await.starts_with("HTTP/1.1 201"));
    let (submitted, stderr) = tokio::task::spawn_blocking(move || {
        (child.wait_with_output().expect("submit finishes"), reader.join().expect("stderr"))
    })
    .await
    .unwrap();
    assert!(waited.is_ok(), "submit says it waits for the busy server: {stderr}");
    assert!(submitted.status.success(), "{stderr}");
    assert!(stderr.contains("the server is busy (503); retrying in 5 s"), "{stderr}");
    let id = text(&submitted.stdout).trim().to_owned();
    let batch = get(&rest, &format!("/v1/batches/{id}")).await;
    assert_eq!(batch["id"], id.as_str(), "{batch}");
    assert!(second.finish().await.starts_with("HTTP/1.1 201"));
    let batches = get(&rest, "/v1/batches").await;
    assert_eq!(batches["items"].as_array().unwrap().len(), 3, "{batches}");

    drop(coordinator);
    db.drop_database().await.expect("drop test database");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn submit_reports_a_refusal_that_arrives_before_the_upload_is_sent() {
    let (db, coordinator, rest) = coordinator().await;
    let folder = tempfile::tempdir().unwrap();
    let path = folder.path().join("hammer");
    copy_example("hammer", &path, None);
    // The server checks the token before it reads the body, so its 401 comes while most of this
    // upload is still unsent: submit must show that answer, not a broken connection.
    pad_obj(&path.join("hammer.obj"), 16 << 20);
    let refused = dexgrasp_with_token(&rest, "not-the-token", &["submit", path.to_str().unwrap()]);
    let stderr = text(&refused.stderr);
    assert!(!refused.status.success(), "{stderr}");
    assert!(stderr.contains("server answered 401"), "{stderr}");
    assert!(stderr.contains("--token"), "the hint names the token: {stderr}");
    let batches = get(&rest, "/v1/batches").await;
    assert_eq!(batches["items"].as_array().unwrap().len(), 0, "{batches}");

    drop(coordinator);
    db.drop_database().await.expect("drop test database");
}
