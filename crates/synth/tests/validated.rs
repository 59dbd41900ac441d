//! Synthesis followed by physical validation on a bundled example: a grasp the validator accepts
//! holds the object when its gravity test is run again from scratch (a new world, closing from
//! the pregrasp, then each push), not from the validator's clone of the closed world.

use dexgrasp_format::GraspRecord;
use dexgrasp_hand::{HandModel, Style};
use dexgrasp_mesh::{examples, prepare, LoadedObject, PrepareConfig};
use dexgrasp_synth::{candidate_record, synthesize, SynthConfig};
use dexgrasp_validate::{
    record_pose, sim::DIRECTIONS, validate_records_with, HandSpec, ValidateConfig, Validator,
};

#[test]
fn an_accepted_hammer_handle_wrap_holds_in_all_six_directions_from_a_fresh_start() {
    let hand = HandModel::builtin("shadow_right").expect("built-in hand");
    let loaded = LoadedObject::in_memory("hammer", examples::hammer());
    let object = prepare(loaded, &PrepareConfig::default()).expect("the example hammer prepares");
    let part = object.part_index("handle").expect("the hammer has a handle");
    let config = SynthConfig::default();
    let candidates =
        synthesize(&object, &hand, part, Style::Wrap, 0..32, 0, &config).expect("synthesis");
    let mut records: Vec<GraspRecord> = candidates
        .iter()
        .map(|c| candidate_record(&object, &hand, part, Style::Wrap, 0, &config, c))
        .collect();
    let validate_config = ValidateConfig::default();
    let spec = HandSpec::from_model(&hand).expect("hand spec");
    let validator = Validator::new(&object, spec, validate_config).expect("validator");
    validate_records_with(&validator, &mut records).expect("validation");
    let accepted = records
        .iter()
        .find(|r| r.validation.as_ref().is_some_and(|v| v.valid))
        .expect("at least one of 32 default hammer-handle wraps is accepted (5 of 32 measured)");
    let recorded = &accepted.validation.as_ref().expect("validated").gravity;
    let (palm, joints) = record_pose(validator.hand(), accepted).expect("pose");
    for (direction, _) in DIRECTIONS {
        let fresh = validator
            .resimulate(part, &palm, &joints, direction)
            .expect("the simulation is enabled and the direction known");
        assert!(
            fresh.ok && fresh.translation_mm < 50.0 && fresh.rotation_deg < 15.0,
            "{direction}: {fresh:?}"
        );
        assert_eq!(Some(&fresh), recorded.get(direction), "{direction}: fresh vs recorded");
    }
}
