//! The total energy's analytic gradient against central finite differences, on an analytic
//! object (a ball, exact signed distance) with the real Shadow Hand, and each weighted term's
//! gradient on its own.

use dexgrasp_hand::{HandModel, Style};
use dexgrasp_synth::config::EnergyConfig;
use dexgrasp_synth::energy::barrier::BarrierField;
use dexgrasp_synth::optim::PoseState;
use dexgrasp_synth::{GraspProblem, ObjectField};
use nalgebra::{Matrix3, Point3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};

/// A ball of radius `r` at `center`: `d(p) = ‖p − c‖ − r`, exact.
struct Ball {
    center: Point3<f64>,
    radius: f64,
}

impl ObjectField for Ball {
    fn distance_with_gradient(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        let v = p - self.center;
        let n = v.norm();
        (n - self.radius, v / n.max(1e-12))
    }

    /// `∂(v/‖v‖)/∂p = (I − n nᵀ)/‖v‖`.
    fn normal_jacobian(&self, p: &Point3<f64>) -> Matrix3<f64> {
        let v = p - self.center;
        let n = v.normalize();
        (Matrix3::identity() - n * n.transpose()) / v.norm()
    }
}

/// The state after a tangent step `delta = [t, ω, q]` (rotation applied on the manifold).
fn stepped(state: &PoseState, delta: &[f64]) -> PoseState {
    let mut s = state.clone();
    s.translation += Vector3::new(delta[0], delta[1], delta[2]);
    s.rotation =
        UnitQuaternion::from_scaled_axis(Vector3::new(delta[3], delta[4], delta[5])) * s.rotation;
    for (q, d) in s.joints.iter_mut().zip(&delta[6..]) {
        *q += d;
    }
    s
}

/// Checks the analytic gradient at `state` against central differences, forces held fixed.
fn check_gradient(problem: &mut GraspProblem<'_, Ball>, state: &PoseState, label: &str) -> usize {
    let dim = state.dim();
    let mut grad = vec![0.0; dim];
    problem.terms(state, true, Some(&mut grad));
    let h = 1e-7;
    let mut checked = 0;
    for k in 0..dim {
        let mut delta = vec![0.0; dim];
        delta[k] = h;
        let plus = problem.terms(&stepped(state, &delta), false, None).total;
        delta[k] = -h;
        let minus = problem.terms(&stepped(state, &delta), false, None).total;
        let fd = (plus - minus) / (2.0 * h);
        let scale = 1.0 + fd.abs().max(grad[k].abs());
        assert!(
            (fd - grad[k]).abs() < 2e-4 * scale,
            "{label}: coordinate {k}: finite difference {fd} vs analytic {}",
            grad[k]
        );
        checked += 1;
    }
    checked
}

fn random_state(hand: &HandModel, style: Style, rng: &mut impl Rng, ball: &Ball) -> PoseState {
    // Palm 5–8 cm from the ball centre, facing it roughly, joints near the canonical shape.
    let rotation = UnitQuaternion::from_scaled_axis(Vector3::new(
        rng.gen_range(-3.0..3.0),
        rng.gen_range(-3.0..3.0),
        rng.gen_range(-3.0..3.0),
    ));
    let palm_front = rotation * -Vector3::y();
    let translation = ball.center.coords
        - palm_front * rng.gen_range(0.05..0.08)
        - rotation * Vector3::new(0.0, 0.0, 0.05);
    let mut joints: Vec<f64> =
        hand.canonical_joints(style).iter().map(|q| q + rng.gen_range(-0.3..0.3)).collect();
    // Push a few joints past their limits so E_limit is active too.
    joints[0] = hand.joint_limits()[0].1 + 0.05;
    PoseState { translation, rotation, joints }
}

/// A ball and the barrier samples of an "other part": a ring of 400 points round its equator.
fn ringed_ball() -> (Ball, Vec<Point3<f64>>) {
    let ball = Ball { center: Point3::new(0.01, -0.02, 0.03), radius: 0.045 };
    let others = (0..400)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 400.0;
            ball.center + Vector3::new(a.cos(), a.sin(), 0.0) * ball.radius
        })
        .collect();
    (ball, others)
}

