//! Every bad-input case of the loader gives its own typed error, and safe repairs are reported.

use std::path::{Path, PathBuf};

use dexgrasp_mesh::{load_object, LoadOptions, MeshError, Repair};

#[path = "common/glb.rs"]
mod glb;
use glb::glb;

fn write(dir: &Path, name: &str, content: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, content).expect("write temp file");
    p
}

/// A closed tetrahedron with two groups.
const TETRA: &str =
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\ng bottom\nf 1 3 2\ng sides\nf 1 2 4\nf 2 3 4\nf 3 1 4\n";

fn load(path: &Path) -> Result<dexgrasp_mesh::LoadedObject, MeshError> {
    load_object(path, &LoadOptions::default())
}

/// Load options that take the parts from SAMesh labels and names files.
fn with_labels(labels: PathBuf, names: PathBuf) -> LoadOptions {
    LoadOptions { labels: Some(labels), part_names: Some(names), ..LoadOptions::default() }
}

#[test]
fn tetra_groups_become_parts() {
    let dir = tempfile::tempdir().unwrap();
    let obj = load(&write(dir.path(), "tetra.obj", TETRA.as_bytes())).unwrap();
    assert_eq!(obj.mesh.part_names, vec!["bottom", "sides"]);
    assert_eq!(obj.mesh.face_parts, vec![0, 1, 1, 1]);
    assert_eq!(obj.category, "tetra");
    assert!(obj.repairs.is_empty());
}

#[test]
fn missing_file() {
    let err = load(Path::new("/definitely/not/here.obj")).unwrap_err();
    assert!(matches!(err, MeshError::NotFound { .. }), "{err}");
}

#[test]
fn empty_file() {
    let dir = tempfile::tempdir().unwrap();
    let err = load(&write(dir.path(), "e.obj", b"")).unwrap_err();
    assert!(matches!(err, MeshError::EmptyFile { .. }), "{err}");
}

#[test]
fn ply_behind_obj_extension() {
    let dir = tempfile::tempdir().unwrap();
    let ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    let err = load(&write(dir.path(), "actually_ply.obj", ply.as_bytes())).unwrap_err();
    match err {
        MeshError::FormatMismatch { detected, extension, .. } => {
            assert_eq!(detected, "PLY");
            assert_eq!(extension, "OBJ");
        }
        other => panic!("expected a format mismatch, got {other}"),
    }
    // The same content under its own extension loads.
    let ok = load(&write(dir.path(), "tri.ply", ply.as_bytes())).unwrap();
    assert_eq!(ok.mesh.faces.len(), 1);
}

#[test]
fn garbage_content() {
    let dir = tempfile::tempdir().unwrap();
    let err = load(&write(dir.path(), "x.obj", &[0xff, 0xfe, 0x00, 0x01, 0x02])).unwrap_err();
    assert!(matches!(err, MeshError::UnrecognisedFormat { .. }), "{err}");
}

#[test]
fn nan_coordinate() {
    let dir = tempfile::tempdir().unwrap();
    let text = TETRA.replace("v 0 1 0", "v 0 nan 0");
    let err = load(&write(dir.path(), "n.obj", text.as_bytes())).unwrap_err();
    assert!(matches!(err, MeshError::NonFiniteCoordinate { vertex: 2, .. }), "{err}");
    let text = TETRA.replace("v 0 1 0", "v 0 inf 0");
    let err = load(&write(dir.path(), "i.obj", text.as_bytes())).unwrap_err();
    assert!(matches!(err, MeshError::NonFiniteCoordinate { .. }), "{err}");
}

#[test]
fn out_of_range_index() {
    let dir = tempfile::tempdir().unwrap();
    let text = TETRA.replace("f 3 1 4", "f 3 1 9");
    let err = load(&write(dir.path(), "o.obj", text.as_bytes())).unwrap_err();
    match err {
        MeshError::IndexOutOfRange { face, index, vertex_count } => {
            assert_eq!((face, index, vertex_count), (3, 8, 4));
        }
        other => panic!("expected out-of-range, got {other}"),
    }
}

