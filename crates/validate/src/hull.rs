//! Facets of the convex hull of a small point set in 6-D (the wrench space of Q1), by the
//! incremental beneath–beyond method (Edelsbrunner, *Algorithms in Combinatorial Geometry*,
//! §8.4) with simplicial facets.
//!
//! Why not Qhull: the Rust bindings (`qhull-sys`) generate their bindings with bindgen at build
//! time and so need libclang on every machine that builds the workspace, which the project's
//! build does not install. The inputs here are tiny (at most a few dozen points), so a direct
//! implementation is fast; its results are tested against scipy's Qhull
//! (`tests/reference/q1_reference.py`) and against the defining property of a hull (every point
//! on the inner side of every facet, every facet spanned by input points).
//!
//! Coplanar handling as in Quickhull: a point is *beyond* a facet only if it is farther than a
//! tolerance `ε = 1e-10 · (1 + max |coordinate|)` from the facet's hyperplane; points within ε
//! of the current hull are skipped (they cannot move any facet by more than ε).

use std::collections::HashMap;

use nalgebra::SVector;

/// Dimension of the wrench space.
pub const DIM: usize = 6;

type Vector6 = SVector<f64, DIM>;

/// A hull facet: the hyperplane `normal · x = offset` (unit normal pointing out of the hull).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Facet {
    /// Outward unit normal.
    pub normal: [f64; DIM],
    /// Offset: signed distance of the hyperplane from the origin along `normal`.
    pub offset: f64,
    /// Indices of the input points spanning the facet.
    pub vertices: [usize; DIM],
}

struct Working {
    vertices: [usize; DIM],
    normal: Vector6,
    offset: f64,
    alive: bool,
}

/// Facets of the hull of `points`, or `None` when the points do not span 6-D (the hull is flat:
/// every origin-containing "hull" then has zero depth).
pub fn hull_facets(points: &[[f64; DIM]]) -> Option<Vec<Facet>> {
    let pts: Vec<Vector6> = points.iter().map(|p| Vector6::from_column_slice(p)).collect();
    let scale = pts.iter().map(|p| p.amax()).fold(0.0, f64::max);
    let eps = 1e-10 * (1.0 + scale);
    let simplex = initial_simplex(&pts, eps)?;
    let interior = simplex.iter().map(|&i| pts[i]).sum::<Vector6>() / (DIM + 1) as f64;

    let mut facets: Vec<Working> = Vec::new();
    for skip in 0..=DIM {
        let mut vertices = [0usize; DIM];
        let mut k = 0;
        for (j, &v) in simplex.iter().enumerate() {
            if j != skip {
                vertices[k] = v;
                k += 1;
            }
        }
        facets.push(make_facet(&pts, vertices, &interior)?);
    }

    let mut in_simplex = vec![false; pts.len()];
    for &i in &simplex {
        in_simplex[i] = true;
    }
    for (p, point) in pts.iter().enumerate() {
        if in_simplex[p] {
            continue;
        }
        let visible: Vec<usize> = facets
            .iter()
            .enumerate()
            .filter(|(_, f)| f.alive && f.normal.dot(point) - f.offset > eps)
            .map(|(i, _)| i)
            .collect();
        if visible.is_empty() {
            continue; // inside (or within ε of) the current hull
        }
        // Horizon ridges: (DIM−1)-subsets of visible facets shared with no other visible facet.
        let mut ridges: HashMap<[usize; DIM - 1], usize> = HashMap::new();
        for &f in &visible {
            for ridge in ridges_of(&facets[f].vertices) {
                *ridges.entry(ridge).or_default() += 1;
            }
            facets[f].alive = false;
        }
        let mut horizon: Vec<[usize; DIM - 1]> =
            ridges.into_iter().filter(|(_, count)| *count == 1).map(|(r, _)| r).collect();
        horizon.sort_unstable(); // deterministic facet order
        for ridge in horizon {
            let mut vertices = [p; DIM];
            vertices[..DIM - 1].copy_from_slice(&ridge);
            vertices.sort_unstable();
            facets.push(make_facet(&pts, vertices, &interior)?);
        }
    }
    Some(
        facets
            .into_iter()
            .filter(|f| f.alive)
            .map(|f| Facet { normal: f.normal.into(), offset: f.offset, vertices: f.vertices })
            .collect(),
    )
}

