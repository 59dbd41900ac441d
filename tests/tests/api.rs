//! The dataset REST API end to end: real PostgreSQL (a fresh database per test), the real router
//! served over HTTP on a free loopback port, batches uploaded as multipart like `dexgrasp submit`
//! does. Grasps are ingested through the store's completion API (as the coordinator does when a
//! validation job finishes), so read tests do not wait on synthesis; their generator below is
//! the independent truth the answers are checked against. One test uploads real example objects
//! to a `dexgrasp coordinator` process and waits for real workers to finish them.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use dexgrasp_coordinator::rest::{router_with, ApiContext, RestConfig, RestListener};
use dexgrasp_e2e::openapi::ApiSchema;
use dexgrasp_e2e::{busy_answer, SlowUpload};
use dexgrasp_format::packed::PackedGrasp;
use dexgrasp_format::{GraspRecord, Validation, Wrist};
use dexgrasp_store::testing::TestDatabase;
use dexgrasp_store::{ClaimRequest, Completion, PartYield, PgStore, PgStoreConfig, Store};
use serde_json::{json, Value};

const OPERATOR: &str = "operator-secret";
const READER: &str = "reader-secret";

/// A closed box `[x0,x1]×[y0,y1]×[z0,z1]` as OBJ faces (outward, counter-clockwise), vertex
/// indices starting at `base + 1`.
fn obj_box(base: usize, lo: [f64; 3], hi: [f64; 3]) -> (String, String) {
    let mut v = String::new();
    for i in 0..8 {
        let x = if i & 1 == 0 { lo[0] } else { hi[0] };
        let y = if i & 2 == 0 { lo[1] } else { hi[1] };
        let z = if i & 4 == 0 { lo[2] } else { hi[2] };
        v.push_str(&format!("v {x} {y} {z}\n"));
    }
    // Corner index = x + 2y + 4z.
    let quads =
        [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let mut f = String::new();
    for q in quads {
        let [a, b, c, d] = q.map(|i| i + base + 1);
        f.push_str(&format!("f {a} {b} {c}\nf {a} {c} {d}\n"));
    }
    (v, f)
}

/// A "mug": a body box and a handle box as OBJ groups.
fn mug_obj() -> String {
    let (v1, f1) = obj_box(0, [0.0, 0.0, 0.0], [0.08, 0.08, 0.1]);
    let (v2, f2) = obj_box(8, [0.09, 0.03, 0.02], [0.11, 0.05, 0.08]);
    format!("{v1}{v2}g body\n{f1}g handle\n{f2}")
}

/// A "bottle": one box, one group.
fn bottle_obj() -> String {
    let (v, f) = obj_box(0, [0.0, 0.0, 0.0], [0.06, 0.06, 0.25]);
    format!("{v}g body\n{f}")
}

/// A UV sphere of radius 5 cm as OBJ text, one group: `rings` rings of `segments` vertices
/// between the poles, quads split in two and fans at the poles.
fn sphere_obj(rings: usize, segments: usize) -> String {
    use std::f64::consts::PI;
    let mut out = String::from("g ball\n");
    for i in 1..rings {
        let theta = PI * i as f64 / rings as f64;
        for j in 0..segments {
            let phi = 2.0 * PI * j as f64 / segments as f64;
            let (x, y, z) = (theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
            out.push_str(&format!("v {:.6} {:.6} {:.6}\n", 0.05 * x, 0.05 * y, 0.05 * z));
        }
    }
    let (top, bottom) = ((rings - 1) * segments + 1, (rings - 1) * segments + 2);
    out.push_str("v 0 0 0.05\nv 0 0 -0.05\n");
    let at = |i: usize, j: usize| (i - 1) * segments + j % segments + 1;
    for j in 0..segments {
        out.push_str(&format!("f {top} {} {}\n", at(1, j + 1), at(1, j)));
        out.push_str(&format!("f {bottom} {} {}\n", at(rings - 1, j), at(rings - 1, j + 1)));
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            let (a, b, c, d) = (at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j));
            out.push_str(&format!("f {a} {b} {c}\nf {a} {c} {d}\n"));
        }
    }
    out
}

struct App {
    db: TestDatabase,
    base: String,
    http: reqwest::Client,
    store: Arc<PgStore>,
    server: tokio::task::JoinHandle<()>,
    /// The served context: its semaphores can be held to fill the server's places.
    ctx: ApiContext,
    /// Every answer read through [`App::answer`] is checked against the OpenAPI document.
    schema: Arc<ApiSchema>,
}

impl App {
    async fn spawn(config: RestConfig) -> App {
        let db = TestDatabase::create(16).await.expect("fresh test database");
        let store = Arc::new(PgStore::new(db.pool().clone(), PgStoreConfig::default()));
        // Reads on a pool of their own, as the coordinator runs them (generic plans).
        let reads = dexgrasp_store::connect_reads(db.url(), 4).await.expect("read pool");
        let ctx = ApiContext::new(
            reads,
            store.clone(),
            config,
            Arc::new(AtomicBool::new(false)),
            prometheus::Registry::new(),
        );
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.expect("bind");
        let base = format!("http://{}", listener.local_addr().expect("addr"));
        let listener = RestListener::new(listener, &ctx.config);
        let router = router_with(ctx.clone());
        let server = tokio::spawn(async move {
            axum::serve(listener, router).await.expect("serve");
        });
        let schema = Arc::new(ApiSchema::with_reads_gated(ctx.config.reads_gated()));
        App { db, base, http: reqwest::Client::new(), store, server, ctx, schema }
    }

    async fn standard() -> App {
        App::spawn(RestConfig { operator_token: Some(OPERATOR.into()), ..RestConfig::default() })
            .await
    }

