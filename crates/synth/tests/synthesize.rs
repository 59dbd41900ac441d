//! End-to-end synthesis on a bundled example object: determinism across thread counts, shards
//! that add up to the full run, records that carry the contract's fields, and typed errors.

use std::sync::OnceLock;

use dexgrasp_hand::{HandModel, Style};
use dexgrasp_mesh::{examples, prepare, LoadedObject, PrepareConfig, PreparedObject};
use dexgrasp_synth::{candidate_record, synthesize, to_state, SynthConfig, SynthError, SynthSetup};

fn mug() -> &'static PreparedObject {
    static MUG: OnceLock<PreparedObject> = OnceLock::new();
    MUG.get_or_init(|| {
        let loaded = LoadedObject::in_memory("mug", examples::mug());
        // Coarser than production so the suite stays fast on two cores.
        let cfg = PrepareConfig {
            samples_per_part: 512,
            sdf_spacing: 0.004,
            sdf_exact_band: 0.012,
            vhacd_resolution: 16,
            ..PrepareConfig::default()
        };
        prepare(loaded, &cfg).expect("the example mug prepares")
    })
}

fn small_config() -> SynthConfig {
    let mut config = SynthConfig::default();
    config.optim.iterations = 25;
    config
}

fn lines(
    object: &PreparedObject,
    hand: &HandModel,
    part: usize,
    style: Style,
    seed: u64,
    config: &SynthConfig,
    candidates: &[dexgrasp_synth::Candidate],
) -> Vec<String> {
    candidates
        .iter()
        .map(|c| {
            serde_json::to_string(&candidate_record(object, hand, part, style, seed, config, c))
                .unwrap()
        })
        .collect()
}

#[test]
fn output_is_byte_identical_across_thread_counts_and_shards() {
    let object = mug();
    let hand = HandModel::builtin("shadow_right").unwrap();
    let part = object.part_index("handle").unwrap();
    let config = small_config();
    let run = |threads: usize, range: std::ops::Range<u64>| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| synthesize(object, &hand, part, Style::Wrap, range, 42, &config)).unwrap()
    };
    let full = lines(object, &hand, part, Style::Wrap, 42, &config, &run(1, 0..6));
    let parallel = lines(object, &hand, part, Style::Wrap, 42, &config, &run(2, 0..6));
    assert_eq!(full, parallel, "thread count changed the output");
    let mut shards = lines(object, &hand, part, Style::Wrap, 42, &config, &run(2, 0..2));
    shards.extend(lines(object, &hand, part, Style::Wrap, 42, &config, &run(1, 2..6)));
    assert_eq!(full, shards, "the union of shards differs from the full run");
    let other_seed = lines(object, &hand, part, Style::Wrap, 43, &config, &run(2, 0..6));
    assert_ne!(full, other_seed);
}

#[test]
fn records_carry_the_contract_fields() {
    let object = mug();
    let hand = HandModel::builtin("shadow_right").unwrap();
    let part = object.part_index("handle").unwrap();
    let config = small_config();
    let candidates = synthesize(object, &hand, part, Style::Pinch, 3..5, 7, &config).unwrap();
    assert_eq!(candidates.iter().map(|c| c.index).collect::<Vec<_>>(), [3, 4]);
    let record = candidate_record(object, &hand, part, Style::Pinch, 7, &config, &candidates[1]);
    let json = serde_json::to_value(&record).unwrap();
    assert_eq!(json["schema"], 1);
    assert_eq!(json["object"], "mug");
    assert_eq!(json["part"], "handle");
    assert_eq!(json["style"], "pinch");
    assert_eq!(json["seed"], 7);
    assert_eq!(json["index"], 4);
    assert_eq!(json["hand"], "shadow_right");
    assert_eq!(json["joints"].as_object().unwrap().len(), 22);
    assert_eq!(json["config_hash"], config.config_hash());
    for key in ["total", "fc", "bar", "dis", "pen", "spen", "limit", "dir"] {
        assert!(json["energy"][key].is_f64(), "energy.{key}");
    }
    let q = record.wrist.quat_wxyz;
    let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    assert!((norm - 1.0).abs() < 1e-9 && q[0] >= 0.0);
    assert_eq!(record.object_transform.unwrap().scale, object.transform.scale);
}

