//! Q1 against independent truth: a grasp without force closure scores 0, and symmetric grasps
//! with friction match values computed independently with scipy (`reference/q1_reference.py`).

use dexgrasp_validate::q1::{q1, WrenchContact};
use nalgebra::{Point3, Vector3};

fn contact(p: [f64; 3], inward: [f64; 3]) -> WrenchContact {
    WrenchContact { point: Point3::from(p), inward_normal: Vector3::from(inward).normalize() }
}

#[test]
fn two_opposing_frictionless_contacts_have_no_force_closure() {
    let contacts =
        [contact([0.03, 0.0, 0.0], [-1.0, 0.0, 0.0]), contact([-0.03, 0.0, 0.0], [1.0, 0.0, 0.0])];
    assert_eq!(q1(&contacts, 0.0, 8), 0.0);
}

#[test]
fn two_opposing_contacts_with_friction_still_cannot_resist_every_torque() {
    // Torque about the line joining two point contacts is never resisted (no soft-finger model).
    let contacts =
        [contact([0.03, 0.0, 0.0], [-1.0, 0.0, 0.0]), contact([-0.03, 0.0, 0.0], [1.0, 0.0, 0.0])];
    assert_eq!(q1(&contacts, 0.6, 8), 0.0);
}

#[test]
fn six_face_contacts_on_a_cube_match_scipy() {
    let h = 0.03;
    let contacts = [
        contact([h, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        contact([-h, 0.0, 0.0], [1.0, 0.0, 0.0]),
        contact([0.0, h, 0.0], [0.0, -1.0, 0.0]),
        contact([0.0, -h, 0.0], [0.0, 1.0, 0.0]),
        contact([0.0, 0.0, h], [0.0, 0.0, -1.0]),
        contact([0.0, 0.0, -h], [0.0, 0.0, 1.0]),
    ];
    // scipy 1.17.1, reference/q1_reference.py: cube_faces_mu03.
    let expected = 0.244948974278;
    let value = q1(&contacts, 0.3, 8);
    assert!((value - expected).abs() < 1e-9, "Q1 = {value}, scipy says {expected}");
}

#[test]
fn tetrahedral_contacts_on_a_sphere_match_scipy() {
    let r = 0.05;
    let dirs = [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]];
    let contacts: Vec<WrenchContact> = dirs
        .iter()
        .map(|d| {
            let u = Vector3::from(*d).normalize();
            contact((u * r).into(), (-u).into())
        })
        .collect();
    // scipy 1.17.1, reference/q1_reference.py: sphere_tetra_mu05.
    let expected = 0.343027458568;
    let value = q1(&contacts, 0.5, 8);
    assert!((value - expected).abs() < 1e-9, "Q1 = {value}, scipy says {expected}");
}

#[test]
fn more_friction_never_lowers_q1() {
    let h = 0.03;
    let contacts = [
        contact([h, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        contact([-h, 0.0, 0.0], [1.0, 0.0, 0.0]),
        contact([0.0, h, 0.0], [0.0, -1.0, 0.0]),
        contact([0.0, -h, 0.0], [0.0, 1.0, 0.0]),
        contact([0.0, 0.0, h], [0.0, 0.0, -1.0]),
        contact([0.0, 0.0, -h], [0.0, 0.0, 1.0]),
    ];
    let low = q1(&contacts, 0.2, 8);
    let high = q1(&contacts, 0.5, 8);
    assert!(low > 0.0 && high > low, "Q1 {low} at mu 0.2, {high} at mu 0.5");
}
