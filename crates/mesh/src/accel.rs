//! Acceleration structures for the distance queries (parry BVHs), rebuilt after loading.
//!
//! The object's solid is the union of its closed shells (connected components of the collision
//! surface). Its signed distance is the minimum over shells of each shell's signed distance
//! (the CSG union rule): exact outside the object; inside, where shells overlap (e.g. a knob
//! sunk into a lid) it is the depth in the deepest shell, a lower bound of the true depth, and
//! the faces of one shell buried in another never give a false "outside". The sign of each shell
//! comes from parry's angle-weighted pseudo-normal test, valid for closed oriented shells.

use nalgebra::{Point3, Vector3};
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::query::{PointQuery, PointQueryWithLocation};
use parry3d_f64::shape::{TriMesh, TriMeshFlags};

use crate::topology::shells;
use crate::{ClosestPoint, RawMesh};

/// One closed shell with its BVH and the map from its faces to the object's faces.
#[derive(Debug)]
struct Shell {
    mesh: TriMesh,
    aabb: Aabb,
    faces: Vec<u32>,
}

/// Per-object query structures.
#[derive(Debug)]
pub(crate) struct Accel {
    whole: Option<TriMesh>,
    shells: Vec<Shell>,
    parts: Vec<Option<(TriMesh, Vec<u32>)>>,
}

/// Builds a TriMesh of the given faces with a compact vertex buffer.
fn sub_mesh(mesh: &RawMesh, faces: &[u32], flags: TriMeshFlags) -> Option<TriMesh> {
    let mut remap = std::collections::HashMap::new();
    let mut vertices = Vec::new();
    let mut indices = Vec::with_capacity(faces.len());
    for &f in faces {
        let tri = mesh.faces[f as usize].map(|v| {
            *remap.entry(v).or_insert_with(|| {
                vertices.push(mesh.vertices[v as usize]);
                (vertices.len() - 1) as u32
            })
        });
        indices.push(tri);
    }
    TriMesh::with_flags(vertices, indices, flags).ok()
}

impl Accel {
    pub(crate) fn build(mesh: &RawMesh) -> Accel {
        let whole = TriMesh::new(mesh.vertices.clone(), mesh.faces.clone()).ok();
        let shells = shells(mesh)
            .into_iter()
            .filter_map(|faces| {
                let tm = sub_mesh(mesh, &faces, TriMeshFlags::ORIENTED)?;
                let aabb = tm.local_aabb();
                Some(Shell { mesh: tm, aabb, faces })
            })
            .collect();
        let parts = (0..mesh.part_names.len())
            .map(|p| {
                let faces: Vec<u32> = mesh.part_faces(p).map(|f| f as u32).collect();
                sub_mesh(mesh, &faces, TriMeshFlags::empty()).map(|tm| (tm, faces))
            })
            .collect();
        Accel { whole, shells, parts }
    }

    fn face_normal(mesh: &RawMesh, f: usize) -> Vector3<f64> {
        mesh.face_cross(f).try_normalize(0.0).unwrap_or_else(Vector3::z)
    }

    /// Signed distance (union of shells) with its witness point.
    pub(crate) fn signed_closest(&self, mesh: &RawMesh, p: &Point3<f64>) -> ClosestPoint {
        match query_point(p) {
            Ok((q, extra)) => {
                let mut cp = self.signed_closest_near(mesh, &q);
                cp.signed_distance += extra;
                cp
            }
            Err(d) => ClosestPoint { point: *p, normal: Vector3::z(), part: 0, signed_distance: d },
        }
    }

