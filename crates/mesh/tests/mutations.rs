//! Mutated inputs: every loader, and `prepare` on whatever still loads, answers a corrupted file
//! with a result or an error, never a panic.
//!
//! Each case starts from a valid closed tetrahedron in one of the formats the loader reads
//! (OBJ, ASCII and binary STL, ASCII and binary PLY, glTF with an embedded buffer, GLB, SAMesh
//! labels and names, an object manifest), applies one to four seeded mutations (bit flips,
//! structural bytes, deleted, repeated or truncated ranges, numbers replaced by hostile ones
//! such as `nan`, `1e308` or `4294967296`, binary words replaced by NaN, infinity or huge
//! counts) and loads the result. The cases are a function of their seed, so a failure names the
//! seed and format that reproduce it, and the mutated file is kept for reading. The suite runs
//! 300 cases per file; `DEXGRASP_MUTATION_CASES=N` runs N.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use dexgrasp_mesh::{load_object, prepare, LoadOptions, PrepareConfig};

#[path = "common/glb.rs"]
mod glb;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mutated cases per seed file (each loads in well under a millisecond; the few that load
/// are prepared at a coarse resolution); `DEXGRASP_MUTATION_CASES` asks for more (or fewer).
const CASES: u64 = 300;

fn cases() -> u64 {
    std::env::var("DEXGRASP_MUTATION_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(CASES)
}

const TETRA: [[f32; 3]; 4] = [[0., 0., 0.], [0.1, 0., 0.], [0., 0.1, 0.], [0., 0., 0.1]];
/// Outward-facing triangles of [`TETRA`].
const FACES: [[u32; 3]; 4] = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]];

fn obj() -> Vec<u8> {
    let mut s = String::new();
    for v in TETRA {
        s.push_str(&format!("v {} {} {}\n", v[0], v[1], v[2]));
    }
    s.push_str("vn 0 0 1\nvt 0.5 0.5\ng bottom\n");
    let [a, b, c] = FACES[0].map(|i| i + 1);
    s.push_str(&format!("f {a}/1/1 {b}/1/1 {c}/1/1\ng sides\n"));
    for f in &FACES[1..] {
        let [a, b, c] = f.map(|i| i + 1);
        s.push_str(&format!("f {a} {b} {c}\n"));
    }
    s.into_bytes()
}

fn stl_ascii() -> Vec<u8> {
    let mut s = String::from("solid tetra\n");
    for f in FACES {
        s.push_str("facet normal 0 0 0\nouter loop\n");
        for i in f {
            let v = TETRA[i as usize];
            s.push_str(&format!("vertex {} {} {}\n", v[0], v[1], v[2]));
        }
        s.push_str("endloop\nendfacet\n");
    }
    s.push_str("endsolid tetra\n");
    s.into_bytes()
}

fn stl_binary() -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&(FACES.len() as u32).to_le_bytes());
    for f in FACES {
        b.extend_from_slice(&[0u8; 12]);
        for i in f {
            for c in TETRA[i as usize] {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0u8; 2]);
    }
    b
}

fn ply_header(format: &str) -> String {
    format!(
        "ply\nformat {format} 1.0\ncomment tetra\nelement vertex 4\nproperty float x\n\
         property float y\nproperty float z\nelement face 4\n\
         property list uchar int vertex_indices\nend_header\n"
    )
}

fn ply_ascii() -> Vec<u8> {
    let mut s = ply_header("ascii");
    for v in TETRA {
        s.push_str(&format!("{} {} {}\n", v[0], v[1], v[2]));
    }
    for f in FACES {
        s.push_str(&format!("3 {} {} {}\n", f[0], f[1], f[2]));
    }
    s.into_bytes()
}

fn ply_binary() -> Vec<u8> {
    let mut b = ply_header("binary_little_endian").into_bytes();
    for v in TETRA {
        for c in v {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for f in FACES {
        b.push(3);
        for i in f {
            b.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    b
}

/// The tetrahedron's buffer: positions (48 bytes), then u16 indices (24 bytes).
fn gltf_buffer() -> Vec<u8> {
    let mut b: Vec<u8> = TETRA.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
    for f in FACES {
        for i in f {
            b.extend_from_slice(&(i as u16).to_le_bytes());
        }
    }
    b
}

fn gltf_json(buffer: &str) -> String {
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0,1]}}],
"nodes":[{{"name":"tetra","mesh":0,"scale":[1,1,1]}},{{"name":"copy","mesh":0,"translation":[0.3,0,0]}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"mode":4}}]}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[0.1,0.1,0.1]}},
{{"bufferView":1,"componentType":5123,"count":12,"type":"SCALAR"}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":48}},{{"buffer":0,"byteOffset":48,"byteLength":24}}],
"buffers":[{{"byteLength":72{buffer}}}]}}"#
    )
}

