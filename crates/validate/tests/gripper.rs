//! The validator on an analytic scene whose answers are known without running it: a box split
//! into a lower and an upper part, held from above by a two-finger gripper whose pads touch
//! the box's ±x faces exactly.

use dexgrasp_validate::fixtures::{gripper, holding_scene, GripperDims, SplitBox};
use dexgrasp_validate::{
    Q1Links, ValidateConfig, Validator, REASON_PART_ALIGNMENT, REASON_PENETRATION,
    REASON_SELF_PENETRATION,
};
use nalgebra::{Isometry3, Translation3};

const UPPER: usize = 1;
const LOWER: usize = 0;

fn scene() -> (SplitBox, Isometry3<f64>) {
    let (object, _, palm) = holding_scene();
    (object, palm)
}

fn touching_gripper() -> dexgrasp_validate::HandSpec {
    holding_scene().1
}

#[test]
fn a_touching_grasp_passes_every_check() {
    let (object, palm) = scene();
    let validator = Validator::new(&object, touching_gripper(), ValidateConfig::default()).unwrap();
    let v = validator.validate(UPPER, &palm, &[0.0; 4]);
    assert!(v.valid, "reasons: {:?}, gravity: {:?}", v.reasons, v.gravity);
    assert!(v.pen_mm < 0.01, "pads only touch the faces, pen = {} mm", v.pen_mm);
    assert_eq!(v.spen_mm, 0.0);
    assert_eq!(v.gravity.len(), 6);
    for (direction, g) in &v.gravity {
        assert!(g.ok && g.translation_mm < 50.0 && g.rotation_deg < 15.0, "{direction}: {g:?}");
    }
    assert_eq!(v.contact_fingers, ["thumb", "index"]);
    assert_eq!(v.caption, "Grasp the upper of the box object, with contacts on thumb and index");
    assert!(v.touches_part && !v.grasps_part, "two fingers touch, fewer than three grasp");
    // Two opposing point contacts cannot resist torque about the line joining them.
    assert_eq!(v.q1, 0.0);
    // The pregrasp backs each pad straight off its face (BODex): the pad centre moves at least
    // 5 mm, within 6.8° of the face's outward normal (−x for the thumb, +x for the index).
    // Measured 5.6°; opening every joint along the hand's opening direction instead swings the
    // pads 8.6° off. The proximal joints open; the squeeze mirrors the pregrasp.
    let hand = touching_gripper();
    let joints = |m: &std::collections::BTreeMap<String, f64>| -> Vec<f64> {
        hand.joint_names.iter().map(|n| m[n]).collect()
    };
    let at_grasp = hand.link_poses(&palm, &[0.0; 4]);
    let at_pregrasp = hand.link_poses(&palm, &joints(&v.pregrasp));
    for (tip, outward) in [(hand.fingertips[0], -1.0), (hand.fingertips[1], 1.0)] {
        let tip = tip.expect("the gripper has a thumb and an index");
        let pad = hand.links[tip].shapes[0].shape_in_link.translation.vector;
        let moved = at_pregrasp[tip] * nalgebra::Point3::from(pad)
            - at_grasp[tip] * nalgebra::Point3::from(pad);
        assert!(moved.norm() > 5e-3, "pad of link {tip} moved only {:.1} mm", moved.norm() * 1e3);
        assert!(
            moved.x * outward > 0.993 * moved.norm(),
            "pad of link {tip} moved {moved:?}, not along its face normal"
        );
    }
    for (name, pre) in &v.pregrasp {
        if name.ends_with("j1") {
            assert!(*pre < 0.0, "{name} not opened: {pre}");
        }
        assert!(
            (v.squeeze[name] + pre).abs() < 1e-12,
            "{name}: squeeze {} vs pre {pre}",
            v.squeeze[name]
        );
    }
}

#[test]
fn q1_over_every_link_counts_the_phalanges_the_fingertips_alone_miss() {
    // At joints 0 both phalanges of each finger lie flat on their face: the fingertips give two
    // opposing point contacts (no resistance to torque about the line joining them, Q1 = 0),
    // every link gives two contacts per face at different heights, which with friction resist
    // every wrench. The palm hangs 1 cm above the box, beyond the 5 mm contact distance.
    let (object, palm) = scene();
    let fingertips = Validator::new(&object, touching_gripper(), ValidateConfig::default())
        .unwrap()
        .validate(UPPER, &palm, &[0.0; 4]);
    assert_eq!(fingertips.q1, 0.0);
    let mut config = ValidateConfig::default();
    config.q1.links = Q1Links::All;
    let all = Validator::new(&object, touching_gripper(), config.clone())
        .unwrap()
        .validate(UPPER, &palm, &[0.0; 4]);
    assert!(all.q1 > 0.01, "four pads with friction are force closure: Q1 = {}", all.q1);
    // Only the metric changes.
    assert_eq!((all.valid, &all.reasons), (fingertips.valid, &fingertips.reasons));
    // Without friction the four pads push along ±x only: no force closure again.
    config.q1.friction = 0.0;
    let frictionless = Validator::new(&object, touching_gripper(), config)
        .unwrap()
        .validate(UPPER, &palm, &[0.0; 4]);
    assert_eq!(frictionless.q1, 0.0);
}

