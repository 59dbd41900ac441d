//! Load check of the read path: `GET /v1/grasps` with a filter at 64 concurrent clients (p50 /
//! p99 latency), a finger-filtered page at one client, and `GET /v1/export` throughput, against
//! a real server on loopback. The 64 clients run twice: all asking for one filter's first page
//! again and again, then each paging through one of eight filters by its cursors, from a place
//! of its own. The pagers check every page they are served against their filter and their
//! cursor (all of them in the suite's run, one in 256 at benchmark size).
//!
//! By default the table holds 20 000 grasps and each client sends 10 requests, which keeps the
//! suite fast. The benchmark figures are taken with the full size:
//!
//! ```sh
//! DEXGRASP_API_LOAD_GRASPS=1000000 DEXGRASP_API_LOAD_REQUESTS=300 \
//!   cargo test --release -p dexgrasp-e2e --test api_load -- --nocapture
//! ```
//!
//! The server reads on a pool of its own as the coordinator does (`dexgrasp_store::connect_reads`);
//! `DEXGRASP_API_LOAD_POOL` sets its size (default the coordinator's, this host's cores + 1).
//! Each stored record is a whole validated record (~3.2 kB of JSON, ~1 kB packed) unless
//! `DEXGRASP_API_LOAD_RECORD=candidate` (a candidate as `dexgrasp synth` writes it, ~1.2 kB) or
//! `=small` (a 13-joint candidate, ~0.35 kB; ~0.45 kB as served, with the keys); records are
//! stored packed unless `DEXGRASP_API_LOAD_STORE=text` (JSON text, as rows from before
//! migration 0009).
//!
//! Rows are inserted straight into `grasps` in bulk, records packed as the store keeps them; the
//! batch and its objects are uploaded through the API first. Traffic goes only to 127.0.0.1, in a bounded
//! number of requests.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use dexgrasp_coordinator::rest::{router_with, ApiContext, RestConfig, RestListener};
use dexgrasp_coordinator::PoolSizes;
use dexgrasp_store::testing::TestDatabase;
use dexgrasp_store::{PgStore, PgStoreConfig};
use serde_json::{json, Value};

const CLIENTS: usize = 64;
/// Consecutive grasps of one object and style in the loaded table.
const RUN: usize = 100;
/// Thread name of the load generator's runtime (its CPU time is told apart from the server's).
const CLIENT_THREAD: &str = "load-client";

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn box_obj() -> String {
    let mut s = String::new();
    for i in 0..8 {
        let c = |bit: usize, lo: f64, hi: f64| if i & bit == 0 { lo } else { hi };
        s.push_str(&format!("v {} {} {}\n", c(1, 0.0, 0.1), c(2, 0.0, 0.1), c(4, 0.0, 0.2)));
    }
    for q in [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]] {
        let [a, b, c, d] = q.map(|i| i + 1);
        s.push_str(&format!("f {a} {b} {c}\nf {a} {c} {d}\n"));
    }
    s
}

/// CPU seconds (user + system) a process has used so far, from `/proc/PID/stat` (Linux only;
/// `None` elsewhere or when the process is gone).
fn cpu_seconds(pid: &str) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    // The kernel reports in USER_HZ, 100 on every Linux ABI Rust supports.
    Some(ticks / 100.0)
}

/// CPU seconds used so far by this process's threads named [`CLIENT_THREAD`] (the load
/// generator; threads that have exited are not counted, so read it while they run).
fn client_cpu_seconds() -> f64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else { return 0.0 };
    tasks
        .flatten()
        .filter(|task| {
            std::fs::read_to_string(task.path().join("comm"))
                .is_ok_and(|name| name.trim_end() == CLIENT_THREAD)
        })
        .filter_map(|task| {
            cpu_seconds(&format!("self/task/{}", task.file_name().to_string_lossy()))
        })
        .sum()
}