    fn signed_closest_near(&self, mesh: &RawMesh, p: &Point3<f64>) -> ClosestPoint {
        let mut best: Option<ClosestPoint> = None;
        // Shells whose box contains p first: they are the only ones that can give a negative
        // distance, and a negative best prunes every other shell.
        let mut order: Vec<(f64, usize)> = self
            .shells
            .iter()
            .enumerate()
            .map(|(i, s)| (s.aabb.distance_to_local_point(p, true), i))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (box_dist, i) in order {
            if let Some(b) = &best {
                if box_dist > b.signed_distance.max(0.0) {
                    break;
                }
            }
            let shell = &self.shells[i];
            let (proj, (tri, _)) = shell.mesh.project_local_point_and_get_location(p, false);
            let dist = (p - proj.point).norm();
            let signed = if proj.is_inside { -dist } else { dist };
            if best.as_ref().is_none_or(|b| signed < b.signed_distance) {
                let face = shell.faces[tri as usize] as usize;
                best = Some(ClosestPoint {
                    point: proj.point,
                    normal: Self::face_normal(mesh, face),
                    part: mesh.face_parts[face],
                    signed_distance: signed,
                });
            }
        }
        best.unwrap_or(ClosestPoint {
            point: *p,
            normal: Vector3::z(),
            part: 0,
            signed_distance: f64::INFINITY,
        })
    }

    /// Closest point on one part (unsigned distance in `signed_distance`).
    pub(crate) fn closest_on_part(
        &self,
        mesh: &RawMesh,
        p: &Point3<f64>,
        part: usize,
    ) -> Option<ClosestPoint> {
        let (tm, faces) = self.parts.get(part)?.as_ref()?;
        let (q, extra) = match query_point(p) {
            Ok(query) => query,
            Err(d) => {
                return Some(ClosestPoint {
                    point: *p,
                    normal: Vector3::z(),
                    part: part as u32,
                    signed_distance: d,
                })
            }
        };
        let (proj, (tri, _)) = tm.project_local_point_and_get_location(&q, false);
        let face = faces[tri as usize] as usize;
        Some(ClosestPoint {
            point: proj.point,
            normal: Self::face_normal(mesh, face),
            part: part as u32,
            signed_distance: (q - proj.point).norm() + extra,
        })
    }

    /// Part of the face closest to `p` over the whole surface, and the unsigned distance.
    pub(crate) fn nearest_face_part(&self, mesh: &RawMesh, p: &Point3<f64>) -> (u32, f64) {
        let (q, extra) = match query_point(p) {
            Ok(query) => query,
            Err(d) => return (0, d),
        };
        match &self.whole {
            Some(tm) => {
                let (proj, (tri, _)) = tm.project_local_point_and_get_location(&q, false);
                (mesh.face_parts[tri as usize], (q - proj.point).norm() + extra)
            }
            None => (0, f64::INFINITY),
        }
    }
}

/// Query points farther than this from the origin (any coordinate beyond it), metres, are
/// answered from a proxy on the way to them (see [`query_point`]). Prepared objects are centred
/// at the origin and at most 0.5 m across.
pub(crate) const FAR_QUERY: f64 = 1e6;

/// The point to query in place of `p` and the distance to add to the answer, or `Err` with the
/// answer itself for a non-finite point (infinite, or NaN for NaN).
///
/// parry's closest-point search over a mesh compares squared distances, which overflow for
/// coordinates near 1e154 and lose every digit of the object's own size well before: it found
/// no candidate and panicked. A point within [`FAR_QUERY`] is queried as it is; one beyond it
/// from the proxy where the segment from the origin to it crosses that distance, with the rest
/// of the way added: by the triangle inequality the result is at least the true distance and
/// exceeds it by at most r²/`FAR_QUERY` for an object within r of the origin (below a
/// micrometre for r = 1 m); the closest point is the proxy's.
fn query_point(p: &Point3<f64>) -> Result<(Point3<f64>, f64), f64> {
    if p.coords.iter().any(|c| c.is_nan()) {
        return Err(f64::NAN);
    }
    let largest = p.coords.amax();
    if largest.is_infinite() {
        return Err(f64::INFINITY);
    }
    if largest <= FAR_QUERY {
        return Ok((*p, 0.0));
    }
    // |p| without overflow: scale by the largest coordinate first.
    let unit = p.coords / largest;
    let r = largest * unit.norm();
    Ok((Point3::from(unit.normalize() * FAR_QUERY), r - FAR_QUERY))
}