#[test]
fn total_gradient_matches_central_differences_on_a_ball() {
    let hand = HandModel::builtin("shadow_right").unwrap();
    let (ball, others) = ringed_ball();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    let mut checked = 0;
    let mut links_barrier_active = false;
    for style in [Style::Wrap, Style::Pinch] {
        for weights in 0..3 {
            let mut config = EnergyConfig { barrier_threshold: 0.03, ..EnergyConfig::default() };
            if weights == 1 {
                // Every term weighted alike, so none hides behind another's scale.
                config = EnergyConfig {
                    w_fc: 1.0,
                    w_bar: 1.0,
                    w_bar_links: 1.0,
                    w_dis: 1.0,
                    w_reg: 1.0,
                    w_limit: 1.0,
                    w_pen: 1.0,
                    w_spen: 1.0,
                    w_dir: 1.0,
                    ..config
                };
            } else if weights == 2 {
                // Only the barriers (fingertips and every sphere) and force closure.
                config =
                    EnergyConfig { w_dis: 0.0, w_reg: 0.0, w_bar: 1e4, w_bar_links: 1e4, ..config };
            }
            let barrier = BarrierField::new(&others, config.barrier_threshold);
            let mut problem = on_ball(&hand, style, &ball, &barrier, &config);
            for trial in 0..4 {
                let state = random_state(&hand, style, &mut rng, &ball);
                links_barrier_active |= problem.terms(&state, true, None).bar_links > 0.0;
                checked += check_gradient(
                    &mut problem,
                    &state,
                    &format!("{style} weights {weights} trial {trial}"),
                );
            }
        }
    }
    assert_eq!(checked, 2 * 3 * 4 * (6 + hand.num_joints()));
    assert!(links_barrier_active, "some pose brings a link within the barrier threshold");
}

/// The link barrier keeps a neighbour list per collision sphere between evaluations; along a walk
/// of small steps and jumps its value and gradient are bit-for-bit those of a fresh problem,
/// whose lists are built at the pose itself (and so equal the grid's queries).
#[test]
fn link_barrier_along_a_walk_equals_a_fresh_problem_to_the_bit() {
    let hand = HandModel::builtin("shadow_right").unwrap();
    let (ball, others) = ringed_ball();
    // Only the link barrier weighs: the other terms (the force QP's warm start among them)
    // depend on the problem's history.
    let config = EnergyConfig {
        w_fc: 0.0,
        w_bar: 0.0,
        w_dis: 0.0,
        w_reg: 0.0,
        w_bar_links: 1e4,
        barrier_threshold: 0.03,
        ..EnergyConfig::default()
    };
    let barrier = BarrierField::new(&others, config.barrier_threshold);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut walker = on_ball(&hand, Style::Wrap, &ball, &barrier, &config);
    let mut state = random_state(&hand, Style::Wrap, &mut rng, &ball);
    let dim = state.dim();
    let mut active = 0;
    for step in 0..240 {
        if step % 60 == 59 {
            state = random_state(&hand, Style::Wrap, &mut rng, &ball);
        } else {
            // Optimiser-sized steps: up to 1 mm, 0.01 rad and 0.02 rad a joint.
            let delta: Vec<f64> = (0..dim)
                .map(|k| match k {
                    0..3 => rng.gen_range(-1e-3..1e-3),
                    3..6 => rng.gen_range(-0.01..0.01),
                    _ => rng.gen_range(-0.02..0.02),
                })
                .collect();
            state = stepped(&state, &delta);
        }
        let (mut kept, mut fresh) = (vec![0.0; dim], vec![0.0; dim]);
        let a = walker.terms(&state, true, Some(&mut kept)).bar_links;
        let b = on_ball(&hand, Style::Wrap, &ball, &barrier, &config)
            .terms(&state, true, Some(&mut fresh))
            .bar_links;
        assert_eq!(a.to_bits(), b.to_bits(), "step {step}: {a} vs {b}");
        for k in 0..dim {
            assert_eq!(kept[k].to_bits(), fresh[k].to_bits(), "step {step} coordinate {k}");
        }
        active += usize::from(a > 0.0);
    }
    assert!(active > 60, "the barrier is active along much of the walk ({active} of 240)");
}

/// A `style` grasp's energy on `ball`, torques about its centre.
fn on_ball<'a>(
    hand: &'a HandModel,
    style: Style,
    ball: &'a Ball,
    barrier: &'a BarrierField,
    config: &EnergyConfig,
) -> GraspProblem<'a, Ball> {
    GraspProblem::new(hand, hand.contact_candidates(style), ball, barrier, ball.center, config)
        .unwrap()
}