    async fn finish(self) {
        self.server.abort();
        self.db.drop_database().await.expect("drop test database");
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    async fn get(&self, path: &str) -> (u16, Value) {
        let response = self.http.get(self.url(path)).send().await.expect("GET");
        let (status, body) = self.answer("GET", response).await;
        (status, serde_json::from_slice(&body).unwrap_or(Value::Null))
    }

    /// Reads `response` whole after checking that its status is documented for the request's
    /// operation and its body matches the status's schema (`dexgrasp_e2e::openapi`).
    async fn answer(&self, method: &str, response: reqwest::Response) -> (u16, Vec<u8>) {
        self.schema.read(method, response).await
    }

    async fn upload(
        &self,
        manifest: &Value,
        files: &[(&str, Vec<u8>)],
        token: Option<&str>,
    ) -> (u16, Value) {
        self.upload_text(&manifest.to_string(), files, token).await
    }

    /// [`Self::upload`] with the manifest as text, which need not be JSON.
    async fn upload_text(
        &self,
        manifest: &str,
        files: &[(&str, Vec<u8>)],
        token: Option<&str>,
    ) -> (u16, Value) {
        let mut form = reqwest::multipart::Form::new().text("manifest", manifest.to_owned());
        for (name, bytes) in files {
            form = form.part(
                "file",
                reqwest::multipart::Part::bytes(bytes.clone()).file_name((*name).to_owned()),
            );
        }
        let mut request = self.http.post(self.url("/v1/batches")).multipart(form);
        if let Some(token) = token {
            request = request.bearer_auth(token);
        }
        let response = request.send().await.expect("POST /v1/batches");
        let (status, body) = self.answer("POST", response).await;
        if status == 201 {
            // What the server accepts, the document describes.
            let manifest = serde_json::from_str(manifest).expect("an accepted manifest is JSON");
            self.schema.assert_matches("BatchManifest", &manifest, "an accepted manifest");
        }
        (status, serde_json::from_slice(&body).unwrap_or(Value::Null))
    }

    async fn upload_two_objects(&self, name: &str) -> Value {
        let manifest = json!({
            "name": name,
            "options": {"styles": ["wrap", "pinch"], "inits_per_part": 8, "seed": 11},
            "objects": [
                {"name": "mug", "mesh": "mug.obj", "category": "mug"},
                {"name": "bottle", "mesh": "bottle.obj", "category": "bottle"},
            ]
        });
        let files =
            [("mug.obj", mug_obj().into_bytes()), ("bottle.obj", bottle_obj().into_bytes())];
        let (status, body) = self.upload(&manifest, &files, Some(OPERATOR)).await;
        assert_eq!(status, 201, "upload: {body}");
        body
    }

    /// Row counts of the tables an upload writes.
    async fn stored_counts(&self) -> [i64; 4] {
        let mut out = [0; 4];
        for (i, table) in ["batches", "objects", "jobs", "artifacts"].iter().enumerate() {
            out[i] = sqlx::query_scalar(&format!("SELECT count(*) FROM {table}"))
                .fetch_one(self.db.pool())
                .await
                .expect("count");
        }
        out
    }

    /// Claims the batch's prepare jobs and completes each with `per_object` generated grasps.
    async fn ingest(&self, batch: &Value, per_object: u64) -> Vec<Generated> {
        let mut objects: BTreeMap<String, (String, String, Vec<String>)> = BTreeMap::new();
        for o in batch["objects"].as_array().expect("objects") {
            let parts = o["parts"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p.as_str().unwrap().to_owned())
                .collect();
            objects.insert(
                o["id"].as_str().unwrap().to_owned(),
                (
                    o["name"].as_str().unwrap().to_owned(),
                    o["category"].as_str().unwrap().to_owned(),
                    parts,
                ),
            );
        }
        let claimed = self
            .store
            .claim(&ClaimRequest {
                worker_id: "api-test".into(),
                kinds: vec!["prepare_object".into()],
                limit: 100,
                lease_duration: Duration::from_secs(60),
            })
            .await
            .expect("claim");
        let mut generated = Vec::new();
        for job in claimed {
            let object_id = job.object_id.expect("job object").to_string();
            let Some((_, category, parts)) = objects.get(&object_id) else { continue };
            let records: Vec<Generated> =
                (0..per_object).map(|i| Generated::new(&object_id, category, parts, i)).collect();
            let mut yields: BTreeMap<(String, String), PartYield> = BTreeMap::new();
            for g in &records {
                let y = yields
                    .entry((g.record.part.clone(), g.record.style.clone()))
                    .or_insert_with(|| PartYield {
                        part: g.record.part.clone(),
                        style: g.record.style.clone(),
                        ..PartYield::default()
                    });
                // Three candidates validated per stored grasp: yield 1/3 by construction.
                y.candidates += 3;
                y.valid += 1;
            }
            let completion = Completion {
                grasps: records.iter().map(|g| PackedGrasp::pack(&g.record).unwrap()).collect(),
                yields: yields.into_values().collect(),
                ..Completion::default()
            };
            self.store.complete(job.lease, completion).await.expect("complete");
            generated.extend(records);
        }
        generated
    }

    /// Every item of `/v1/grasps?query` through pages of `limit`.
    async fn all_grasps(&self, query: &str, limit: u32) -> Vec<Value> {
        let mut items = Vec::new();
        let mut cursor: Option<String> = None;
        loop {
            let mut path = format!("/v1/grasps?limit={limit}");
            if !query.is_empty() {
                path.push('&');
                path.push_str(query);
            }
            if let Some(c) = &cursor {
                path.push_str(&format!("&cursor={c}"));
            }
            let (status, page) = self.get(&path).await;
            assert_eq!(status, 200, "{path}: {page}");
            let page_items = page["items"].as_array().expect("items").clone();
            assert!(page_items.len() <= limit as usize);
            items.extend(page_items);
            match page["next_cursor"].as_str() {
                Some(c) => cursor = Some(c.to_owned()),
                None => break,
            }
        }
        items
    }
}

/// One generated grasp and the facts the filters select on.
#[derive(Debug, Clone)]
struct Generated {
    object_id: String,
    record: GraspRecord,
}

const FINGERS: [&str; 5] = ["thumb", "index", "middle", "ring", "little"];

impl Generated {
    fn new(object_id: &str, category: &str, parts: &[String], i: u64) -> Self {
        let part = parts[(i as usize) % parts.len()].clone();
        let style = if i % 2 == 0 { "wrap" } else { "pinch" };
        // Fingers: thumb always, plus index when i%3 != 0, plus middle when i%4 == 0.
        let mut fingers = vec!["thumb".to_owned()];
        if i % 3 != 0 {
            fingers.push(FINGERS[1].into());
        }
        if i % 4 == 0 {
            fingers.push(FINGERS[2].into());
        }
        let q1 = (i % 10) as f64 / 100.0;
        let pen_mm = (i % 7) as f64 * 0.5;
        let spen_mm = (i % 5) as f64 * 0.25;
        let record = GraspRecord {
            schema: dexgrasp_format::SCHEMA_VERSION,
            object: category.to_owned(),
            part: part.clone(),
            style: style.into(),
            seed: 11,
            index: i,
            hand: "shadow_right".into(),
            object_transform: None,
            wrist: Wrist {
                translation: [0.0, 0.0, 0.1 + i as f64 * 1e-3],
                quat_wxyz: [1.0, 0.0, 0.0, 0.0],
            },
            joints: BTreeMap::from([("rh_FFJ3".to_owned(), 0.1 * i as f64)]),
            energy: BTreeMap::new(),
            config_hash: String::new(),
            validation: Some(Validation {
                valid: true,
                reasons: vec![],
                pen_mm,
                spen_mm,
                gravity: BTreeMap::new(),
                q1,
                contact_fingers: fingers.clone(),
                touches_part: true,
                grasps_part: fingers.len() >= 3,
                caption: format!("Grasp the {part} of the {category} object"),
                pregrasp: BTreeMap::new(),
                squeeze: BTreeMap::new(),
            }),
        };
        Generated { object_id: object_id.to_owned(), record }
    }

    fn key(&self) -> (String, u64) {
        (self.object_id.clone(), self.record.index)
    }