#[test]
fn zero_area_faces_dropped_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    // A collinear triangle (5, on the x axis) and a face repeating a vertex.
    let text = format!("{TETRA}v 0.5 0 0\nf 1 2 5\nf 1 1 2\n");
    let obj = load(&write(dir.path(), "z.obj", text.as_bytes())).unwrap();
    assert_eq!(obj.mesh.faces.len(), 4);
    assert!(obj.repairs.contains(&Repair::DroppedDegenerateFaces { count: 2 }));
    // Vertex 5 is then unused and dropped too.
    assert!(obj.repairs.contains(&Repair::DroppedUnusedVertices { count: 1 }));
}

#[test]
fn duplicate_vertices_merged_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    // Vertex 5 duplicates vertex 1 and is used by one face.
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 0 0 0\nf 1 3 2\nf 5 2 4\nf 2 3 4\nf 3 1 4\n";
    let obj = load(&write(dir.path(), "d.obj", text.as_bytes())).unwrap();
    assert_eq!(obj.mesh.vertices.len(), 4);
    assert!(obj.repairs.contains(&Repair::MergedDuplicateVertices { count: 1 }));
    assert!(dexgrasp_mesh::topology::is_watertight(&obj.mesh));
}

#[test]
fn part_whose_faces_are_all_degenerate_is_empty() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("{TETRA}v 0.5 0 0\ng sliver\nf 1 2 5\n");
    let err = load(&write(dir.path(), "s.obj", text.as_bytes())).unwrap_err();
    assert!(matches!(err, MeshError::EmptyPart { ref name } if name == "sliver"), "{err}");
}

#[test]
fn no_faces_at_all() {
    let dir = tempfile::tempdir().unwrap();
    let err = load(&write(dir.path(), "p.obj", b"v 0 0 0\nv 1 0 0\n")).unwrap_err();
    assert!(matches!(err, MeshError::NoFaces), "{err}");
}

#[test]
fn too_many_faces_and_vertices() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "t.obj", TETRA.as_bytes());
    let opts = LoadOptions { max_faces: 3, ..LoadOptions::default() };
    let err = load_object(&path, &opts).unwrap_err();
    assert!(matches!(err, MeshError::TooLarge { what: "faces", count: 4, limit: 3 }), "{err}");
    let opts = LoadOptions { max_vertices: 2, ..LoadOptions::default() };
    let err = load_object(&path, &opts).unwrap_err();
    // Reading stops at the vertex over the limit.
    assert!(matches!(err, MeshError::TooLarge { what: "vertices", count: 3, limit: 2 }), "{err}");
}

/// A binary little-endian PLY header for `vertices` x/y/z floats and `faces` uchar/int lists,
/// after `before` (element declarations ahead of them).
fn ply_header(before: &str, vertices: u64, faces: u64) -> Vec<u8> {
    format!(
        "ply\nformat binary_little_endian 1.0\n{before}element vertex {vertices}\n\
         property float x\nproperty float y\nproperty float z\nelement face {faces}\n\
         property list uchar int vertex_indices\nend_header\n"
    )
    .into_bytes()
}

