//! The contact-force QP of the LP-based differentiable force closure (DexVLG paper §4.3 and
//! appendix A), solved by a small exact active-set method.
//!
//! Problem: with the wrench columns `aᵢ = [cᵢ; rᵢ × cᵢ]` (see [`super::fc`]), find force
//! magnitudes `f` with `fᵢ ≥ 0` and `max fᵢ = 1` minimising `‖Σ fᵢ aᵢ‖₂`.
//!
//! **How `max fᵢ = 1` is handled.** The set `{f ≥ 0, max f = 1}` is the union over `k` of the
//! convex boxes `{f_k = 1, 0 ≤ f ≤ 1}`, so the problem is solved as `n` small convex box QPs in
//! the `n − 1` free magnitudes (one `f_k` pinned to 1 in each) and the best of them is kept.
//! Every box QP shares the Gram matrix `M = AᵀA`, computed once.
//!
//! Each box QP is solved by a primal active-set method: solve the unconstrained minimiser on the
//! free set (Cholesky of the free block of `M`, with a ridge of `1e-14·(1 + trace M)` for the
//! semidefinite case of coplanar or repeated contacts), step back to the first bound it crosses,
//! and release the bound variable whose multiplier has the wrong sign, until the KKT conditions
//! hold. It terminates in a handful of steps on these ≤ 11-variable problems and is tested
//! against clarabel ([`super::fc_clarabel`]).
//!
//! **Warm starts.** An optimisation re-solves the QP at every step for contacts that moved by
//! millimetres, and the active set of each box QP rarely changes from one step to the next.
//! [`solve_forces_warm`] starts each box QP from the forces and bounds the previous solve of
//! the same contact count ended with (any feasible point and working set is a valid start for
//! the primal method), so most box QPs take one factorisation and one KKT check instead of
//! adding their free variables one at a time from `f = e_k`. The KKT point it reaches is the
//! same box QP's minimiser; only the rounding differs, and where contacts are redundant (seven
//! wrench columns in six dimensions) the forces along the near-null direction of `M` may settle
//! differently at the same residual.

/// Most contacts a force QP handles (the Shadow Hand's wrap set has 7).
pub const MAX_CONTACTS: usize = 12;

/// The minimising force magnitudes and their residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceSolution {
    /// Force magnitudes `fᵢ ∈ [0, 1]`, the largest equal to 1; entries past `count` are 0.
    pub forces: [f64; MAX_CONTACTS],
    /// Number of contacts.
    pub count: usize,
    /// `‖Σ fᵢ aᵢ‖₂` at the solution.
    pub residual: f64,
}

impl ForceSolution {
    /// The force magnitudes of the `count` contacts.
    pub fn forces(&self) -> &[f64] {
        &self.forces[..self.count]
    }

    /// Unit forces on every contact: the plain DFC weighting.
    pub fn ones(count: usize) -> Self {
        let mut forces = [0.0; MAX_CONTACTS];
        forces[..count].iter_mut().for_each(|f| *f = 1.0);
        Self { forces, count, residual: f64::NAN }
    }
}

/// Gram matrix `M = AᵀA` of the wrench columns, row-major in a `MAX_CONTACTS²` array.
fn gram(columns: &[[f64; 6]]) -> [f64; MAX_CONTACTS * MAX_CONTACTS] {
    let mut m = [0.0; MAX_CONTACTS * MAX_CONTACTS];
    for (i, a) in columns.iter().enumerate() {
        for (j, b) in columns.iter().enumerate().skip(i) {
            let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
            m[i * MAX_CONTACTS + j] = dot;
            m[j * MAX_CONTACTS + i] = dot;
        }
    }
    m
}

/// Solves the force QP for the given wrench columns (at most [`MAX_CONTACTS`]; extra columns
/// are ignored), every box QP from `f = e_k`.
pub fn solve_forces(columns: &[[f64; 6]]) -> ForceSolution {
    solve_forces_warm(columns, &mut WarmStart::default())
}

/// Where the box QPs of the last solve ended, per pinned contact: the start of the next solve
/// with as many contacts ([`solve_forces_warm`]). The default is empty (a cold start).
#[derive(Debug, Clone, PartialEq)]
pub struct WarmStart {
    /// Contact count of the solve recorded; 0 when none is.
    count: usize,
    forces: [[f64; MAX_CONTACTS]; MAX_CONTACTS],
    status: [[Bound; MAX_CONTACTS]; MAX_CONTACTS],
}

