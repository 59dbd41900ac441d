//! Structural checks of the deployment files (Docker does not run on the test machines): the
//! Compose file, the Dockerfile and the Kubernetes manifests parse, name the right images, ports,
//! health checks and dependencies, and pass only environment variables that the `dexgrasp`
//! binary actually accepts (read from its `--help`, which lists each flag's `[env: …]`).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::Deserialize as _;
use serde_yaml::Value;

/// The REST port (health endpoints, API, metrics) and the workers' gRPC port inside containers.
const REST_PORT: u64 = 8080;
const GRPC_PORT: u64 = 50051;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ has a parent").to_path_buf()
}

fn read(path: &str) -> String {
    let full = repo_root().join(path);
    std::fs::read_to_string(&full).unwrap_or_else(|e| panic!("cannot read {}: {e}", full.display()))
}

fn yaml_documents(path: &str) -> Vec<Value> {
    let text = read(path);
    serde_yaml::Deserializer::from_str(&text)
        .map(|doc| {
            let mut value = Value::deserialize(doc).unwrap_or_else(|e| panic!("{path}: {e}"));
            value.apply_merge().unwrap_or_else(|e| panic!("{path}: merge keys: {e}"));
            value
        })
        .filter(|v| !v.is_null())
        .collect()
}

/// The `dexgrasp` binary built by `cargo build -p dexgrasp-cli` (scripts/test does this first).
fn dexgrasp_binary() -> PathBuf {
    if let Ok(path) = std::env::var("DEXGRASP_BIN") {
        return PathBuf::from(path);
    }
    let target = std::env::var("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| repo_root().join("target"));
    let candidates = [target.join("debug/dexgrasp"), target.join("release/dexgrasp")];
    candidates.iter().find(|p| p.is_file()).cloned().unwrap_or_else(|| {
        panic!(
            "no dexgrasp binary under {} (hint: run `cargo build -p dexgrasp-cli` first)",
            target.display()
        )
    })
}

/// Environment variables a subcommand reads, from clap's `[env: NAME=…]` help annotations.
fn accepted_env(subcommand: &str) -> BTreeSet<String> {
    let output = Command::new(dexgrasp_binary())
        .args([subcommand, "--help"])
        .output()
        .expect("run dexgrasp --help");
    assert!(output.status.success(), "dexgrasp {subcommand} --help failed");
    let help = String::from_utf8_lossy(&output.stdout);
    let mut names: BTreeSet<String> = help
        .match_indices("[env: ")
        .filter_map(|(at, _)| {
            let rest = &help[at + "[env: ".len()..];
            let end = rest.find(['=', ']'])?;
            Some(rest[..end].to_owned())
        })
        .collect();
    // Read by `main` for every subcommand (the logging filter), not a clap flag.
    names.insert("DEXGRASP_LOG".to_owned());
    names
}

fn env_keys(map: &Value) -> BTreeSet<String> {
    match map {
        Value::Mapping(m) => m.keys().filter_map(|k| k.as_str().map(str::to_owned)).collect(),
        Value::Sequence(items) => items
            .iter()
            .filter_map(|item| item.as_str()?.split('=').next().map(str::to_owned))
            .collect(),
        _ => BTreeSet::new(),
    }
}

fn assert_accepted(who: &str, given: &BTreeSet<String>, accepted: &BTreeSet<String>) {
    let unknown: Vec<&String> = given.iter().filter(|k| !accepted.contains(*k)).collect();
    assert!(
        unknown.is_empty(),
        "{who} is given {unknown:?}, which the binary does not read (it reads {accepted:?})"
    );
}

fn container_ports(service: &Value) -> BTreeSet<u64> {
    service["ports"]
        .as_sequence()
        .map(|ports| {
            ports.iter().filter_map(|p| p.as_str()?.rsplit(':').next()?.parse().ok()).collect()
        })
        .unwrap_or_default()
}

#[test]
fn compose_services_images_ports_health_and_dependencies() {
    let docs = yaml_documents("docker-compose.yml");
    let compose = &docs[0];
    let services = &compose["services"];
    for name in ["postgres", "coordinator", "worker"] {
        assert!(services[name].is_mapping(), "service `{name}` missing");
    }

    let postgres = &services["postgres"];
    let image = postgres["image"].as_str().expect("postgres image");
    assert!(image.starts_with("postgres:"), "official postgres image, got {image}");
    let volumes = postgres["volumes"].as_sequence().expect("postgres volume");
    assert!(volumes
        .iter()
        .any(|v| v.as_str().is_some_and(|v| v.ends_with(":/var/lib/postgresql/data"))));
    let named = volumes[0].as_str().and_then(|v| v.split(':').next()).expect("named volume");
    assert!(compose["volumes"][named].is_mapping() || compose["volumes"][named].is_null());
    assert!(compose["volumes"].get(named).is_some(), "volume `{named}` declared");
    let command = format!("{:?}", postgres["command"]);
    assert!(command.contains("wal_buffers=64MB"), "ingestion-sized WAL buffers, got {command}");
    let pg_check = format!("{:?}", postgres["healthcheck"]["test"]);
    assert!(pg_check.contains("pg_isready"), "postgres health check uses pg_isready");

    let coordinator = &services["coordinator"];
    let worker = &services["worker"];
    for (name, svc) in [("coordinator", coordinator), ("worker", worker)] {
        assert_eq!(svc["build"]["dockerfile"].as_str(), Some("deploy/Dockerfile"), "{name} build");
        assert!(svc["image"].as_str().is_some_and(|i| i.contains("dexgrasp")), "{name} image");
    }
    assert_eq!(
        coordinator["depends_on"]["postgres"]["condition"].as_str(),
        Some("service_healthy"),
        "coordinator waits for a healthy database"
    );
    assert_eq!(container_ports(coordinator), BTreeSet::from([REST_PORT, GRPC_PORT]));
    let check = format!("{:?}", coordinator["healthcheck"]["test"]);
    assert!(
        check.contains(&format!("127.0.0.1:{REST_PORT}/readyz")),
        "coordinator health: {check}"
    );
    assert_eq!(coordinator["command"][0].as_str(), Some("coordinator"));

    // Workers scale with `--scale worker=N`: no fixed name, no host ports.
    assert_eq!(worker["command"][0].as_str(), Some("worker"));
    assert!(worker.get("container_name").is_none() && worker.get("ports").is_none());
    let grace = worker["stop_grace_period"].as_str().expect("worker stop_grace_period");
    assert!(grace.ends_with('m') || grace.trim_end_matches('s').parse::<u64>().unwrap_or(0) >= 30);
    let coordinator_url = worker["environment"]["DEXGRASP_COORDINATOR"].as_str().expect("url");
    assert_eq!(coordinator_url, format!("http://coordinator:{GRPC_PORT}"));
    let db_url = coordinator["environment"]["DEXGRASP_DATABASE_URL"].as_str().expect("db url");
    assert!(db_url.contains("@postgres:5432/"), "coordinator reaches the `postgres` service");
}

#[test]
fn compose_variables_are_documented_in_env_example() {
    let compose = read("docker-compose.yml");
    let example = read(".env.example");
    let documented: BTreeSet<&str> = example
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .filter_map(|l| l.split_once('=').map(|(k, _)| k.trim()))
        .collect();
    let mut rest = compose.as_str();
    let mut referenced = BTreeSet::new();
    while let Some(at) = rest.find("${") {
        rest = &rest[at + 2..];
        let end = rest.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(0);
        referenced.insert(rest[..end].to_owned());
    }
    assert!(
        referenced.contains("DEXGRASP_OPERATOR_TOKEN")
            && referenced.contains("DEXGRASP_WORKER_TOKEN")
    );
    let missing: Vec<&String> =
        referenced.iter().filter(|v| !documented.contains(v.as_str())).collect();
    assert!(missing.is_empty(), ".env.example lacks {missing:?}");
    assert!(read(".gitignore").lines().any(|l| l.trim() == ".env"), ".env is never committed");
}

#[test]
fn compose_environment_is_what_the_binary_reads() {
    let docs = yaml_documents("docker-compose.yml");
    let services = &docs[0]["services"];
    for name in ["coordinator", "worker"] {
        let given = env_keys(&services[name]["environment"]);
        assert_accepted(&format!("compose `{name}`"), &given, &accepted_env(name));
    }
}

#[test]
fn dockerfile_is_multi_stage_non_root_with_health_check() {
    let dockerfile = read("deploy/Dockerfile");
    let instructions: Vec<&str> = dockerfile
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .collect();
    let froms = instructions.iter().filter(|l| l.starts_with("FROM ")).count();
    assert!(froms >= 2, "multi-stage build");
    assert!(instructions.iter().any(|l| l.starts_with("COPY --from=build")));
    let user = instructions.iter().rev().find(|l| l.starts_with("USER ")).expect("USER");
    assert!(!user.contains("root") && !user.ends_with(" 0"), "non-root: {user}");
    let health =
        instructions.iter().position(|l| l.starts_with("HEALTHCHECK")).expect("HEALTHCHECK");
    let health_cmd = instructions[health..=health + 1].join(" ");
    assert!(health_cmd.contains(&format!(":{REST_PORT}/healthz")), "{health_cmd}");
    assert!(instructions.iter().any(|l| l.starts_with("ENTRYPOINT [\"dexgrasp\"]")));
    let expose = instructions.iter().find(|l| l.starts_with("EXPOSE")).expect("EXPOSE");
    assert!(expose.contains(&REST_PORT.to_string()) && expose.contains(&GRPC_PORT.to_string()));
}

/// All Kubernetes objects of `deploy/k8s/`, by (kind, name).
fn k8s_objects() -> Vec<Value> {
    let dir = repo_root().join("deploy/k8s");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("deploy/k8s")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    files.sort();
    files
        .iter()
        .flat_map(|f| {
            yaml_documents(&format!("deploy/k8s/{}", f.file_name().unwrap().to_string_lossy()))
        })
        .collect()
}

fn find<'a>(objects: &'a [Value], kind: &str, name: &str) -> &'a Value {
    objects
        .iter()
        .find(|o| o["kind"].as_str() == Some(kind) && o["metadata"]["name"].as_str() == Some(name))
        .unwrap_or_else(|| panic!("no {kind} `{name}` in deploy/k8s"))
}

