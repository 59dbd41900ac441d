//! `prepare`: normalisation, watertight collision surface, convex pieces, part boxes and
//! categories, surface samples and the signed-distance grid. Pure: the same object, config and
//! seed give the same result, whatever the thread count.

use std::sync::OnceLock;

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::accel::Accel;
use crate::category::{classify, PartGeometry};
use crate::{
    decompose, obb, remesh, sample, topology, LoadedObject, MeshError, Part, PreparedObject,
    RawMesh, Repair, SdfGrid, Transform,
};

/// Smallest normalised bounding-box diagonal, m (DexGraspNet 3.0).
pub const MIN_DIAGONAL: f64 = 0.20;
/// Largest normalised bounding-box diagonal, m (DexGraspNet 3.0).
pub const MAX_DIAGONAL: f64 = 0.50;

/// Most signed-distance grid nodes a configuration may allow (`sdf_max_nodes`).
pub const MAX_SDF_NODES: usize = 128_000_000;
/// Most surface samples per part a configuration may ask for (`samples_per_part`).
pub const MAX_SAMPLES_PER_PART: usize = 1_000_000;
/// Largest `max_convex_pieces` a configuration may set (20× the default). V-HACD splits to a
/// depth of log₂ of the limit, and parry's computation of that depth never ends for limits near
/// 2³¹; a simulation of thousands of pieces per object would crawl long before.
pub const MAX_CONVEX_PIECES: usize = 4096;

/// Settings of [`prepare`]. The defaults are the documented production values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PrepareConfig {
    /// Seed of the surface sampling (default 0).
    pub seed: u64,
    /// Surface samples per part (default 2048).
    pub samples_per_part: usize,
    /// Node spacing of the signed-distance grid, m (default 0.0025 = 2.5 mm, which keeps the
    /// trilinear error under 1 mm within 2 cm of the surface of boxes, spheres and cylinders).
    pub sdf_spacing: f64,
    /// Margin of the grid around the normalised bounding box, m (default 0.05; at least 0.05).
    pub sdf_margin: f64,
    /// Largest number of grid nodes (default 8 000 000 ≈ 32 MB); past it the spacing is
    /// increased until the grid fits.
    pub sdf_max_nodes: usize,
    /// Nodes farther than this from the surface, m, are interpolated from a 4× coarser grid of
    /// exact values instead of queried exactly (default 0.02). Within it every node is exact.
    pub sdf_exact_band: f64,
    /// Voxel cells along the longest side for the watertight repair (default 128).
    pub remesh_resolution: usize,
    /// V-HACD voxel resolution (default 48).
    pub vhacd_resolution: u32,
    /// V-HACD concavity threshold (default 0.01).
    pub vhacd_concavity: f64,
    /// Refuse objects whose decomposition needs more pieces (default 200, as DexGraspNet 3.0).
    pub max_convex_pieces: usize,
}

impl Default for PrepareConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            samples_per_part: 2048,
            sdf_spacing: 0.0025,
            sdf_margin: 0.05,
            sdf_max_nodes: 8_000_000,
            sdf_exact_band: 0.02,
            remesh_resolution: 128,
            vhacd_resolution: 48,
            vhacd_concavity: 0.01,
            max_convex_pieces: 200,
        }
    }
}

impl PrepareConfig {
    /// Checks that every value is in its valid range, as [`prepare`] does before it starts, so a
    /// configuration can be refused before any object is sent to be prepared with it.
    pub fn check(&self) -> Result<(), MeshError> {
        let bad = |s: String| Err(MeshError::Config(s));
        if !(self.sdf_spacing.is_finite() && self.sdf_spacing > 0.0) {
            return bad(format!("sdf_spacing must be > 0, got {:?}", self.sdf_spacing));
        }
        if !(self.sdf_margin.is_finite() && self.sdf_margin >= 0.05) {
            return bad(format!("sdf_margin must be >= 0.05 m, got {:?}", self.sdf_margin));
        }
        // Upper bounds keep a configuration from asking for memory without end: a grid of
        // 128 M nodes is 1 GiB of values (16 × the default), 1 M samples per part 80 MB.
        if !(8..=MAX_SDF_NODES).contains(&self.sdf_max_nodes) {
            return bad(format!(
                "sdf_max_nodes must be in 8..={MAX_SDF_NODES}, got {}",
                self.sdf_max_nodes
            ));
        }
        if !(1..=MAX_SAMPLES_PER_PART).contains(&self.samples_per_part) {
            return bad(format!(
                "samples_per_part must be in 1..={MAX_SAMPLES_PER_PART}, got {}",
                self.samples_per_part
            ));
        }
        if !(self.sdf_exact_band.is_finite() && self.sdf_exact_band >= 0.0) {
            return bad("sdf_exact_band must be >= 0".into());
        }
        if self.remesh_resolution < 8 || self.remesh_resolution > 1024 {
            return bad("remesh_resolution must be in 8..=1024".into());
        }
        if self.vhacd_resolution < 8 || self.vhacd_resolution > 512 {
            return bad("vhacd_resolution must be in 8..=512".into());
        }
        if !(self.vhacd_concavity.is_finite() && self.vhacd_concavity > 0.0) {
            return bad("vhacd_concavity must be > 0".into());
        }
        if !(1..=MAX_CONVEX_PIECES).contains(&self.max_convex_pieces) {
            return bad(format!(
                "max_convex_pieces must be in 1..={MAX_CONVEX_PIECES}, got {}",
                self.max_convex_pieces
            ));
        }
        Ok(())
    }
}