#[test]
fn every_format_is_held_to_the_limits_as_it_is_read() {
    let dir = tempfile::tempdir().unwrap();
    // A PLY that states four billion vertices (and holds ten bytes): refused by its header,
    // not read until its data runs out.
    let mut huge = ply_header("", 4_000_000_000, 1);
    huge.extend_from_slice(&[0; 10]);
    let err = load(&write(dir.path(), "huge.ply", &huge)).unwrap_err();
    assert!(
        matches!(err, MeshError::TooLarge { what: "vertices", count: 4_000_000_000, .. }),
        "{err}"
    );
    // A PLY with an element ahead of its mesh: read past, the mesh read as usual.
    let mut ply = ply_header("element extra 2\nproperty uchar a\n", 3, 1);
    ply.extend_from_slice(&[7, 7]);
    for v in [[0f32, 0., 0.], [1., 0., 0.], [0., 1., 0.]] {
        v.iter().for_each(|c| ply.extend_from_slice(&c.to_le_bytes()));
    }
    ply.push(3);
    [0i32, 1, 2].iter().for_each(|i| ply.extend_from_slice(&i.to_le_bytes()));
    let loaded = load(&write(dir.path(), "extra.ply", &ply)).unwrap();
    assert_eq!((loaded.mesh.vertices.len(), loaded.mesh.faces), (3, vec![[0, 1, 2]]));
    let opts = LoadOptions { max_faces: 0, ..LoadOptions::default() };
    let err = load_object(&dir.path().join("extra.ply"), &opts).unwrap_err();
    assert!(matches!(err, MeshError::TooLarge { what: "faces", count: 1, .. }), "{err}");

    // A binary STL stating more triangles than the limit, refused before it is read.
    let mut stl = vec![0u8; 80];
    stl.extend_from_slice(&3u32.to_le_bytes());
    stl.extend_from_slice(&[0; 150]);
    let opts = LoadOptions { max_faces: 2, ..LoadOptions::default() };
    let err = load_object(&write(dir.path(), "three.stl", &stl), &opts).unwrap_err();
    assert!(matches!(err, MeshError::TooLarge { what: "faces", count: 3, limit: 2 }), "{err}");

    // A glTF mesh is read again for every node that uses it: two nodes of a triangle are six
    // vertices, over a limit of five as the second node is read.
    let glb = write(dir.path(), "two.glb", &glb_two_nodes());
    let opts = LoadOptions { max_vertices: 5, ..LoadOptions::default() };
    let err = load_object(&glb, &opts).unwrap_err();
    assert!(matches!(err, MeshError::TooLarge { what: "vertices", count: 6, .. }), "{err}");

    // An OBJ polygon's corners beyond the third are a triangle each.
    let fan = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 1 0\nf 1 2 3 4 5\n";
    let opts = LoadOptions { max_faces: 2, ..LoadOptions::default() };
    let err = load_object(&write(dir.path(), "fan.obj", fan.as_bytes()), &opts).unwrap_err();
    assert!(matches!(err, MeshError::TooLarge { what: "faces", count: 3, limit: 2 }), "{err}");

    // Group names, used or not, are capped at the face limit: past it the file is refused as
    // having too many parts, without reading on.
    let mut names = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\n");
    (0..5).for_each(|i| names.push_str(&format!("g unused{i}\n")));
    names.push_str("g used\nf 1 2 3\n");
    let path = write(dir.path(), "names.obj", names.as_bytes());
    let opts = LoadOptions { max_faces: 4, max_parts: 2, ..LoadOptions::default() };
    let err = load_object(&path, &opts).unwrap_err();
    assert!(matches!(err, MeshError::TooManyParts { count: 5, limit: 2 }), "{err}");
    // Within it, unused names are dropped and do not count as parts.
    let opts = LoadOptions { max_faces: 6, max_parts: 1, ..LoadOptions::default() };
    assert_eq!(load_object(&path, &opts).unwrap().mesh.part_names, vec!["used"]);
}

#[test]
fn extents_that_cannot_be_normalised_are_named_not_called_zero() {
    let dir = tempfile::tempdir().unwrap();
    let tetra_at = |s: &str| {
        format!("v 0 0 0\nv {s} 0 0\nv 0 {s} 0\nv 0 0 {s}\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")
    };
    // Coordinates near f64's limits: the diagonal overflows, or squared lengths underflow.
    for (name, scale) in [("huge.obj", "1e308"), ("tiny.obj", "1e-300")] {
        let err = load(&write(dir.path(), name, tetra_at(scale).as_bytes())).unwrap_err();
        assert!(matches!(err, MeshError::ExtentOutOfRange { .. }), "{name}: {err}");
        assert!(err.to_string().contains("wrong unit"), "{err}");
    }
    // A millimetre and a hundred metres are units, not corruption.
    for (name, scale) in [("mm.obj", "1e-3"), ("big.obj", "100")] {
        let obj = load(&write(dir.path(), name, tetra_at(scale).as_bytes())).unwrap();
        assert_eq!(obj.mesh.faces.len(), 4, "{name}");
    }
}

#[test]
fn too_many_parts() {
    let dir = tempfile::tempdir().unwrap();
    // A closed tetrahedron with one group per face, as CAD exports often write them.
    let per_face = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n\
                    g a\nf 1 3 2\ng b\nf 1 2 4\ng c\nf 2 3 4\ng d\nf 3 1 4\n";
    let path = write(dir.path(), "faces.obj", per_face.as_bytes());
    let opts = LoadOptions { max_parts: 3, ..LoadOptions::default() };
    let err = load_object(&path, &opts).unwrap_err();
    assert!(matches!(err, MeshError::TooManyParts { count: 4, limit: 3 }), "{err}");
    assert!(err.to_string().contains("source = \"single\""), "{err}");
    let opts = LoadOptions { max_parts: 4, ..LoadOptions::default() };
    assert_eq!(load_object(&path, &opts).unwrap().mesh.part_names.len(), 4);
    // The default leaves room for real segmentations.
    assert!(LoadOptions::default().max_parts >= 64);
}

