//! Geometry that loads but that no later stage could use is refused by `prepare` with its own
//! error, naming the reason: a surface that encloses no volume, a part without surface.

mod common;

use dexgrasp_mesh::shapes::{combine, cuboid};
use dexgrasp_mesh::{prepare, topology, LoadedObject, MeshError, PrepareConfig, RawMesh};
use nalgebra::{Point3, Vector3};

fn prepared(
    mesh: RawMesh,
    cfg: &PrepareConfig,
) -> Result<dexgrasp_mesh::PreparedObject, MeshError> {
    prepare(LoadedObject::in_memory("shape", mesh), cfg)
}

/// Fast settings: these tests look at what is accepted, not at the decomposition.
fn test_cfg() -> PrepareConfig {
    PrepareConfig { vhacd_resolution: 24, samples_per_part: 64, ..PrepareConfig::default() }
}

#[test]
fn a_flattened_or_collinear_solid_encloses_no_volume() {
    let solid = cuboid("box", Point3::origin(), Vector3::new(0.05, 0.03, 0.02));
    assert!(topology::is_watertight(&solid));
    let mut flat = solid.clone();
    for v in &mut flat.vertices {
        v.z = 0.0;
    }
    let mut line = flat.clone();
    for v in &mut line.vertices {
        v.y = 0.0;
    }
    for (what, mesh) in [("flattened", flat), ("collinear", line)] {
        // Still closed as a graph of faces: only the geometry says there is no solid.
        assert!(topology::is_watertight(&mesh), "{what}");
        let err = prepared(mesh, &test_cfg()).unwrap_err();
        assert!(
            matches!(err, MeshError::NoVolume { volume, .. } if volume < 1e-12),
            "{what}: {err}"
        );
        assert!(err.to_string().contains("encloses no volume"), "{err}");
    }
}

#[test]
fn a_thin_real_solid_still_prepares() {
    // A 0.2 mm sheet, 20 × 10 cm: thin, but a solid.
    let sheet = cuboid("sheet", Point3::origin(), Vector3::new(0.1, 0.05, 0.0001));
    let obj = prepared(sheet, &test_cfg()).expect("a thin solid is accepted");
    assert!(obj.mesh.signed_volume() > 0.0);
}

#[test]
fn a_part_without_surface_is_refused_by_name() {
    let a = cuboid("a", Point3::origin(), Vector3::repeat(0.03));
    let b = cuboid("b", Point3::new(0.1, 0.0, 0.0), Vector3::repeat(0.02));
    // Every face given to `a`: `b` is named but has none.
    let mut unused = combine(&[a.clone(), b]);
    unused.face_parts.iter_mut().for_each(|p| *p = 0);
    // `b`'s faces all collapsed onto one point: faces, but no surface.
    let speck = cuboid("b", Point3::new(0.1, 0.0, 0.0), Vector3::zeros());
    let degenerate = combine(&[a, speck]);
    for (what, mesh) in [("no faces", unused), ("zero-area faces", degenerate)] {
        let err = prepared(mesh, &test_cfg()).unwrap_err();
        assert!(matches!(err, MeshError::EmptyPart { ref name } if name == "b"), "{what}: {err}");
    }
}

#[test]
fn a_part_thinner_than_the_rebuild_voxels_is_named_when_lost() {
    // An open ball (a hole at the top) needs the watertight rebuild; beside it a 20 µm cube,
    // far below the rebuild's voxel (~3 mm), cannot survive it.
    let ball = common::open_ball(0.05, 16, 32);
    let grain = cuboid("grain", Point3::new(0.0, 0.0, -0.08), Vector3::repeat(1e-5));
    let mesh = combine(&[ball, grain]);
    assert!(!topology::is_watertight(&mesh));
    let cfg = PrepareConfig { remesh_resolution: 48, ..test_cfg() };
    let err = prepared(mesh, &cfg).unwrap_err();
    assert!(
        matches!(err, MeshError::PartLostInRemesh { ref name, resolution: 48 } if name == "grain"),
        "{err}"
    );
    assert!(err.to_string().contains("remesh_resolution"), "{err}");
}

#[test]
fn settings_asking_for_memory_without_end_are_refused_before_any_work() {
    let solid = cuboid("box", Point3::origin(), Vector3::new(0.05, 0.03, 0.02));
    let cases = [
        PrepareConfig { sdf_max_nodes: 1 << 40, ..test_cfg() },
        PrepareConfig { samples_per_part: 1 << 40, ..test_cfg() },
        PrepareConfig { samples_per_part: 0, ..test_cfg() },
        // V-HACD's depth for a limit near 2³¹ is never computed: refused, not run.
        PrepareConfig { max_convex_pieces: usize::MAX, ..test_cfg() },
        PrepareConfig { max_convex_pieces: dexgrasp_mesh::MAX_CONVEX_PIECES + 1, ..test_cfg() },
    ];
    for cfg in cases {
        let err = prepared(solid.clone(), &cfg).unwrap_err();
        assert!(matches!(err, MeshError::Config(_)), "{err}");
    }
    let at_most = PrepareConfig {
        sdf_max_nodes: dexgrasp_mesh::MAX_SDF_NODES,
        max_convex_pieces: dexgrasp_mesh::MAX_CONVEX_PIECES,
        ..test_cfg()
    };
    prepared(solid, &at_most).expect("the bounds themselves are allowed");
}
