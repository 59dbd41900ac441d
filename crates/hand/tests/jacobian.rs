//! Point Jacobians against central finite differences of forward kinematics, all 28 columns.

use dexgrasp_hand::{HandModel, HandPose, Style};
use nalgebra::{DMatrix, Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_pose(hand: &HandModel, rng: &mut ChaCha8Rng) -> HandPose {
    let t =
        Vector3::new(rng.gen_range(-0.3..0.3), rng.gen_range(-0.3..0.3), rng.gen_range(-0.3..0.3));
    let axis =
        Vector3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
    let rotation = UnitQuaternion::from_scaled_axis(axis * 2.0);
    let joints = hand.joint_limits().iter().map(|&(lo, hi)| rng.gen_range(lo..=hi)).collect();
    HandPose::new(Isometry3::from_parts(Translation3::from(t), rotation), joints)
}

/// `pose` moved by `h` along parameter `k` (palm translation, world rotation increment of the
/// palm about its origin, or a joint).
fn perturbed(pose: &HandPose, k: usize, h: f64) -> HandPose {
    let mut out = pose.clone();
    match k {
        0..=2 => out.palm_in_object.translation.vector[k] += h,
        3..=5 => {
            let mut w = Vector3::zeros();
            w[k - 3] = h;
            out.palm_in_object.rotation =
                UnitQuaternion::from_scaled_axis(w) * out.palm_in_object.rotation;
        }
        _ => out.joints[k - 6] += h,
    }
    out
}

fn finite_difference(
    hand: &HandModel,
    pose: &HandPose,
    link: usize,
    point: &Point3<f64>,
) -> DMatrix<f64> {
    let h = 1e-6;
    let mut jac = DMatrix::zeros(3, hand.num_params());
    for k in 0..hand.num_params() {
        let plus = hand.forward_kinematics(&perturbed(pose, k, h)).point_in_world(link, point);
        let minus = hand.forward_kinematics(&perturbed(pose, k, -h)).point_in_world(link, point);
        let column = (plus - minus) / (2.0 * h);
        jac.set_column(k, &column);
    }
    jac
}

#[test]
fn point_jacobians_match_central_differences_on_random_poses() {
    let hand = HandModel::builtin("shadow_right").expect("built-in hand loads");
    assert_eq!(hand.num_params(), 28);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut analytic = DMatrix::zeros(3, hand.num_params());
    let mut worst: f64 = 0.0;
    let mut nonzero_joint_columns = 0;
    for _ in 0..20 {
        let pose = random_pose(&hand, &mut rng);
        let kin = hand.forward_kinematics(&pose);
        for link in 0..hand.links().len() {
            let point = Point3::new(
                rng.gen_range(-0.02..0.02),
                rng.gen_range(-0.02..0.02),
                rng.gen_range(-0.01..0.04),
            );
            hand.point_jacobian(&kin, link, &point, &mut analytic);
            let numeric = finite_difference(&hand, &pose, link, &point);
            let err = (&analytic - &numeric).abs().max();
            worst = worst.max(err);
            assert!(err < 1e-6, "link {} Jacobian off by {err:.2e}", hand.links()[link].name);
            nonzero_joint_columns +=
                (6..hand.num_params()).filter(|&c| analytic.column(c).norm() > 1e-9).count();
        }
    }
    // The chains are non-trivial: every finger link depends on 1..5 joints.
    assert!(
        nonzero_joint_columns > 20 * 40,
        "only {nonzero_joint_columns} joint columns were exercised"
    );
    eprintln!("worst Jacobian entry error vs central differences: {worst:.2e} m/unit");
}

#[test]
fn stacked_sphere_jacobians_equal_single_point_jacobians() {
    let hand = HandModel::builtin("shadow_right").expect("built-in hand loads");
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let pose = random_pose(&hand, &mut rng);
    let kin = hand.forward_kinematics(&pose);
    let mut stacked = DMatrix::zeros(0, 0);
    hand.sphere_jacobians_into(&kin, &mut stacked);
    assert_eq!(stacked.nrows(), 3 * hand.collision_spheres().len());
    // Check a spread of spheres against finite differences directly.
    for (i, s) in hand.collision_spheres().iter().enumerate().step_by(7) {
        let numeric = finite_difference(&hand, &pose, s.link, &s.center_in_link);
        let err = (stacked.rows(3 * i, 3) - &numeric).abs().max();
        assert!(err < 1e-6, "sphere {i} Jacobian off by {err:.2e}");
    }
    // Contact candidates of both styles.
    let mut single = DMatrix::zeros(3, hand.num_params());
    for style in Style::ALL {
        for c in hand.contact_candidates(style) {
            hand.point_jacobian(&kin, c.link, &c.point_in_link, &mut single);
            let numeric = finite_difference(&hand, &pose, c.link, &c.point_in_link);
            assert!((&single - &numeric).abs().max() < 1e-6, "{} Jacobian", c.name);
        }
    }
}

#[test]
fn compact_jacobian_transpose_product_equals_dense_transpose_product() {
    let hand = HandModel::builtin("shadow_right").expect("built-in hand loads");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let pose = random_pose(&hand, &mut rng);
    let kin = hand.forward_kinematics(&pose);
    let mut sparse = Vec::new();
    hand.sphere_jacobians_sparse_into(&kin, &mut sparse);
    assert_eq!(sparse.len(), hand.collision_spheres().len());
    let mut dense = DMatrix::zeros(3, hand.num_params());
    for (s, jac) in hand.collision_spheres().iter().zip(&sparse) {
        let g = Vector3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        );
        let mut grad = vec![0.0; hand.num_params()];
        jac.add_transpose_times(&g, &mut grad);
        // Dense reference, itself checked against finite differences above.
        let numeric = finite_difference(&hand, &pose, s.link, &s.center_in_link);
        let expected = numeric.transpose() * g;
        for (k, (a, b)) in grad.iter().zip(expected.iter()).enumerate() {
            assert!((a - b).abs() < 1e-6, "param {k}: {a} vs {b}");
        }
        hand.point_jacobian(&kin, s.link, &s.center_in_link, &mut dense);
        assert!(
            (jac.point_in_world - kin.point_in_world(s.link, &s.center_in_link)).norm() < 1e-15
        );
    }
}
