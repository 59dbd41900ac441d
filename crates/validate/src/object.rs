//! What the validator needs to know about an object, as a trait: implemented for
//! [`dexgrasp_mesh::PreparedObject`] and, in tests, for analytic shapes whose distances are known
//! in closed form.

use nalgebra::{Point3, Vector3};

/// The closest point of the object's surface to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceHit {
    /// Closest surface point, object frame, metres.
    pub point: Point3<f64>,
    /// Outward unit surface normal at `point`, object frame.
    pub normal: Vector3<f64>,
    /// Index of the part that point belongs to.
    pub part: usize,
    /// Signed distance of the query point, metres, **positive outside** the object.
    pub signed_distance: f64,
}

/// Geometry queries on an object in its normalised frame (metres). Signed distances are exact
/// (not a cached grid) and positive outside, the project-wide convention.
pub trait ObjectGeometry: Sync {
    /// Object category used in captions (e.g. `mug`).
    fn category(&self) -> &str;
    /// Number of named parts.
    fn part_count(&self) -> usize;
    /// Name of part `part` (`part < part_count()`).
    fn part_name(&self, part: usize) -> &str;
    /// Exact signed distance, metres, positive outside.
    fn signed_distance(&self, point: &Point3<f64>) -> f64;
    /// Closest surface point, its normal and part.
    fn closest_surface_point(&self, point: &Point3<f64>) -> SurfaceHit;
    /// Unsigned distance from `point` to the surface of part `part`, metres.
    fn distance_to_part(&self, point: &Point3<f64>, part: usize) -> f64;
    /// Vertices of each convex piece of the object (object frame, metres): the rigid body the
    /// simulation holds.
    fn convex_pieces(&self) -> Vec<Vec<Point3<f64>>>;

    /// Index of the part called `name`.
    fn part_index(&self, name: &str) -> Option<usize> {
        (0..self.part_count()).find(|&i| self.part_name(i) == name)
    }

    /// All part names, comma-separated (for error hints).
    fn part_list(&self) -> String {
        (0..self.part_count()).map(|i| self.part_name(i)).collect::<Vec<_>>().join(", ")
    }
}