    fn validation(&self) -> &Validation {
        self.record.validation.as_ref().expect("validated")
    }
}

fn key_of(item: &Value) -> (String, u64) {
    (
        item["object_id"].as_str().expect("object_id").to_owned(),
        item["index"].as_u64().expect("index"),
    )
}

fn keys(items: &[Value]) -> BTreeSet<(String, u64)> {
    items.iter().map(key_of).collect()
}

#[tokio::test]
async fn every_filter_selects_exactly_the_matching_grasps() {
    let app = App::standard().await;
    let batch = app.upload_two_objects("filters").await;
    let batch_id = batch["id"].as_str().unwrap().to_owned();
    let all = app.ingest(&batch, 40).await;
    assert_eq!(all.len(), 80);
    let mug_id = all.iter().find(|g| g.record.object == "mug").unwrap().object_id.clone();

    type Pred = Box<dyn Fn(&Generated) -> bool>;
    let cases: Vec<(String, Pred)> = vec![
        (String::new(), Box::new(|_| true)),
        (
            format!("object={mug_id}"),
            Box::new({
                let m = mug_id.clone();
                move |g| g.object_id == m
            }),
        ),
        (format!("batch={batch_id}"), Box::new(|_| true)),
        ("category=bottle".into(), Box::new(|g| g.record.object == "bottle")),
        ("part=handle".into(), Box::new(|g| g.record.part == "handle")),
        ("style=pinch".into(), Box::new(|g| g.record.style == "pinch")),
        // Styles and fingers match whatever their case.
        ("style=PINCH".into(), Box::new(|g| g.record.style == "pinch")),
        (
            "finger=Index".into(),
            Box::new(|g| g.validation().contact_fingers.iter().any(|f| f == "index")),
        ),
        (
            "finger=index".into(),
            Box::new(|g| g.validation().contact_fingers.iter().any(|f| f == "index")),
        ),
        (
            "finger=index&finger=middle".into(),
            Box::new(|g| {
                let f = &g.validation().contact_fingers;
                f.iter().any(|x| x == "index") && f.iter().any(|x| x == "middle")
            }),
        ),
        ("min_q1=0.05".into(), Box::new(|g| g.validation().q1 >= 0.05)),
        ("max_pen_mm=1.0".into(), Box::new(|g| g.validation().pen_mm <= 1.0)),
        (
            "category=mug&style=wrap&min_q1=0.02&max_pen_mm=2".into(),
            Box::new(|g| {
                g.record.object == "mug"
                    && g.record.style == "wrap"
                    && g.validation().q1 >= 0.02
                    && g.validation().pen_mm <= 2.0
            }),
        ),
    ];
    for (query, pred) in &cases {
        let expected: BTreeSet<(String, u64)> =
            all.iter().filter(|g| pred(g)).map(Generated::key).collect();
        let got = app.all_grasps(query, 13).await;
        assert_eq!(got.len(), expected.len(), "`{query}`: no duplicates, right count");
        assert_eq!(keys(&got), expected, "`{query}`");
        assert!(!expected.is_empty() || query.contains("finger=index&finger=middle"));
    }

    // Items carry the JSON Lines field names and parse as records; one grasp by id matches.
    let first = &app.all_grasps("part=handle", 5).await[0];
    let record: GraspRecord = serde_json::from_value(first.clone()).expect("a GraspRecord");
    assert_eq!(record.part, "handle");
    let (status, one) = app.get(&format!("/v1/grasps/{}", first["id"])).await;
    assert_eq!(status, 200);
    assert_eq!(&one, first);

    // Malformed filter values and unknown parameters are 400s in the one error shape.
    for bad in
        ["min_q1=abc", "object=not-a-uuid", "colour=red", "limit=0", "cursor=zzz", "part=%00"]
    {
        let (status, body) = app.get(&format!("/v1/grasps?{bad}")).await;
        assert_eq!(status, 400, "{bad}: {body}");
        assert!(body["error"]["message"].as_str().is_some_and(|m| !m.is_empty()), "{bad}");
    }
    // A style or finger outside the vocabulary is a 400 naming the accepted values, not an
    // empty page (on the export too).
    for (bad, accepted) in [
        ("style=grip", "`wrap` or `pinch`"),
        ("finger=toe", "thumb, index, middle, ring, little, palm"),
        ("finger=index,toe", "thumb, index, middle, ring, little, palm"),
    ] {
        for route in ["/v1/grasps", "/v1/export"] {
            let (status, body) = app.get(&format!("{route}?{bad}")).await;
            assert_eq!(status, 400, "{route}?{bad}: {body}");
            let message = body["error"]["message"].as_str().unwrap_or_default();
            assert!(message.contains(accepted), "{route}?{bad}: {message}");
        }
    }
    app.finish().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn paging_by_seven_returns_each_grasp_once_while_another_batch_inserts() {
    let app = App::standard().await;
    let first = app.upload_two_objects("first").await;
    let existing = app.ingest(&first, 50).await;

    // Another batch inserts while we page: upload, then complete its jobs one object at a time.
    let second = app.upload_two_objects("second").await;
    let store = app.store.clone();
    let writer = {
        tokio::spawn(async move {
            let claimed = store
                .claim(&ClaimRequest {
                    worker_id: "writer".into(),
                    kinds: vec!["prepare_object".into()],
                    limit: 100,
                    lease_duration: Duration::from_secs(60),
                })
                .await
                .expect("claim");
            let objects = second["objects"].as_array().unwrap().clone();
            for job in claimed {
                let id = job.object_id.unwrap().to_string();
                let o = objects.iter().find(|o| o["id"] == id.as_str()).unwrap();
                let parts: Vec<String> = o["parts"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|p| p.as_str().unwrap().to_owned())
                    .collect();
                let grasps = (0..200)
                    .map(|i| Generated::new(&id, o["category"].as_str().unwrap(), &parts, i).record)
                    .map(|r| PackedGrasp::pack(&r).unwrap())
                    .collect();
                store
                    .complete(job.lease, Completion { grasps, ..Completion::default() })
                    .await
                    .expect("complete");
                tokio::task::yield_now().await;
            }
        })
    };
    let paged = app.all_grasps("", 7).await;
    writer.await.expect("writer");

    let ids: Vec<i64> = paged.iter().map(|g| g["id"].as_i64().unwrap()).collect();
    let unique: BTreeSet<i64> = ids.iter().copied().collect();
    assert_eq!(unique.len(), ids.len(), "no grasp returned twice");
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "id order");
    let seen = keys(&paged);
    for g in &existing {
        assert!(
            seen.contains(&g.key()),
            "grasp {:?} that existed before paging was returned",
            g.key()
        );
    }
    app.finish().await;
}

#[tokio::test]
async fn stats_agree_with_rows_and_export_matches_the_query() {
    let app = App::standard().await;
    let batch = app.upload_two_objects("stats").await;
    app.ingest(&batch, 30).await;

    let rows = app.all_grasps("", 1000).await;
    let (status, stats) = app.get("/v1/stats").await;
    assert_eq!(status, 200, "{stats}");
    assert_eq!(stats["objects"], 2);
    assert_eq!(stats["parts"], 3, "mug: body + handle; bottle: body");
    assert_eq!(stats["grasps"].as_u64(), Some(rows.len() as u64));
    for style in stats["styles"].as_array().unwrap() {
        let name = style["style"].as_str().unwrap();
        let of_style: Vec<&Value> = rows.iter().filter(|r| r["style"] == name).collect();
        assert_eq!(style["grasps"].as_u64(), Some(of_style.len() as u64), "{name}");
        let mean = |field: &str| {
            of_style.iter().map(|r| r["validation"][field].as_f64().unwrap()).sum::<f64>()
                / of_style.len() as f64
        };
        for (stat, field) in
            [("mean_pen_mm", "pen_mm"), ("mean_spen_mm", "spen_mm"), ("mean_q1", "q1")]
        {
            let got = style[stat].as_f64().unwrap();
            assert!((got - mean(field)).abs() < 1e-9, "{name} {stat}: {got} vs {}", mean(field));
        }
        let y = style["yield"].as_f64().unwrap();
        assert!((y - 1.0 / 3.0).abs() < 1e-12, "yield of {name}: {y}");
    }
    let batch_id = batch["id"].as_str().unwrap();
    let (_, scoped) = app.get(&format!("/v1/stats?batch={batch_id}")).await;
    assert_eq!(scoped["grasps"], stats["grasps"]);
    let (status, _) = app.get(&format!("/v1/stats?batch={}", uuid::Uuid::new_v4())).await;
    assert_eq!(status, 404);

    // Export: JSON Lines, each line a GraspRecord, exactly the query's grasps in the same order.
    let query = "category=mug&style=wrap";
    let response = app.http.get(app.url(&format!("/v1/export?{query}"))).send().await.unwrap();
    assert_eq!(response.status(), 200);
    assert_eq!(response.headers()["content-type"], "application/x-ndjson");
    let (_, body) = app.answer("GET", response).await;
    let text = String::from_utf8(body).expect("UTF-8 lines");
    let lines: Vec<Value> =
        text.lines().map(|l| serde_json::from_str(l).expect("JSON line")).collect();
    for line in &lines {
        let record: GraspRecord = serde_json::from_value(line.clone()).expect("GraspRecord line");
        assert_eq!((record.object.as_str(), record.style.as_str()), ("mug", "wrap"));
    }
    assert_eq!(lines, app.all_grasps(query, 7).await);
    app.finish().await;
}

#[tokio::test]
async fn uploads_beyond_the_concurrent_limit_are_refused_before_their_body_is_read() {
    let app = App::spawn(RestConfig {
        operator_token: Some(OPERATOR.into()),
        max_concurrent_uploads: 1,
        ..RestConfig::default()
    })
    .await;
    let before = app.stored_counts().await;
    // An upload whose body arrives slowly holds the one place; another upload meanwhile is a
    // 503 with Retry-After, its body unread.
    let address = app.base.trim_start_matches("http://").parse().expect("the server's address");
    let slow = SlowUpload::start(address, OPERATOR, "mug", "mug.obj", &mug_obj()).await;
    let (retry_after, body) = busy_answer(&app.base, OPERATOR).await;
    assert!(retry_after.is_some(), "503 carries Retry-After: {body}");
    assert_eq!(body["error"]["code"], "unavailable", "{body}");
    assert!(body["error"]["message"].as_str().is_some_and(|m| m.contains("upload")), "{body}");
    // Also when the refused upload is large: its 503 comes while it is still being sent.
    let manifest = json!({"objects": [{"name": "mug", "mesh": "mug.obj"}]});
    let large = [("mug.obj", mug_obj().into_bytes()), ("padding.obj", vec![b'#'; 16 << 20])];
    let (status, body) = app.upload(&manifest, &large, Some(OPERATOR)).await;
    assert_eq!(status, 503, "{body}");

    // The slow upload completes, and the next upload is served (a 400, not a 503).
    let response = slow.finish().await;
    assert!(response.starts_with("HTTP/1.1 201"), "{response}");
    let (status, body) = app.upload(&json!({}), &[], Some(OPERATOR)).await;
    assert_eq!(status, 400, "{body}");
    let after = app.stored_counts().await;
    assert_eq!(after[0], before[0] + 1, "only the slow upload stored a batch");
    app.finish().await;
}

#[tokio::test]
async fn missing_or_wrong_token_is_401_and_stores_nothing() {
    let app = App::spawn(RestConfig {
        operator_token: Some(OPERATOR.into()),
        read_token: Some(READER.into()),
        ..RestConfig::default()
    })
    .await;
    let manifest = json!({"objects": [{"name": "mug", "mesh": "mug.obj"}]});
    let files = [("mug.obj", mug_obj().into_bytes())];
    let before = app.stored_counts().await;
    for (token, status) in [(None, 401), (Some("wrong"), 401), (Some(READER), 403)] {
        let (got, body) = app.upload(&manifest, &files, token).await;
        assert_eq!(got, status, "{token:?}: {body}");
        assert!(body["error"]["code"].is_string());
    }
    // Refused before its body is read, a large upload still gets its answer: the server reads
    // on (and discards) instead of closing while the client is sending.
    let padding = ("padding.obj", vec![b'#'; 16 << 20]);
    let (got, body) = app.upload(&manifest, &[files[0].clone(), padding], Some("wrong")).await;
    assert_eq!(got, 401, "{body}");
    assert_eq!(app.stored_counts().await, before, "nothing stored");
    // Gated reads: no token → 401; the read token or the operator token → 200.
    let (status, _) = app.get("/v1/batches").await;
    assert_eq!(status, 401);
    for token in [READER, OPERATOR] {
        let r = app.http.get(app.url("/v1/grasps")).bearer_auth(token).send().await.unwrap();
        assert_eq!(app.answer("GET", r).await.0, 200);
    }
    let (status, _) = app.get("/healthz").await;
    assert_eq!(status, 200, "probes need no token");
    app.finish().await;
}

#[tokio::test]
async fn bad_uploads_and_unknown_ids_get_their_status_and_change_nothing() {
    let app = App::spawn(RestConfig {
        operator_token: Some(OPERATOR.into()),
        max_upload_bytes: 64 * 1024,
        ..RestConfig::default()
    })
    .await;
    let before = app.stored_counts().await;

    // Garbage mesh next to a good one: 422, the bad object named, nothing stored.
    let manifest = json!({"objects": [
        {"name": "mug", "mesh": "mug.obj"},
        {"name": "junk", "mesh": "junk.obj"}]});
    let files = [
        ("mug.obj", mug_obj().into_bytes()),
        ("junk.obj", b"v 0 0 0\nf 1 2 9\nthis is not a mesh\n".to_vec()),
    ];
    let (status, body) = app.upload(&manifest, &files, Some(OPERATOR)).await;
    assert_eq!(status, 422, "{body}");
    assert_eq!(body["error"]["code"], "invalid_objects");
    let details = body["error"]["details"].as_array().expect("details");
    assert_eq!(details.len(), 1);
    assert_eq!(details[0]["object"], "junk");

    // A "mesh" that is an object manifest naming a file of the server's (a mesh that would
    // load): 422 naming the object, the file not read. A glTF whose buffer is a file of the
    // server's: the same.
    let elsewhere = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/objects/mug/mug.obj")
        .canonicalize()
        .expect("the example mug");
    let gltf = json!({"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}], "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 0]}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "buffers": [{"byteLength": 36, "uri": elsewhere}]});
    for (file, text, problem) in [
        ("pointer.toml", format!("mesh = {:?}\n", elsewhere.display().to_string()), "only a mesh"),
        ("pointer.json", json!({"mesh": elsewhere}).to_string(), "only a mesh file"),
        ("pointer.gltf", gltf.to_string(), "outside the glTF"),
    ] {
        let manifest = json!({"objects": [{"name": "pointer", "mesh": file}]});
        let (status, body) =
            app.upload(&manifest, &[(file, text.into_bytes())], Some(OPERATOR)).await;
        assert_eq!(status, 422, "{file}: {body}");
        let detail = &body["error"]["details"][0];
        assert_eq!(detail["object"], "pointer", "{body}");
        assert!(detail["error"].as_str().is_some_and(|e| e.contains(problem)), "{file}: {body}");
    }

    // Malformed manifests: 400 malformed_manifest.
    for manifest in [
        json!("not an object"),
        json!({"objects": []}),
        json!({"objects": [{"name": "x"}]}),
        json!({"objects": [{"name": "m", "mesh": "mug.obj"}], "colour": 1}),
    ] {
        let (status, body) =
            app.upload(&manifest, &[("mug.obj", mug_obj().into_bytes())], Some(OPERATOR)).await;
        assert_eq!(status, 400, "{manifest}: {body}");
        assert_eq!(body["error"]["code"], "malformed_manifest", "{manifest}");
    }
    // Options that would split a part into billions of synthesis jobs: 400 before anything is
    // stored (a prepared object's jobs are built at once).
    let manifest = json!({"objects": [{"name": "m", "mesh": "mug.obj"}],
                          "options": {"inits_per_part": 4_000_000_000u32, "shard_size": 1}});
    let (status, body) =
        app.upload(&manifest, &[("mug.obj", mug_obj().into_bytes())], Some(OPERATOR)).await;
    assert_eq!(status, 400, "{body}");
    assert!(body["error"]["message"].as_str().is_some_and(|m| m.contains("shard_size")), "{body}");

    // A referenced file that was not uploaded: 422 naming the object.
    let (status, body) = app
        .upload(&json!({"objects": [{"name": "m", "mesh": "gone.obj"}]}), &[], Some(OPERATOR))
        .await;
    assert_eq!(status, 422, "{body}");

    // NUL characters, which PostgreSQL text cannot hold: in the batch name a 400, in an
    // object's fields or its mesh's part names a 422 naming the object (not a failed insert).
    let (status, body) = app
        .upload(
            &json!({"name": "b\u{0}", "objects": [{"name": "m", "mesh": "mug.obj"}]}),
            &[("mug.obj", mug_obj().into_bytes())],
            Some(OPERATOR),
        )
        .await;
    assert_eq!(status, 400, "{body}");
    assert_eq!(body["error"]["code"], "malformed_manifest");
    let tetra_with = |group: &str| {
        format!(
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\ng {group}\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n"
        )
    };
    for (object, file, field) in [
        (json!({"name": "m\u{0}", "mesh": "t.obj"}), tetra_with("body"), "`name`"),
        (
            json!({"name": "m", "mesh": "t.obj", "category": "c\u{0}"}),
            tetra_with("body"),
            "`category`",
        ),
        (json!({"name": "m", "mesh": "t.obj"}), tetra_with("ha\u{0}ndle"), "part name"),
    ] {
        let manifest = json!({"objects": [object]});
        let (status, body) =
            app.upload(&manifest, &[("t.obj", file.into_bytes())], Some(OPERATOR)).await;
        assert_eq!(status, 422, "{manifest}: {body}");
        let error = body["error"]["details"][0]["error"].as_str().unwrap_or_default();
        assert!(error.starts_with(field) && error.contains("NUL"), "{manifest}: {error}");
    }

    // Oversize body: 413, answered from the declared size while most of the body is unsent.
    let big = vec![b'#'; 16 << 20];
    let (status, body) = app
        .upload(
            &json!({"objects": [{"name": "m", "mesh": "big.obj"}]}),
            &[("big.obj", big)],
            Some(OPERATOR),
        )
        .await;
    assert_eq!(status, 413, "{body}");
    assert_eq!(body["error"]["code"], "payload_too_large");

    assert_eq!(app.stored_counts().await, before, "nothing stored by any refused upload");

    // Unknown ids: 404 in the error shape.
    let unknown = uuid::Uuid::new_v4();
    for path in [
        format!("/v1/batches/{unknown}"),
        format!("/v1/objects/{unknown}"),
        format!("/v1/objects/{unknown}/mesh"),
        "/v1/grasps/999999".to_owned(),
        "/v1/grasps/abc".to_owned(),
        "/v1/nowhere".to_owned(),
    ] {
        let (status, body) = app.get(&path).await;
        assert_eq!(status, 404, "{path}: {body}");
        assert_eq!(body["error"]["code"], "not_found", "{path}");
    }
    // A path and query string over 8 KiB: 414 in the error shape (just under it is served).
    let long = "a".repeat(8 * 1024);
    let (status, body) = app.get(&format!("/v1/grasps?category={long}")).await;
    assert_eq!(status, 414, "{body}");
    assert_eq!(body["error"]["code"], "uri_too_long");
    let (status, body) = app.get(&format!("/v1/grasps?category={}", &long[..8000])).await;
    assert_eq!(status, 200, "{body}");
    let r = app
        .http
        .post(app.url(&format!("/v1/batches/{unknown}/cancel")))
        .bearer_auth(OPERATOR)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    assert_eq!(app.stored_counts().await, before);
    app.finish().await;
}