/// A wrap grasp's energy on `ball`, torques about its centre.
fn wrap_on_ball<'a>(
    hand: &'a HandModel,
    ball: &'a Ball,
    barrier: &'a BarrierField,
    config: &EnergyConfig,
) -> GraspProblem<'a, Ball> {
    on_ball(hand, Style::Wrap, ball, barrier, config)
}

#[test]
fn penetrating_and_self_colliding_poses_have_active_terms_and_correct_gradients() {
    let hand = HandModel::builtin("shadow_right").unwrap();
    // A big ball the hand sinks into, and a fist that folds fingers onto the palm.
    let ball = Ball { center: Point3::new(0.0, -0.04, 0.07), radius: 0.035 };
    let barrier = BarrierField::new(&[], 0.02);
    let config = EnergyConfig::default();
    let mut problem = wrap_on_ball(&hand, &ball, &barrier, &config);
    let joints: Vec<f64> =
        hand.joint_limits().iter().map(|(lo, hi)| lo + 0.93 * (hi - lo)).collect();
    let state =
        PoseState { translation: Vector3::zeros(), rotation: UnitQuaternion::identity(), joints };
    let terms = problem.terms(&state, true, None);
    assert!(terms.pen > 0.0, "the ball overlaps the palm: {terms:?}");
    assert!(terms.spen > 0.0, "a closed fist self-collides: {terms:?}");
    check_gradient(&mut problem, &state, "fist in ball");
}

/// `E_pen` and `E_spen` by brute force: every sphere against the field, every pair.
fn brute_force_pen_spen(
    hand: &HandModel,
    ball: &Ball,
    state: &PoseState,
    allowance: f64,
    spen_allowance: f64,
) -> (f64, f64) {
    let pose = dexgrasp_synth::to_pose(state);
    let kin = hand.forward_kinematics(&pose);
    let spheres = hand.collision_spheres();
    let centers: Vec<Point3<f64>> =
        spheres.iter().map(|s| kin.point_in_world(s.link, &s.center_in_link)).collect();
    let pen = spheres
        .iter()
        .zip(&centers)
        .map(|(s, c)| ((s.radius - allowance).max(0.0) - ball.distance_with_gradient(c).0).max(0.0))
        .sum();
    let spen = hand
        .self_collision_pairs()
        .iter()
        .map(|&(a, b)| {
            // Each sphere shrunk by half the allowance (not below a point).
            let radius = |i: usize| (spheres[i].radius - 0.5 * spen_allowance).max(0.0);
            (radius(a) + radius(b) - (centers[a] - centers[b]).norm()).max(0.0)
        })
        .sum();
    (pen, spen)
}

#[test]
fn the_sphere_broad_phase_leaves_pen_and_spen_unchanged() {
    let hand = HandModel::builtin("shadow_right").unwrap();
    let ball = Ball { center: Point3::new(0.0, -0.05, 0.08), radius: 0.04 };
    let barrier = BarrierField::new(&[], 0.02);
    let config = EnergyConfig::default();
    let mut problem = wrap_on_ball(&hand, &ball, &barrier, &config);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let (mut active_pen, mut active_spen) = (0, 0);
    for _ in 0..300 {
        // From open to fist, palm around the ball at varying depth.
        let s: f64 = rng.gen_range(0.0..1.0);
        let joints: Vec<f64> = hand
            .joint_limits()
            .iter()
            .map(|(lo, hi)| lo + (s + rng.gen_range(-0.1..0.1)).clamp(0.0, 1.0) * (hi - lo))
            .collect();
        let state = PoseState {
            translation: Vector3::new(
                rng.gen_range(-0.03..0.03),
                rng.gen_range(-0.03..0.03),
                rng.gen_range(-0.03..0.03),
            ),
            rotation: UnitQuaternion::from_scaled_axis(Vector3::new(
                rng.gen_range(-0.3..0.3),
                rng.gen_range(-0.3..0.3),
                rng.gen_range(-0.3..0.3),
            )),
            joints,
        };
        let terms = problem.terms(&state, true, None);
        let (pen, spen) =
            brute_force_pen_spen(&hand, &ball, &state, config.pen_allowance, config.spen_allowance);
        assert!((terms.pen - pen).abs() <= 1e-12 * (1.0 + pen), "pen {} vs {pen}", terms.pen);
        assert!((terms.spen - spen).abs() <= 1e-12 * (1.0 + spen), "spen {} vs {spen}", terms.spen);
        active_pen += usize::from(pen > 0.0);
        active_spen += usize::from(spen > 0.0);
    }
    assert!(
        active_pen > 30 && active_spen > 30,
        "poses exercise both terms: {active_pen}, {active_spen}"
    );
}