/// The normalisation of DexGraspNet 3.0: scale uniformly so the bounding-box diagonal is the real
/// size (or, without one, the mesh's own diagonal) clipped into [0.20, 0.50] m, and centre the
/// bounding box at the origin.
pub fn normalisation(mesh: &RawMesh, real_size: Option<f64>) -> Result<Transform, MeshError> {
    let (lo, hi) = mesh.bounds().ok_or(MeshError::NoFaces)?;
    let diagonal = crate::raw::checked_diagonal(&lo, &hi)?;
    let target = real_size.unwrap_or(diagonal).clamp(MIN_DIAGONAL, MAX_DIAGONAL);
    let scale = target / diagonal;
    let centre = nalgebra::center(&lo, &hi);
    Ok(Transform { scale, translation: -centre.coords * scale })
}

/// Prepares a loaded object (see the crate documentation for each step).
pub fn prepare(obj: LoadedObject, cfg: &PrepareConfig) -> Result<PreparedObject, MeshError> {
    cfg.check()?;
    let transform = normalisation(&obj.mesh, obj.real_size)?;
    let mut input = obj.mesh;
    for v in &mut input.vertices {
        *v = transform.apply(v);
    }
    let mut repairs = obj.repairs;

    // Watertight collision surface.
    let watertight = topology::is_watertight(&input);
    let (mut mesh, repair_path) = if watertight {
        (input.clone(), "input-watertight".to_string())
    } else {
        let rebuilt = remesh::winding_remesh(&input, cfg.remesh_resolution);
        if rebuilt.faces.is_empty() {
            return Err(MeshError::NoFaces);
        }
        repairs.push(Repair::Remeshed {
            method: "voxel-winding-remesh".to_string(),
            resolution: cfg.remesh_resolution,
            faces: rebuilt.faces.len(),
        });
        if !topology::is_watertight(&rebuilt) {
            tracing::warn!(
                "rebuilt surface is not edge-manifold everywhere (ambiguous voxel configurations)"
            );
        }
        (rebuilt, "voxel-winding-remesh".to_string())
    };
    let flipped = topology::orient_outward(&mut mesh);
    if flipped > 0 {
        repairs.push(Repair::ReorientedShells { count: flipped });
    }
    check_solid(&mesh, watertight, cfg.remesh_resolution)?;

    // Parts: boxes and categories from the input geometry (exact even when the collision
    // surface was rebuilt), face counts and areas from the collision surface.
    let part_count = input.part_names.len();
    let boxes: Vec<crate::Obb> = (0..part_count)
        .into_par_iter()
        .map(|p| {
            // Each vertex once (a triangle list repeats most about six times).
            let mut corners: Vec<u32> = input.part_faces(p).flat_map(|f| input.faces[f]).collect();
            corners.sort_unstable();
            corners.dedup();
            let points: Vec<Point3<f64>> =
                corners.iter().map(|&v| input.vertices[v as usize]).collect();
            obb::fit_obb(&points).unwrap_or(crate::Obb {
                center: Point3::origin(),
                axes: [Vector3::x(), Vector3::y(), Vector3::z()],
                extents: Vector3::zeros(),
            })
        })
        .collect();
    let geometry: Vec<PartGeometry> = (0..part_count)
        .map(|p| PartGeometry {
            obb: &boxes[p],
            triangles: input.part_faces(p).map(|f| input.triangle(f)).collect(),
        })
        .collect();
    let categories = classify(&geometry);
    let parts: Vec<Part> = (0..part_count)
        .map(|p| {
            let faces: Vec<usize> = mesh.part_faces(p).collect();
            Part {
                name: mesh.part_names[p].clone(),
                face_count: faces.len(),
                area: faces.iter().map(|&f| mesh.face_area(f)).sum(),
                obb: boxes[p].clone(),
                category: categories[p].0,
                principal_direction: categories[p].1,
            }
        })
        .collect();
    for part in &parts {
        tracing::debug!(part = %part.name, category = part.category.as_str(), "classified part");
    }

    let convex_pieces = decompose::decompose(&mesh, cfg)?;
    let samples = sample::sample_parts(&mesh, cfg.samples_per_part, cfg.seed);
    let accel = Accel::build(&mesh);
    let sdf_grid = build_grid(&mesh, &accel, cfg);
    let lock = OnceLock::new();
    let _ = lock.set(accel);
    Ok(PreparedObject {
        category: obj.category,
        transform,
        mesh,
        watertight,
        repair_path,
        repairs,
        parts,
        convex_pieces,
        samples,
        sdf_grid,
        accel: lock,
        part_grids: OnceLock::new(),
    })
}

