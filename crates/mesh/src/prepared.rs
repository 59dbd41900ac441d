//! The prepared object: everything the synthesis and validation stages need, in the
//! normalised frame, with its distance queries.

use std::sync::{Arc, OnceLock};

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::accel::Accel;
use crate::{MeshError, RawMesh, Repair, SdfGrid};

/// The uniform scaling that maps the user's mesh into the normalised frame:
/// `p_norm = scale · p_raw + translation` (metres on both sides).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Uniform scale factor (dimensionless).
    pub scale: f64,
    /// Translation applied after scaling, m.
    pub translation: Vector3<f64>,
}

impl Transform {
    /// Maps a point of the user's mesh into the normalised frame.
    pub fn apply(&self, p_raw: &Point3<f64>) -> Point3<f64> {
        Point3::from(p_raw.coords * self.scale + self.translation)
    }

    /// Maps a point of the normalised frame back to the user's mesh.
    pub fn invert(&self, p_norm: &Point3<f64>) -> Point3<f64> {
        Point3::from((p_norm.coords - self.translation) / self.scale)
    }
}

/// An oriented bounding box.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Obb {
    /// Centre of the box, m.
    pub center: Point3<f64>,
    /// Unit axes (rows), longest extent first; right-handed (`axes[2] = axes[0] × axes[1]`).
    pub axes: [Vector3<f64>; 3],
    /// Full side lengths along `axes`, m, in decreasing order.
    pub extents: Vector3<f64>,
}

impl Obb {
    /// The eight corners, corner `k` at `center + Σ_i s_i · extents_i / 2 · axes_i` with
    /// `s_i = +1` if bit `i` of `k` is set, else `-1`.
    pub fn corners(&self) -> [Point3<f64>; 8] {
        std::array::from_fn(|k| {
            let mut p = self.center;
            for i in 0..3 {
                let s = if k & (1 << i) != 0 { 0.5 } else { -0.5 };
                p += self.axes[i] * (s * self.extents[i]);
            }
            p
        })
    }

    /// Coordinates of `p` in the box frame (along `axes`, from the centre), m.
    pub fn local(&self, p: &Point3<f64>) -> Vector3<f64> {
        let d = p - self.center;
        Vector3::new(self.axes[0].dot(&d), self.axes[1].dot(&d), self.axes[2].dot(&d))
    }

    /// Whether `p` lies strictly inside the box, shrunk by `margin` m on every side.
    pub fn contains(&self, p: &Point3<f64>, margin: f64) -> bool {
        let l = self.local(p);
        (0..3).all(|i| l[i].abs() < 0.5 * self.extents[i] - margin)
    }

    /// Box volume, m³.
    pub fn volume(&self) -> f64 {
        self.extents.x * self.extents.y * self.extents.z
    }
}

/// The shape class of a part, which decides how initial palm poses are aligned
/// (DexVLG, appendix "Aligning initial palm poses").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PartCategory {
    /// Sits on another part like a lid or a knob.
    LidLike,
    /// Flat: one side much thinner than the other two.
    DiskLike,
    /// Bent: a corner region of its box is empty.
    #[serde(rename = "l-shaped")]
    LShaped,
    /// Anything else: grasped around its long axis.
    ShaftLike,
}

impl PartCategory {
    /// Every category, in declaration order.
    pub const ALL: [PartCategory; 4] = [
        PartCategory::LidLike,
        PartCategory::DiskLike,
        PartCategory::LShaped,
        PartCategory::ShaftLike,
    ];

    /// The serialised name (`lid-like`, `disk-like`, `l-shaped`, `shaft-like`).
    pub fn as_str(self) -> &'static str {
        match self {
            PartCategory::LidLike => "lid-like",
            PartCategory::DiskLike => "disk-like",
            PartCategory::LShaped => "l-shaped",
            PartCategory::ShaftLike => "shaft-like",
        }
    }
}

/// A named part of the prepared object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// Part name (e.g. `handle`).
    pub name: String,
    /// Faces of the collision surface labelled with this part.
    pub face_count: usize,
    /// Surface area of those faces, m².
    pub area: f64,
    /// Minimum-volume oriented bounding box, normalised frame.
    pub obb: Obb,
    /// Shape class.
    pub category: PartCategory,
    /// Unit principal direction of the category (see [`crate::category`]), normalised frame.
    pub principal_direction: Vector3<f64>,
}

