//! The optimiser: Adam on the palm pose's tangent space and the joint angles, with a fixed
//! iteration budget, an exponentially decaying step and an optional early stop.
//!
//! **Why Adam.** The energy mixes metres, radians and dimensionless terms, has kinks
//! (hinge-style penetration and limit terms, `|d|` in `E_dis`) and a switch in `E_fc` between
//! the QP-weighted and the plain DFC residual. Adam's per-coordinate normalisation makes one step
//! size per group (translation, rotation, joints) meaningful whatever the local scale of the
//! gradient, and its momentum rides over the kinks. L-BFGS's curvature model breaks on exactly
//! those kinks and switches (line searches stall), and DexGraspNet 1.0's annealed Langevin
//! (MALA with RMSProp scaling) spends thousands of iterations on exploration per grasp — its
//! 6000-step budget alone would cap us far below the target rate on two cores. Adam converges
//! from the part-aware initial poses, which the paper's initialisation already places near the
//! part, in a few hundred steps: the default 700 (quick quality on the hammer's handle, wrap:
//! 200 steps 4/24, 500 steps 12/32, 700 steps 32/64, 1000 steps 34/64 at 30 % lower rate), so
//! most of the budget goes to refinement rather than search. Measured again on the seven rows of
//! `docs/validation.md`'s table, 96 candidates each (`cargo run -p dexgrasp-synth --example tune
//! -- OBJECT PART STYLE 96 '{"optim":{"iterations":N}}'`): 500 / 700 / 1000 / 1400 steps pass
//! the quick check 338 / 387 / 401 / 415 times, but the validator keeps 309 / 326 / 306 / 259
//! (the bottle-body wraps 92 / 89 / 73 / 41, the ones lost failing the gravity pushes), so 700
//! stays the default; the early stop at a relative 10⁻³ over 50 steps saves ~15 % of the
//! synthesis time for 363 quick and 317 valid, and stays off.
//!
//! **Rotation on the manifold.** The gradient's rotation block is with respect to a world-frame
//! increment `ω` applied as `R ← exp([ω]×) R` about the palm origin (the hand crate's Jacobian
//! convention). The Adam step in that tangent space is applied the same way, so the rotation stays
//! exactly orthonormal and there is no Euler-angle singularity. Joints are projected onto their
//! limits after each step.
//!
//! **Determinism.** Everything here is sequential floating point in a fixed order; batching is
//! done by the caller across initial poses, never inside one optimisation.

use nalgebra::{UnitQuaternion, Vector3};

use crate::config::OptimConfig;

/// Adam's ε, added to the root of the second moment.
const ADAM_EPSILON: f64 = 1e-12;

/// The optimisation variables: palm pose in the object frame and joint angles.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseState {
    /// Palm origin in the object frame, metres.
    pub translation: Vector3<f64>,
    /// Palm orientation in the object frame.
    pub rotation: UnitQuaternion<f64>,
    /// Joint angles, radians, in the hand model's order.
    pub joints: Vec<f64>,
}

impl PoseState {
    /// Number of optimisation coordinates: 3 translation + 3 rotation + joints.
    pub fn dim(&self) -> usize {
        6 + self.joints.len()
    }
}

/// Something to minimise: energy and gradient `[∂t (3), ∂ω (3, world-frame rotation increment
/// about the palm origin), ∂q (n)]`.
pub trait Objective {
    /// Evaluates the energy at `state`, writing the gradient into `grad` (length `state.dim()`).
    /// `iteration` lets the objective refresh cached quantities on its own schedule.
    fn evaluate(&mut self, state: &PoseState, iteration: u32, grad: &mut [f64]) -> f64;
}

/// What an optimisation ended with.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimOutcome {
    /// The lowest-energy state evaluated.
    pub best: PoseState,
    /// Its energy (as the objective reported it during the run).
    pub best_energy: f64,
    /// Iterations run (less than the budget after an early stop).
    pub iterations: u32,
}

