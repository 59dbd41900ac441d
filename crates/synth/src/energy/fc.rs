//! `E_fc`, the LP-based differentiable force closure (DexVLG paper §4.3 and appendix A; the
//! plain DFC of DexGraspNet, Wang et al. 2023, eq. 3, as the fallback).
//!
//! With contact points `xᵢ` (metres, object frame), inward contact normals `cᵢ` (unit, the
//! direction a finger pushes) and the torque origin `o` (the target part's box centre), the
//! wrench column of contact `i` is `aᵢ = [cᵢ; (xᵢ − o) × cᵢ]` and the grasp matrix applied to
//! weighted normals is `G(f ⊙ c) = Σ fᵢ aᵢ`. With the pose fixed, the force magnitudes `f`
//! come from the QP of [`super::fc_qp`]; then
//!
//! `E_fc = ‖Σ fᵢ aᵢ‖₂` if that residual is below `τ_FC` and every `fᵢ ≥ τ_f`, else the plain
//! DFC `‖Σ aᵢ‖₂` (all `fᵢ = 1`).
//!
//! The gradient holds `f` fixed: by the envelope theorem the derivative of the QP's optimal
//! value equals the partial derivative at the optimal `f` wherever its active set is stable.
//! With `w = Σ fᵢ aᵢ = [w_f; w_τ]` and `E = ‖w‖`:
//! `∂E/∂xᵢ = fᵢ (cᵢ × w_τ) / E` and `∂E/∂cᵢ = fᵢ (w_f + w_τ × rᵢ) / E`, `rᵢ = xᵢ − o`.

use nalgebra::{Point3, Vector3};

use super::fc_qp::{solve_forces_warm, ForceSolution, WarmStart, MAX_CONTACTS};

/// Wrench columns `aᵢ = [cᵢ; (xᵢ − o) × cᵢ]` of the contacts.
pub fn wrench_columns(
    points: &[Point3<f64>],
    normals: &[Vector3<f64>],
    origin: &Point3<f64>,
) -> ([[f64; 6]; MAX_CONTACTS], usize) {
    let n = points.len().min(normals.len()).min(MAX_CONTACTS);
    let mut columns = [[0.0; 6]; MAX_CONTACTS];
    for i in 0..n {
        let c = normals[i];
        let tau = (points[i] - origin).cross(&c);
        columns[i] = [c.x, c.y, c.z, tau.x, tau.y, tau.z];
    }
    (columns, n)
}

/// The force weighting `E_fc` uses: the QP's forces when they pass the `τ_FC` / `τ_f` test,
/// else unit forces (plain DFC).
pub fn choose_forces(solution: &ForceSolution, tau_fc: f64, tau_f: f64) -> ForceSolution {
    let usable = solution.residual < tau_fc && solution.forces().iter().all(|&f| f >= tau_f);
    if usable {
        *solution
    } else {
        ForceSolution::ones(solution.count)
    }
}

/// Solves the QP and applies the `τ` test: the forces `E_fc` is evaluated with.
pub fn fc_forces(
    points: &[Point3<f64>],
    normals: &[Vector3<f64>],
    origin: &Point3<f64>,
    tau_fc: f64,
    tau_f: f64,
) -> ForceSolution {
    fc_forces_warm(points, normals, origin, tau_fc, tau_f, &mut WarmStart::default())
}

/// [`fc_forces`] with the QP warm-started from, and recorded into, `warm`
/// ([`super::fc_qp::solve_forces_warm`]).
pub fn fc_forces_warm(
    points: &[Point3<f64>],
    normals: &[Vector3<f64>],
    origin: &Point3<f64>,
    tau_fc: f64,
    tau_f: f64,
    warm: &mut WarmStart,
) -> ForceSolution {
    let (columns, n) = wrench_columns(points, normals, origin);
    choose_forces(&solve_forces_warm(&columns[..n], warm), tau_fc, tau_f)
}

/// `E_fc = ‖Σ fᵢ aᵢ‖₂` for fixed forces, with its gradient with respect to every contact point
/// and normal written into `d_points` / `d_normals` (overwritten, same length as `points`).
pub fn fc_energy(
    points: &[Point3<f64>],
    normals: &[Vector3<f64>],
    origin: &Point3<f64>,
    forces: &[f64],
    d_points: &mut [Vector3<f64>],
    d_normals: &mut [Vector3<f64>],
) -> f64 {
    let n = points.len().min(normals.len()).min(forces.len());
    let mut w_force = Vector3::zeros();
    let mut w_torque = Vector3::zeros();
    for i in 0..n {
        let r = points[i] - origin;
        w_force += forces[i] * normals[i];
        w_torque += forces[i] * r.cross(&normals[i]);
    }
    let energy = (w_force.norm_squared() + w_torque.norm_squared()).sqrt();
    for i in 0..n {
        if energy > 1e-15 {
            let r = points[i] - origin;
            d_points[i] = forces[i] * normals[i].cross(&w_torque) / energy;
            d_normals[i] = forces[i] * (w_force + w_torque.cross(&r)) / energy;
        } else {
            d_points[i] = Vector3::zeros();
            d_normals[i] = Vector3::zeros();
        }
    }
    energy
}