fn labels_json(labels: &[u32]) -> String {
    let entries: Vec<String> =
        labels.iter().enumerate().map(|(i, l)| format!("\"{i}\": {l}")).collect();
    format!("{{{}}}", entries.join(", "))
}

#[test]
fn samesh_labels_applied() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = write(dir.path(), "t.obj", TETRA.as_bytes());
    let labels = write(dir.path(), "l.json", labels_json(&[7, 3, 3, 7]).as_bytes());
    let names = write(dir.path(), "n.json", br#"{"3": "side", "7": "other"}"#);
    let opts = with_labels(labels, names);
    let obj = load_object(&mesh, &opts).unwrap();
    // Parts in ascending label order.
    assert_eq!(obj.mesh.part_names, vec!["side", "other"]);
    assert_eq!(obj.mesh.face_parts, vec![1, 0, 0, 1]);
}

#[test]
fn labels_are_read_entry_by_entry_as_a_json_map_and_stop_at_the_first_bad_one() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = write(dir.path(), "t.obj", TETRA.as_bytes());
    let names = write(dir.path(), "n.json", br#"{"3": "side", "7": "other"}"#);
    let load_with = |labels: &str, names: &Path| {
        let labels = write(dir.path(), "l.json", labels.as_bytes());
        load_object(&mesh, &with_labels(labels, names.to_path_buf()))
    };
    // A face given twice counts once and keeps its last label, as a JSON map would.
    let obj = load_with(r#"{"0": 3, "1": 3, "2": 3, "3": 7, "0": 7}"#, &names).unwrap();
    assert_eq!(obj.mesh.face_parts, vec![1, 0, 0, 1]);
    // Entries are checked as they are read: the first bad one is the error.
    let err = load_with(r#"{"0": 3, "x": 3, "1": "y"}"#, &names).unwrap_err();
    assert!(err.to_string().contains(r#"key "x" is not a face index"#), "{err}");
    let err = load_with(r#"{"0": 3, "1": 3"#, &names).unwrap_err();
    assert!(matches!(err, MeshError::Labels { .. }), "{err}");
    assert!(err.to_string().contains("not a JSON object"), "{err}");
    let err = load_with("[3, 3, 3, 7]", &names).unwrap_err();
    assert!(err.to_string().contains("not a JSON object"), "{err}");
    // More named labels than faces cannot all have a face.
    let many =
        write(dir.path(), "many.json", br#"{"1": "a", "2": "b", "3": "c", "4": "d", "5": "e"}"#);
    let err = load_with(&labels_json(&[1, 2, 3, 4]), &many).unwrap_err();
    assert!(err.to_string().contains("more named labels than the mesh's 4 faces"), "{err}");
}

#[test]
fn label_count_mismatch() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = write(dir.path(), "t.obj", TETRA.as_bytes());
    let labels = write(dir.path(), "l.json", labels_json(&[3, 3, 3]).as_bytes());
    let names = write(dir.path(), "n.json", br#"{"3": "all"}"#);
    let opts = with_labels(labels, names);
    let err = load_object(&mesh, &opts).unwrap_err();
    assert!(matches!(err, MeshError::LabelCountMismatch { labels: 3, faces: 4 }), "{err}");
}

#[test]
fn named_label_without_faces_is_an_empty_part() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = write(dir.path(), "t.obj", TETRA.as_bytes());
    let labels = write(dir.path(), "l.json", labels_json(&[3, 3, 3, 3]).as_bytes());
    let names = write(dir.path(), "n.json", br#"{"3": "all", "4": "ghost"}"#);
    let opts = with_labels(labels, names);
    let err = load_object(&mesh, &opts).unwrap_err();
    assert!(matches!(err, MeshError::EmptyPart { ref name } if name == "ghost"), "{err}");
}

#[test]
fn labels_for_another_face_order_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = write(dir.path(), "t.obj", TETRA.as_bytes());
    let checksum = load(&mesh).unwrap().label_checksum.unwrap();
    // The same tetrahedron with its faces in another order has another checksum.
    let reordered = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 4\nf 1 3 2\nf 2 3 4\nf 3 1 4\n";
    let other = write(dir.path(), "r.obj", reordered.as_bytes());
    let mut labels = labels_json(&[3, 3, 3, 3]);
    labels.insert_str(1, &format!("\"face_order_sha256\": \"{checksum}\", "));
    let labels = write(dir.path(), "l.json", labels.as_bytes());
    let names = write(dir.path(), "n.json", br#"{"3": "all"}"#);
    let opts = with_labels(labels, names);
    assert!(load_object(&mesh, &opts).is_ok());
    let err = load_object(&other, &opts).unwrap_err();
    assert!(matches!(err, MeshError::LabelChecksumMismatch { .. }), "{err}");
}

#[test]
fn labels_need_names() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = write(dir.path(), "t.obj", TETRA.as_bytes());
    let opts = LoadOptions { labels: Some(dir.path().join("l.json")), ..LoadOptions::default() };
    assert!(matches!(load_object(&mesh, &opts), Err(MeshError::LabelsWithoutNames)));
}

#[test]
fn toml_manifest_with_labels_and_checksum() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "t.obj", TETRA.as_bytes());
    write(dir.path(), "l.json", labels_json(&[1, 2, 2, 2]).as_bytes());
    write(dir.path(), "n.json", br#"{"1": "base", "2": "top"}"#);
    let good = load(&dir.path().join("t.obj")).unwrap().label_checksum.unwrap();
    let manifest = |checksum: &str| {
        format!(
            "category = \"pyramid\"\nmesh = \"t.obj\"\nreal_size = 0.3\n[parts]\nsource = \"labels\"\nlabels = \"l.json\"\nnames = \"n.json\"\nchecksum = \"{checksum}\"\n"
        )
    };
    let m = write(dir.path(), "object.toml", manifest(&good).as_bytes());
    let obj = load(&m).unwrap();
    assert_eq!(obj.category, "pyramid");
    assert_eq!(obj.real_size, Some(0.3));
    assert_eq!(obj.mesh.part_names, vec!["base", "top"]);
    let bad = write(dir.path(), "bad.toml", manifest(&"0".repeat(64)).as_bytes());
    assert!(matches!(load(&bad), Err(MeshError::LabelChecksumMismatch { .. })));
}

#[test]
fn json_manifest_single_part() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "t.obj", TETRA.as_bytes());
    let m = write(
        dir.path(),
        "object.json",
        br#"{"category": "tetra", "mesh": "t.obj", "parts": {"source": "single", "name": "whole"}}"#,
    );
    let obj = load(&m).unwrap();
    assert_eq!(obj.mesh.part_names, vec!["whole"]);
    let bad = write(dir.path(), "bad.json", br#"{"mesh": "t.obj", "colour": "red"}"#);
    assert!(matches!(load(&bad), Err(MeshError::Manifest { .. })));
}

#[test]
fn an_object_folder_loads_as_its_manifest_and_a_folder_without_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "t.obj", TETRA.as_bytes());
    // Only object.json: the folder is that manifest.
    write(
        dir.path(),
        "object.json",
        br#"{"category": "from_json", "mesh": "t.obj", "parts": {"source": "single"}}"#,
    );
    let folder = load(dir.path()).unwrap();
    assert_eq!(folder.category, "from_json");
    assert_eq!(folder.mesh.part_names, vec!["body"]);
    // object.toml is preferred over object.json, and loading the folder is loading it.
    let toml = write(dir.path(), "object.toml", b"category = \"from_toml\"\nmesh = \"t.obj\"\n");
    let (folder, manifest) = (load(dir.path()).unwrap(), load(&toml).unwrap());
    assert_eq!(folder.category, "from_toml");
    assert_eq!(folder.mesh, manifest.mesh);
    assert_eq!(folder.mesh.part_names, vec!["bottom", "sides"]);
    assert_eq!(dexgrasp_mesh::object_manifest_in(dir.path()), Some(toml));

    let empty = tempfile::tempdir().unwrap();
    write(empty.path(), "t.obj", TETRA.as_bytes());
    let err = load(empty.path()).unwrap_err();
    assert!(matches!(err, MeshError::NotAnObjectFolder { .. }), "{err}");
    assert!(err.to_string().contains("object.toml"), "the hint names the manifest: {err}");
}

#[test]
fn only_regular_files_of_a_bounded_size_are_read() {
    // A device would be read without end.
    let err = load(Path::new("/dev/zero")).unwrap_err();
    assert!(matches!(err, MeshError::NotAFile { .. }), "{err}");
    // A file over the size limit is refused by its size (a sparse file: nothing is written).
    let dir = tempfile::tempdir().unwrap();
    let huge = std::fs::File::create(dir.path().join("huge.obj")).unwrap();
    huge.set_len(dexgrasp_mesh::MAX_FILE_BYTES + 1).unwrap();
    let err = load(&dir.path().join("huge.obj")).unwrap_err();
    assert!(
        matches!(err, MeshError::FileTooLarge { bytes, .. } if bytes == dexgrasp_mesh::MAX_FILE_BYTES + 1),
        "{err}"
    );
    // A labels path that is a folder is named as not a file.
    let mesh = write(dir.path(), "t.obj", TETRA.as_bytes());
    let opts = with_labels(dir.path().to_path_buf(), dir.path().to_path_buf());
    let err = load_object(&mesh, &opts).unwrap_err();
    assert!(matches!(err, MeshError::NotAFile { .. }), "{err}");
    assert!(err.to_string().contains("hint: only regular files are read"), "{err}");
}

#[test]
fn a_read_error_names_its_cause_once() {
    // A path through a regular file fails with an I/O error other than "not found".
    let dir = tempfile::tempdir().unwrap();
    let file = write(dir.path(), "t.obj", TETRA.as_bytes());
    let err = load(&file.join("inner.obj")).unwrap_err();
    assert!(matches!(err, MeshError::Io { .. }), "{err}");
    // The cause is in the message, and not repeated by the error's source (which `{:#}`
    // chains print after it).
    assert!(err.to_string().contains("os error"), "{err}");
    assert!(std::error::Error::source(&err).is_none(), "{err}");
}

#[test]
fn binary_stl_loads_as_one_part() {
    let dir = tempfile::tempdir().unwrap();
    let tris: [[[f32; 3]; 3]; 4] = [
        [[0., 0., 0.], [0., 1., 0.], [1., 0., 0.]],
        [[0., 0., 0.], [1., 0., 0.], [0., 0., 1.]],
        [[1., 0., 0.], [0., 1., 0.], [0., 0., 1.]],
        [[0., 1., 0.], [0., 0., 0.], [0., 0., 1.]],
    ];
    let mut bytes = vec![0u8; 80];
    bytes.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    for t in &tris {
        bytes.extend_from_slice(&[0u8; 12]);
        for v in t {
            for c in v {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        bytes.extend_from_slice(&[0u8; 2]);
    }
    let obj = load(&write(dir.path(), "t.stl", &bytes)).unwrap();
    assert_eq!(obj.mesh.faces.len(), 4);
    assert_eq!(obj.mesh.vertices.len(), 4);
    assert_eq!(obj.mesh.part_names, vec!["body"]);
    assert!(dexgrasp_mesh::topology::is_watertight(&obj.mesh));
}

/// A GLB with two nodes sharing one triangle mesh, the second translated by +2 m in x.
fn glb_two_nodes() -> Vec<u8> {
    let positions: [f32; 9] = [0., 0., 0., 1., 0., 0., 0., 1., 0.];
    let bin: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
    let json = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,1]}],
"nodes":[{"name":"left","mesh":0},{"name":"right","mesh":0,"translation":[2,0,0]}],
"meshes":[{"name":"tri","primitives":[{"attributes":{"POSITION":0}}]}],
"accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],
"bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36}],
"buffers":[{"byteLength":36}]}"#;
    glb(json.as_bytes(), &bin)
}

