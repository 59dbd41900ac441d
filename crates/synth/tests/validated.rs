//! Synthesis followed by physical validation on the bundled examples: a grasp the validator
//! accepts holds the object when its gravity test is run again from scratch (a new world, closing
//! from the pregrasp, then each push), not from the validator's clone of the closed world.

use dexgrasp_format::{GraspRecord, GravityResult};
use dexgrasp_hand::{HandModel, Style};
use dexgrasp_mesh::{examples, prepare, LoadedObject, PrepareConfig};
use dexgrasp_synth::quality::assess;
use dexgrasp_synth::{candidate_record, synthesize, SynthConfig};
use dexgrasp_validate::{
    record_pose, sim::DIRECTIONS, validate_records_with, HandSpec, ValidateConfig, Validator,
};

/// The built-in hand, the prepared example `name` and the index of its part `part_name`.
fn example_part(
    name: &str,
    mesh: dexgrasp_mesh::RawMesh,
    part_name: &str,
) -> (HandModel, dexgrasp_mesh::PreparedObject, usize) {
    let hand = HandModel::builtin("shadow_right").expect("built-in hand");
    let loaded = LoadedObject::in_memory(name, mesh);
    let object = prepare(loaded, &PrepareConfig::default()).expect("the example prepares");
    let part = object.part_index(part_name).expect("the example has the part");
    (hand, object, part)
}

/// The default `style` candidates `indices` (seed 0) on `part`, as records.
fn candidate_records(
    hand: &HandModel,
    object: &dexgrasp_mesh::PreparedObject,
    part: usize,
    style: Style,
    indices: std::ops::Range<u64>,
) -> Vec<GraspRecord> {
    let config = SynthConfig::default();
    let candidates = synthesize(object, hand, part, style, indices, 0, &config).expect("synthesis");
    candidates.iter().map(|c| candidate_record(object, hand, part, style, 0, &config, c)).collect()
}

/// A copy of `records` validated on `object` with `config`.
fn validated_copy(
    object: &dexgrasp_mesh::PreparedObject,
    hand: &HandModel,
    records: &[GraspRecord],
    config: ValidateConfig,
) -> Vec<GraspRecord> {
    let spec = HandSpec::from_model(hand).expect("hand spec");
    let validator = Validator::new(object, spec, config).expect("validator");
    let mut records = records.to_vec();
    validate_records_with(&validator, &mut records).expect("validation");
    records
}

/// Synthesizes the default `style` grasps `indices` (seed 0) on `part` of the example `name`, validates
/// them with the default configuration, and re-simulates the first accepted one from scratch in
/// every direction with `resim` (the default configuration, or a variant of its simulation):
/// returns the recorded and the fresh results per direction.
fn accepted_resimulated(
    name: &str,
    mesh: dexgrasp_mesh::RawMesh,
    part_name: &str,
    style: Style,
    indices: std::ops::Range<u64>,
    resim: &ValidateConfig,
) -> Vec<(&'static str, GravityResult, GravityResult)> {
    let (hand, object, part) = example_part(name, mesh, part_name);
    let mut records = candidate_records(&hand, &object, part, style, indices);
    let spec = HandSpec::from_model(&hand).expect("hand spec");
    let validator =
        Validator::new(&object, spec.clone(), ValidateConfig::default()).expect("validator");
    validate_records_with(&validator, &mut records).expect("validation");
    let accepted = records
        .iter()
        .find(|r| r.validation.as_ref().is_some_and(|v| v.valid))
        .unwrap_or_else(|| panic!("no accepted {name} {part_name} {style}"));
    let recorded = &accepted.validation.as_ref().expect("validated").gravity;
    let resimulator = Validator::new(&object, spec, resim.clone()).expect("validator");
    let (palm, joints) = record_pose(resimulator.hand(), accepted).expect("pose");
    DIRECTIONS
        .iter()
        .map(|(direction, _)| {
            let fresh = resimulator
                .resimulate(part, &palm, &joints, direction)
                .expect("the simulation is enabled and the direction known");
            let recorded = *recorded.get(*direction).expect("every direction recorded");
            (*direction, recorded, fresh)
        })
        .collect()
}