#[cfg(test)]
mod tests {
    use super::super::fc_qp::solve_forces;
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_contacts(rng: &mut impl Rng, n: usize) -> (Vec<Point3<f64>>, Vec<Vector3<f64>>) {
        let points = (0..n)
            .map(|_| {
                Point3::new(
                    rng.gen_range(-0.05..0.05),
                    rng.gen_range(-0.05..0.05),
                    rng.gen_range(-0.05..0.05),
                )
            })
            .collect();
        let normals = (0..n)
            .map(|_| {
                Vector3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                )
                .normalize()
            })
            .collect();
        (points, normals)
    }

    #[test]
    fn gradient_with_fixed_forces_matches_central_differences() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let origin = Point3::new(0.01, -0.02, 0.005);
        for _ in 0..20 {
            let (points, normals) = random_contacts(&mut rng, 7);
            let forces: Vec<f64> = (0..7).map(|_| rng.gen_range(0.1..1.0)).collect();
            let mut dp = vec![Vector3::zeros(); 7];
            let mut dn = vec![Vector3::zeros(); 7];
            fc_energy(&points, &normals, &origin, &forces, &mut dp, &mut dn);
            let h = 1e-6;
            let mut scratch_p = vec![Vector3::zeros(); 7];
            let mut scratch_n = vec![Vector3::zeros(); 7];
            let mut eval = |p: &[Point3<f64>], c: &[Vector3<f64>]| {
                fc_energy(p, c, &origin, &forces, &mut scratch_p, &mut scratch_n)
            };
            for i in 0..7 {
                for axis in 0..3 {
                    let mut plus = points.clone();
                    let mut minus = points.clone();
                    plus[i][axis] += h;
                    minus[i][axis] -= h;
                    let fd = (eval(&plus, &normals) - eval(&minus, &normals)) / (2.0 * h);
                    assert!(
                        (fd - dp[i][axis]).abs() < 1e-6,
                        "d/dx {i} {axis}: fd {fd} vs {}",
                        dp[i][axis]
                    );
                    let mut plus = normals.clone();
                    let mut minus = normals.clone();
                    plus[i][axis] += h;
                    minus[i][axis] -= h;
                    let fd = (eval(&points, &plus) - eval(&points, &minus)) / (2.0 * h);
                    assert!(
                        (fd - dn[i][axis]).abs() < 1e-6,
                        "d/dc {i} {axis}: fd {fd} vs {}",
                        dn[i][axis]
                    );
                }
            }
        }
    }

    #[test]
    fn envelope_gradient_matches_differences_of_the_re_solved_value() {
        // The QP optimum as a function of the contact points: its derivative is the fixed-f
        // partial at the optimum (envelope theorem) wherever the active set does not change.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let origin = Point3::origin();
        let value = |p: &[Point3<f64>], c: &[Vector3<f64>]| {
            let (cols, n) = wrench_columns(p, c, &origin);
            solve_forces(&cols[..n]).residual
        };
        let mut checked = 0;
        for _ in 0..40 {
            let (points, normals) = random_contacts(&mut rng, 4);
            let (cols, n) = wrench_columns(&points, &normals, &origin);
            let solution = solve_forces(&cols[..n]);
            if solution.residual < 1e-3 {
                continue;
            }
            let mut dp = vec![Vector3::zeros(); 4];
            let mut dn = vec![Vector3::zeros(); 4];
            fc_energy(&points, &normals, &origin, solution.forces(), &mut dp, &mut dn);
            let h = 1e-7;
            for i in 0..4 {
                for axis in 0..3 {
                    let mut plus = normals.clone();
                    let mut minus = normals.clone();
                    plus[i][axis] += h;
                    minus[i][axis] -= h;
                    let fd = (value(&points, &plus) - value(&points, &minus)) / (2.0 * h);
                    assert!((fd - dn[i][axis]).abs() < 1e-4, "fd {fd} vs envelope {}", dn[i][axis]);
                }
            }
            checked += 1;
        }
        assert!(checked > 20);
    }

    #[test]
    fn tau_test_falls_back_to_plain_dfc() {
        // Antipodal pair: the QP balances (residual 0, both forces 1) and is used.
        let points = [Point3::new(0.0, 0.0, 0.05), Point3::new(0.0, 0.0, -0.05)];
        let normals = [-Vector3::z(), Vector3::z()];
        let f = fc_forces(&points, &normals, &Point3::origin(), 0.3, 0.05);
        assert!(f.residual < 1e-9);
        // Add a third contact pushing sideways: the QP drops it (f = 0 < τ_f), so E_fc falls
        // back to unit forces, whose residual is the sideways unit force.
        let points = [points[0], points[1], Point3::new(0.05, 0.0, 0.0)];
        let normals = [normals[0], normals[1], -Vector3::x()];
        let f = fc_forces(&points, &normals, &Point3::origin(), 0.3, 0.05);
        assert_eq!(f.forces(), &[1.0, 1.0, 1.0]);
        let mut dp = [Vector3::zeros(); 3];
        let mut dn = [Vector3::zeros(); 3];
        let e = fc_energy(&points, &normals, &Point3::origin(), f.forces(), &mut dp, &mut dn);
        assert!((e - 1.0).abs() < 1e-12);
    }
}