/// A hostile variant of a valid two-object upload, drawn from `rng`: one or two of a JSON value of
/// the manifest replaced (by null, a negative or huge number, an empty, NUL-laden or long
/// string, an empty list or map, a deep list), an unknown key, the manifest text cut or given a
/// stray byte, a mesh cut or with a number made hostile, a file renamed (to a path outside the
/// upload too), an extra or repeated file.
fn hostile_upload(rng: &mut impl rand::Rng) -> (String, Vec<(String, Vec<u8>)>) {
    let mut manifest = json!({
        "name": "hostile",
        "options": {"styles": ["wrap"], "inits_per_part": 8, "seed": 3},
        "objects": [
            {"name": "mug", "mesh": "mug.obj", "category": "mug", "real_size": 0.12},
            {"name": "bottle", "mesh": "bottle.obj"},
        ]
    });
    let mut files = vec![
        ("mug.obj".to_owned(), mug_obj().into_bytes()),
        ("bottle.obj".to_owned(), bottle_obj().into_bytes()),
    ];
    let mut text = None;
    for _ in 0..rng.gen_range(1..=2) {
        match rng.gen_range(0..8) {
            0 | 1 => {
                // Some value of the manifest, at any depth, replaced.
                let mut slots = Vec::new();
                fn collect(v: &Value, path: Vec<String>, out: &mut Vec<Vec<String>>) {
                    out.push(path.clone());
                    let children: Vec<(String, &Value)> = match v {
                        Value::Object(m) => m.iter().map(|(k, v)| (k.clone(), v)).collect(),
                        Value::Array(a) => {
                            a.iter().enumerate().map(|(i, v)| (i.to_string(), v)).collect()
                        }
                        _ => Vec::new(),
                    };
                    for (key, child) in children {
                        let mut p = path.clone();
                        p.push(key);
                        collect(child, p, out);
                    }
                }
                collect(&manifest, Vec::new(), &mut slots);
                let path = &slots[rng.gen_range(1..slots.len())];
                let pointer: String = path.iter().map(|k| format!("/{k}")).collect();
                let deep = (0..300).fold(json!(0), |v, _| json!([v]));
                let with = [
                    Value::Null,
                    json!(-1),
                    json!(1e308),
                    json!(18446744073709551615u64),
                    json!(""),
                    json!("a\u{0}b"),
                    json!("../../etc/passwd"),
                    json!("x".repeat(70_000)),
                    json!([]),
                    json!({}),
                    json!(true),
                    deep,
                ];
                *manifest.pointer_mut(&pointer).expect("a slot") =
                    with[rng.gen_range(0..with.len())].clone();
            }
            2 => {
                manifest["objects"][0]["surprise"] = json!(1);
            }
            3 => {
                let mut t = text.take().unwrap_or_else(|| manifest.to_string());
                let at = rng.gen_range(0..t.len());
                if rng.gen_bool(0.5) {
                    t.truncate(at);
                } else if t.is_char_boundary(at) {
                    t.insert(at, ['{', '"', ',', ']', '\\', '\u{0}'][rng.gen_range(0..6)]);
                }
                text = Some(t);
            }
            4 => {
                let file = &mut files[rng.gen_range(0..2)].1;
                file.truncate(rng.gen_range(0..file.len()));
            }
            5 => {
                let file = &mut files[rng.gen_range(0..2)].1;
                let numbers: Vec<usize> = (1..file.len())
                    .filter(|&i| file[i].is_ascii_digit() && !file[i - 1].is_ascii_digit())
                    .collect();
                let at = numbers[rng.gen_range(0..numbers.len())];
                let hostile = ["nan", "inf", "-1e308", "99999999999", "0"][rng.gen_range(0..5)];
                file.splice(at..at + 1, hostile.bytes());
            }
            6 => {
                let names =
                    ["mug.OBJ", "../mug.obj", "/tmp/mug.obj", "a/../../b.obj", "m\\ug.obj", ""];
                files[rng.gen_range(0..2)].0 = names[rng.gen_range(0..names.len())].to_owned();
            }
            _ => {
                let copy = files[rng.gen_range(0..2)].clone();
                files.push(if rng.gen_bool(0.5) { copy } else { ("extra.obj".into(), copy.1) });
            }
        }
    }
    (text.unwrap_or_else(|| manifest.to_string()), files)
}

