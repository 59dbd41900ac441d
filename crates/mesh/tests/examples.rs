//! The bundled example objects: committed files match the code, parts are closed, categories
//! make sense, and they load and prepare from their manifests.

use std::path::PathBuf;

use dexgrasp_mesh::{
    examples, load_object, prepare, topology, LoadOptions, PartCategory, PrepareConfig,
};

fn objects_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/objects")
}

#[test]
fn committed_example_files_match_the_code() {
    for (name, mesh) in examples::all() {
        let folder = objects_dir().join(name);
        let obj = std::fs::read_to_string(folder.join(format!("{name}.obj"))).unwrap_or_else(|e| {
            panic!("{name}.obj: {e} (run `cargo run -p dexgrasp-mesh --example write_objects`)")
        });
        assert!(obj == examples::to_obj(&mesh), "examples/objects/{name}/{name}.obj is stale");
        let manifest = std::fs::read_to_string(folder.join("object.toml")).unwrap();
        assert_eq!(manifest, examples::manifest(name), "{name}/object.toml is stale");
    }
}

#[test]
fn example_parts_are_closed_pieces() {
    for (name, mesh) in examples::all() {
        // Every connected piece on its own is watertight with positive volume.
        for shell in topology::shells(&mesh) {
            let piece = dexgrasp_mesh::RawMesh {
                vertices: mesh.vertices.clone(),
                faces: shell.iter().map(|&f| mesh.faces[f as usize]).collect(),
                face_parts: vec![0; shell.len()],
                part_names: vec!["p".into()],
            };
            assert!(topology::is_watertight(&piece), "{name}: a piece is not closed");
            assert!(piece.signed_volume() > 0.0, "{name}: a piece points inwards");
        }
        assert!(topology::is_watertight(&mesh), "{name}");
    }
}

#[test]
fn example_sizes_are_realistic() {
    let height = |m: &dexgrasp_mesh::RawMesh| {
        let (lo, hi) = m.bounds().unwrap();
        hi.z - lo.z
    };
    assert!((height(&examples::mug()) - 0.10).abs() < 1e-9);
    assert!((height(&examples::hammer()) - 0.3075).abs() < 1e-9);
    assert!((height(&examples::bottle()) - 0.25).abs() < 1e-9);
}

#[test]
fn example_categories_make_sense() {
    let cfg =
        PrepareConfig { samples_per_part: 64, vhacd_resolution: 24, ..PrepareConfig::default() };
    let expect = [
        ("mug", "handle", PartCategory::LShaped),
        ("hammer", "handle", PartCategory::ShaftLike),
        ("pan", "bottom", PartCategory::DiskLike),
        ("pot", "knob", PartCategory::LidLike),
        ("pot", "lid", PartCategory::LidLike),
    ];
    for (name, _) in examples::all() {
        let path = objects_dir().join(name).join("object.toml");
        let loaded = load_object(&path, &LoadOptions::default()).unwrap();
        assert_eq!(loaded.category, name);
        let obj = prepare(loaded, &cfg).unwrap();
        assert!(obj.watertight, "{name} is watertight");
        assert_eq!(obj.repair_path, "input-watertight");
        for part in &obj.parts {
            println!("{name}/{}: {}", part.name, part.category.as_str());
            assert!((part.principal_direction.norm() - 1.0).abs() < 1e-9);
        }
        for (obj_name, part, category) in expect {
            if obj_name == name {
                let p = &obj.parts[obj.part_index(part).unwrap()];
                assert_eq!(p.category, category, "{name}/{part}");
            }
        }
        if name == "pot" {
            // The knob and the lid sit on top: their principal direction points up.
            for part in ["knob", "lid"] {
                let p = &obj.parts[obj.part_index(part).unwrap()];
                assert!(p.principal_direction.z > 0.99, "{part}: {:?}", p.principal_direction);
            }
        }
        if name == "pan" {
            let p = &obj.parts[obj.part_index("bottom").unwrap()];
            assert!(p.principal_direction.z.abs() > 0.99, "the disk normal is vertical");
        }
    }
}
