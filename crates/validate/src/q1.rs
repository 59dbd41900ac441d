//! Ferrari–Canny ε (Q1) as DexGraspBench defines it (`src/task/fc_metric/q1.py`, after Ferrari &
//! Canny, "Planning optimal grasps", ICRA 1992): the radius of the largest origin-centred ball
//! inside the convex hull of the contact wrenches.
//!
//! For contact `i` at `pᵢ` with inward unit normal `nᵢ` (the direction the finger pushes) and
//! tangents `t₁ᵢ, t₂ᵢ`, the friction cone is linearised by `K` edges
//! `f_k = nᵢ + μ (sin θ_k t₁ᵢ + cos θ_k t₂ᵢ)`, `θ_k = 2πk/K` (unnormalised, as DexGraspBench).
//! Each edge gives the wrench `[f_k ; ((pᵢ − c)/ρ) × f_k]`, with `c` the contacts' centroid and
//! `ρ` their mean distance to it, so torques are in the same units as forces (N, per unit normal
//! force). The hull of all wrenches plus the origin is computed by [`crate::hull`] (checked
//! against scipy's Qhull); ε is the smallest
//! distance from the origin to a hull facet, which is 0 when the origin is not strictly inside
//! (it is then a hull vertex, on some facets) and also 0 when the hull is degenerate (fewer than
//! six independent wrenches, e.g. frictionless or coplanar contacts: no force closure).

use nalgebra::{Point3, Vector3};

/// One contact for Q1: position (object frame, metres) and the inward unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchContact {
    /// Contact point, metres.
    pub point: Point3<f64>,
    /// Unit normal pointing *into* the object (the direction of the normal force).
    pub inward_normal: Vector3<f64>,
}

/// Tangent basis `(t₁, t₂)` of a unit normal: `t₁ = normalise(n × a)` with `a` the x axis, or the
/// y axis when `|n_x| ≥ 0.9`; `t₂ = n × t₁`. (The hull depends on the pyramid's roll about `n`;
/// this convention is the one `tests/reference/q1_reference.py` reproduces.)
pub fn tangent_basis(normal: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if normal.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let t1 = normal.cross(&helper).normalize();
    let t2 = normal.cross(&t1);
    (t1, t2)
}

/// The `6 × (K·m)` wrench vectors of `contacts` (see the module documentation).
pub fn contact_wrenches(contacts: &[WrenchContact], friction: f64, edges: usize) -> Vec<[f64; 6]> {
    if contacts.is_empty() {
        return Vec::new();
    }
    let centroid = contacts.iter().fold(Vector3::zeros(), |acc, c| acc + c.point.coords)
        / contacts.len() as f64;
    let mean_radius = contacts.iter().map(|c| (c.point.coords - centroid).norm()).sum::<f64>()
        / contacts.len() as f64;
    let scale = if mean_radius > 0.0 { 1.0 / mean_radius } else { 0.0 };
    let mut wrenches = Vec::with_capacity(contacts.len() * edges);
    for contact in contacts {
        let n = contact.inward_normal.normalize();
        let (t1, t2) = tangent_basis(&n);
        let lever = (contact.point.coords - centroid) * scale;
        for k in 0..edges {
            let theta = 2.0 * std::f64::consts::PI * k as f64 / edges as f64;
            let force = n + (t1 * theta.sin() + t2 * theta.cos()) * friction;
            let torque = lever.cross(&force);
            wrenches.push([force.x, force.y, force.z, torque.x, torque.y, torque.z]);
        }
    }
    wrenches
}

/// Q1 of a set of contacts with friction coefficient `friction` and a `edges`-sided pyramid.
/// Returns 0 for no force closure (including degenerate hulls); higher is better.
pub fn q1(contacts: &[WrenchContact], friction: f64, edges: usize) -> f64 {
    let mut points: Vec<[f64; 6]> = contact_wrenches(contacts, friction, edges);
    if points.len() < 7 {
        return 0.0;
    }
    points.push([0.0; 6]);
    let Some(facets) = crate::hull::hull_facets(&points) else { return 0.0 };
    // The origin is one of the points, so it is inside or on the hull: every offset is ≥ 0
    // (up to rounding) and the smallest one is the depth of the origin.
    facets.iter().map(|f| f.offset.max(0.0)).fold(f64::INFINITY, f64::min).min(f64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tangent_basis_is_orthonormal() {
        for n in [Vector3::x(), Vector3::y(), Vector3::new(1.0, 2.0, -3.0).normalize()] {
            let (t1, t2) = tangent_basis(&n);
            assert!((t1.norm() - 1.0).abs() < 1e-12 && (t2.norm() - 1.0).abs() < 1e-12);
            assert!(
                t1.dot(&n).abs() < 1e-12 && t2.dot(&n).abs() < 1e-12 && t1.dot(&t2).abs() < 1e-12
            );
        }
    }

    #[test]
    fn no_contacts_or_one_contact_is_not_force_closure() {
        assert_eq!(q1(&[], 0.3, 8), 0.0);
        let one = WrenchContact { point: Point3::origin(), inward_normal: Vector3::z() };
        assert_eq!(q1(&[one], 0.3, 8), 0.0);
    }
}