/// Minimises `objective` from `start` with Adam (see the module docs), keeping the joints within
/// `limits` (`(lower, upper)` radians, one per joint).
pub fn minimise(
    start: PoseState,
    objective: &mut impl Objective,
    limits: &[(f64, f64)],
    config: &OptimConfig,
) -> OptimOutcome {
    let dim = start.dim();
    let mut state = start;
    project_joints(&mut state.joints, limits);
    let mut grad = vec![0.0; dim];
    let mut m = vec![0.0; dim];
    let mut v = vec![0.0; dim];
    let mut best = state.clone();
    let mut best_energy = f64::INFINITY;
    // Best energy at each past iteration, for the early-stop window.
    let mut history: Vec<f64> = Vec::new();
    let budget = config.iterations.max(1);
    let decay = if budget > 1 { config.lr_final_fraction.ln() / (budget - 1) as f64 } else { 0.0 };
    let (mut beta1_t, mut beta2_t) = (1.0, 1.0);
    let mut iterations = 0;
    for it in 0..budget {
        grad.iter_mut().for_each(|g| *g = 0.0);
        let energy = objective.evaluate(&state, it, &mut grad);
        iterations = it + 1;
        if energy < best_energy {
            best_energy = energy;
            best.clone_from(&state);
        }
        if config.early_stop_tol > 0.0 {
            history.push(best_energy);
            let window = config.early_stop_window as usize;
            if history.len() > window {
                let then = history[history.len() - 1 - window];
                if then - best_energy <= config.early_stop_tol * best_energy.abs().max(1e-12) {
                    break;
                }
            }
        }
        if it + 1 == budget || !grad.iter().all(|g| g.is_finite()) {
            break;
        }
        beta1_t *= config.beta1;
        beta2_t *= config.beta2;
        let scale = (decay * it as f64).exp();
        let mut step = [0.0; 6];
        for k in 0..dim {
            m[k] = config.beta1 * m[k] + (1.0 - config.beta1) * grad[k];
            v[k] = config.beta2 * v[k] + (1.0 - config.beta2) * grad[k] * grad[k];
            let m_hat = m[k] / (1.0 - beta1_t);
            let v_hat = v[k] / (1.0 - beta2_t);
            let lr = match k {
                0..=2 => config.lr_translation,
                3..=5 => config.lr_rotation,
                _ => config.lr_joints,
            } * scale;
            let delta = lr * m_hat / (v_hat.sqrt() + ADAM_EPSILON);
            if k < 6 {
                step[k] = delta;
            } else {
                state.joints[k - 6] -= delta;
            }
        }
        state.translation -= Vector3::new(step[0], step[1], step[2]);
        // R ← exp([−δω]×) R: a world-frame rotation about the palm origin, which stays put.
        let increment = UnitQuaternion::from_scaled_axis(-Vector3::new(step[3], step[4], step[5]));
        state.rotation = increment * state.rotation;
        state.rotation.renormalize();
        project_joints(&mut state.joints, limits);
    }
    OptimOutcome { best, best_energy, iterations }
}

fn project_joints(joints: &mut [f64], limits: &[(f64, f64)]) {
    for (q, &(lo, hi)) in joints.iter_mut().zip(limits) {
        *q = q.clamp(lo, hi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    /// A rigid triangle (body frame) to be moved onto known world targets, plus one joint with
    /// a quadratic well centred outside its limits: the optimum is known exactly.
    struct Alignment {
        body: [Point3<f64>; 3],
        targets: [Point3<f64>; 3],
    }

    impl Objective for Alignment {
        fn evaluate(&mut self, state: &PoseState, _iteration: u32, grad: &mut [f64]) -> f64 {
            let mut energy = 0.0;
            for (b, t) in self.body.iter().zip(&self.targets) {
                let p = state.rotation * b.coords + state.translation;
                let r = p - t.coords;
                energy += r.norm_squared();
                // ∂/∂t = 2r; ∂/∂ω (world increment about the origin t) = (p − t_palm) × 2r.
                let g = 2.0 * r;
                let lever = p - state.translation;
                let gw = lever.cross(&g);
                for a in 0..3 {
                    grad[a] += g[a];
                    grad[3 + a] += gw[a];
                }
            }
            let q = state.joints[0];
            energy += (q - 2.0) * (q - 2.0);
            grad[6] += 2.0 * (q - 2.0);
            energy
        }
    }

    #[test]
    fn adam_on_the_manifold_recovers_a_known_rigid_pose_and_respects_limits() {
        let body =
            [Point3::new(0.05, 0.0, 0.0), Point3::new(0.0, 0.08, 0.0), Point3::new(0.0, 0.0, 0.03)];
        let truth_r = UnitQuaternion::from_euler_angles(0.4, -0.3, 0.9);
        let truth_t = Vector3::new(0.1, -0.05, 0.2);
        let targets = body.map(|b| Point3::from(truth_r * b.coords + truth_t));
        let mut objective = Alignment { body, targets };
        let start = PoseState {
            translation: Vector3::new(0.09, -0.04, 0.21),
            rotation: UnitQuaternion::from_euler_angles(0.2, -0.1, 0.7),
            joints: vec![0.0],
        };
        let config = OptimConfig {
            iterations: 3000,
            lr_translation: 0.002,
            lr_rotation: 0.02,
            lr_joints: 0.05,
            lr_final_fraction: 0.01,
            ..OptimConfig::default()
        };
        let outcome = minimise(start, &mut objective, &[(-1.0, 1.0)], &config);
        assert!(
            (outcome.best.translation - truth_t).norm() < 2e-4,
            "{:?}",
            outcome.best.translation
        );
        assert!(outcome.best.rotation.angle_to(&truth_r) < 5e-3);
        assert!((outcome.best.joints[0] - 1.0).abs() < 1e-9, "joint is held at its upper limit");
        assert!((outcome.best.rotation.norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn early_stop_ends_a_converged_run_before_the_budget() {
        let body =
            [Point3::new(0.05, 0.0, 0.0), Point3::new(0.0, 0.08, 0.0), Point3::new(0.0, 0.0, 0.03)];
        let mut objective = Alignment { body, targets: body };
        let start = PoseState {
            translation: Vector3::zeros(),
            rotation: UnitQuaternion::identity(),
            joints: vec![2.0],
        };
        let config = OptimConfig {
            iterations: 500,
            early_stop_tol: 1e-6,
            early_stop_window: 10,
            ..OptimConfig::default()
        };
        let outcome = minimise(start, &mut objective, &[(-3.0, 3.0)], &config);
        assert!(outcome.iterations < 50, "ran {} iterations", outcome.iterations);
        assert!(outcome.best_energy < 1e-20);
    }
}