/// The `DIM` ridges of a simplicial facet (each vertex left out in turn), sorted.
fn ridges_of(vertices: &[usize; DIM]) -> impl Iterator<Item = [usize; DIM - 1]> + '_ {
    (0..DIM).map(move |skip| {
        let mut ridge = [0usize; DIM - 1];
        let mut k = 0;
        for (j, &v) in vertices.iter().enumerate() {
            if j != skip {
                ridge[k] = v;
                k += 1;
            }
        }
        ridge.sort_unstable();
        ridge
    })
}

/// The hyperplane through `vertices`, oriented away from `interior`. `None` when the vertices
/// are affinely dependent (cannot happen for facets built from a full-rank hull, but guarded).
fn make_facet(pts: &[Vector6], vertices: [usize; DIM], interior: &Vector6) -> Option<Working> {
    let origin = pts[vertices[0]];
    let mut edges = [Vector6::zeros(); DIM - 1];
    for (edge, &v) in edges.iter_mut().zip(&vertices[1..]) {
        *edge = pts[v] - origin;
    }
    let mut normal = orthogonal_complement(&edges)?;
    let mut offset = normal.dot(&origin);
    if normal.dot(interior) > offset {
        normal = -normal;
        offset = -offset;
    }
    Some(Working { vertices, normal, offset, alive: true })
}

/// The unit vector orthogonal to the five `edges`, or `None` when they do not span 5-D. Modified
/// Gram–Schmidt with a second pass makes them orthonormal (to rounding); the normal is the
/// residual of a coordinate axis they leave enough of, projected off them twice. It replaces a
/// singular value decomposition, which made the facets of a Q1 over every hand link (up to 176
/// wrenches) a sixth of a validation's time: 96 bottle-body wraps validated in 11.3 s with
/// `q1.links = "all"` then, 9.1 s now, 7.9 s with the fingertips' Q1 (2-core Zen 5).
fn orthogonal_complement(edges: &[Vector6; DIM - 1]) -> Option<Vector6> {
    let scale = edges.iter().map(|e| e.norm()).fold(0.0, f64::max);
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    // Two passes of the rejection: orthonormal to rounding.
    let reject_twice = |v: Vector6, basis: &[Vector6]| reject(reject(v, basis), basis);
    let mut basis = [Vector6::zeros(); DIM - 1];
    for (k, edge) in edges.iter().enumerate() {
        let v = reject_twice(*edge, &basis[..k]);
        let norm = v.norm();
        // Dependent edges: the facet would be degenerate.
        if norm <= 1e-13 * scale {
            return None;
        }
        basis[k] = v / norm;
    }
    let residual_of = |axis: usize| reject_twice(Vector6::ith(axis, 1.0), &basis);
    // Axis i leaves |nᵢ| of a unit, and the largest |nᵢ| is at least 1/√6 ≈ 0.408 (their
    // squares sum to 1): the first axis that leaves 0.4, else the one that leaves most.
    let (mut best, mut best_norm) = (Vector6::zeros(), -1.0);
    for axis in 0..DIM {
        let v = residual_of(axis);
        let norm = v.norm();
        if norm > best_norm {
            (best, best_norm) = (v, norm);
        }
        if norm >= 0.4 {
            break;
        }
    }
    Some(best / best_norm)
}

/// `v` less its components along the orthonormal `basis`, one after the other (one pass of
/// modified Gram–Schmidt).
fn reject(mut v: Vector6, basis: &[Vector6]) -> Vector6 {
    for b in basis {
        v -= b * b.dot(&v);
    }
    v
}