/// Largest enclosed volume, relative to the cube of the bounding-box diagonal, that counts as
/// none: a mesh flattened onto a plane or a line encloses exactly 0 (up to rounding, ~1e-16 of
/// it), while the thinnest real objects (a 0.1 mm sheet of paper on a 30 cm diagonal) enclose
/// more than 1e-6.
const MIN_RELATIVE_VOLUME: f64 = 1e-9;
/// Smallest part area on the collision surface, relative to the squared diagonal, that counts as
/// a surface (a part of zero-area faces has none to sample grasp points from).
const MIN_RELATIVE_AREA: f64 = 1e-12;

/// Refuses a collision surface the later stages cannot use, with the reason, rather than let
/// synthesis or validation fail on it later with a hint that does not apply: one that encloses
/// no volume (the physics needs a solid), or a part left without surface (nothing to grasp):
/// zero-area faces only, or, when the surface was rebuilt, a part thinner than the rebuild's
/// voxels that no rebuilt face was assigned to.
fn check_solid(mesh: &RawMesh, watertight: bool, resolution: usize) -> Result<(), MeshError> {
    let (lo, hi) = mesh.bounds().ok_or(MeshError::NoFaces)?;
    let diagonal = (hi - lo).norm();
    let volume = mesh.signed_volume().abs();
    if volume.is_nan() || volume <= MIN_RELATIVE_VOLUME * diagonal.powi(3) {
        return Err(MeshError::NoVolume { volume, diagonal });
    }
    for (p, name) in mesh.part_names.iter().enumerate() {
        let area: f64 = mesh.part_faces(p).map(|f| mesh.face_area(f)).sum();
        if area.is_nan() || area <= MIN_RELATIVE_AREA * diagonal * diagonal {
            let name = name.clone();
            return Err(if watertight {
                MeshError::EmptyPart { name }
            } else {
                MeshError::PartLostInRemesh { name, resolution }
            });
        }
    }
    Ok(())
}

/// Fills the object's grid (see [`banded_grid`], with `sdf_exact_band`).
fn build_grid(mesh: &RawMesh, accel: &Accel, cfg: &PrepareConfig) -> SdfGrid {
    let (lo, hi) = mesh.bounds().unwrap_or((Point3::origin(), Point3::origin()));
    let margin = Vector3::repeat(cfg.sdf_margin);
    let (lo, hi) = (lo - margin, hi + margin);
    let size = hi - lo;
    let mut spacing = cfg.sdf_spacing;
    let nodes_for = |h: f64| (0..3).map(|a| (size[a] / h).ceil() + 1.0).product::<f64>();
    while nodes_for(spacing) > cfg.sdf_max_nodes as f64 {
        spacing *= 1.1;
    }
    let exact = |p: &Point3<f64>| accel.signed_closest(mesh, p).signed_distance;
    banded_grid(lo, hi, spacing, cfg.sdf_exact_band, exact)
}

/// A distance grid over `[lo, hi]` with node spacing `spacing`: `exact` on a 4× coarser grid,
/// then `exact` at every node that may lie within `band` of the zero set, trilinear from the
/// coarse grid elsewhere. A node is far when the coarse value exceeds band + one coarse-cell
/// diagonal (a distance is 1-Lipschitz and the coarse interpolant is within one diagonal of it).
pub(crate) fn banded_grid(
    lo: Point3<f64>,
    hi: Point3<f64>,
    spacing: f64,
    band: f64,
    exact: impl Fn(&Point3<f64>) -> f64 + Sync,
) -> SdfGrid {
    let coarse = SdfGrid::build(lo, hi + Vector3::repeat(4.0 * spacing), 4.0 * spacing, |nodes| {
        nodes.par_iter().map(&exact).collect()
    });
    let far_limit = band + 4.0 * spacing * 3f64.sqrt();
    SdfGrid::build(lo, hi, spacing, |nodes| {
        nodes
            .par_iter()
            .map(|p| {
                let approx = coarse.eval(p);
                if approx.abs() > far_limit {
                    approx
                } else {
                    exact(p)
                }
            })
            .collect()
    })
}