fn assert_holds(direction: &str, fresh: &GravityResult) {
    assert!(
        fresh.ok && fresh.translation_mm < 50.0 && fresh.rotation_deg < 15.0,
        "{direction}: {fresh:?}"
    );
}

#[test]
fn an_accepted_hammer_handle_wrap_holds_in_all_six_directions_from_a_fresh_start() {
    // 8 of the first 32 default wraps are accepted (measured with the tune example).
    let results = accepted_resimulated(
        "hammer",
        examples::hammer(),
        "handle",
        Style::Wrap,
        0..32,
        &ValidateConfig::default(),
    );
    for (direction, recorded, fresh) in results {
        assert_holds(direction, &fresh);
        assert_eq!(fresh, recorded, "{direction}: fresh vs recorded");
    }
}

#[test]
fn an_accepted_mug_body_wrap_holds_for_the_full_push_in_all_six_directions_from_a_fresh_start() {
    // 5 of the first 8 default mug-body wraps are accepted (indices 2–6, measured with
    // `TUNE_CONTACTS=8 cargo run -p dexgrasp-synth --example tune -- mug body wrap 8`); this
    // takes the first. It is re-simulated with every push run for its whole 2 s (no settled
    // stop), the protocol's own check.
    let mut full = ValidateConfig::default();
    full.sim.settle_checks = 0;
    full.sim.all_directions = true;
    let results = accepted_resimulated("mug", examples::mug(), "body", Style::Wrap, 0..8, &full);
    for (direction, recorded, fresh) in results {
        assert_holds(direction, &fresh);
        assert!(recorded.ok, "{direction}: {recorded:?}");
    }
}

#[test]
fn an_accepted_bottle_body_pinch_holds_for_the_full_push_in_all_six_directions_from_a_fresh_start()
{
    // Both of the default bottle-body pinches 14 and 15 are accepted (measured with
    // `TUNE_CONTACTS=16 cargo run -p dexgrasp-synth --example tune -- bottle body pinch 16`);
    // this takes 14 (thumb and middle finger, moved at most 7 mm and 8°), re-simulated with
    // every push run for its whole 2 s.
    let mut full = ValidateConfig::default();
    full.sim.settle_checks = 0;
    full.sim.all_directions = true;
    let results =
        accepted_resimulated("bottle", examples::bottle(), "body", Style::Pinch, 14..16, &full);
    for (direction, recorded, fresh) in results {
        assert_holds(direction, &fresh);
        assert!(recorded.ok, "{direction}: {recorded:?}");
    }
}

/// One example part and grasp style with the built-in hand, for counting how many of the first
/// 16 grasps (seed 0) pass the quick check under a configuration.
struct QuickCheck {
    hand: HandModel,
    object: dexgrasp_mesh::PreparedObject,
    part: usize,
    style: Style,
}

impl QuickCheck {
    fn new(name: &str, mesh: dexgrasp_mesh::RawMesh, part_name: &str, style: Style) -> Self {
        let (hand, object, part) = example_part(name, mesh, part_name);
        Self { hand, object, part, style }
    }

    /// How many of the first 16 `config` grasps pass the quick check.
    fn passing(&self, config: &SynthConfig) -> usize {
        let (hand, object, part, style) = (&self.hand, &self.object, self.part, self.style);
        let candidates =
            synthesize(object, hand, part, style, 0..16, 0, config).expect("synthesis");
        candidates.iter().filter(|c| assess(object, hand, part, style, &c.pose).passes()).count()
    }
}