#[test]
fn kubernetes_manifests_probes_ports_grace_and_references() {
    let objects = k8s_objects();
    let kustomization = &yaml_documents("deploy/k8s/kustomization.yaml")[0];
    for resource in kustomization["resources"].as_sequence().expect("resources") {
        let file = resource.as_str().expect("resource path");
        assert!(repo_root().join("deploy/k8s").join(file).is_file(), "kustomization lists {file}");
    }
    let config = find(&objects, "ConfigMap", "dexgrasp-config");
    let secret = find(&objects, "Secret", "dexgrasp-secrets");
    for token in ["DEXGRASP_WORKER_TOKEN", "DEXGRASP_OPERATOR_TOKEN", "DEXGRASP_DATABASE_URL"] {
        assert!(secret["stringData"].get(token).is_some(), "Secret holds {token}");
    }

    let coordinator = find(&objects, "Deployment", "dexgrasp-coordinator");
    let pod = &coordinator["spec"]["template"]["spec"];
    let container = &pod["containers"][0];
    assert_eq!(container["image"].as_str(), Some("dexgrasp"));
    assert_eq!(container["args"][0].as_str(), Some("coordinator"));
    let ports: BTreeSet<u64> = container["ports"]
        .as_sequence()
        .expect("ports")
        .iter()
        .filter_map(|p| p["containerPort"].as_u64())
        .collect();
    assert_eq!(ports, BTreeSet::from([REST_PORT, GRPC_PORT]));
    assert_eq!(container["livenessProbe"]["httpGet"]["path"].as_str(), Some("/healthz"));
    assert_eq!(container["readinessProbe"]["httpGet"]["path"].as_str(), Some("/readyz"));
    assert_eq!(pod["securityContext"]["runAsNonRoot"].as_bool(), Some(true));
    let labels = &coordinator["spec"]["template"]["metadata"]["labels"];

    let service = find(&objects, "Service", "dexgrasp-coordinator");
    for (key, value) in service["spec"]["selector"].as_mapping().expect("selector") {
        assert_eq!(&labels[key.as_str().unwrap()], value, "Service selects the coordinator pods");
    }
    let service_ports: BTreeSet<u64> = service["spec"]["ports"]
        .as_sequence()
        .expect("service ports")
        .iter()
        .filter_map(|p| p["port"].as_u64())
        .collect();
    assert_eq!(service_ports, BTreeSet::from([REST_PORT, GRPC_PORT]));
    assert_eq!(
        config["data"]["DEXGRASP_COORDINATOR"].as_str(),
        Some(format!("http://dexgrasp-coordinator:{GRPC_PORT}").as_str())
    );

    let worker = find(&objects, "Deployment", "dexgrasp-worker");
    let worker_pod = &worker["spec"]["template"]["spec"];
    let grace = worker_pod["terminationGracePeriodSeconds"].as_u64().expect("grace period");
    assert!(grace >= 60, "workers get time to drain: {grace}s");
    assert_eq!(worker_pod["containers"][0]["args"][0].as_str(), Some("worker"));

    // Every referenced ConfigMap/Secret key exists.
    for deployment in [coordinator, worker] {
        for container in deployment["spec"]["template"]["spec"]["containers"].as_sequence().unwrap()
        {
            for env in container["env"].as_sequence().into_iter().flatten() {
                let from = &env["valueFrom"];
                if let Some(key) = from["configMapKeyRef"]["key"].as_str() {
                    assert!(config["data"].get(key).is_some(), "ConfigMap lacks {key}");
                }
                if let Some(key) = from["secretKeyRef"]["key"].as_str() {
                    assert!(secret["stringData"].get(key).is_some(), "Secret lacks {key}");
                }
            }
        }
    }
}

