//! The force QP of [`super::fc_qp`] solved by clarabel, the reference the specialised solver is
//! tested (and benchmarked) against. Same decomposition of `max fᵢ = 1`: one QP per pinned `k`,
//! `min fᵀMf` s.t. `f_k = 1`, `0 ≤ f ≤ 1`, best of the `n`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus,
    SupportedConeT::NonnegativeConeT, SupportedConeT::ZeroConeT,
};

use super::fc_qp::{ForceSolution, MAX_CONTACTS};
use crate::SynthError;

/// Solves the force QP with clarabel (slow; for tests and benchmarks).
pub fn solve_forces_clarabel(columns: &[[f64; 6]]) -> Result<ForceSolution, SynthError> {
    let n = columns.len().min(MAX_CONTACTS);
    if n == 0 {
        return Ok(ForceSolution::ones(0));
    }
    let columns = &columns[..n];
    // P = 2M, upper triangle, column-major CSC.
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..n {
        for i in 0..=j {
            let dot: f64 = columns[i].iter().zip(&columns[j]).map(|(a, b)| a * b).sum();
            rowval.push(i);
            nzval.push(2.0 * dot);
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(n, n, colptr, rowval, nzval);
    let q = vec![0.0; n];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .map_err(|e| SynthError::Solver(format!("{e:?}")))?;

    let mut best = ForceSolution { forces: [0.0; MAX_CONTACTS], count: n, residual: f64::INFINITY };
    let mut best_value = f64::INFINITY;
    for k in 0..n {
        // Rows: f_k = 1 (zero cone); −f ≤ 0 and f ≤ 1 (nonnegative cone on the slacks).
        let mut triplets_i = vec![0usize];
        let mut triplets_j = vec![k];
        let mut triplets_v = vec![1.0];
        let mut b = vec![1.0];
        for j in 0..n {
            triplets_i.push(1 + j);
            triplets_j.push(j);
            triplets_v.push(-1.0);
            b.push(0.0);
        }
        for j in 0..n {
            triplets_i.push(1 + n + j);
            triplets_j.push(j);
            triplets_v.push(1.0);
            b.push(1.0);
        }
        let a = CscMatrix::new_from_triplets(1 + 2 * n, n, triplets_i, triplets_j, triplets_v);
        let cones = [ZeroConeT(1), NonnegativeConeT(2 * n)];
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings.clone())
            .map_err(|e| SynthError::Solver(format!("{e:?}")))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            status => return Err(SynthError::Solver(format!("clarabel status {status:?}"))),
        }
        let value = solver.solution.obj_val;
        if value < best_value {
            best_value = value;
            for (dst, src) in best.forces.iter_mut().zip(&solver.solution.x) {
                *dst = src.clamp(0.0, 1.0);
            }
        }
    }
    best.residual = best_value.max(0.0).sqrt();
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::super::fc_qp::{solve_forces, solve_forces_warm, WarmStart};
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Random wrench columns of unit inward normals at points on a 5 cm sphere, as contact sets
    /// on a ball look.
    fn random_columns(rng: &mut impl Rng, n: usize) -> Vec<[f64; 6]> {
        (0..n)
            .map(|_| {
                let mut v = [0.0f64; 3];
                loop {
                    v.iter_mut().for_each(|x| *x = rng.gen_range(-1.0..1.0));
                    let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                    if norm > 0.1 && norm <= 1.0 {
                        v.iter_mut().for_each(|x| *x /= norm);
                        break;
                    }
                }
                // Normal perturbed off the radial direction so torques are not all zero.
                let tilt: [f64; 3] =
                    [rng.gen_range(-0.3..0.3), rng.gen_range(-0.3..0.3), rng.gen_range(-0.3..0.3)];
                let mut c = [-v[0] + tilt[0], -v[1] + tilt[1], -v[2] + tilt[2]];
                let cn = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
                c.iter_mut().for_each(|x| *x /= cn);
                let x = [0.05 * v[0], 0.05 * v[1], 0.05 * v[2]];
                [
                    c[0],
                    c[1],
                    c[2],
                    x[1] * c[2] - x[2] * c[1],
                    x[2] * c[0] - x[0] * c[2],
                    x[0] * c[1] - x[1] * c[0],
                ]
            })
            .collect()
    }

    #[test]
    fn active_set_matches_clarabel_on_random_contact_sets() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for trial in 0..200 {
            let n = [2, 3, 4, 5, 7, 9][trial % 6];
            let cols = random_columns(&mut rng, n);
            let fast = solve_forces(&cols);
            let reference = solve_forces_clarabel(&cols).unwrap();
            // Compare objective values ‖Af‖² (the residual is their root, which magnifies the
            // interior-point solver's 1e-8 tolerance near zero).
            let (fast_value, reference_value) = (fast.residual.powi(2), reference.residual.powi(2));
            assert!(
                fast_value <= reference_value + 1e-7 && reference_value <= fast_value + 1e-6,
                "trial {trial} (n = {n}): active set {} vs clarabel {}",
                fast.residual,
                reference.residual
            );
            let max = fast.forces().iter().cloned().fold(0.0, f64::max);
            assert!((max - 1.0).abs() < 1e-12);
            assert!(fast.forces().iter().all(|f| (0.0..=1.0).contains(f)));
        }
    }

    /// Solves warm-started from the previous solve, as an optimisation makes them: contact sets
    /// that drift a little per step, now and then replaced by an unrelated set or one of another
    /// size (a start far from, or of no use to, the new problem). Every solve reaches the
    /// minimum clarabel and a cold start find.
    #[test]
    fn warm_started_solves_match_clarabel_and_cold_starts_along_moving_contact_sets() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let mut warm = WarmStart::default();
        let mut cols = random_columns(&mut rng, 7);
        for step in 0..400 {
            if step % 50 == 49 {
                let n = [3, 5, 7, 9][step / 50 % 4];
                cols = random_columns(&mut rng, n);
            } else if step % 50 == 24 {
                cols = random_columns(&mut rng, cols.len());
            } else {
                for column in &mut cols {
                    column.iter_mut().for_each(|x| *x += rng.gen_range(-0.01..0.01));
                }
            }
            let n = cols.len();
            let resumed = solve_forces_warm(&cols, &mut warm);
            let cold = solve_forces(&cols);
            let reference = solve_forces_clarabel(&cols).unwrap();
            let value = resumed.residual.powi(2);
            let (cold_value, reference_value) = (cold.residual.powi(2), reference.residual.powi(2));
            assert!(
                (value - cold_value).abs() <= 1e-10 * (1.0 + cold_value),
                "step {step} (n = {n}): warm {} vs cold {}",
                resumed.residual,
                cold.residual
            );
            assert!(
                value <= reference_value + 1e-7 && reference_value <= value + 1e-6,
                "step {step} (n = {n}): warm {} vs clarabel {}",
                resumed.residual,
                reference.residual
            );
            let max = resumed.forces().iter().cloned().fold(0.0, f64::max);
            assert!((max - 1.0).abs() < 1e-12, "step {step}: max force {max}");
            assert!(resumed.forces().iter().all(|f| (0.0..=1.0).contains(f)), "step {step}");
            assert_eq!(resumed.forces().len(), n);
        }
    }

    /// A solve of non-finite columns leaves nothing behind: the next solve of finite columns
    /// is the cold solve's.
    #[test]
    fn a_non_finite_solve_leaves_no_warm_start() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let cols = random_columns(&mut rng, 7);
        let mut bad = cols.clone();
        bad[2][4] = f64::NAN;
        let mut warm = WarmStart::default();
        solve_forces_warm(&cols, &mut warm);
        assert!(!solve_forces_warm(&bad, &mut warm).residual.is_finite());
        assert_eq!(solve_forces_warm(&cols, &mut warm), solve_forces(&cols));
        assert_eq!(warm, {
            let mut fresh = WarmStart::default();
            solve_forces_warm(&cols, &mut fresh);
            fresh
        });
    }
}