/// `config` with every pinch starting from the canonical pinch's fully opposed thumb, on thin
/// parts too (`init.joints` replaces the thin-part configuration's `rh_THJ4`).
fn with_opposed_thumb(hand: &HandModel, mut config: SynthConfig) -> SynthConfig {
    let thumb = hand.joint_index("rh_THJ4").expect("the thumb's rotation joint");
    config.init.joints.insert("rh_THJ4".into(), hand.canonical_joints(Style::Pinch)[thumb]);
    config
}

/// On a part wider than `init.pad_thickness` the initial poses start with the part between the
/// thumb and the fingers: the pinches' thumbs reach the bottle body, where with the palm placed
/// in front of it they start with the bottle behind the thumb's nail and few reach it (on 96
/// default pinches: quick quality 96 against 9, 23 valid against 0; on these 16, 16 against 1).
/// The palm placement is taken with the canonical pinch's fully opposed thumb: from the hand's
/// thin-part configuration, which palm-anchored starts take, 92 of 96 pass the quick check but
/// only 6 are valid, against 96 and 68 from the pads.
#[test]
fn pad_anchored_pinches_bring_the_thumb_to_a_thick_part() {
    let check = QuickCheck::new("bottle", examples::bottle(), "body", Style::Pinch);
    let pads = check.passing(&SynthConfig::default());
    let mut palm_config = SynthConfig::default();
    palm_config.init.pad_thickness = 10.0;
    let palm = check.passing(&with_opposed_thumb(&check.hand, palm_config));
    assert!(pads >= 12, "{pads} of 16 pad-anchored pinches pass the quick check");
    assert!(palm <= 6, "{palm} of 16 palm-anchored pinches pass the quick check");
}

/// A hammer handle is thinner than `init.pad_thickness`, so its pinches start with the palm in
/// front of it and from the hand's thin-part configuration, whose thumb is half opposed: the
/// thumbs reach the handle. Started fully opposed (the canonical pinch's thumb, set through
/// `init.joints`) they end pressed against the palm or the index finger instead (on 96 default
/// pinches: quick quality 64 against 3, 45 valid against 13; on these 16, 10 against 1).
#[test]
fn thin_part_pinches_bring_the_thumb_to_a_hammer_handle() {
    let check = QuickCheck::new("hammer", examples::hammer(), "handle", Style::Pinch);
    let thin = check.passing(&SynthConfig::default());
    let opposed = check.passing(&with_opposed_thumb(&check.hand, SynthConfig::default()));
    assert!(thin >= 7, "{thin} of 16 thin-part pinches pass the quick check");
    assert!(opposed <= 3, "{opposed} of 16 opposed-thumb pinches pass the quick check");
}

/// Wraps round a hammer handle start with the handle across the palm from the heel of its
/// little-finger side towards the index knuckle (`init.shaft_tilt`), and their fingers may lie
/// against one another as the links do (`energy.spen_allowance`): every fingertip reaches the
/// handle. With the handle along the palm's thumb–little axis the thumb stops beyond the
/// handle's far side, and with the collision spheres kept apart the little finger stops against
/// the ring finger (on 96 wraps: the quick check passes 58 with both, 22 untilted, 0 with the
/// spheres apart; 54, 47 and 31 valid; on these 16: 9, 4 and 0).
#[test]
fn tilted_wraps_bring_every_fingertip_to_a_hammer_handle() {
    let check = QuickCheck::new("hammer", examples::hammer(), "handle", Style::Wrap);
    let tilted = check.passing(&SynthConfig::default());
    let mut straight = SynthConfig::default();
    straight.init.shaft_tilt = 0.0;
    let mut apart = SynthConfig::default();
    apart.energy.spen_allowance = 0.0;
    let (straight, apart) = (check.passing(&straight), check.passing(&apart));
    assert!(tilted >= 7, "{tilted} of 16 default wraps pass the quick check");
    assert!(straight <= 5, "{straight} of 16 untilted wraps pass the quick check");
    assert!(apart <= 1, "{apart} of 16 wraps with the spheres apart pass the quick check");
}

