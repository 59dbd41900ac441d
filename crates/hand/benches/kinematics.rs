//! The optimiser's inner loop for one pose: forward kinematics plus the Jacobians of every
//! collision-sphere centre and every wrap contact candidate.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dexgrasp_hand::{HandModel, HandPose, Kinematics, Style};
use nalgebra::{DMatrix, Isometry3, Translation3, UnitQuaternion, Vector3};

fn bench(c: &mut Criterion) {
    let hand = HandModel::builtin("shadow_right").expect("built-in hand loads");
    let palm = Isometry3::from_parts(
        Translation3::new(0.05, -0.1, 0.2),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.5, 0.8)),
    );
    let pose = HandPose::new(palm, hand.canonical_joints(Style::Wrap).to_vec());
    let mut kin = Kinematics::with_sizes(hand.links().len(), hand.num_joints());
    let contacts = hand.contact_candidates(Style::Wrap);
    let mut spheres_dense = DMatrix::zeros(3 * hand.collision_spheres().len(), hand.num_params());
    let mut contacts_dense = DMatrix::zeros(3 * contacts.len(), hand.num_params());
    let mut spheres_sparse = Vec::with_capacity(hand.collision_spheres().len());
    let mut contacts_sparse = Vec::with_capacity(contacts.len());

    c.bench_function("fk", |b| b.iter(|| hand.forward_kinematics_into(black_box(&pose), &mut kin)));
    // The hot path: compact Jacobians (palm block + chain columns only).
    c.bench_function("fk_and_compact_jacobians", |b| {
        b.iter(|| {
            hand.forward_kinematics_into(black_box(&pose), &mut kin);
            hand.sphere_jacobians_sparse_into(&kin, &mut spheres_sparse);
            contacts_sparse.clear();
            contacts_sparse.extend(
                contacts
                    .iter()
                    .map(|cand| hand.point_jacobian_sparse(&kin, cand.link, &cand.point_in_link)),
            );
            black_box((&spheres_sparse, &contacts_sparse));
        })
    });
    // The same into dense 3N × 28 matrices (zeroed every call).
    c.bench_function("fk_and_dense_jacobians", |b| {
        b.iter(|| {
            hand.forward_kinematics_into(black_box(&pose), &mut kin);
            hand.sphere_jacobians_into(&kin, &mut spheres_dense);
            contacts_dense.fill(0.0);
            for (i, cand) in contacts.iter().enumerate() {
                hand.point_jacobian_rows(
                    &kin,
                    cand.link,
                    &cand.point_in_link,
                    &mut contacts_dense,
                    3 * i,
                );
            }
            black_box((&spheres_dense, &contacts_dense));
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