#[test]
fn glb_nodes_are_parts_with_transforms() {
    let dir = tempfile::tempdir().unwrap();
    let obj = load(&write(dir.path(), "two.glb", &glb_two_nodes())).unwrap();
    assert_eq!(obj.mesh.part_names, vec!["left", "right"]);
    assert_eq!(obj.mesh.faces.len(), 2);
    let right_face = obj.mesh.faces[1];
    let xs: Vec<f64> = right_face.iter().map(|&i| obj.mesh.vertices[i as usize].x).collect();
    let min_x = xs.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!((min_x - 2.0).abs() < 1e-12, "translation applied: {xs:?}");
}

/// A glTF of one triangle whose buffer is `uri`.
fn gltf_with_buffer(uri: &str) -> String {
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
"nodes":[{{"name":"tri","mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}}],
"buffers":[{{"byteLength":36,"uri":"{uri}"}}]}}"#
    )
}

#[test]
fn gltf_buffers_in_other_files_are_read_unless_only_the_mesh_file_may_be() {
    let dir = tempfile::tempdir().unwrap();
    let positions: [f32; 9] = [0., 0., 0., 1., 0., 0., 0., 1., 0.];
    let bin: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
    let bin_path = write(dir.path(), "tri.bin", &bin);
    let mesh_only = LoadOptions { mesh_only: true, ..LoadOptions::default() };
    let beside = write(dir.path(), "beside.gltf", gltf_with_buffer("tri.bin").as_bytes());
    let absolute = gltf_with_buffer(&bin_path.display().to_string());
    let absolute = write(dir.path(), "absolute.gltf", absolute.as_bytes());
    for gltf in [&beside, &absolute] {
        // A local file may use the buffer files it names (the usual .gltf + .bin pair)...
        let loaded = load(gltf).unwrap();
        assert_eq!(loaded.mesh.vertices.len(), 3, "{}", gltf.display());
        // ...a file from elsewhere may not.
        let err = load_object(gltf, &mesh_only).unwrap_err();
        assert!(matches!(err, MeshError::Parse { .. }), "{err}");
        assert!(err.to_string().contains("outside the glTF"), "{err}");
    }
    // Buffers inside the file are read either way.
    let uri =
        "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA";
    let embedded = write(dir.path(), "embedded.gltf", gltf_with_buffer(uri).as_bytes());
    let loaded = load_object(&embedded, &mesh_only).unwrap();
    assert_eq!(loaded.mesh, load(&beside).unwrap().mesh);
}