#[test]
fn optimisation_lowers_the_energy_of_the_initial_poses() {
    let object = mug();
    let hand = HandModel::builtin("shadow_right").unwrap();
    let part = object.part_index("handle").unwrap();
    let config = small_config();
    let setup = SynthSetup::new(object, &hand, part, Style::Wrap, &config).unwrap();
    let mut lowered = 0;
    for index in 0..6 {
        let (start, anchor) = setup.start(1, index);
        let mut problem = setup.problem_for(anchor).unwrap();
        let before = problem.terms(&to_state(&start), true, None).total;
        let after = setup.run_one(1, index).unwrap().energy.total;
        lowered += usize::from(after < before);
    }
    assert!(lowered >= 5, "only {lowered} of 6 candidates improved on their initial pose");
}

/// A candidate's recorded energy is its recorded pose's, as a fresh problem evaluates it: what
/// the optimisation remembered (the force QP's warm start, the culls' last distances) does not
/// leak into the record.
#[test]
fn a_candidates_energy_is_its_poses_energy() {
    let object = mug();
    let hand = HandModel::builtin("shadow_right").unwrap();
    let part = object.part_index("body").unwrap();
    // The default budget: the warm start's rounding has hundreds of solves to drift over.
    let config = SynthConfig::default();
    let setup = SynthSetup::new(object, &hand, part, Style::Wrap, &config).unwrap();
    for index in 0..24 {
        let candidate = setup.run_one(0, index).unwrap();
        let (_, anchor) = setup.start(0, index);
        let mut problem = setup.problem_for(anchor).unwrap();
        let again = problem.terms(&to_state(&candidate.pose), true, None);
        assert_eq!(again, candidate.energy, "candidate {index}");
    }
}

#[test]
fn bad_inputs_give_typed_errors() {
    let object = mug();
    let hand = HandModel::builtin("shadow_right").unwrap();
    let err = synthesize(object, &hand, 99, Style::Wrap, 0..1, 0, &small_config()).unwrap_err();
    assert!(matches!(err, SynthError::UnknownPart { index: 99, .. }), "{err}");
    let mut bad = small_config();
    bad.optim.beta1 = 1.5;
    let err = synthesize(object, &hand, 0, Style::Wrap, 0..1, 0, &bad).unwrap_err();
    assert!(matches!(err, SynthError::InvalidConfig(_)), "{err}");
    assert!(synthesize(object, &hand, 0, Style::Wrap, 5..5, 0, &small_config())
        .unwrap()
        .is_empty());
}

/// `init.joints` replaces the canonical value of the joints it names (every initial pose starts
/// there when the joints are not jittered), and an unknown joint or a value outside the limits
/// is refused with the name.
#[test]
fn init_joints_replace_the_canonical_configuration_and_bad_ones_are_refused() {
    let object = mug();
    let hand = HandModel::builtin("shadow_right").unwrap();
    let part = object.part_index("body").unwrap();
    let mut config = small_config();
    config.init.joint_jitter = 0.0;
    let thumb = hand.joint_index("rh_THJ4").unwrap();
    let default_start = SynthSetup::new(object, &hand, part, Style::Wrap, &config)
        .unwrap()
        .initial_pose(3, 0)
        .joints;
    assert_eq!(default_start, hand.canonical_joints(Style::Wrap));
    config.init.joints.insert("rh_THJ4".into(), 0.4);
    let setup = SynthSetup::new(object, &hand, part, Style::Wrap, &config).unwrap();
    for index in 0..4 {
        let joints = setup.initial_pose(3, index).joints;
        assert_eq!(joints[thumb], 0.4, "pose {index}");
        let others_unchanged =
            (0..joints.len()).filter(|&j| j != thumb).all(|j| joints[j] == default_start[j]);
        assert!(others_unchanged, "pose {index}: only the named joint changes");
    }

    for (name, value, says) in
        [("rh_THJ9", 0.1, "rh_THJ9"), ("rh_THJ4", 2.0, "outside the joint's limits")]
    {
        let mut bad = small_config();
        bad.init.joints.insert(name.into(), value);
        let err = synthesize(object, &hand, part, Style::Wrap, 0..1, 0, &bad).unwrap_err();
        assert!(
            matches!(&err, SynthError::InvalidConfig(m) if m.contains(says)),
            "{name} = {value}: {err}"
        );
    }
}