/// The default solver budget (8 substeps × 4 PGS iterations) is strict, not lenient: rapier's
/// joint and contact impulses have not converged at that budget, so the fingers press less than
/// their servos ask and some grasps that hold are rejected, but every grasp it accepts is also
/// accepted with four times the iterations (near convergence: `docs/validation.md`, "Solver
/// budget"). Measured on 96 default hammer-handle wraps (`TUNE_CONTACTS=96 cargo run -p
/// dexgrasp-synth --example tune -- hammer handle wrap 96`, and with
/// `TUNE_VALIDATE='{"sim":{"solver_iterations":32}}'`): 54 accepted at 8 substeps, 73 at 32, none
/// accepted at 8 and rejected at 32 (before the tilted wraps: 47, 55 at 32; before grasp points
/// kept clear of the head: 32, 40 at 48;
/// with the links at 1000 kg/m³: 20, 35 at 32, 36 at 48 and 96, and again none accepted at 8
/// and rejected with more iterations).
#[test]
fn the_default_solver_budget_accepts_only_grasps_a_converged_simulation_accepts() {
    let (hand, object, part) = example_part("hammer", examples::hammer(), "handle");
    let records = candidate_records(&hand, &object, part, Style::Wrap, 0..24);
    let verdicts = |validate: ValidateConfig| -> Vec<bool> {
        let records = validated_copy(&object, &hand, &records, validate);
        records.iter().map(|r| r.validation.as_ref().expect("validated").valid).collect()
    };
    let default = verdicts(ValidateConfig::default());
    let mut converged = ValidateConfig::default();
    converged.sim.solver_iterations *= 4;
    let converged = verdicts(converged);
    assert!(default.iter().any(|&v| v), "no default-accepted wrap among the first 24");
    for (i, (d, c)) in default.iter().zip(&converged).enumerate() {
        assert!(
            !d || *c,
            "wrap {i} is accepted at the default budget but not at 4× the iterations"
        );
    }
}

/// The settled stop is an approximation that must not accept what the full protocol rejects:
/// every grasp the default configuration accepts among the first 16 bottle-body pinches also
/// passes with every push simulated for its whole 2 s. The bottle's pinches are where the near
/// band (`sim.settle_near_checks`) matters most (their closing turns the bottle by 9–14°), and
/// the test checks that some accepted push ends in it. Measured: 9 of the 16 accepted either
/// way (`docs/validation.md`, "Speed").
#[test]
fn the_settled_stop_accepts_only_grasps_the_full_pushes_accept() {
    let (hand, object, part) = example_part("bottle", examples::bottle(), "body");
    let records = candidate_records(&hand, &object, part, Style::Pinch, 0..16);
    let default = validated_copy(&object, &hand, &records, ValidateConfig::default());
    let mut full = ValidateConfig::default();
    full.sim.settle_checks = 0;
    let full = validated_copy(&object, &hand, &records, full);
    let sim = ValidateConfig::default().sim;
    let (low, high) = (sim.settle_margin, sim.settle_near_margin);
    let mut in_band = 0;
    let mut accepted = 0;
    for (i, (d, f)) in default.iter().zip(&full).enumerate() {
        let (d, f) =
            (d.validation.as_ref().expect("validated"), f.validation.as_ref().expect("validated"));
        if !d.valid {
            continue;
        }
        accepted += 1;
        assert!(
            f.valid,
            "pinch {i} is accepted with the settled stop but not with full pushes: {:?}",
            f.reasons
        );
        in_band += d
            .gravity
            .values()
            .filter(|g| {
                let t = g.translation_mm / sim.max_translation_mm;
                let r = g.rotation_deg / sim.max_rotation_deg;
                let worst = t.max(r);
                worst >= low && worst < high
            })
            .count();
    }
    assert!(accepted >= 4, "only {accepted} of 16 bottle-body pinches accepted");
    assert!(in_band > 0, "no accepted push ends in the near band");
}