/// Greedy full-rank simplex: the point farthest from the first, then repeatedly the point
/// farthest from the affine span of those chosen. `None` if the points span fewer than 6
/// dimensions (beyond `eps`).
fn initial_simplex(pts: &[Vector6], eps: f64) -> Option<[usize; DIM + 1]> {
    if pts.len() < DIM + 1 {
        return None;
    }
    let mut chosen = vec![0usize];
    let mut basis: Vec<Vector6> = Vec::new(); // orthonormal basis of the span's directions
    for _ in 0..DIM {
        let origin = pts[chosen[0]];
        let (best, distance) = pts
            .iter()
            .enumerate()
            .map(|(i, p)| (i, reject(p - origin, &basis).norm()))
            .max_by(|a, b| a.1.total_cmp(&b.1))?;
        if distance <= eps {
            return None;
        }
        let d = reject(pts[best] - origin, &basis);
        basis.push(d / d.norm());
        chosen.push(best);
    }
    let mut simplex = [0usize; DIM + 1];
    simplex.copy_from_slice(&chosen);
    Some(simplex)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 12 points ±eᵢ: the cross-polytope, whose 64 facets are all at distance 1/√6.
    #[test]
    fn cross_polytope_has_64_facets_at_one_over_root_six() {
        let mut points = Vec::new();
        for i in 0..DIM {
            for s in [1.0, -1.0] {
                let mut p = [0.0; DIM];
                p[i] = s;
                points.push(p);
            }
        }
        points.push([0.0; DIM]);
        let facets = hull_facets(&points).unwrap();
        assert_eq!(facets.len(), 64);
        for f in &facets {
            assert!((f.offset - 1.0 / 6f64.sqrt()).abs() < 1e-12, "{f:?}");
        }
    }

    /// The 64 points (±1, …, ±1): the hypercube, 12 facets at distance 1 (each split into
    /// simplices, all on the same 12 hyperplanes).
    #[test]
    fn hypercube_facets_lie_on_its_twelve_faces() {
        let mut points = Vec::new();
        for bits in 0..64u32 {
            points.push(std::array::from_fn(|i| if bits >> i & 1 == 1 { 1.0 } else { -1.0 }));
        }
        let facets = hull_facets(&points).unwrap();
        for f in &facets {
            assert!((f.offset - 1.0).abs() < 1e-9, "{f:?}");
            let axis = f.normal.iter().filter(|v| (v.abs() - 1.0).abs() < 1e-9).count();
            assert_eq!(axis, 1, "facet normal not along an axis: {f:?}");
        }
        let mut hyperplanes: Vec<(usize, bool)> = facets
            .iter()
            .map(|f| {
                let i = f.normal.iter().position(|v| v.abs() > 0.5).unwrap();
                (i, f.normal[i] > 0.0)
            })
            .collect();
        hyperplanes.sort_unstable();
        hyperplanes.dedup();
        assert_eq!(hyperplanes.len(), 12);
    }

    /// The normal is a unit vector orthogonal to every edge, whatever their scale and however
    /// close to an axis; dependent edges have none.
    #[test]
    fn the_complement_of_five_edges_is_a_unit_normal_to_all_of_them() {
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for trial in 0..500 {
            let scale = [1e-6, 1.0, 1e4][trial % 3];
            let mut edges = [Vector6::zeros(); DIM - 1];
            for e in &mut edges {
                *e = Vector6::from_fn(|_, _| scale * next());
            }
            if trial % 5 == 0 {
                // Edges spanning the first five axes only: the normal is ±e₆.
                for e in &mut edges {
                    e[5] = 0.0;
                }
            }
            let n = orthogonal_complement(&edges).expect("independent edges");
            assert!((n.norm() - 1.0).abs() < 1e-12, "trial {trial}: |n| = {}", n.norm());
            for e in &edges {
                let cos = n.dot(e) / e.norm();
                assert!(cos.abs() < 1e-12, "trial {trial}: cos {cos}");
            }
            if trial % 5 == 0 {
                assert!((n[5].abs() - 1.0).abs() < 1e-12, "trial {trial}: {n:?}");
            }
        }
        // Five multiples of one vector.
        let dependent: [Vector6; DIM - 1] =
            std::array::from_fn(|k| Vector6::from_fn(|i, _| ((i + 1) * (k + 1)) as f64));
        assert!(orthogonal_complement(&dependent).is_none());
        assert!(orthogonal_complement(&[Vector6::zeros(); DIM - 1]).is_none());
    }

    #[test]
    fn flat_point_sets_have_no_hull() {
        let points: Vec<[f64; DIM]> =
            (0..20).map(|i| [i as f64, (i * i) as f64, 1.0, 0.0, 0.0, 0.0]).collect();
        assert!(hull_facets(&points).is_none());
    }
}
