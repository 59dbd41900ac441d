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
//! six independent wrenches, e.g. frictionless or coplanar contacts: no force closure). A small
//! linear program first looks for a hyperplane through the origin with every wrench on one side;
//! when it finds one (checked wrench by wrench) the origin is not inside and ε is 0 without the
//! hull, which is most grasps (on the bottle's body ~0.5 ms per grasp instead of ~15 ms).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT::NonnegativeConeT,
};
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

/// The `6 × (K·m)` wrench vectors of `contacts` (see the module documentation). A contact
/// without a direction (a zero or non-finite normal, as a degenerate mesh triangle can give) or
/// with a non-finite point pushes nothing and is left out.
pub fn contact_wrenches(contacts: &[WrenchContact], friction: f64, edges: usize) -> Vec<[f64; 6]> {
    let usable: Vec<WrenchContact> = contacts
        .iter()
        .filter(|c| {
            c.point.coords.iter().all(|v| v.is_finite())
                && c.inward_normal.iter().all(|v| v.is_finite())
                && c.inward_normal.norm() > 1e-12
        })
        .copied()
        .collect();
    let contacts = usable.as_slice();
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
///
/// Most grasps are not in force closure, and the 6-D hull is the expensive part, so a linear
/// program first looks for a direction `d` with `d · w ≤ 0` for every wrench `w`: one exists
/// exactly when the origin is not inside the hull, and then ε is 0. The direction found is
/// checked against every wrench before it is believed, so a solver inaccuracy can only send a
/// grasp on to the hull, never return 0 for one in force closure.
pub fn q1(contacts: &[WrenchContact], friction: f64, edges: usize) -> f64 {
    let points: Vec<[f64; 6]> = contact_wrenches(contacts, friction, edges);
    if points.len() < 7 || separating_direction(&points).is_some() {
        return 0.0;
    }
    q1_of_hull(points)
}

/// ε from the hull of `points` and the origin, without the separation test of [`q1`].
fn q1_of_hull(mut points: Vec<[f64; 6]>) -> f64 {
    if points.len() < 7 {
        return 0.0;
    }
    points.push([0.0; 6]);
    let Some(facets) = crate::hull::hull_facets(&points) else { return 0.0 };
    // The origin is one of the points, so it is inside or on the hull: every offset is ≥ 0
    // (up to rounding) and the smallest one is the depth of the origin.
    facets.iter().map(|f| f.offset.max(0.0)).fold(f64::INFINITY, f64::min).min(f64::MAX)
}

/// A nonzero direction `d` (each component in `[−1, 1]`) with `d · w ≤ 0` for every `w` in
/// `wrenches`, if the linear program `min s` s.t. `d · wᵢ ≤ s`, `−1 ≤ d ≤ 1` (clarabel) finds
/// one with `s < 0`. `None` when the origin is inside the hull (then `s = 0` is optimal, at
/// `d = 0`), on its boundary, or when the solver does not finish or its direction fails the
/// check.
fn separating_direction(wrenches: &[[f64; 6]]) -> Option<[f64; 6]> {
    // Variables x = (d₁ … d₆, s); rows b − A x ≥ 0: wᵢ·d − s ≤ 0, then d_j ≤ 1 and −d_j ≤ 1.
    let rows = wrenches.len() + 12;
    let (mut ri, mut ci, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    for (i, w) in wrenches.iter().enumerate() {
        for (j, &v) in w.iter().enumerate() {
            if v != 0.0 {
                ri.push(i);
                ci.push(j);
                vals.push(v);
            }
        }
        ri.push(i);
        ci.push(6);
        vals.push(-1.0);
    }
    for j in 0..6 {
        for (k, sign) in [(0, 1.0), (1, -1.0)] {
            ri.push(wrenches.len() + 2 * j + k);
            ci.push(j);
            vals.push(sign);
        }
    }
    let a = CscMatrix::new_from_triplets(rows, 7, ri, ci, vals);
    let p = CscMatrix::zeros((7, 7));
    let q = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let mut b = vec![0.0; wrenches.len()];
    b.resize(rows, 1.0);
    let settings = DefaultSettingsBuilder::default().verbose(false).build().ok()?;
    let cones = [NonnegativeConeT(rows)];
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
    solver.solve();
    if !matches!(solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
        return None;
    }
    let x = &solver.solution.x;
    if x[6] >= -1e-9 {
        return None; // the origin is (numerically) inside or on the hull
    }
    let d: [f64; 6] = std::array::from_fn(|j| x[j]);
    let separates =
        wrenches.iter().all(|w| w.iter().zip(&d).map(|(a, b)| a * b).sum::<f64>() <= 0.0);
    separates.then_some(d)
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

    /// Contacts on the unit sphere pressing towards its centre, tilted by up to `tilt` radians,
    /// from a fixed-seed generator.
    fn sphere_contacts(state: &mut u64, count: usize, tilt: f64) -> Vec<WrenchContact> {
        let mut uniform = || {
            *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (*state >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..count)
            .map(|_| {
                let z = 2.0 * uniform() - 1.0;
                let phi = 2.0 * std::f64::consts::PI * uniform();
                let r = (1.0 - z * z).sqrt();
                let point = Point3::new(r * phi.cos(), r * phi.sin(), z);
                let jitter = Vector3::new(uniform() - 0.5, uniform() - 0.5, uniform() - 0.5);
                let inward = (-point.coords + jitter * (2.0 * tilt)).normalize();
                WrenchContact { point, inward_normal: inward }
            })
            .collect()
    }

    #[test]
    fn the_separation_test_returns_zero_exactly_where_the_hull_does() {
        let mut state = 7;
        let (mut separated, mut closed) = (0, 0);
        for trial in 0..300 {
            let count = 2 + trial % 5;
            let friction = [0.1, 0.3, 0.6][trial % 3];
            let contacts = sphere_contacts(&mut state, count, 0.3);
            let wrenches = contact_wrenches(&contacts, friction, 8);
            let by_hull = q1_of_hull(wrenches.clone());
            let fast = q1(&contacts, friction, 8);
            if let Some(d) = separating_direction(&wrenches) {
                // A certificate: every wrench on one side of a hyperplane through the origin.
                assert!(d.iter().any(|v| *v != 0.0), "trial {trial}");
                assert_eq!(fast, 0.0, "trial {trial}");
                assert!(by_hull < 1e-12, "trial {trial}: separated but the hull gives {by_hull}");
                separated += 1;
            } else {
                assert_eq!(fast, by_hull, "trial {trial}");
                closed += usize::from(by_hull > 1e-6);
            }
        }
        // Both kinds of grasp occur, so both paths were compared.
        assert!(separated > 50 && closed > 50, "{separated} separated, {closed} in force closure");
    }

    #[test]
    fn contacts_without_a_direction_push_nothing() {
        // A zero normal (a degenerate mesh triangle) normalises to NaN wrenches.
        let mut state = 3;
        let mut contacts = sphere_contacts(&mut state, 4, 0.0);
        contacts[1].inward_normal = Vector3::zeros();
        let without: Vec<WrenchContact> =
            contacts.iter().enumerate().filter(|(i, _)| *i != 1).map(|(_, c)| *c).collect();
        // The contact without a direction is left out: Q1 of the other three.
        assert_eq!(q1(&contacts, 0.6, 8), q1(&without, 0.6, 8));
        contacts[1].inward_normal = Vector3::new(f64::NAN, 0.0, 1.0);
        assert_eq!(q1(&contacts, 0.6, 8), q1(&without, 0.6, 8));
        contacts[1].inward_normal = Vector3::z();
        contacts[1].point = Point3::new(f64::INFINITY, 0.0, 0.0);
        assert_eq!(q1(&contacts, 0.6, 8), q1(&without, 0.6, 8));
        assert!(q1(&without, 0.6, 8).is_finite());
    }

    #[test]
    fn no_contacts_or_one_contact_is_not_force_closure() {
        assert_eq!(q1(&[], 0.3, 8), 0.0);
        let one = WrenchContact { point: Point3::origin(), inward_normal: Vector3::z() };
        assert_eq!(q1(&[one], 0.3, 8), 0.0);
    }
}