/// 80 seeded hostile uploads (`DEXGRASP_HOSTILE_UPLOADS=N` sends N): each is accepted whole
/// (201, the batch and both objects stored) or refused with a 4xx in the error shape and nothing
/// stored; any other answer, or none, fails.
#[tokio::test]
async fn hostile_uploads_are_answered_in_the_error_shape_and_store_all_or_nothing() {
    use rand::SeedableRng;
    let app = App::standard().await;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20261224);
    let (mut accepted, mut refused) = (0, 0);
    let cases = std::env::var("DEXGRASP_HOSTILE_UPLOADS").ok().and_then(|v| v.parse().ok());
    let mut statuses = BTreeMap::new();
    for case in 0..cases.unwrap_or(80) {
        let (manifest, files) = hostile_upload(&mut rng);
        let files: Vec<(&str, Vec<u8>)> =
            files.iter().map(|(n, b)| (n.as_str(), b.clone())).collect();
        let before = app.stored_counts().await;
        let (status, body) = app.upload_text(&manifest, &files, Some(OPERATOR)).await;
        let after = app.stored_counts().await;
        let shown = format!(
            "case {case}: {status} {}",
            body.to_string().chars().take(400).collect::<String>()
        );
        *statuses
            .entry((status, body["error"]["code"].as_str().unwrap_or("").to_owned()))
            .or_insert(0) += 1;
        match status {
            201 => {
                // The whole batch, its two objects with it.
                accepted += 1;
                assert_eq!(after[0], before[0] + 1, "{shown}");
                assert_eq!(after[1], before[1] + 2, "{shown}");
            }
            400..=499 => {
                refused += 1;
                assert_eq!(after, before, "a refused upload stored something: {shown}");
                assert!(body["error"]["code"].is_string(), "{shown}");
                assert!(!body["error"]["message"].as_str().unwrap_or("").is_empty(), "{shown}");
            }
            _ => panic!("{shown}"),
        }
    }
    // Both outcomes occur, so neither branch is vacuous.
    assert!(accepted > 0 && refused > 0, "{accepted} accepted, {refused} refused");
    eprintln!("answers to hostile uploads (status, code): {statuses:?}");
    // What was accepted is still served.
    assert_eq!(app.get("/v1/batches").await.0, 200);
    app.finish().await;
}

#[tokio::test]
async fn batch_progress_objects_mesh_cancel_and_requeue() {
    let app = App::standard().await;
    let batch = app.upload_two_objects("progress").await;
    let id = batch["id"].as_str().unwrap();
    let (status, progress) = app.get(&format!("/v1/batches/{id}")).await;
    assert_eq!(status, 200);
    assert_eq!(progress["state"], "queued");
    assert_eq!(progress["jobs"]["available"], 2);
    assert_eq!(progress["objects"]["total"], 2);

    let (_, objects) = app.get(&format!("/v1/objects?batch={id}&category=mug")).await;
    let items = objects["items"].as_array().unwrap();
    assert_eq!(items.len(), 1);
    let mug = items[0]["id"].as_str().unwrap();
    let (status, detail) = app.get(&format!("/v1/objects/{mug}")).await;
    assert_eq!(status, 200);
    let parts: BTreeSet<&str> =
        detail["parts"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(parts, BTreeSet::from(["body", "handle"]));

    // The normalised mesh: 16 vertices, 24 faces; diagonal of the bounding box clipped into
    // DexGraspNet 3.0's [0.20, 0.50] m (the raw mug's diagonal is about 0.16 m, so 0.20 m).
    let obj = app
        .http
        .get(app.url(&format!("/v1/objects/{mug}/mesh")))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let vertices: Vec<[f64; 3]> = obj
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let c: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [c[0], c[1], c[2]]
        })
        .collect();
    assert_eq!(vertices.len(), 16);
    assert_eq!(obj.lines().filter(|l| l.starts_with("f ")).count(), 24);
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for v in &vertices {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    let diagonal = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    assert!((diagonal - 0.20).abs() < 1e-9, "normalised diagonal {diagonal}");

    let cancel = |path: String| {
        let http = app.http.clone();
        async move { http.post(path).bearer_auth(OPERATOR).send().await.unwrap() }
    };
    let r = cancel(app.url(&format!("/v1/batches/{id}/cancel"))).await;
    let (status, body) = app.answer("POST", r).await;
    assert_eq!(status, 200);
    let cancelled: Value = serde_json::from_slice(&body).expect("JSON");
    assert_eq!(cancelled["state"], "cancelled");
    let (_, progress) = app.get(&format!("/v1/batches/{id}")).await;
    assert_eq!(progress["state"], "cancelled");
    assert_eq!(progress["jobs"]["cancelled"], 2);
    let r = cancel(app.url(&format!("/v1/batches/{id}/requeue"))).await;
    assert_eq!(app.answer("POST", r).await.0, 409);
    let r = app.http.post(app.url(&format!("/v1/batches/{id}/cancel"))).send().await.unwrap();
    assert_eq!(app.answer("POST", r).await.0, 401);

    let (status, listing) = app.get("/v1/batches?limit=1").await;
    assert_eq!(status, 200);
    assert_eq!(listing["items"].as_array().unwrap().len(), 1);
    app.finish().await;
}