#[test]
fn kubernetes_environment_is_what_the_binary_reads() {
    let objects = k8s_objects();
    let config = find(&objects, "ConfigMap", "dexgrasp-config");
    let secret = find(&objects, "Secret", "dexgrasp-secrets");
    for (name, subcommand) in
        [("dexgrasp-coordinator", "coordinator"), ("dexgrasp-worker", "worker")]
    {
        let deployment = find(&objects, "Deployment", name);
        let container = &deployment["spec"]["template"]["spec"]["containers"][0];
        let mut given = BTreeSet::new();
        for env in container["env"].as_sequence().into_iter().flatten() {
            given.insert(env["name"].as_str().expect("env name").to_owned());
        }
        for source in container["envFrom"].as_sequence().into_iter().flatten() {
            if source.get("configMapRef").is_some() {
                given.extend(env_keys(&config["data"]));
            }
            if source.get("secretRef").is_some() {
                given.extend(env_keys(&secret["stringData"]));
            }
        }
        // envFrom hands the whole ConfigMap to the coordinator, including the workers' settings;
        // those are harmless there, so only the keys the coordinator must understand are checked.
        let accepted = accepted_env(subcommand);
        if subcommand == "coordinator" {
            let worker_only = accepted_env("worker");
            given.retain(|k| !worker_only.contains(k) || accepted.contains(k));
        }
        assert_accepted(name, &given, &accepted);
    }
}
