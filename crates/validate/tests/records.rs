//! Validating records: reading poses by joint name, errors for bad records, the report, and
//! byte-identical output whatever the thread count.

use std::collections::BTreeMap;

use dexgrasp_format::{GraspRecord, Wrist};
use dexgrasp_validate::fixtures::{holding_scene, SplitBox};
use dexgrasp_validate::HandSpec;
use dexgrasp_validate::{validate_records_with, ValidateConfig, ValidateError, Validator};
use nalgebra::{Isometry3, Translation3};

fn record(palm: &Isometry3<f64>, part: &str) -> GraspRecord {
    let q = palm.rotation.quaternion();
    let t = palm.translation.vector;
    GraspRecord {
        schema: 1,
        object: String::new(),
        part: part.to_owned(),
        style: "pinch".into(),
        seed: 0,
        index: 0,
        hand: "test_gripper".into(),
        object_transform: None,
        wrist: Wrist { translation: [t.x, t.y, t.z], quat_wxyz: [q.w, q.i, q.j, q.k] },
        joints: BTreeMap::from([("thumb_j1".to_owned(), 0.0), ("index_j1".to_owned(), 0.0)]),
        energy: BTreeMap::new(),
        config_hash: String::new(),
        validation: None,
    }
}

fn scene() -> (SplitBox, HandSpec, Vec<GraspRecord>) {
    let (object, hand, palm) = holding_scene();
    let records = vec![
        record(&palm, "upper"),
        record(&(Translation3::new(0.01, 0.0, 0.0) * palm), "upper"),
        record(&(Translation3::new(0.1, 0.1, 0.1) * palm), "upper"),
        record(&palm, "lower"),
    ];
    (object, hand, records)
}

#[test]
fn output_is_byte_identical_for_one_and_two_threads() {
    let (object, hand, records) = scene();
    let validator = Validator::new(&object, hand, ValidateConfig::default()).unwrap();
    let run = |threads: usize| {
        let mut records = records.clone();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let report = pool.install(|| validate_records_with(&validator, &mut records)).unwrap();
        (serde_json::to_string(&records).unwrap(), serde_json::to_string(&report).unwrap())
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn the_report_counts_what_each_record_failed() {
    for all_directions in [false, true] {
        let (object, hand, mut records) = scene();
        let mut config = ValidateConfig::default();
        config.sim.all_directions = all_directions;
        let validator = Validator::new(&object, hand, config).unwrap();
        let report = validate_records_with(&validator, &mut records).unwrap();
        assert!(records.iter().all(|r| r.object == "box" && r.validation.is_some()));
        let valid: Vec<bool> =
            records.iter().map(|r| r.validation.as_ref().unwrap().valid).collect();
        assert_eq!(valid, [true, false, false, false]);

        assert_eq!(report.groups.len(), 2, "upper and lower are separate rows");
        let upper = &report.groups[0];
        assert_eq!((upper.part.as_str(), upper.candidates, upper.valid), ("upper", 3, 1));
        assert!((upper.yield_fraction - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(upper.rejections["penetration"], 1);
        for direction in ["-x", "+x", "-y", "+y", "-z", "+z"] {
            // The grasp 10 cm off fails every direction; without `all_directions` only the
            // first (-x) is simulated and counted. The valid grasp is simulated in all six;
            // the pushed-in one never reaches the simulation.
            let counted = all_directions || direction == "-x";
            let reason = format!("gravity_{direction}");
            assert_eq!(upper.rejections.get(&reason).copied(), counted.then_some(1), "{reason}");
            let simulated = if counted { 2 } else { 1 };
            assert_eq!(
                (upper.directions[direction].passed, upper.directions[direction].simulated),
                (1, simulated),
                "{direction}, all directions {all_directions}"
            );
        }
        assert_eq!(report.groups[1].rejections["part_alignment"], 1);
        assert_eq!(report.total.candidates, 4);
        let table = report.to_string();
        assert!(
            table.lines().count() >= 4 && table.contains("rejections:") && table.contains("upper")
        );
    }
}

#[test]
fn bad_records_are_errors_that_name_the_record() {
    let (object, hand, records) = scene();
    let validator = Validator::new(&object, hand, ValidateConfig::default()).unwrap();

    let mut unknown_part = records.clone();
    unknown_part[1].part = "handle".into();
    match validate_records_with(&validator, &mut unknown_part) {
        Err(ValidateError::UnknownPart { index: 2, part, known }) => {
            assert_eq!(part, "handle");
            assert_eq!(known, "lower, upper");
        }
        other => panic!("expected an unknown-part error, got {other:?}"),
    }

    let mut unknown_joint = records.clone();
    unknown_joint[0].joints.insert("rh_FFJ3".into(), 0.1);
    let err = validate_records_with(&validator, &mut unknown_joint).unwrap_err();
    assert!(err.to_string().contains("unknown joint `rh_FFJ3`"), "{err}");

    let mut bad_quaternion = records;
    bad_quaternion[0].wrist.quat_wxyz = [2.0, 0.0, 0.0, 0.0];
    assert!(matches!(
        validate_records_with(&validator, &mut bad_quaternion),
        Err(ValidateError::BadRecord { index: 1, .. })
    ));
}