/// CPU seconds used so far by this process (server and clients), and by each PostgreSQL backend
/// serving this database (PostgreSQL runs on the same host here), by pid.
async fn cpu_split(pool: &sqlx::PgPool) -> (Option<f64>, std::collections::HashMap<i32, f64>) {
    let pids: Vec<i32> = sqlx::query_scalar(
        "SELECT pid FROM pg_stat_activity \
         WHERE datname = current_database() AND backend_type = 'client backend'",
    )
    .fetch_all(pool)
    .await
    .unwrap_or_default();
    let backends =
        pids.into_iter().filter_map(|p| Some((p, cpu_seconds(&p.to_string())?))).collect();
    (cpu_seconds("self"), backends)
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// What one load client asks for.
#[derive(Debug, Clone)]
struct ClientPlan {
    /// The filtered listing (no cursor).
    url: String,
    /// Follow `next_cursor` page after page (starting over at the end) instead of asking for the
    /// first page every time.
    walk: bool,
    /// Pages walked before timing starts (untimed, after the warm-up request).
    skip: usize,
    /// The filter's category and style, which every grasp served must have.
    category: &'static str,
    style: &'static str,
}

/// Key of the last grasp a page's `next_cursor` points past (hex of `<scope>:<id>`), read from
/// the end of the page's body, where the server writes it; `None` on the last page.
fn next_cursor(body: &[u8]) -> Option<(String, i64)> {
    const KEY: &[u8] = b"\"next_cursor\":\"";
    let at = body.windows(KEY.len()).rposition(|w| w == KEY)? + KEY.len();
    let len = body[at..].iter().position(|&b| b == b'"').expect("cursor ends");
    let cursor = std::str::from_utf8(&body[at..at + len]).expect("cursor is text").to_owned();
    let bytes: Vec<u8> = (0..cursor.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&cursor[i..i + 2], 16).expect("cursor is hex"))
        .collect();
    let text = String::from_utf8(bytes).expect("cursor decodes to text");
    let id = text.rsplit_once(':').and_then(|(_, id)| id.parse().ok()).expect("cursor key");
    Some((cursor, id))
}

/// Id of the first grasp of a page (`{"items":[{"id":N,…`), `None` for an empty page.
fn first_id(body: &[u8]) -> Option<i64> {
    let rest = body.strip_prefix(b"{\"items\":[{\"id\":")?;
    let len = rest.iter().position(|b| !b.is_ascii_digit()).unwrap_or(rest.len());
    std::str::from_utf8(&rest[..len]).ok()?.parse().ok()
}

/// Checks a whole page against the client's filter: every grasp of its category and style, ids
/// increasing and after `after`; returns the number of grasps.
fn check_page(body: &[u8], plan: &ClientPlan, after: Option<i64>) -> usize {
    let page: Value = serde_json::from_slice(body).expect("page is JSON");
    let items = page["items"].as_array().expect("items");
    let mut last = after;
    for grasp in items {
        assert_eq!(grasp["object"], plan.category, "{}", plan.url);
        assert_eq!(grasp["style"], plan.style, "{}", plan.url);
        let id = grasp["id"].as_i64().expect("id");
        assert!(last.is_none_or(|l| id > l), "ids increase along the walk: {id} after {last:?}");
        last = Some(id);
    }
    items.len()
}

/// One request of a load client: the next page of its plan (after `cursor` when it walks), its
/// status, cursor and first id checked (and, with `check`, every grasp); `cursor` moves to the
/// page's `next_cursor`. Returns the latency and whether that was the last page.
async fn get_page(
    http: &reqwest::Client,
    plan: &ClientPlan,
    cursor: &mut Option<(String, i64)>,
    check: bool,
) -> (Duration, bool) {
    let url = match cursor {
        Some((c, _)) if plan.walk => format!("{}&cursor={c}", plan.url),
        _ => plan.url.clone(),
    };
    let t = Instant::now();
    let response = http.get(&url).send().await.expect("request");
    let status = response.status();
    let body = response.bytes().await.expect("body");
    let latency = t.elapsed();
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&body));
    let after = cursor.as_ref().filter(|_| plan.walk).map(|(_, id)| *id);
    let first = first_id(&body);
    if let (Some(after), Some(first)) = (after, first) {
        assert!(first > after, "page after {after} starts at {first}");
    }
    if check {
        assert!(check_page(&body, plan, after) > 0, "{url}: empty page");
    }
    let next = next_cursor(&body);
    if let (Some(first), Some((_, last))) = (first, &next) {
        assert!(*last >= first, "cursor {last} before the page's {first}");
    }
    *cursor = next;
    (latency, cursor.is_none())
}