/// Initial poses placed by the palm (parts thinner than `init.pad_thickness`) start from the
/// hand's thin-part configuration, those placed by the pads from the canonical one, and
/// `init.joints` replaces a joint in both.
#[test]
fn palm_anchored_starts_take_the_thin_part_configuration() {
    let object = mug();
    let hand = HandModel::builtin("shadow_right").unwrap();
    let part = object.part_index("body").unwrap();
    let (canonical, thin) =
        (hand.canonical_joints(Style::Pinch), hand.canonical_joints_thin(Style::Pinch));
    assert_ne!(canonical, thin, "the built-in hand has a thin-part pinch");
    let start = |pad_thickness: f64, joints: &[(&str, f64)]| {
        let mut config = small_config();
        config.init.joint_jitter = 0.0;
        config.init.pad_thickness = pad_thickness;
        config.init.joints = joints.iter().map(|&(n, v)| (n.to_string(), v)).collect();
        SynthSetup::new(object, &hand, part, Style::Pinch, &config).unwrap().initial_pose(1, 2)
    };
    // A width no part reaches puts every start on the palm; 0 puts every start on the pads.
    assert_eq!(start(10.0, &[]).joints, thin);
    assert_eq!(start(0.0, &[]).joints, canonical);
    let little = hand.joint_index("rh_LFJ3").unwrap();
    for pad_thickness in [0.0, 10.0] {
        let joints = start(pad_thickness, &[("rh_LFJ3", 0.9)]).joints;
        assert_eq!(joints[little], 0.9, "pad_thickness {pad_thickness}");
    }
}

/// Measured: 6 of 32 touch the handle facing away, 18 from anywhere on the body.
#[test]
fn mug_body_wraps_keep_off_the_handle_when_they_start_facing_away_from_it() {
    let mug = mug();
    let hand = HandModel::builtin("shadow_right").unwrap();
    let body = mug.part_index("body").expect("the mug has a body");
    let touching = |config: &SynthConfig| {
        let candidates = synthesize(mug, &hand, body, Style::Wrap, 0..32, 3, config).unwrap();
        candidates
            .iter()
            .filter(|c| {
                dexgrasp_synth::quality::assess(mug, &hand, body, Style::Wrap, &c.pose)
                    .touches_other_part
            })
            .count()
    };
    let facing_away = touching(&SynthConfig::default());
    let mut anywhere = SynthConfig::default();
    anywhere.init.away_from_other_parts_cos = 1.0;
    let anywhere = touching(&anywhere);
    assert!(
        anywhere >= 8 && 2 * facing_away < anywhere,
        "{facing_away} of 32 touch the handle facing away, {anywhere} from anywhere"
    );
}

#[test]
fn grasp_points_clear_of_other_parts_are_those_far_from_every_other_part() {
    let mug = mug();
    let body = mug.part_index("body").expect("the mug has a body");
    let handle = mug.part_index("handle").expect("the mug has a handle");
    let samples: Vec<_> = mug.samples_of_part(body).map(|s| (s.point, s.normal)).collect();
    // Independent of the exact surface query: the distance to the handle's own surface samples,
    // which is never below the distance to its surface and above it by at most their spacing.
    let handle_points: Vec<_> = mug.samples_of_part(handle).map(|s| s.point).collect();
    let to_handle = |p: &nalgebra::Point3<f64>| {
        handle_points.iter().map(|q| (q - p).norm()).fold(f64::INFINITY, f64::min)
    };
    let clearance = 0.03;
    let clear = dexgrasp_synth::init::clear_of_other_parts(mug, body, &samples, clearance);
    assert_eq!(clear.len(), samples.len());
    let kept = clear.iter().filter(|&&c| c).count();
    assert!(kept > 0 && kept < samples.len(), "{kept} of {} kept", samples.len());
    for ((point, _), &is_clear) in samples.iter().zip(&clear) {
        let d = to_handle(point);
        if is_clear {
            assert!(d >= clearance, "a kept grasp point lies {d} m from the handle's samples");
        } else {
            assert!(d < clearance + 0.015, "a dropped grasp point lies {d} m from the handle");
        }
    }
    let off = dexgrasp_synth::init::clear_of_other_parts(mug, body, &samples, 0.0);
    assert!(off.iter().all(|&c| c), "clearance 0 keeps every grasp point");
}
