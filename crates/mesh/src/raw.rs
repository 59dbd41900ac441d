//! The labelled triangle mesh every stage works on, and the repairs applied to it.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// A triangle mesh whose faces carry a part index.
///
/// Coordinates are metres. Faces are counter-clockwise seen from outside (outward normals) once
/// the mesh has been prepared; a freshly loaded mesh keeps the orientation of its file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RawMesh {
    /// Vertex positions, m.
    pub vertices: Vec<Point3<f64>>,
    /// Triangles as indices into `vertices`.
    pub faces: Vec<[u32; 3]>,
    /// Part index of each face (same length as `faces`), an index into `part_names`.
    pub face_parts: Vec<u32>,
    /// Name of each part.
    pub part_names: Vec<String>,
}

/// Shortest longest side of a bounding box that can be normalised, m. Below it, squared lengths
/// and areas underflow (coordinates of 1e-300 m made every face look degenerate).
pub const MIN_EXTENT: f64 = 1e-100;
/// Longest side of a bounding box that can be normalised, m. Beyond it, squared lengths
/// overflow (the diagonal of coordinates near 1e308 is infinite).
pub const MAX_EXTENT: f64 = 1e100;

/// The bounding-box diagonal of `[lo, hi]`: `ZeroExtent` when the box is a point,
/// `ExtentOutOfRange` outside [`MIN_EXTENT`]..=[`MAX_EXTENT`].
pub(crate) fn checked_diagonal(
    lo: &Point3<f64>,
    hi: &Point3<f64>,
) -> Result<f64, crate::MeshError> {
    let sides = hi - lo;
    let extent = sides.amax();
    if extent == 0.0 {
        return Err(crate::MeshError::ZeroExtent);
    }
    if !(MIN_EXTENT..=MAX_EXTENT).contains(&extent) {
        return Err(crate::MeshError::ExtentOutOfRange { extent });
    }
    Ok(sides.norm())
}

impl RawMesh {
    /// The three corners of face `f`.
    pub fn triangle(&self, f: usize) -> [Point3<f64>; 3] {
        let [a, b, c] = self.faces[f];
        [self.vertices[a as usize], self.vertices[b as usize], self.vertices[c as usize]]
    }

    /// Area-weighted normal of face `f` (length = 2 × area, direction by the right-hand rule).
    pub fn face_cross(&self, f: usize) -> Vector3<f64> {
        let [a, b, c] = self.triangle(f);
        (b - a).cross(&(c - a))
    }

    /// Area of face `f`, m².
    pub fn face_area(&self, f: usize) -> f64 {
        0.5 * self.face_cross(f).norm()
    }

    /// Axis-aligned bounds `(min, max)` of the vertices that faces use; `None` without faces.
    pub fn bounds(&self) -> Option<(Point3<f64>, Point3<f64>)> {
        let mut it = self.faces.iter().flatten().map(|&i| self.vertices[i as usize]);
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| (lo.inf(&p), hi.sup(&p))))
    }

    /// Signed volume enclosed by the faces, m³ (positive for a closed, outward-oriented surface).
    ///
    /// Divergence theorem: V = Σ (a · (b × c)) / 6 over the triangles.
    pub fn signed_volume(&self) -> f64 {
        (0..self.faces.len())
            .map(|f| {
                let [a, b, c] = self.triangle(f);
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum()
    }

    /// Indices of the faces of part `part`.
    pub fn part_faces(&self, part: usize) -> impl Iterator<Item = usize> + '_ {
        self.face_parts.iter().enumerate().filter(move |(_, &p)| p as usize == part).map(|(f, _)| f)
    }
}

/// A repair applied to the input. Repairs are always reported, never silent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Repair {
    /// Vertices with identical coordinates were merged into one.
    MergedDuplicateVertices {
        /// Number of vertices removed by merging.
        count: usize,
    },
    /// Faces with (near-)zero area or repeated corners were dropped.
    DroppedDegenerateFaces {
        /// Number of faces dropped.
        count: usize,
    },
    /// Vertices no face uses were dropped.
    DroppedUnusedVertices {
        /// Number of vertices dropped.
        count: usize,
    },
    /// Closed shells whose faces pointed inwards were flipped to point outwards.
    ReorientedShells {
        /// Number of shells flipped.
        count: usize,
    },
    /// The surface was rebuilt to make it watertight.
    Remeshed {
        /// How it was rebuilt (e.g. `voxel-winding-remesh`).
        method: String,
        /// Voxel cells along the longest side of the bounding box.
        resolution: usize,
        /// Faces of the rebuilt surface.
        faces: usize,
    },
}
