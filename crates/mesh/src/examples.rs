//! The bundled example objects, built in code: a mug with a handle, a hammer, a bottle with neck
//! and cap, a pan and a pot with lid and knob. Sizes are realistic, in metres; every part is a
//! closed, outward-oriented piece; parts meet by touching or slightly overlapping.
//!
//! [`write_examples`] writes them to `examples/objects/<name>/` as `<name>.obj` (one `g` group
//! per part) plus an `object.toml` manifest; a test checks the committed files are what this
//! code writes.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Point3, Vector3};

use crate::shapes::{combine, cuboid, cylinder, half_ring, revolve};
use crate::RawMesh;

/// Segments around every surface of revolution.
const SEGMENTS: usize = 48;

/// A 10 cm mug (outer radius 4 cm, 5 mm wall) with a half-ring handle touching its side.
///
/// The handle's ends sit on the body's outer surface rather than sinking into it, so the
/// handle's box does not reach into the body's box (which would make it lid-like by DexVLG's
/// first rule).
pub fn mug() -> RawMesh {
    let (r, h, wall, floor) = (0.04, 0.10, 0.005, 0.008);
    let body = revolve(
        "body",
        Point3::origin(),
        &[(0.0, 0.0), (r, 0.0), (r, h), (r - wall, h), (r - wall, floor), (0.0, floor)],
        SEGMENTS,
    );
    // The body's flat side facing +x is at the polygon's apothem.
    let side = r * (std::f64::consts::PI / SEGMENTS as f64).cos();
    let handle = half_ring("handle", Point3::new(side, 0.0, 0.05), 0.028, 0.0075, 24, 16);
    combine(&[body, handle])
}

/// A 30 cm hammer: a 30 × 22 mm handle whose top end sits inside an 11 cm steel head.
pub fn hammer() -> RawMesh {
    let handle = cuboid("handle", Point3::new(0.0, 0.0, 0.15), Vector3::new(0.015, 0.011, 0.15));
    let head = cuboid("head", Point3::new(0.0, 0.0, 0.29), Vector3::new(0.055, 0.015, 0.0175));
    combine(&[handle, head])
}

/// A 25 cm bottle: 7 cm body with a conical shoulder, a 2.6 cm neck and a 3 cm screw cap.
pub fn bottle() -> RawMesh {
    let body = revolve(
        "body",
        Point3::origin(),
        &[(0.0, 0.0), (0.035, 0.0), (0.035, 0.17), (0.013, 0.20), (0.0, 0.20)],
        SEGMENTS,
    );
    let neck = cylinder("neck", Point3::new(0.0, 0.0, 0.195), 0.013, 0.035, SEGMENTS);
    let cap = cylinder("cap", Point3::new(0.0, 0.0, 0.225), 0.015, 0.025, SEGMENTS);
    combine(&[body, neck, cap])
}

/// A 24 cm frying pan (4.5 cm deep, 4 mm walls) with an 18 cm handle sunk 3 mm into the rim.
pub fn pan() -> RawMesh {
    let (r, h, wall) = (0.12, 0.045, 0.004);
    let bottom = revolve(
        "bottom",
        Point3::origin(),
        &[(0.0, 0.0), (r, 0.0), (r, h), (r - wall, h), (r - wall, wall), (0.0, wall)],
        SEGMENTS,
    );
    let handle =
        cuboid("handle", Point3::new(r + 0.087, 0.0, 0.026), Vector3::new(0.09, 0.0125, 0.006));
    combine(&[bottom, handle])
}

/// A 20 cm pot: a 13 cm body, a lid sunk 5 mm into its top and a knob sunk 3 mm into the lid.
pub fn pot() -> RawMesh {
    let body = cylinder("body", Point3::origin(), 0.10, 0.13, SEGMENTS);
    let lid = cylinder("lid", Point3::new(0.0, 0.0, 0.125), 0.098, 0.012, SEGMENTS);
    let knob = cylinder("knob", Point3::new(0.0, 0.0, 0.134), 0.015, 0.02, SEGMENTS);
    combine(&[body, lid, knob])
}

/// Every example with its category name.
pub fn all() -> Vec<(&'static str, RawMesh)> {
    vec![("mug", mug()), ("hammer", hammer()), ("bottle", bottle()), ("pan", pan()), ("pot", pot())]
}

/// Wavefront OBJ text of a mesh, one `g` group per part (faces grouped by part, in order).
pub fn to_obj(mesh: &RawMesh) -> String {
    let mut s = String::new();
    for v in &mesh.vertices {
        // Fixed precision keeps the files stable and diff-friendly (0.1 µm).
        let _ = writeln!(s, "v {:.7} {:.7} {:.7}", v.x, v.y, v.z);
    }
    for (p, name) in mesh.part_names.iter().enumerate() {
        let _ = writeln!(s, "g {name}");
        for f in mesh.part_faces(p) {
            let [a, b, c] = mesh.faces[f];
            let _ = writeln!(s, "f {} {} {}", a + 1, b + 1, c + 1);
        }
    }
    s
}

/// The manifest written next to an example's OBJ.
pub fn manifest(name: &str) -> String {
    format!(
        "# dexgrasp object manifest (see docs/objects.md)\ncategory = \"{name}\"\nmesh = \"{name}.obj\"\n\n[parts]\nsource = \"groups\"\n"
    )
}

/// Writes every example to `dir/<name>/<name>.obj` and `dir/<name>/object.toml`.
pub fn write_examples(dir: &Path) -> std::io::Result<()> {
    for (name, mesh) in all() {
        let folder = dir.join(name);
        std::fs::create_dir_all(&folder)?;
        std::fs::write(folder.join(format!("{name}.obj")), to_obj(&mesh))?;
        std::fs::write(folder.join("object.toml"), manifest(name))?;
    }
    Ok(())
}