#[test]
fn the_grasp_moved_ten_centimetres_off_fails_every_direction() {
    let (object, palm) = scene();
    // 10 cm off along each axis: no push direction can bring the object back into the hand
    // within the 5 cm threshold.
    let away = Translation3::new(0.10, 0.10, 0.10) * palm;
    let mut config = ValidateConfig::default();
    config.sim.all_directions = true;
    let validator = Validator::new(&object, touching_gripper(), config).unwrap();
    let v = validator.validate(UPPER, &away, &[0.0; 4]);
    assert!(!v.valid);
    assert_eq!(v.gravity.len(), 6);
    for (direction, g) in &v.gravity {
        assert!(!g.ok, "{direction} passed with nothing holding the object: {g:?}");
        assert!(v.reasons.contains(&format!("gravity_{direction}")));
    }
    assert!(v.contact_fingers.is_empty());
    assert_eq!(v.caption, "Grasp the upper of the box object");
}

#[test]
fn by_default_the_gravity_test_stops_at_the_first_failed_direction() {
    let (object, palm) = scene();
    let away = Translation3::new(0.10, 0.10, 0.10) * palm;
    let validator = Validator::new(&object, touching_gripper(), ValidateConfig::default()).unwrap();
    let v = validator.validate(UPPER, &away, &[0.0; 4]);
    assert!(!v.valid);
    // DexGraspBench's order starts with -x: it fails, and nothing after it is simulated.
    assert_eq!(v.gravity.keys().collect::<Vec<_>>(), ["-x"], "{:?}", v.gravity);
    assert!(!v.gravity["-x"].ok);
    assert_eq!(v.reasons, ["gravity_-x"]);
    // A grasp that holds is still simulated in all six directions.
    let held = validator.validate(UPPER, &palm, &[0.0; 4]);
    assert!(held.valid, "{:?}", held.reasons);
    assert_eq!(held.gravity.len(), 6);
}

#[test]
fn the_grasp_pushed_one_centimetre_in_fails_penetration() {
    let (object, palm) = scene();
    // Shift the palm 1 cm along +x: the −x finger goes 1 cm into the box.
    let pushed = Translation3::new(0.01, 0.0, 0.0) * palm;
    let validator = Validator::new(&object, touching_gripper(), ValidateConfig::default()).unwrap();
    let v = validator.validate(UPPER, &pushed, &[0.0; 4]);
    assert!(v.reasons.contains(&REASON_PENETRATION.to_owned()), "{:?}", v.reasons);
    // Exact depth is 10 mm; the pad face is sampled on a grid, so only float error remains.
    assert!((v.pen_mm - 10.0).abs() < 1e-6, "pen = {} mm", v.pen_mm);
    assert!(v.gravity.is_empty(), "the simulation must not run after a cheap check failed");
}

#[test]
fn penetration_depth_matches_the_geometry() {
    let (object, palm) = scene();
    let validator = Validator::new(&object, touching_gripper(), ValidateConfig::default()).unwrap();
    for depth_mm in [0.5, 2.0, 2.9, 3.1, 6.0] {
        let pushed = Translation3::new(depth_mm * 1e-3, 0.0, 0.0) * palm;
        let v = validator.validate(UPPER, &pushed, &[0.0; 4]);
        assert!((v.pen_mm - depth_mm).abs() < 1e-6, "{depth_mm} mm in: pen = {}", v.pen_mm);
        assert_eq!(v.reasons.contains(&REASON_PENETRATION.to_owned()), depth_mm >= 3.0);
    }
}

#[test]
fn a_grasp_of_the_upper_part_checked_against_the_lower_part_fails_alignment() {
    let (object, palm) = scene();
    let validator = Validator::new(&object, touching_gripper(), ValidateConfig::default()).unwrap();
    let v = validator.validate(LOWER, &palm, &[0.0; 4]);
    assert!(v.reasons.contains(&REASON_PART_ALIGNMENT.to_owned()), "{:?}", v.reasons);
    assert!(!v.touches_part, "no finger is closer to the lower part");
    assert!(v.gravity.is_empty());
}

#[test]
fn self_penetration_is_the_exact_pad_overlap() {
    let (object, _, _) = holding_scene();
    let far = Isometry3::translation(1.0, 1.0, 1.0);
    let mut config = ValidateConfig::default();
    config.sim.enabled = false;
    // Parallel pads 2 cm thick whose mid-planes are 2·hinge_x apart overlap by 2 cm − 2·hinge_x.
    for (hinge_x, overlap_mm) in [(0.009, 2.0), (0.008, 4.0), (0.011, 0.0)] {
        let hand = gripper(GripperDims { hinge_x, phalanx: 0.025, radius: 0.01 });
        let validator = Validator::new(&object, hand, config.clone()).unwrap();
        let v = validator.validate(UPPER, &far, &[0.0; 4]);
        assert!((v.spen_mm - overlap_mm).abs() < 1e-3, "hinge {hinge_x}: spen = {}", v.spen_mm);
        assert_eq!(v.reasons.contains(&REASON_SELF_PENETRATION.to_owned()), overlap_mm >= 3.0);
    }
}

#[test]
fn a_fresh_re_simulation_reproduces_the_cloned_world_bit_for_bit() {
    let (object, palm) = scene();
    let validator = Validator::new(&object, touching_gripper(), ValidateConfig::default()).unwrap();
    let v = validator.validate(UPPER, &palm, &[0.0; 4]);
    for (direction, cloned) in &v.gravity {
        let fresh = validator.resimulate(UPPER, &palm, &[0.0; 4], direction).unwrap();
        assert_eq!(fresh.translation_mm.to_bits(), cloned.translation_mm.to_bits(), "{direction}");
        assert_eq!(fresh.rotation_deg.to_bits(), cloned.rotation_deg.to_bits(), "{direction}");
        assert_eq!(fresh.ok, cloned.ok);
    }
}