/// One convex piece of the decomposition, normalised frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConvexPiece {
    /// Hull vertices, m.
    pub vertices: Vec<Point3<f64>>,
    /// Hull triangles (outward), indices into `vertices`.
    pub indices: Vec<[u32; 3]>,
}

/// A point on the surface with its outward unit normal and part.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SurfaceSample {
    /// Position, m, normalised frame.
    pub point: Point3<f64>,
    /// Outward unit normal.
    pub normal: Vector3<f64>,
    /// Part index.
    pub part: u32,
}

/// The answer of a closest-point query.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClosestPoint {
    /// Closest surface point, m.
    pub point: Point3<f64>,
    /// Outward unit normal of the face the point lies on.
    pub normal: Vector3<f64>,
    /// Part of that face.
    pub part: u32,
    /// Signed distance of the query point, m: positive outside the object, negative inside.
    pub signed_distance: f64,
}

/// A prepared object (the artifact of the `prepare_object` job), in the normalised frame.
///
/// Sign convention used everywhere: **signed distances are positive outside the object and
/// negative inside**, in metres.
#[derive(Debug, Serialize, Deserialize)]
pub struct PreparedObject {
    /// Object category used in captions.
    pub category: String,
    /// Maps the user's mesh into this object's frame.
    pub transform: Transform,
    /// The collision surface (watertight when `repair_path` is not `as-is`), part labels kept.
    pub mesh: RawMesh,
    /// Whether the input surface was watertight (closed, edge-manifold, consistently oriented).
    pub watertight: bool,
    /// How the collision surface was obtained: `input-watertight` or `voxel-winding-remesh`.
    pub repair_path: String,
    /// Every repair applied, from loading on.
    pub repairs: Vec<Repair>,
    /// The parts, indexed like `mesh.part_names`.
    pub parts: Vec<Part>,
    /// Convex decomposition for the physics engine.
    pub convex_pieces: Vec<ConvexPiece>,
    /// Area-weighted surface samples, grouped by part in part order.
    pub samples: Vec<SurfaceSample>,
    /// Cached signed-distance grid.
    pub sdf_grid: SdfGrid,
    /// Acceleration structures, rebuilt on first use after deserialisation.
    #[serde(skip)]
    pub(crate) accel: OnceLock<Accel>,
    /// Distance grids of single parts, built on first use ([`Self::part_distance_grid`]).
    #[serde(skip)]
    pub(crate) part_grids: OnceLock<Vec<OnceLock<Arc<SdfGrid>>>>,
}

/// Nodes of a part distance grid within this distance of the part get exact values, metres.
pub const PART_GRID_BAND: f64 = 0.03;

impl PreparedObject {
    /// Encodes the object with postcard (acceleration structures are not stored).
    pub fn to_bytes(&self) -> Vec<u8> {
        // Serialising plain data into a Vec cannot fail.
        postcard::to_allocvec(self).unwrap_or_default()
    }