fn gltf() -> Vec<u8> {
    use base64::Engine;
    let data = base64::engine::general_purpose::STANDARD.encode(gltf_buffer());
    gltf_json(&format!(r#","uri":"data:application/octet-stream;base64,{data}""#)).into_bytes()
}

fn glb() -> Vec<u8> {
    glb::glb(gltf_json("").as_bytes(), &gltf_buffer())
}

const LABELS: &str = r#"{"0": 3, "1": 7, "2": 7, "3": 7}"#;
const NAMES: &str = r#"{"3": "bottom", "7": "sides"}"#;
const MANIFEST: &str = "category = \"tetra\"\nmesh = \"mesh.obj\"\nreal_size = 0.12\n\
                        [parts]\nsource = \"labels\"\nlabels = \"labels.json\"\n\
                        names = \"names.json\"\n";

/// Numbers a mutation may put in place of one in a text file.
const HOSTILE_NUMBERS: [&str; 14] = [
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "-1",
    "0",
    "-0",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999999",
    "1.5",
];

/// Bytes a mutation may write over one.
const STRUCTURAL: &[u8] = b"\0\xff\n\r \t-.e/\"{}[],:\\#";

/// 32-bit words a mutation may write over one in a binary file.
fn hostile_word(rng: &mut ChaCha8Rng) -> [u8; 4] {
    match rng.gen_range(0..9) {
        0 => 0u32.to_le_bytes(),
        1 => u32::MAX.to_le_bytes(),
        2 => (i32::MAX as u32).to_le_bytes(),
        3 => 0x8000_0000u32.to_le_bytes(),
        4 => f32::NAN.to_le_bytes(),
        5 => f32::INFINITY.to_le_bytes(),
        6 => 1e38f32.to_le_bytes(),
        7 => 100_000u32.to_le_bytes(),
        _ => rng.gen_range(1u32..8).to_le_bytes(),
    }
}

/// Replaces a random run of number characters in `bytes` with a hostile number.
fn replace_number(bytes: &mut Vec<u8>, rng: &mut ChaCha8Rng) {
    let is_num = |b: u8| b.is_ascii_digit() || b == b'.' || b == b'-' || b == b'e';
    let starts: Vec<usize> = (0..bytes.len())
        .filter(|&i| is_num(bytes[i]) && (i == 0 || !is_num(bytes[i - 1])))
        .collect();
    if starts.is_empty() {
        return;
    }
    let start = starts[rng.gen_range(0..starts.len())];
    let end = (start..bytes.len()).find(|&i| !is_num(bytes[i])).unwrap_or(bytes.len());
    let with = HOSTILE_NUMBERS[rng.gen_range(0..HOSTILE_NUMBERS.len())].as_bytes();
    bytes.splice(start..end, with.iter().copied());
}

/// One to four mutations of `seed`, drawn from `rng`.
fn mutate(seed: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut bytes = seed.to_vec();
    for _ in 0..rng.gen_range(1..=4) {
        if bytes.is_empty() {
            break;
        }
        let at = rng.gen_range(0..bytes.len());
        match rng.gen_range(0..7) {
            0 => bytes[at] ^= 1 << rng.gen_range(0..8),
            1 => bytes[at] = STRUCTURAL[rng.gen_range(0..STRUCTURAL.len())],
            2 => {
                let end = (at + rng.gen_range(1..16)).min(bytes.len());
                bytes.drain(at..end);
            }
            3 => {
                let end = (at + rng.gen_range(1..32)).min(bytes.len());
                let copy = bytes[at..end].to_vec();
                let to = rng.gen_range(0..=bytes.len());
                bytes.splice(to..to, copy);
            }
            4 => bytes.truncate(at),
            5 => replace_number(&mut bytes, rng),
            _ => {
                let at = at & !3;
                if at + 4 <= bytes.len() {
                    bytes[at..at + 4].copy_from_slice(&hostile_word(rng));
                }
            }
        }
    }
    bytes
}

/// Coarse preparation settings: each mutated object that loads is prepared in milliseconds.
fn coarse() -> PrepareConfig {
    PrepareConfig {
        samples_per_part: 32,
        sdf_spacing: 0.02,
        sdf_margin: 0.05,
        sdf_exact_band: 0.02,
        remesh_resolution: 16,
        vhacd_resolution: 16,
        max_convex_pieces: 8,
        ..PrepareConfig::default()
    }
}

/// Loads `path` (and prepares what loads): whether it loaded, or a panic's message.
fn survives(path: &Path, opts: &LoadOptions) -> Result<bool, String> {
    catch_unwind(AssertUnwindSafe(|| match load_object(path, opts) {
        Ok(object) => {
            if let Err(e) = prepare(object, &coarse()) {
                assert!(!e.to_string().is_empty(), "an empty prepare error");
            }
            true
        }
        Err(e) => {
            assert!(!e.to_string().is_empty(), "an empty load error");
            false
        }
    }))
    .map_err(|panic| {
        panic
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "a panic without a message".into())
    })
}

/// A file of the case's object folder that the cases mutate, and the path loaded.
struct Target {
    name: &'static str,
    seed: Vec<u8>,
    /// The file the case loads (the mutated file itself unless it is a labels, names or
    /// manifest file).
    load: &'static str,
    opts: fn(&Path) -> LoadOptions,
}

fn plain(_: &Path) -> LoadOptions {
    LoadOptions::default()
}

fn labelled(dir: &Path) -> LoadOptions {
    LoadOptions {
        labels: Some(dir.join("labels.json")),
        part_names: Some(dir.join("names.json")),
        ..LoadOptions::default()
    }
}

fn targets() -> Vec<Target> {
    let mesh = |name, seed| Target { name, seed, load: name, opts: plain };
    vec![
        mesh("mesh.obj", obj()),
        mesh("ascii.stl", stl_ascii()),
        mesh("binary.stl", stl_binary()),
        mesh("ascii.ply", ply_ascii()),
        mesh("binary.ply", ply_binary()),
        mesh("embedded.gltf", gltf()),
        mesh("binary.glb", glb()),
        Target { name: "labels.json", seed: LABELS.into(), load: "mesh.obj", opts: labelled },
        Target { name: "names.json", seed: NAMES.into(), load: "mesh.obj", opts: labelled },
        Target { name: "object.toml", seed: MANIFEST.into(), load: "object.toml", opts: plain },
    ]
}

/// Writes the valid object folder: the mesh, its labels and names, and the manifest.
fn write_valid(dir: &Path) -> PathBuf {
    std::fs::write(dir.join("mesh.obj"), obj()).unwrap();
    std::fs::write(dir.join("labels.json"), LABELS).unwrap();
    std::fs::write(dir.join("names.json"), NAMES).unwrap();
    std::fs::write(dir.join("object.toml"), MANIFEST).unwrap();
    dir.to_path_buf()
}

#[test]
fn every_seed_file_loads_and_prepares_unmutated() {
    let dir = tempfile::tempdir().unwrap();
    write_valid(dir.path());
    for target in targets() {
        let path = dir.path().join(target.name);
        std::fs::write(&path, &target.seed).unwrap();
        let object = load_object(&dir.path().join(target.load), &(target.opts)(dir.path()))
            .unwrap_or_else(|e| panic!("{}: {e}", target.name));
        prepare(object, &coarse()).unwrap_or_else(|e| panic!("{}: {e}", target.name));
        write_valid(dir.path());
    }
}

#[test]
fn mutated_files_give_errors_or_objects_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    let kept = tempfile::Builder::new().prefix("dexgrasp-mutations-").tempdir().unwrap();
    let mut failures = Vec::new();
    let mut loaded = 0;
    for (t, target) in targets().into_iter().enumerate() {
        for case in 0..cases() {
            write_valid(dir.path());
            let mut rng = ChaCha8Rng::seed_from_u64(case);
            rng.set_stream(t as u64);
            let bytes = mutate(&target.seed, &mut rng);
            std::fs::write(dir.path().join(target.name), &bytes).unwrap();
            let load = dir.path().join(target.load);
            let opts = (target.opts)(dir.path());
            match survives(&load, &opts) {
                Ok(ok) => loaded += usize::from(ok),
                Err(message) => {
                    let keep = kept.path().join(format!("{case}-{}", target.name));
                    std::fs::write(&keep, &bytes).unwrap();
                    failures.push(format!(
                        "{} case {case}: {message} ({})",
                        target.name,
                        keep.display()
                    ));
                }
            }
        }
    }
    if !failures.is_empty() {
        // Keep the failing files for reading.
        let path = kept.keep();
        panic!(
            "{} of the mutated files panicked (kept in {}):\n{}",
            failures.len(),
            path.display(),
            failures.join("\n")
        );
    }
    // The mutations must leave some files loadable, or prepare would never be reached.
    assert!(loaded > 0, "no mutated file loaded");
    eprintln!("{loaded} of {} mutated files loaded", cases() as usize * targets().len());
}