/// The unsigned distance to a sphere's surface: a "part" the fingertips are drawn to.
struct SphereSurface {
    center: Point3<f64>,
    radius: f64,
}

impl dexgrasp_synth::TargetDistance for SphereSurface {
    fn distance_with_gradient(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        let v = p - self.center;
        let n = v.norm();
        let d = n - self.radius;
        (d.abs(), d.signum() * v / n.max(1e-12))
    }
}

/// Fingertips measured to a target part and a self-penetration allowance keep the analytic
/// gradient exact, and the fingertips' distance term is the one to the part.
#[test]
fn a_part_target_and_a_self_penetration_allowance_keep_the_gradient_exact() {
    let hand = HandModel::builtin("shadow_right").unwrap();
    let ball = Ball { center: Point3::new(0.01, -0.02, 0.03), radius: 0.045 };
    // The target part: a smaller sphere off to one side of the ball.
    let part = SphereSurface { center: Point3::new(0.03, -0.03, 0.05), radius: 0.02 };
    let barrier = BarrierField::new(&[], 0.02);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let plain = EnergyConfig::default();
    let config = EnergyConfig { spen_allowance: 0.002, w_spen: 1.0, ..plain.clone() };
    for style in [Style::Wrap, Style::Pinch] {
        let mut to_object = on_ball(&hand, style, &ball, &barrier, &plain);
        let mut to_part = on_ball(&hand, style, &ball, &barrier, &config).with_tip_target(&part);
        for trial in 0..4 {
            let state = random_state(&hand, style, &mut rng, &ball);
            let (a, b) = (to_object.terms(&state, true, None), to_part.terms(&state, true, None));
            assert_ne!(a.dis, b.dis, "{style} trial {trial}: the tips measure to another surface");
            check_gradient(&mut to_part, &state, &format!("{style} to the part, trial {trial}"));
        }
    }
    // Without the palm term, E_dis is the sum of the fingertips' distances to the part.
    let contacts = hand.contact_candidates(Style::Pinch);
    let state = random_state(&hand, Style::Pinch, &mut rng, &ball);
    let kin = hand.forward_kinematics(&dexgrasp_synth::to_pose(&state));
    let tips: Vec<Point3<f64>> = contacts
        .iter()
        .filter(|c| c.finger != dexgrasp_hand::Finger::Palm)
        .map(|c| kin.point_in_world(c.link, &c.point_in_link))
        .collect();
    let expected: f64 = tips
        .iter()
        .map(|p| {
            use dexgrasp_synth::TargetDistance;
            part.distance_with_gradient(p).0.abs()
        })
        .sum();
    let only_tips = EnergyConfig { w_palm: 0.0, w_palm_pinch: 0.0, ..config.clone() };
    let mut problem =
        on_ball(&hand, Style::Pinch, &ball, &barrier, &only_tips.for_style(Style::Pinch))
            .with_tip_target(&part);
    let dis = problem.terms(&state, true, None).dis;
    assert!((dis - expected).abs() < 1e-12, "E_dis {dis} vs Σ |d_part| {expected}");
}

/// The self-penetration allowance: a pair of spheres counts only its overlap beyond it.
#[test]
fn the_self_penetration_allowance_discounts_each_overlapping_pair() {
    let hand = HandModel::builtin("shadow_right").unwrap();
    let ball = Ball { center: Point3::new(0.0, -0.5, 0.0), radius: 0.01 };
    let barrier = BarrierField::new(&[], 0.02);
    // A closed fist: many pairs overlap.
    let joints: Vec<f64> =
        hand.joint_limits().iter().map(|(lo, hi)| lo + 0.93 * (hi - lo)).collect();
    let state =
        PoseState { translation: Vector3::zeros(), rotation: UnitQuaternion::identity(), joints };
    let allowance = 0.002;
    let (_, full) = brute_force_pen_spen(&hand, &ball, &state, 0.0, 0.0);
    let pose = dexgrasp_synth::to_pose(&state);
    let kin = hand.forward_kinematics(&pose);
    let spheres = hand.collision_spheres();
    let expected: f64 = hand
        .self_collision_pairs()
        .iter()
        .map(|&(a, b)| {
            let gap = (kin.point_in_world(spheres[a].link, &spheres[a].center_in_link)
                - kin.point_in_world(spheres[b].link, &spheres[b].center_in_link))
            .norm();
            (spheres[a].radius + spheres[b].radius - allowance - gap).max(0.0)
        })
        .sum();
    let config = EnergyConfig { spen_allowance: allowance, ..EnergyConfig::default() };
    let spen = wrap_on_ball(&hand, &ball, &barrier, &config).terms(&state, true, None).spen;
    assert!(expected > 0.0 && expected < full, "the allowance discounts some overlap");
    assert!((spen - expected).abs() < 1e-12, "E_spen {spen} vs brute force {expected}");
}