    /// Decodes an object written by [`PreparedObject::to_bytes`] and rebuilds its acceleration
    /// structures.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, MeshError> {
        let obj: PreparedObject =
            postcard::from_bytes(bytes).map_err(|e| MeshError::Decode(e.to_string()))?;
        obj.validate()?;
        obj.accel();
        Ok(obj)
    }

    fn validate(&self) -> Result<(), MeshError> {
        let m = &self.mesh;
        let bad = |s: &str| Err(MeshError::Decode(s.to_string()));
        if m.faces.is_empty() || m.face_parts.len() != m.faces.len() {
            return bad("face and part buffers disagree");
        }
        let n = m.vertices.len() as u32;
        if m.faces.iter().flatten().any(|&i| i >= n) {
            return bad("face index out of range");
        }
        if m.face_parts.iter().any(|&p| p as usize >= m.part_names.len())
            || self.parts.len() != m.part_names.len()
        {
            return bad("part index out of range");
        }
        if !self.sdf_grid.is_consistent() {
            return bad("signed-distance grid has inconsistent dimensions");
        }
        Ok(())
    }

    pub(crate) fn accel(&self) -> &Accel {
        self.accel.get_or_init(|| Accel::build(&self.mesh))
    }

    /// Index of the part called `name`.
    pub fn part_index(&self, name: &str) -> Option<usize> {
        self.mesh.part_names.iter().position(|n| n == name)
    }

    /// Exact signed distance to the object, m (positive outside, negative inside).
    pub fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        self.accel().signed_closest(&self.mesh, p).signed_distance
    }

    /// Closest point of the object's surface, with the signed distance of `p`.
    pub fn closest_point(&self, p: &Point3<f64>) -> ClosestPoint {
        self.accel().signed_closest(&self.mesh, p)
    }

    /// Closest point on part `part`'s surface. The distance is the distance to that part; its
    /// sign is the sign of the object's signed distance at `p` (negative inside the object).
    /// An out-of-range `part` gives the closest point on the whole surface.
    pub fn closest_point_on_part(&self, p: &Point3<f64>, part: usize) -> ClosestPoint {
        let accel = self.accel();
        match accel.closest_on_part(&self.mesh, p, part) {
            Some(mut cp) => {
                let inside = accel.signed_closest(&self.mesh, p).signed_distance < 0.0;
                if inside {
                    cp.signed_distance = -cp.signed_distance;
                }
                cp
            }
            None => accel.signed_closest(&self.mesh, p),
        }
    }

    /// Unsigned distance from `p` to part `part`'s surface, m: the distance of
    /// [`Self::closest_point_on_part`] without the inside test that signs it (one query instead
    /// of two). An out-of-range `part` gives the distance to the whole surface.
    pub fn distance_to_part(&self, p: &Point3<f64>, part: usize) -> f64 {
        match self.nearest_point_on_part(p, part) {
            Some(cp) => cp.signed_distance,
            None => self.accel().signed_closest(&self.mesh, p).signed_distance.abs(),
        }
    }

    /// A distance grid of one part's surface on the nodes of the object's grid: the distance to
    /// part `part` (m), negative where the point is inside the object and that part's surface
    /// is (within one grid spacing) the object's nearest, positive elsewhere, so that near the
    /// part it is the object's signed distance and away from it the distance to the part.
    /// Exact at the nodes within [`PART_GRID_BAND`] of the part (and on a 4× coarser grid),
    /// trilinear from the coarse grid farther out, as the object's own grid is built; built on
    /// first use and kept with the object (a worker's cached object keeps its grids for the
    /// next shard of the same part). The sign's jump inside the object, where another part's
    /// surface becomes the nearer one, is the one place the field is not a distance; a
    /// fingertip there is inside the object. An out-of-range `part` gives the object's own grid.
    pub fn part_distance_grid(&self, part: usize) -> Arc<SdfGrid> {
        let slots = self
            .part_grids
            .get_or_init(|| (0..self.parts.len()).map(|_| OnceLock::new()).collect());
        match slots.get(part) {
            Some(slot) => slot.get_or_init(|| Arc::new(self.build_part_grid(part))).clone(),
            None => Arc::new(self.sdf_grid.clone()),
        }
    }

    fn build_part_grid(&self, part: usize) -> SdfGrid {
        let object = &self.sdf_grid;
        if part >= self.parts.len() || object.values.is_empty() {
            return object.clone();
        }
        let h = object.spacing;
        let exact = |p: &Point3<f64>| {
            let to_part = self.distance_to_part(p, part);
            let to_object = object.eval(p);
            if to_object < 0.0 && to_part <= -to_object + h {
                -to_part
            } else {
                to_part
            }
        };
        crate::prepare::banded_grid(object.origin, object.max_corner(), h, PART_GRID_BAND, exact)
    }

    /// Closest point on part `part`'s surface, with the *unsigned* distance to it in
    /// `signed_distance` (one query, no inside test); `None` for an out-of-range part.
    pub fn nearest_point_on_part(&self, p: &Point3<f64>, part: usize) -> Option<ClosestPoint> {
        self.accel().closest_on_part(&self.mesh, p, part)
    }

    /// The part whose surface is closest to `p`, and the unsigned distance to it, m.
    pub fn nearest_part(&self, p: &Point3<f64>) -> (usize, f64) {
        let (part, dist) = self.accel().nearest_face_part(&self.mesh, p);
        (part as usize, dist)
    }

    /// Surface samples that do not belong to part `part`.
    pub fn samples_outside_part(&self, part: usize) -> impl Iterator<Item = &SurfaceSample> {
        self.samples.iter().filter(move |s| s.part as usize != part)
    }

    /// Surface samples of part `part`.
    pub fn samples_of_part(&self, part: usize) -> impl Iterator<Item = &SurfaceSample> {
        self.samples.iter().filter(move |s| s.part as usize == part)
    }

    /// The cached signed-distance grid.
    pub fn sdf_grid(&self) -> &SdfGrid {
        &self.sdf_grid
    }
}