impl Default for WarmStart {
    fn default() -> Self {
        Self {
            count: 0,
            forces: [[0.0; MAX_CONTACTS]; MAX_CONTACTS],
            status: [[Bound::Lower; MAX_CONTACTS]; MAX_CONTACTS],
        }
    }
}

/// [`solve_forces`], each box QP started where the same box QP of `warm` ended when `warm`
/// holds a solve of as many contacts (else from `f = e_k`); `warm` then holds this solve.
pub fn solve_forces_warm(columns: &[[f64; 6]], warm: &mut WarmStart) -> ForceSolution {
    let n = columns.len().min(MAX_CONTACTS);
    let m = gram(&columns[..n]);
    let mut best = ForceSolution { forces: [0.0; MAX_CONTACTS], count: n, residual: f64::INFINITY };
    let mut best_value = f64::INFINITY;
    let resume = warm.count == n;
    for k in 0..n {
        let (mut f, mut status) = if resume {
            (warm.forces[k], warm.status[k])
        } else {
            let mut f = [0.0; MAX_CONTACTS];
            f[k] = 1.0;
            (f, [Bound::Lower; MAX_CONTACTS])
        };
        let value = solve_pinned(&m, n, k, &mut f, &mut status);
        warm.forces[k] = f;
        warm.status[k] = status;
        // Strict comparison: ties go to the lowest k, so the result is deterministic.
        if value < best_value {
            best_value = value;
            best.forces = f;
        }
    }
    // A solve that went non-finite (NaN columns) leaves no start: the next begins cold.
    warm.count = if best_value.is_finite() { n } else { 0 };
    best.residual = best_value.max(0.0).sqrt();
    best
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Bound {
    Lower,
    Upper,
    Free,
}

/// Minimises `fᵀMf` over `f_k = 1, 0 ≤ f ≤ 1` from the feasible point `f` (`f_k = 1`, every
/// `Lower` / `Upper` entry at its bound) and working set `status` (entry `k` is not read);
/// leaves the minimiser and its working set there and returns the objective value.
fn solve_pinned(
    m: &[f64; MAX_CONTACTS * MAX_CONTACTS],
    n: usize,
    k: usize,
    f: &mut [f64; MAX_CONTACTS],
    status: &mut [Bound; MAX_CONTACTS],
) -> f64 {
    let at = |i: usize, j: usize| m[i * MAX_CONTACTS + j];
    let trace: f64 = (0..n).map(|i| at(i, i)).sum();
    let ridge = 1e-14 * (1.0 + trace);
    let tol = 1e-12 * (1.0 + trace);
    // Half-gradient of fᵀMf with respect to variable j: (M f)_j.
    let half_gradient =
        |f: &[f64; MAX_CONTACTS], j: usize| (0..n).map(|i| at(j, i) * f[i]).sum::<f64>();

    // The free set and the Cholesky block live on the stack across iterations: the block's
    // `nf × nf` entries that `cholesky_solve` reads are all written before each solve.
    let mut free_set = [0usize; MAX_CONTACTS];
    let mut h = [0.0; MAX_CONTACTS * MAX_CONTACTS];
    for _ in 0..8 * MAX_CONTACTS {
        let mut nf = 0;
        for j in (0..n).filter(|&j| j != k && status[j] == Bound::Free) {
            free_set[nf] = j;
            nf += 1;
        }
        let free = &free_set[..nf];
        if !free.is_empty() {
            // Unconstrained minimiser over the free set: M_FF x_F = −(M_F· f with free entries zeroed).
            let mut rhs = [0.0; MAX_CONTACTS];
            for (a, &i) in free.iter().enumerate() {
                for (b, &j) in free.iter().enumerate() {
                    h[a * MAX_CONTACTS + b] = at(i, j) + if a == b { ridge } else { 0.0 };
                }
                rhs[a] = -(0..n)
                    .filter(|&j| j == k || status[j] != Bound::Free)
                    .map(|j| at(i, j) * f[j])
                    .sum::<f64>();
            }
            let target = cholesky_solve(&mut h, &mut rhs, nf);
            // Step from the current point towards the target, stopping at the first bound.
            let mut alpha = 1.0;
            let mut blocking = None;
            for (a, &i) in free.iter().enumerate() {
                let (from, to) = (f[i], target[a]);
                let step = if to < 0.0 {
                    Some((from / (from - to), Bound::Lower))
                } else if to > 1.0 {
                    Some(((1.0 - from) / (to - from), Bound::Upper))
                } else {
                    None
                };
                if let Some((s, bound)) = step {
                    if s < alpha {
                        alpha = s;
                        blocking = Some((i, bound));
                    }
                }
            }
            for (a, &i) in free.iter().enumerate() {
                f[i] += alpha * (target[a] - f[i]);
            }
            if let Some((i, bound)) = blocking {
                status[i] = bound;
                f[i] = if bound == Bound::Lower { 0.0 } else { 1.0 };
                continue;
            }
        }
        // KKT check on the bound variables: release the one whose multiplier has the wrong sign.
        let mut worst = None;
        let mut worst_violation = tol;
        for j in (0..n).filter(|&j| j != k) {
            let g = half_gradient(f, j);
            let violation = match status[j] {
                Bound::Lower => -g,
                Bound::Upper => g,
                Bound::Free => continue,
            };
            if violation > worst_violation {
                worst_violation = violation;
                worst = Some(j);
            }
        }
        match worst {
            Some(j) => status[j] = Bound::Free,
            None => break,
        }
    }
    (0..n).map(|i| f[i] * half_gradient(f, i)).sum()
}

/// Solves `H x = rhs` for the symmetric positive definite `nf × nf` block of `h` (row stride
/// `MAX_CONTACTS`), in place; returns `x`.
fn cholesky_solve(
    h: &mut [f64; MAX_CONTACTS * MAX_CONTACTS],
    rhs: &mut [f64; MAX_CONTACTS],
    nf: usize,
) -> [f64; MAX_CONTACTS] {
    let s = MAX_CONTACTS;
    for j in 0..nf {
        let mut d = h[j * s + j];
        for p in 0..j {
            d -= h[j * s + p] * h[j * s + p];
        }
        let d = d.max(f64::MIN_POSITIVE).sqrt();
        h[j * s + j] = d;
        for i in j + 1..nf {
            let mut v = h[i * s + j];
            for p in 0..j {
                v -= h[i * s + p] * h[j * s + p];
            }
            h[i * s + j] = v / d;
        }
    }
    // Forward substitution L y = rhs, then back substitution Lᵀ x = y.
    for i in 0..nf {
        let mut v = rhs[i];
        for p in 0..i {
            v -= h[i * s + p] * rhs[p];
        }
        rhs[i] = v / h[i * s + i];
    }
    for i in (0..nf).rev() {
        let mut v = rhs[i];
        for p in i + 1..nf {
            v -= h[p * s + i] * rhs[p];
        }
        rhs[i] = v / h[i * s + i];
    }
    *rhs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn column(c: [f64; 3], x: [f64; 3]) -> [f64; 6] {
        // τ = x × c
        [
            c[0],
            c[1],
            c[2],
            x[1] * c[2] - x[2] * c[1],
            x[2] * c[0] - x[0] * c[2],
            x[0] * c[1] - x[1] * c[0],
        ]
    }

    #[test]
    fn opposing_pair_balances_exactly() {
        // Two antipodal pushes on a sphere of radius 5 cm: unit forces cancel, torque is zero.
        let cols = [
            column([0.0, 0.0, -1.0], [0.0, 0.0, 0.05]),
            column([0.0, 0.0, 1.0], [0.0, 0.0, -0.05]),
        ];
        let s = solve_forces(&cols);
        assert!(s.residual < 1e-9, "residual {}", s.residual);
        assert!((s.forces()[0] - 1.0).abs() < 1e-9 && (s.forces()[1] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn unbalanced_pair_drops_the_useless_contact() {
        // Both pushes along +z: the best is one contact at full force, the other at zero,
        // residual exactly 1 (a unit force).
        let cols = [
            column([0.0, 0.0, 1.0], [0.0, 0.0, -0.05]),
            column([0.0, 0.0, 1.0], [0.01, 0.0, -0.05]),
        ];
        let s = solve_forces(&cols);
        assert!((s.residual - 1.0).abs() < 1e-9, "residual {}", s.residual);
        assert_eq!(s.forces().iter().filter(|f| **f == 1.0).count(), 1);
        assert!(s.forces().iter().any(|f| f.abs() < 1e-12));
    }

    #[test]
    fn three_coplanar_pushes_at_120_degrees_balance_with_equal_forces() {
        let cols: Vec<[f64; 6]> = (0..3)
            .map(|i| {
                let a = i as f64 * 2.0 * std::f64::consts::PI / 3.0;
                let n = [a.cos(), a.sin(), 0.0];
                column([-n[0], -n[1], 0.0], [0.05 * n[0], 0.05 * n[1], 0.0])
            })
            .collect();
        let s = solve_forces(&cols);
        assert!(s.residual < 1e-6, "{s:?}");
        for f in s.forces() {
            assert!((f - 1.0).abs() < 1e-7, "{f}");
        }
    }
}