/// An object field that counts its evaluations.
struct Counting<F> {
    field: F,
    evaluations: std::sync::atomic::AtomicUsize,
}

impl<F: ObjectField> ObjectField for Counting<F> {
    fn distance_with_gradient(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        self.evaluations.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.field.distance_with_gradient(p)
    }

    fn normal_jacobian(&self, p: &Point3<f64>) -> Matrix3<f64> {
        self.field.normal_jacobian(p)
    }

    fn normal_step(&self) -> f64 {
        self.field.normal_step()
    }
}

#[test]
fn the_energy_does_not_depend_on_earlier_evaluations() {
    // The production field (a distance grid, `f32` nodes) of a 4 cm ball, and a hand closing
    // on it in small steps from far away, as an optimisation moves: one problem evaluates the
    // whole walk and remembers where it evaluated the field; a fresh problem evaluates each
    // pose with nothing remembered. Terms and gradients must agree to the bit, while the
    // remembering problem evaluates the field less (about a third as often here).
    let hand = HandModel::builtin("shadow_right").unwrap();
    let center = Point3::new(0.0, -0.05, 0.08);
    let lo = center - Vector3::repeat(0.16);
    let grid = dexgrasp_mesh::SdfGrid::build(lo, center + Vector3::repeat(0.16), 0.004, |nodes| {
        nodes.iter().map(|n| (n - center).norm() - 0.04).collect()
    });
    let field = Counting { field: grid, evaluations: 0.into() };
    let barrier = BarrierField::new(&[], 0.02);
    let config = EnergyConfig::default();
    let contacts = hand.contact_candidates(Style::Wrap);
    let mut walker = GraspProblem::new(&hand, contacts, &field, &barrier, center, &config).unwrap();
    let (mut remembered, mut fresh) = (0, 0);
    let (mut active_pen, mut active_spen) = (0, 0);
    let steps = 240;
    for step in 0..=steps {
        let s = step as f64 / steps as f64;
        // From 10 cm off and open to a fist sunk 1 cm into the ball, with a slow turn.
        let joints: Vec<f64> =
            hand.joint_limits().iter().map(|(lo, hi)| lo + (0.2 + 0.8 * s) * (hi - lo)).collect();
        let state = PoseState {
            translation: Vector3::new(0.0, 0.1 * (1.0 - s), -0.01 * s),
            rotation: UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 0.3 * s)),
            joints,
        };
        let mut grad_walker = vec![0.0; state.dim()];
        let before = field.evaluations.load(std::sync::atomic::Ordering::Relaxed);
        let walked = walker.terms(&state, true, Some(&mut grad_walker));
        let middle = field.evaluations.load(std::sync::atomic::Ordering::Relaxed);
        let mut newcomer =
            GraspProblem::new(&hand, contacts, &field, &barrier, center, &config).unwrap();
        let mut grad_fresh = vec![0.0; state.dim()];
        let first = newcomer.terms(&state, true, Some(&mut grad_fresh));
        let after = field.evaluations.load(std::sync::atomic::Ordering::Relaxed);
        remembered += middle - before;
        fresh += after - middle;
        let bits = |t: &dexgrasp_synth::EnergyTerms| t.named().map(|(_, v)| v.to_bits());
        assert_eq!(bits(&walked), bits(&first), "step {step}: {walked:?} vs {first:?}");
        let grad_bits = |g: &[f64]| g.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(grad_bits(&grad_walker), grad_bits(&grad_fresh), "step {step}: gradients");
        active_pen += usize::from(walked.pen > 0.0);
        active_spen += usize::from(walked.spen > 0.0);
    }
    assert!(
        active_pen > 30 && active_spen > 30,
        "the walk exercises both terms: {active_pen}, {active_spen}"
    );
    assert!(
        (remembered as f64) < 0.9 * fresh as f64,
        "remembering saves evaluations: {remembered} vs {fresh}"
    );
}