#[tokio::test]
async fn mesh_downloads_wait_for_a_conversion_place_within_the_request_timeout() {
    let app = App::spawn(RestConfig {
        operator_token: Some(OPERATOR.into()),
        max_concurrent_mesh_conversions: 1,
        request_timeout: Duration::from_secs(1),
        ..RestConfig::default()
    })
    .await;
    let batch = app.upload_two_objects("downloads").await;
    let id = batch["id"].as_str().unwrap();
    let (_, objects) = app.get(&format!("/v1/objects?batch={id}&category=mug")).await;
    let mug = objects["items"][0]["id"].as_str().unwrap().to_owned();
    let path = format!("/v1/objects/{mug}/mesh");
    // The one place is taken: a download waits for it, and past the request timeout it is a 503
    // with Retry-After, nothing converted.
    let taken = app.ctx.mesh_conversions.clone().acquire_owned().await.unwrap();
    let response = app.http.get(app.url(&path)).send().await.unwrap();
    assert_eq!(response.status(), 503);
    assert!(response.headers().contains_key("retry-after"));
    // A download waiting when the place comes free is served.
    let waiting = tokio::spawn({
        let (http, url) = (app.http.clone(), app.url(&path));
        async move { http.get(url).send().await.unwrap() }
    });
    // Wait until the download is inside the handler (it holds a request place), where the only
    // thing it can wait on is the conversion place.
    let places = app.ctx.config.max_concurrent_requests.max(1);
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    while app.ctx.limiter.available_permits() == places {
        assert!(std::time::Instant::now() < deadline, "the download never reached the server");
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    assert!(!waiting.is_finished(), "the download waits while the place is taken");
    drop(taken);
    let response = waiting.await.unwrap();
    assert_eq!(response.status(), 200);
    let obj = response.text().await.unwrap();
    assert_eq!(obj.lines().filter(|l| l.starts_with("f ")).count(), 24, "{obj}");
    app.finish().await;
}

/// Uploads a 320 000-face sphere (its normalised OBJ is about 14 MB, far more than a 4 KiB
/// receive buffer and the server's send buffer hold) and starts downloading its mesh with a
/// client that reads the head of the answer and then nothing more. Returns that client, the
/// mesh's path and the bytes it read.
async fn stalled_mesh_download(app: &App) -> (tokio::net::TcpStream, String, usize) {
    use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
    let manifest = json!({"objects": [{"name": "ball", "mesh": "ball.obj", "category": "ball"}]});
    let (status, batch) = app
        .upload(&manifest, &[("ball.obj", sphere_obj(400, 400).into_bytes())], Some(OPERATOR))
        .await;
    assert_eq!(status, 201, "{batch}");
    let ball = batch["objects"][0]["id"].as_str().unwrap().to_owned();
    let path = format!("/v1/objects/{ball}/mesh");
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.set_recv_buffer_size(4096).unwrap();
    let address = app.base.trim_start_matches("http://").parse().unwrap();
    let mut slow = socket.connect(address).await.unwrap();
    slow.write_all(format!("GET {path} HTTP/1.1\r\nhost: dexgrasp\r\n\r\n").as_bytes())
        .await
        .unwrap();
    let mut head = vec![0u8; 1024];
    let n = slow.read(&mut head).await.unwrap();
    assert!(head[..n].starts_with(b"HTTP/1.1 200"), "{}", String::from_utf8_lossy(&head[..n]));
    (slow, path, n)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_reader_keeps_its_download_place_until_it_has_the_mesh_or_goes() {
    let app = App::spawn(RestConfig {
        operator_token: Some(OPERATOR.into()),
        max_concurrent_mesh_conversions: 1,
        request_timeout: Duration::from_secs(3),
        ..RestConfig::default()
    })
    .await;
    let (slow, path, _) = stalled_mesh_download(&app).await;

    // Its text is not sent yet, so it keeps the one place: another download waits past the
    // request timeout.
    let (status, body) = app.get(&path).await;
    assert_eq!(status, 503, "{body}");
    // Once it goes away its place is free.
    drop(slow);
    let response = app.http.get(app.url(&path)).send().await.unwrap();
    assert_eq!(response.status(), 200);
    let length: usize = response.headers()["content-length"].to_str().unwrap().parse().unwrap();
    let obj = response.text().await.unwrap();
    assert_eq!(obj.len(), length);
    assert_eq!(obj.lines().filter(|l| l.starts_with("f ")).count(), 2 * 400 * 399);
    app.finish().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_stops_reading_is_cut_off_after_the_send_timeout() {
    use tokio::io::AsyncReadExt as _;
    let app = App::spawn(RestConfig {
        operator_token: Some(OPERATOR.into()),
        max_concurrent_mesh_conversions: 1,
        request_timeout: Duration::from_secs(20),
        send_timeout: Duration::from_secs(1),
        ..RestConfig::default()
    })
    .await;
    let (mut slow, path, n) = stalled_mesh_download(&app).await;

    // The stalled download is closed a second later and its place is free: the next download
    // is served well within its 20 s request timeout.
    let started = std::time::Instant::now();
    let response = app.http.get(app.url(&path)).send().await.unwrap();
    assert_eq!(response.status(), 200);
    let length: usize = response.headers()["content-length"].to_str().unwrap().parse().unwrap();
    assert_eq!(response.bytes().await.unwrap().len(), length);
    assert!(started.elapsed() < Duration::from_secs(15), "waited {:?}", started.elapsed());
    // What the stalled client reads now ends short of the text.
    let mut rest = Vec::new();
    let _ = slow.read_to_end(&mut rest).await;
    assert!(n + rest.len() < length, "the stalled client got all {length} bytes");
    app.finish().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_beyond_the_cap_wait_until_one_closes() {
    let app = App::spawn(RestConfig { max_connections: 2, ..RestConfig::default() }).await;
    let address: std::net::SocketAddr = app.base.trim_start_matches("http://").parse().unwrap();
    let idle = [
        tokio::net::TcpStream::connect(address).await.unwrap(),
        tokio::net::TcpStream::connect(address).await.unwrap(),
    ];
    // Both places are taken: a third connection is not served.
    let client = || reqwest::Client::builder().timeout(Duration::from_secs(1)).build().unwrap();
    let refused = client().get(app.url("/healthz")).send().await;
    assert!(refused.as_ref().is_err_and(reqwest::Error::is_timeout), "{refused:?}");
    // Once one closes, the next is served.
    let [first, _second] = idle;
    drop(first);
    let served = client().get(app.url("/healthz")).send().await.unwrap();
    assert_eq!(served.status(), 200);
    app.finish().await;
}

#[tokio::test]
async fn a_handler_that_panics_answers_500_in_the_error_shape_and_the_server_goes_on() {
    let app = App::standard().await;
    // One panicking route behind the guard every `/v1` route passes, sharing the app's context
    // (its request places and metrics).
    async fn boom() -> &'static str {
        panic!("a handler bug")
    }
    let router = axum::Router::new()
        .route("/v1/boom", axum::routing::get(boom))
        .route_layer(axum::middleware::from_fn_with_state(
            app.ctx.clone(),
            dexgrasp_coordinator::rest::metrics::guard,
        ))
        .with_state(app.ctx.clone());
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let server = tokio::spawn(async move { axum::serve(listener, router).await.unwrap() });
    let places = app.ctx.limiter.available_permits();
    for _ in 0..2 {
        let response = app.http.get(format!("{base}/v1/boom")).send().await.expect("answered");
        assert_eq!(response.status(), 500);
        let body: Value = response.json().await.unwrap();
        assert_eq!(body["error"]["code"], "internal", "{body}");
        assert_eq!(body["error"]["message"], "internal error", "{body}");
    }
    // The request places came back, the answers were counted, and the API still serves.
    assert_eq!(app.ctx.limiter.available_permits(), places);
    let metrics = app.http.get(app.url("/metrics")).send().await.unwrap().text().await.unwrap();
    let line = metrics
        .lines()
        .find(|l| l.starts_with("dexgrasp_http_requests_total") && l.contains("/v1/boom"))
        .unwrap_or_else(|| panic!("no count of the panicking route:\n{metrics}"));
    assert!(line.contains(r#"status="500""#) && line.ends_with(" 2"), "{line}");
    assert_eq!(app.get("/v1/batches").await.0, 200);
    server.abort();
    app.finish().await;
}

/// 400 seeded hostile reads (`DEXGRASP_HOSTILE_READS=N` sends N) of every GET route: unknown,
/// repeated and empty parameters, values that are huge, negative, non-finite, not UTF-8 once
/// decoded, badly percent-encoded or 5 000 bytes long, cursors from another query or made up,
/// and ids of every wrong shape. Each is answered 200 or a 4xx in the error shape, never a 5xx
/// or a dropped connection.
#[tokio::test]
async fn hostile_reads_are_answered_200_or_a_4xx_in_the_error_shape() {
    use rand::{Rng, SeedableRng};
    let app = App::standard().await;
    let batch = app.upload_two_objects("reads").await;
    app.ingest(&batch, 30).await;
    let batch_id = batch["id"].as_str().unwrap().to_owned();
    let object_id = batch["objects"][0]["id"].as_str().unwrap().to_owned();
    let (_, page) = app.get("/v1/grasps?limit=5").await;
    let cursor = page["next_cursor"].as_str().expect("a next page").to_owned();
    let long = "x".repeat(5000);
    let keys = [
        "object",
        "batch",
        "category",
        "part",
        "style",
        "finger",
        "min_q1",
        "max_pen_mm",
        "valid",
        "limit",
        "cursor",
        "x",
        "",
        "limit[]",
    ];
    let values = [
        "",
        "0",
        "-1",
        "1e308",
        "-1e308",
        "nan",
        "inf",
        "%00",
        "%ff%fe",
        "%",
        "%zz",
        "+",
        "99999999999999999999",
        "1.5",
        "wrap",
        "WRAP",
        "thumb",
        "palm",
        "true",
        "yes",
        &batch_id,
        &object_id,
        "00000000-0000-0000-0000-000000000000",
        "not-a-uuid",
        &cursor,
        "zz",
        "6772617370733a616263",
        "mug",
        "body",
        &long,
    ];
    let ids =
        ["1", "0", "-1", "99999999999999999999", &object_id, &batch_id, "%2e%2e", "%00", &long];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1224);
    let cases = std::env::var("DEXGRASP_HOSTILE_READS").ok().and_then(|v| v.parse().ok());
    let mut statuses = BTreeMap::new();
    for case in 0..cases.unwrap_or(400) {
        let id = ids[rng.gen_range(0..ids.len())];
        let path = match rng.gen_range(0..9) {
            0 => "/v1/export".to_owned(),
            1 => "/v1/objects".to_owned(),
            2 => "/v1/batches".to_owned(),
            3 => "/v1/stats".to_owned(),
            4 => format!("/v1/grasps/{id}"),
            5 => format!("/v1/objects/{id}"),
            6 => format!("/v1/batches/{id}"),
            7 => format!("/v1/objects/{id}/mesh"),
            _ => "/v1/grasps".to_owned(),
        };
        let query: Vec<String> = (0..rng.gen_range(0..4))
            .map(|_| {
                let key = keys[rng.gen_range(0..keys.len())];
                format!("{key}={}", values[rng.gen_range(0..values.len())])
            })
            .collect();
        let url = format!("{}{path}?{}", app.base, query.join("&"));
        let response = app.http.get(&url).send().await.unwrap_or_else(|e| panic!("{url}: {e}"));
        let (status, body) = app.answer("GET", response).await;
        let shown = || {
            format!(
                "case {case}: GET {url} → {status} {}",
                String::from_utf8_lossy(&body[..body.len().min(300)])
            )
        };
        *statuses.entry(status).or_insert(0) += 1;
        match status {
            200 => {}
            400..=499 => {
                let error: Value =
                    serde_json::from_slice(&body).unwrap_or_else(|_| panic!("{}", shown()));
                assert!(error["error"]["code"].is_string(), "{}", shown());
                assert!(error["error"]["message"].is_string(), "{}", shown());
            }
            _ => panic!("{}", shown()),
        }
    }
    assert!(statuses.contains_key(&200) && statuses.keys().any(|s| *s >= 400), "{statuses:?}");
    eprintln!("answers to hostile reads by status: {statuses:?}");
    app.finish().await;
}

/// Answers that no handler writes, axum's own rejections, are in the error shape too: a method a
/// route does not serve (405, with `Allow`), a path id that is not UTF-8 once decoded, an upload
/// that is not multipart (after the token check: without the token it is a 401); and empty or
/// repeated parameters are refused rather than read as "no filter" or "the last one wins".
/// Nothing is stored by any of them.
#[tokio::test]
async fn answers_no_handler_writes_are_in_the_error_shape_too() {
    let app = App::standard().await;
    let batch = app.upload_two_objects("shapes").await;
    app.ingest(&batch, 12).await;
    let before = app.stored_counts().await;
    let send = |method: &str, path: &str, token: Option<&str>, body: Option<&str>| {
        let method = reqwest::Method::from_bytes(method.as_bytes()).expect("a method");
        let mut request = app.http.request(method, app.url(path));
        if let Some(token) = token {
            request = request.bearer_auth(token);
        }
        if let Some(body) = body {
            request = request.header("content-type", "text/plain").body(body.to_owned());
        }
        request.send()
    };
    let error_of = |body: &[u8]| -> (String, String) {
        let body: Value = serde_json::from_slice(body).expect("JSON");
        let text = |k: &str| body["error"][k].as_str().unwrap_or_default().to_owned();
        (text("code"), text("message"))
    };
    for (method, path, allowed) in [
        ("DELETE", "/v1/grasps", "GET"),
        ("PUT", "/v1/batches", "POST"),
        ("PATCH", "/healthz", "GET"),
        ("DELETE", "/v1/objects/x", "GET"),
        ("GET", "/v1/batches/x/cancel", "POST"),
    ] {
        let response = send(method, path, Some(OPERATOR), None).await.expect("answered");
        let allow = response.headers().get("allow").map(|v| v.to_str().unwrap().to_owned());
        let (status, body) = app.answer(method, response).await;
        assert_eq!(status, 405, "{method} {path}");
        assert!(
            allow.as_deref().is_some_and(|a| a.contains(allowed)),
            "{method} {path}: {allow:?}"
        );
        let (code, message) = error_of(&body);
        assert_eq!(code, "method_not_allowed", "{method} {path}");
        assert!(message.contains(path) && message.contains(method), "{message}");
    }
    for (method, path) in [
        ("GET", "/v1/objects/%ff"),
        ("GET", "/v1/grasps/%ff%fe"),
        ("POST", "/v1/batches/%c3/cancel"),
    ] {
        let response = send(method, path, Some(OPERATOR), None).await.expect("answered");
        let (status, body) = app.answer(method, response).await;
        assert_eq!(status, 400, "{method} {path}");
        let (code, message) = error_of(&body);
        assert_eq!(code, "bad_request", "{method} {path}");
        assert!(message.contains("UTF-8"), "{method} {path}: {message}");
    }
    for (token, status, code, says) in [
        (Some(OPERATOR), 400, "bad_request", "multipart"),
        (None, 401, "unauthorized", "operator token"),
    ] {
        let response = send("POST", "/v1/batches", token, Some("objects")).await.expect("answered");
        let (got, body) = app.answer("POST", response).await;
        assert_eq!(got, status, "{token:?}");
        let (got_code, message) = error_of(&body);
        assert_eq!(got_code, code);
        assert!(message.contains(says), "{message}");
    }
    for (query, says) in [
        ("object=", "`object` is empty"),
        ("category=%20", "`category` is empty"),
        ("style=wrap&style=pinch", "`style` is given more than once"),
        ("limit=5&limit=6", "`limit` is given more than once"),
    ] {
        let (status, body) = app.get(&format!("/v1/grasps?{query}")).await;
        assert_eq!(status, 400, "{query}: {body}");
        let message = body["error"]["message"].as_str().unwrap_or_default();
        assert!(message.contains(says), "{query}: {message}");
    }
    // What may repeat does, and a page size of any length is capped rather than refused.
    let (status, page) = app.get("/v1/grasps?finger=thumb&finger=index").await;
    assert_eq!(status, 200, "{page}");
    let (status, page) = app.get("/v1/grasps?limit=100000000000000000000").await;
    assert_eq!(status, 200, "{page}");
    assert_eq!(page["items"].as_array().map(Vec::len), Some(24), "every grasp on one page");
    assert_eq!(app.stored_counts().await, before, "nothing stored");
    app.finish().await;
}

#[tokio::test]
async fn openapi_lists_every_route_and_every_listed_route_is_served() {
    let app = App::standard().await;
    let (status, doc) = app.get("/openapi.json").await;
    assert_eq!(status, 200);
    assert_eq!(&doc, app.schema.document(), "answers are checked against the served document");
    // Reads are public here: no read operation asks for a token or lists a 401; a coordinator
    // with a read token documents both.
    let grasps = &doc["paths"]["/v1/grasps"]["get"];
    assert!(grasps.get("security").is_none() && grasps["responses"].get("401").is_none());
    let gated = ApiSchema::with_reads_gated(true);
    let grasps = &gated.document()["paths"]["/v1/grasps"]["get"];
    assert!(grasps["security"].is_array() && grasps["responses"]["401"].is_object());
    let upload = &doc["paths"]["/v1/batches"]["post"];
    assert!(upload["security"].is_array() && upload["responses"]["401"].is_object());
    let documented: BTreeSet<String> = doc["paths"].as_object().unwrap().keys().cloned().collect();

    // The routes the router serves, read from its source (independent of the document).
    let source = include_str!("../../services/coordinator/src/rest/mod.rs");
    let served: BTreeSet<String> = source
        .match_indices(".route(")
        .filter_map(|(at, _)| {
            let rest = source[at + ".route(".len()..].trim_start().strip_prefix('"')?;
            Some(rest[..rest.find('"')?].to_owned())
        })
        .collect();
    assert!(served.len() >= 15, "{served:?}");
    assert_eq!(served, documented, "every served route is documented and vice versa");

    // Every documented operation is routed (answers anything but the unknown-route 404).
    for (path, item) in doc["paths"].as_object().unwrap() {
        for method in item.as_object().unwrap().keys() {
            let url = app.url(&path.replace("{id}", &uuid::Uuid::new_v4().to_string()));
            let request = match method.as_str() {
                "get" => app.http.get(url),
                "post" => app.http.post(url),
                other => panic!("unexpected method {other}"),
            };
            let response = request.send().await.unwrap();
            let (_, body) = app.answer(method, response).await;
            let body: Value = serde_json::from_slice(&body).unwrap_or(Value::Null);
            let message = body["error"]["message"].as_str().unwrap_or("");
            assert!(!message.starts_with("no route"), "{method} {path} is not routed");
        }
    }
    app.finish().await;
}

fn example_file(path: &str) -> Vec<u8> {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/objects").join(path);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_upload_of_two_example_objects_completes_through_real_workers() {
    use dexgrasp_e2e::{eventually, CoordinatorOptions, CoordinatorProcess, WorkerProcess, TOKEN};

    let db = TestDatabase::create(4).await.expect("fresh test database");
    let store = PgStore::new(db.pool().clone(), PgStoreConfig::default());
    let coordinator = CoordinatorProcess::spawn(
        db.url(),
        &CoordinatorOptions { operator_token: Some(OPERATOR.into()), ..Default::default() },
    );
    let base = format!("http://{}", coordinator.rest);
    let http = reqwest::Client::new();
    let (inits, shard) = (4u64, 2u64);
    let manifest = json!({
        "name": "examples",
        "options": {
            "styles": ["wrap", "pinch"], "inits_per_part": inits, "shard_size": shard, "seed": 5,
            "config": {
                "prepare": {"samples_per_part": 256, "sdf_spacing": 0.005, "sdf_exact_band": 0.01,
                            "vhacd_resolution": 16},
                "synth": {"optim": {"iterations": 20}},
                "validate": {"sim": {"push_duration_s": 0.5}}
            }
        },
        "objects": [
            {"name": "mug", "mesh": "mug.obj", "category": "mug"},
            {"name": "hammer", "mesh": "hammer.obj"}
        ]
    });
    let mut form = reqwest::multipart::Form::new().text("manifest", manifest.to_string());
    for (name, path) in [("mug.obj", "mug/mug.obj"), ("hammer.obj", "hammer/hammer.obj")] {
        form =
            form.part("file", reqwest::multipart::Part::bytes(example_file(path)).file_name(name));
    }
    let response = http
        .post(format!("{base}/v1/batches"))
        .bearer_auth(OPERATOR)
        .multipart(form)
        .send()
        .await
        .expect("POST /v1/batches");
    assert_eq!(response.status(), 201);
    // Real prepared objects, records and progress: each answer is checked against the API's
    // document as well as read.
    let schema = Arc::new(ApiSchema::new());
    let checked = |method: &'static str, response: reqwest::Response| {
        let schema = schema.clone();
        async move {
            let (_, body) = schema.read(method, response).await;
            serde_json::from_slice::<Value>(&body).expect("JSON body")
        }
    };
    let batch = checked("POST", response).await;
    let id = batch["id"].as_str().unwrap().to_owned();
    let _worker = WorkerProcess::spawn(&coordinator.grpc_url(), "api-worker", 2, TOKEN, 5.0);

    let get = |path: String| {
        let (http, base, checked) = (http.clone(), base.clone(), &checked);
        async move {
            let response = http.get(format!("{base}{path}")).send().await.expect("GET");
            assert_eq!(response.status(), 200, "{path}");
            checked("GET", response).await
        }
    };
    let progress = eventually("the batch to finish", Duration::from_secs(120), || {
        let progress = get(format!("/v1/batches/{id}"));
        async move {
            let p = progress.await;
            let open = p["jobs"]["available"].as_u64()? + p["jobs"]["running"].as_u64()?;
            (open == 0).then_some(p)
        }
    })
    .await;
    // Per object: 1 prepare + 2 parts × 2 styles × 2 shards, each synthesized then validated.
    let per_object = 1 + 2 * (2 * 2 * (inits / shard));
    assert_eq!(progress["jobs"]["completed"].as_u64(), Some(2 * per_object), "{progress}");
    assert_eq!(progress["jobs"]["dead"], 0, "{progress}");

    let mut valid_total = 0;
    for object in batch["objects"].as_array().unwrap() {
        let object_id = object["id"].as_str().unwrap();
        let detail = get(format!("/v1/objects/{object_id}")).await;
        let parts = detail["parts"].as_array().unwrap();
        assert_eq!(parts.len(), 2, "{detail}");
        for part in parts {
            assert!(!part["category"].as_str().unwrap_or("").is_empty(), "{part}");
            assert!(part["obb"].is_object(), "{part}");
        }
        // The yields add up to the candidates, whatever the valid fraction.
        let yields = store.object_yields(object_id.parse().unwrap()).await.unwrap();
        assert_eq!(yields.len(), 2 * 2, "one row per part and style: {yields:?}");
        for y in &yields {
            assert_eq!(y.candidates, inits, "{y:?}");
            let rejected = y.candidates - y.valid;
            assert!(y.rejections.values().sum::<u64>() >= rejected, "{y:?}");
            assert!(y.rejections.values().all(|&n| n <= rejected), "{y:?}");
        }
        let valid: u64 = yields.iter().map(|y| y.valid).sum();
        let grasps = get(format!("/v1/grasps?object={object_id}&limit=1000")).await;
        let items = grasps["items"].as_array().unwrap();
        assert_eq!(items.len() as u64, valid, "one grasp row per valid candidate");
        for item in items {
            let record: GraspRecord = serde_json::from_value(item.clone()).expect("a record");
            let v = record.validation.expect("validated");
            assert!(v.valid, "{item}");
            assert!(v.caption.contains(object["category"].as_str().unwrap()), "{}", v.caption);
        }
        valid_total += valid;
    }
    let stats = get(format!("/v1/stats?batch={id}")).await;
    assert_eq!(stats["grasps"].as_u64(), Some(valid_total), "{stats}");
    drop(coordinator);
    db.drop_database().await.expect("drop test database");
}