#[test]
fn gltf_accessors_of_the_wrong_type_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    // One triangle (36 bytes of positions) and three indices of `component` (12 bytes).
    let gltf = |position_component: u32, index_component: u32, index_type: &str, count: u32| {
        let data = "AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAEAAAACAAAA";
        format!(
            r#"{{"asset":{{"version":"2.0"}},"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
"accessors":[{{"bufferView":0,"componentType":{position_component},"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
 {{"bufferView":1,"componentType":{index_component},"count":{count},"type":"{index_type}"}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":12}}],
"buffers":[{{"byteLength":48,"uri":"data:application/octet-stream;base64,{data}"}}]}}"#
        )
    };
    // Unsigned 32-bit indices 0, 1, 2: the triangle.
    let good = write(dir.path(), "good.gltf", gltf(5126, 5125, "SCALAR", 3).as_bytes());
    assert_eq!(load(&good).unwrap().mesh.faces, vec![[0, 1, 2]]);
    for (name, text, problem) in [
        ("float_indices.gltf", gltf(5126, 5126, "SCALAR", 3), "indices are not unsigned"),
        ("vector_indices.gltf", gltf(5126, 5125, "VEC3", 1), "indices are not unsigned"),
        ("byte_positions.gltf", gltf(5121, 5125, "SCALAR", 3), "positions are not float VEC3"),
        ("two_indices.gltf", gltf(5126, 5125, "SCALAR", 2), "not a multiple of 3"),
    ] {
        let err = load(&write(dir.path(), name, text.as_bytes())).unwrap_err();
        assert!(matches!(err, MeshError::Parse { .. }), "{name}: {err}");
        assert!(err.to_string().contains(problem), "{name}: {err}");
    }
}

#[test]
fn gltf_primitives_naming_missing_accessors_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    // The accessor list is missing: the primitive's POSITION (and its indices) name nothing.
    let positions = gltf_with_buffer("data:application/octet-stream;base64,AAAA")
        .replace(r#""accessors":"#, r#""unused":"#);
    let err = load(&write(dir.path(), "no_accessors.gltf", positions.as_bytes())).unwrap_err();
    assert!(matches!(err, MeshError::Parse { .. }), "{err}");
    assert!(err.to_string().contains("accessor 0 does not exist (the file has 0)"), "{err}");
    // A morph target naming an accessor past the end.
    let target = gltf_with_buffer("data:application/octet-stream;base64,AAAA").replace(
        r#""attributes":{"POSITION":0}"#,
        r#""attributes":{"POSITION":0},"targets":[{"POSITION":5}]"#,
    );
    let err = load(&write(dir.path(), "bad_target.gltf", target.as_bytes())).unwrap_err();
    assert!(err.to_string().contains("accessor 5 does not exist (the file has 1)"), "{err}");
}
