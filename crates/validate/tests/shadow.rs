//! The Shadow Hand on the bundled example mug: the adapters build, the hand at rest does not
//! count as self-penetrating, and a hand far from the mug holds nothing.

use std::path::PathBuf;

use dexgrasp_hand::{HandModel, Style};
use dexgrasp_mesh::{load_object, prepare, LoadOptions, PrepareConfig};
use dexgrasp_validate::{
    HandSpec, ValidateConfig, Validator, MAX_PALM_DISTANCE, REASON_INVALID_POSE,
};
use nalgebra::Isometry3;

fn mug() -> dexgrasp_mesh::PreparedObject {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/objects/mug");
    let path = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "json" || x == "toml" || x == "obj"))
        .expect("the example mug is bundled");
    prepare(load_object(&path, &LoadOptions::default()).unwrap(), &PrepareConfig::default())
        .unwrap()
}

#[test]
fn the_shadow_hand_far_from_the_mug_holds_nothing() {
    let object = mug();
    let model = HandModel::builtin("shadow_right").unwrap();
    let hand = HandSpec::from_model(&model).unwrap();
    assert_eq!(hand.joint_names.len(), 22);
    let mut config = ValidateConfig::default();
    config.sim.all_directions = true;
    let validator = Validator::new(&object, hand, config).unwrap();
    let part = object.part_index("handle").unwrap_or(0);
    let far = Isometry3::translation(0.5, 0.5, 0.5);
    let v = validator.validate(part, &far, model.canonical_joints(Style::Wrap));
    assert_eq!(v.pen_mm, 0.0);
    assert!(v.spen_mm < 3.0, "the canonical wrap pose self-penetrates by {} mm", v.spen_mm);
    assert!(v.contact_fingers.is_empty() && !v.touches_part);
    assert_eq!(v.gravity.len(), 6);
    assert!(v.gravity.values().all(|g| !g.ok), "{:?}", v.gravity);
    assert!(!v.valid);
}

#[test]
fn a_palm_astronomically_far_away_is_an_invalid_pose_not_a_contact_or_a_panic() {
    let object = mug();
    let model = HandModel::builtin("shadow_right").unwrap();
    let hand = HandSpec::from_model(&model).unwrap();
    let validator = Validator::new(&object, hand, ValidateConfig::default()).unwrap();
    let part = object.part_index("handle").unwrap_or(0);
    let joints = model.canonical_joints(Style::Wrap);
    // At 10^20 m the links' millimetre offsets round away (they reported penetration and
    // self-penetration); at 10^308 the distance queries overflowed and panicked.
    for distance in [1e20, 1e308, f64::MAX] {
        let palm = Isometry3::translation(distance, 0.0, 0.0);
        let v = validator.validate(part, &palm, joints);
        assert!(!v.valid);
        assert_eq!(v.reasons, [REASON_INVALID_POSE], "at {distance:e} m");
    }
    // Up to the bound the pose is judged: far from the mug, it holds nothing.
    let palm = Isometry3::translation(MAX_PALM_DISTANCE * 0.999, 0.0, 0.0);
    let v = validator.validate(part, &palm, joints);
    assert_eq!(v.pen_mm, 0.0);
    assert!(!v.reasons.iter().any(|r| r == REASON_INVALID_POSE), "{:?}", v.reasons);
}