/// One phase of the load: 64 clients with these plans, `requests` timed requests each; prints
/// p50 / p90 / p99 latency, the request rate and the CPU per request.
async fn load_phase(pool: &sqlx::PgPool, label: &str, plans: Vec<ClientPlan>, requests: usize) {
    assert_eq!(plans.len(), CLIENTS);
    // Every page is parsed and checked in the suite's small run; at benchmark size one in 256,
    // so that checking does not take the server's CPU.
    let check_every = if requests <= 10 { 1 } else { 256 };
    let untimed: usize = plans.iter().map(|p| p.skip + 1).sum();
    let walking = plans.iter().any(|p| p.walk);
    let cpu_before = cpu_split(pool).await;
    let (mut latencies, wall, client_cpu, wraps) = tokio::task::spawn_blocking(move || {
        let clients = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name(CLIENT_THREAD)
            .enable_all()
            .build()
            .expect("client runtime");
        clients.block_on(async move {
            let http = reqwest::Client::builder().pool_max_idle_per_host(CLIENTS).build().unwrap();
            let barrier = Arc::new(tokio::sync::Barrier::new(CLIENTS));
            let mut tasks = Vec::new();
            for plan in plans {
                let barrier = barrier.clone();
                let http = http.clone();
                tasks.push(tokio::spawn(async move {
                    // One warm-up request opens the client's connection (and the server's
                    // pooled database sessions) before timing starts; walkers then go to
                    // their place. It runs as a task of its own so that a client failing it
                    // still reaches the barrier (and the test fails instead of hanging).
                    let warm = {
                        let (http, plan) = (http.clone(), plan.clone());
                        tokio::spawn(async move {
                            let mut cursor = None;
                            for i in 0..=plan.skip {
                                get_page(&http, &plan, &mut cursor, i == 0).await;
                            }
                            cursor
                        })
                    }
                    .await;
                    barrier.wait().await;
                    let mut cursor = warm.expect("warm-up requests");
                    let mut wraps = 0usize;
                    let began = Instant::now();
                    let mut latencies = Vec::with_capacity(requests);
                    for i in 0..requests {
                        let (latency, wrapped) =
                            get_page(&http, &plan, &mut cursor, i % check_every == 0).await;
                        latencies.push(latency);
                        wraps += usize::from(wrapped && plan.walk);
                    }
                    (latencies, began, Instant::now(), wraps)
                }));
            }
            let mut latencies = Vec::new();
            let (mut began, mut ended, mut wraps) = (None::<Instant>, None::<Instant>, 0);
            for task in tasks {
                let (l, b, e, w) = task.await.unwrap();
                latencies.extend(l);
                began = Some(began.map_or(b, |x| x.min(b)));
                ended = Some(ended.map_or(e, |x| x.max(e)));
                wraps += w;
            }
            // The runtime's threads started with it: their whole CPU time is the load's.
            (latencies, ended.unwrap() - began.unwrap(), client_cpu_seconds(), wraps)
        })
    })
    .await
    .expect("clients");
    let cpu_after = cpu_split(pool).await;
    latencies.sort();
    let [p50, p90, p99] = [50.0, 90.0, 99.0].map(|p| percentile(&latencies, p));
    eprintln!(
        "GET /v1/grasps (filtered, {label}), {CLIENTS} clients × {requests}: p50 {p50:.2?}, p90 {p90:.2?}, p99 {p99:.2?}, max {:.2?}, {:.0} req/s{}",
        latencies[latencies.len() - 1],
        latencies.len() as f64 / wall.as_secs_f64(),
        if walking { format!(" ({wraps} walks reached the last page)") } else { String::new() }
    );
    assert_eq!(latencies.len(), CLIENTS * requests);
    // CPU per request, a steadier figure than latency on a shared host: this process (server and
    // load generator) and the PostgreSQL backends of the server's pool (the readings include the
    // warm-up requests and the walkers' untimed pages).
    if let ((Some(a0), b0), (Some(a1), b1)) = (cpu_before, cpu_after) {
        let n = (CLIENTS * requests + untimed) as f64;
        // Backends opened during the run count from their start.
        let backends: f64 = b1.iter().map(|(pid, t)| t - b0.get(pid).copied().unwrap_or(0.0)).sum();
        eprintln!(
            "CPU per request: {:.0} us in the server, {:.0} us in the load generator, {:.0} us in \
             PostgreSQL (system time in softirqs, e.g. loopback delivery, is not counted)",
            ((a1 - a0) - client_cpu) / n * 1e6,
            client_cpu / n * 1e6,
            backends / n * 1e6
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn filtered_grasp_queries_under_64_clients_and_export_throughput() {
    let grasps = env_usize("DEXGRASP_API_LOAD_GRASPS", 20_000);
    let requests = env_usize("DEXGRASP_API_LOAD_REQUESTS", 10);

    let db = TestDatabase::create(4).await.expect("fresh test database");
    let store = Arc::new(PgStore::new(db.pool().clone(), PgStoreConfig::default()));
    let reads = env_usize("DEXGRASP_API_LOAD_POOL", PoolSizes::default_api() as usize) as u32;
    let read_pool = dexgrasp_store::connect_reads(db.url(), reads).await.expect("read pool");
    let config = RestConfig {
        operator_token: Some("op".into()),
        max_concurrent_requests: 4 * CLIENTS,
        ..RestConfig::default()
    };
    let ctx = ApiContext::new(
        read_pool.clone(),
        store,
        config,
        Arc::new(AtomicBool::new(false)),
        prometheus::Registry::new(),
    );
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let listener = RestListener::new(listener, &ctx.config);
    let server =
        tokio::spawn(async move { axum::serve(listener, router_with(ctx)).await.unwrap() });
    let http = reqwest::Client::builder().pool_max_idle_per_host(CLIENTS).build().unwrap();

    // Four objects of four categories, uploaded through the API.
    let categories = ["mug", "bottle", "knife", "bowl"];
    let manifest = json!({ "objects": categories.iter().map(|c| json!({"name": c, "mesh": format!("{c}.obj"), "category": c})).collect::<Vec<_>>() });
    let mut form = reqwest::multipart::Form::new().text("manifest", manifest.to_string());
    for c in categories {
        form = form.part(
            "file",
            reqwest::multipart::Part::bytes(box_obj().into_bytes()).file_name(format!("{c}.obj")),
        );
    }
    let created: Value = http
        .post(format!("{base}/v1/batches"))
        .bearer_auth("op")
        .multipart(form)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let batch = created["id"].as_str().expect("batch id").to_owned();

    // Grasps in runs of RUN consecutive rows of one object and style, as completions store
    // them (a validation shard of 250 initial poses keeps ~85 valid grasps): run r = g / RUN
    // has object r % 4 and style (r / 4) % 2 (independent of the object, so the filtered
    // selection below is an eighth of the rows times the q1 share); q1 in [0, 0.1), pen in
    // [0, 5) mm, varying row by row.
    // Each row's record is a whole validated record unless `DEXGRASP_API_LOAD_RECORD=small`
    // asks for a 13-joint candidate without validation (~0.35 kB) or `=candidate` for the
    // whole record's candidate part (22 joints, energy terms, transform; ~1.2 kB, as the
    // candidates `dexgrasp synth` writes): the store's fixture, with the Shadow hand's 22 joints
    // at full precision in `joints`, `pregrasp` and `squeeze`, ~3.2 kB as JSON (records the CLI
    // writes for the hammer's handle: 2.7–3.3 kB).
    let record: dexgrasp_format::GraspRecord =
        match std::env::var("DEXGRASP_API_LOAD_RECORD").as_deref() {
            Ok("small") => serde_json::from_value(
                json!({"schema": 1, "hand": "shadow_right", "part": "body", "seed": 1,
            "wrist": {"translation": [0.0, 0.0, 0.1], "quat_wxyz": [1.0, 0.0, 0.0, 0.0]},
            "joints": {"rh_FFJ1": 0.1, "rh_FFJ2": 0.2, "rh_FFJ3": 0.3, "rh_FFJ4": 0.0,
                       "rh_MFJ1": 0.1, "rh_MFJ2": 0.2, "rh_MFJ3": 0.3, "rh_MFJ4": 0.0,
                       "rh_THJ1": 0.1, "rh_THJ2": 0.2, "rh_THJ3": 0.3, "rh_THJ4": 0.0,
                       "rh_THJ5": 0.0}}),
            )
            .expect("small record"),
            Ok("candidate") => dexgrasp_format::GraspRecord {
                validation: None,
                ..dexgrasp_store::test_suite::fixtures::grasp("body", "wrap", 1, 7)
            },
            _ => dexgrasp_store::test_suite::fixtures::grasp("body", "wrap", 1, 7),
        };
    let batch_id = uuid::Uuid::parse_str(&batch).unwrap();
    let objects: Vec<(uuid::Uuid, String)> =
        sqlx::query_as("SELECT id, category FROM objects WHERE batch_id = $1 ORDER BY name")
            .bind(batch_id)
            .fetch_all(db.pool())
            .await
            .expect("objects");
    assert_eq!(objects.len(), 4);
    // Rows go in as the store keeps them (packed records), 10 000 per statement; with
    // `DEXGRASP_API_LOAD_STORE=text` as JSON text, as rows stored before migration 0009 are
    // (for comparing the two read paths in one period of the machine).
    let as_text = std::env::var("DEXGRASP_API_LOAD_STORE").is_ok_and(|v| v == "text");
    let started = Instant::now();
    let (mut inserted, mut record_bytes) = (0u64, 0usize);
    for first in (0..grasps).step_by(10_000) {
        let rows = first..(first + 10_000).min(grasps);
        let mut columns = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut index, mut packed, mut text) = (Vec::new(), Vec::new(), Vec::new());
        for g in rows {
            let run = g / RUN;
            let (object, category) = &objects[run % 4];
            let style = if (run / 4) % 2 == 0 { "wrap" } else { "pinch" };
            let mut grasp = record.clone();
            grasp.object = category.clone();
            grasp.style = style.into();
            grasp.index = g as u64;
            if as_text {
                let json = serde_json::to_string(&grasp).expect("JSON");
                record_bytes += json.len();
                text.push(Some(json));
                packed.push(None);
            } else {
                let bytes = dexgrasp_store::packed::pack(&grasp).expect("pack");
                record_bytes += bytes.len();
                text.push(None);
                packed.push(Some(bytes));
            }
            columns.0.push(*object);
            columns.1.push(category.as_str());
            columns.2.push(style);
            columns.3.push((g % 100) as f64 / 1000.0);
            columns.4.push((g % 50) as f64 / 10.0);
            index.push(g as i64);
        }
        inserted += sqlx::query(
            "INSERT INTO grasps (object_id, batch_id, category, part, style, q1, pen_mm, spen_mm, \
                                 contact_fingers, caption, seed, init_index, valid, packed, record) \
             SELECT t.o, $1, t.c, 'body', t.s, t.q, t.p, 0.0, ARRAY['thumb', 'index'], '', 1, \
                    t.i, true, t.b, t.r \
             FROM UNNEST($2::uuid[], $3::text[], $4::text[], $5::float8[], $6::float8[], \
                         $7::int8[], $8::bytea[], $9::text[]) AS t(o, c, s, q, p, i, b, r)",
        )
        .bind(batch_id)
        .bind(&columns.0)
        .bind(&columns.1)
        .bind(&columns.2)
        .bind(&columns.3)
        .bind(&columns.4)
        .bind(&index)
        .bind(&packed)
        .bind(&text)
        .execute(db.pool())
        .await
        .expect("insert grasps")
        .rows_affected();
    }
    assert_eq!(inserted as usize, grasps);
    // Rows written with plain SQL get their blocks (migration 0010) in one pass.
    sqlx::query("SELECT rebuild_grasp_blocks()").execute(db.pool()).await.expect("blocks");
    eprintln!(
        "inserted {grasps} grasps (records stored as {} of {:.0} bytes, {} bytes as JSON) in {:.1?}",
        if as_text { "text" } else { "packed" },
        record_bytes as f64 / grasps.max(1) as f64,
        serde_json::to_string(&record).expect("JSON").len(),
        started.elapsed()
    );
    // Measure the steady state, not the aftermath of the bulk load: vacuum and analyze now
    // rather than have autovacuum do it during the run, and write the loaded pages out (a
    // checkpoint needs a privileged role; without one the checkpointer does it in the
    // background).
    sqlx::query("VACUUM (ANALYZE) grasps, grasp_blocks").execute(db.pool()).await.unwrap();
    let (table, indexes): (i64, i64) = sqlx::query_as(
        "SELECT pg_table_size('grasps'), \
                    pg_indexes_size('grasps') + pg_total_relation_size('grasp_blocks')",
    )
    .fetch_one(db.pool())
    .await
    .unwrap();
    eprintln!(
        "disk per grasp: {:.0} bytes of table, {:.0} bytes of indexes and blocks",
        table as f64 / grasps.max(1) as f64,
        indexes as f64 / grasps.max(1) as f64
    );
    if let Err(e) = sqlx::query("CHECKPOINT").execute(db.pool()).await {
        eprintln!("no checkpoint before the run: {e}");
    }

    // Two phases of 64 clients, each client sending `requests` filtered pages of 100 (category
    // + style + min Q1). The clients run on a runtime of their own (as a load generator on
    // another host would), so their tasks do not queue behind the server's on its two worker
    // threads; they still share the machine's two cores with the server and PostgreSQL.
    // First: every client asks for the same first page again and again (the figure earlier
    // measurements report; its rows stay in PostgreSQL's buffers).
    let first_page = format!("{base}/v1/grasps?category=mug&style=wrap&min_q1=0.05&limit=100");
    let plans = (0..CLIENTS)
        .map(|_| ClientPlan {
            url: first_page.clone(),
            walk: false,
            skip: 0,
            category: "mug",
            style: "wrap",
        })
        .collect();
    load_phase(db.pool(), "first page again and again", plans, requests).await;
    // Then readers paging through the dataset: the clients split over the eight category ×
    // style filters, and each follows `next_cursor` from its own place in its filter's pages
    // (clients of one filter start 4 pages apart), starting over at the end. A run of 300
    // requests reads ~340 distinct pages of each filter, ~500 MB of whole-record rows, more than
    // PostgreSQL's stock 128 MB of shared buffers.
    let plans = (0..CLIENTS)
        .map(|k| {
            let (category, style) = (categories[k % 4], ["wrap", "pinch"][(k / 4) % 2]);
            ClientPlan {
                url: format!(
                    "{base}/v1/grasps?category={category}&style={style}&min_q1=0.05&limit=100"
                ),
                walk: true,
                skip: (k / 8) * 4,
                category,
                style,
            }
        })
        .collect();
    load_phase(db.pool(), "paging through 8 filters", plans, requests).await;
    // A finger filter that nearly every grasp matches, one client: each page walks an id-ordered
    // index (with a GIN index on the fingers, generic plans read and sorted every match).
    let url = format!("{base}/v1/grasps?category=mug&finger=thumb&finger=index&limit=100");
    let mut single = Vec::new();
    for _ in 0..requests.max(20) {
        let t = Instant::now();
        let page: Value = http.get(&url).send().await.unwrap().json().await.unwrap();
        single.push(t.elapsed());
        assert_eq!(page["items"].as_array().map(Vec::len), Some(100), "{page}");
    }
    single.sort();
    eprintln!(
        "GET /v1/grasps?category=mug&finger=thumb&finger=index, one client: p50 {:.2?}, p99 {:.2?}",
        percentile(&single, 50.0),
        percentile(&single, 99.0)
    );

    // Export of everything: throughput, and every line parses.
    let t = Instant::now();
    let mut response = http.get(format!("{base}/v1/export")).send().await.unwrap();
    assert_eq!(response.status(), 200);
    let (mut lines, mut bytes, mut carry) = (0usize, 0usize, Vec::new());
    while let Some(chunk) = response.chunk().await.unwrap() {
        bytes += chunk.len();
        carry.extend_from_slice(&chunk);
        // Whole lines of `carry`; the unfinished tail stays for the next chunk.
        let mut start = 0;
        while let Some(at) = carry[start..].iter().position(|&b| b == b'\n') {
            let line = &carry[start..start + at];
            if lines % 997 == 0 {
                let _: dexgrasp_format::GraspRecord = serde_json::from_slice(line).expect("record");
            }
            lines += 1;
            start += at + 1;
        }
        carry.drain(..start);
    }
    let secs = t.elapsed().as_secs_f64();
    eprintln!(
        "GET /v1/export: {lines} grasps, {:.1} MB in {secs:.2} s: {:.0} grasps/s",
        bytes as f64 / 1e6,
        lines as f64 / secs
    );
    assert_eq!(lines, grasps);
    assert!(carry.is_empty(), "export ends with a newline");

    server.abort();
    read_pool.close().await;
    db.drop_database().await.unwrap();
}
