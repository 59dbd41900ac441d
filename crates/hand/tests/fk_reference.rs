//! Forward kinematics against the reference: MuJoCo 4.0.1 forward kinematics of Menagerie's
//! `right_hand.xml`. A few golden cases are transcribed below so the check never depends on the
//! reference files alone; the full golden file is replayed when it is present.

// Figures are transcribed exactly as the reference writes them (e.g. 0.7854, 0.707107), not as
// the nearby std constants.
#![allow(clippy::approx_constant)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use dexgrasp_hand::{Finger, HandModel, HandPose, Kinematics};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// Position tolerance for every body origin and fingertip (m): 0.1 mm.
const POS_TOL: f64 = 1e-4;
/// Orientation tolerance (rad).
const ROT_TOL: f64 = 1e-4;

fn hand() -> HandModel {
    HandModel::builtin("shadow_right").expect("built-in hand loads")
}

fn quat(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

fn palm(t: [f64; 3], q: [f64; 4]) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(Vector3::from(t)), quat(q))
}

fn pose_from(hand: &HandModel, joints: &[(&str, f64)], palm_in_world: Isometry3<f64>) -> HandPose {
    let named: BTreeMap<String, f64> = joints.iter().map(|(n, v)| (n.to_string(), *v)).collect();
    let named = hand.joints_from_named(&named).expect("reference joint names are known");
    HandPose::new(palm_in_world, named.joints)
}

/// Checks one body against a reference position and orientation; returns the position error.
fn check_body(
    hand: &HandModel,
    kin: &Kinematics,
    case: &str,
    body: &str,
    pos: [f64; 3],
    q: [f64; 4],
) -> f64 {
    let link = hand.link_index(body).unwrap_or_else(|| panic!("{case}: model lacks body {body}"));
    let got = kin.link_in_world[link];
    let err = (got.translation.vector - Vector3::from(pos)).norm();
    assert!(err < POS_TOL, "{case}: {body} origin off by {:.4} mm", err * 1e3);
    let angle = got.rotation.angle_to(&quat(q));
    assert!(angle < ROT_TOL, "{case}: {body} orientation off by {angle:.2e} rad");
    err
}

fn check_tip(hand: &HandModel, kin: &Kinematics, case: &str, finger: Finger, tip: [f64; 3]) -> f64 {
    let (link, point) = hand.fingertip(finger);
    let err = (kin.point_in_world(link, &point).coords - Vector3::from(tip)).norm();
    assert!(err < POS_TOL, "{case}: {finger} tip off by {:.4} mm", err * 1e3);
    err
}

const RANDOM_0_JOINTS: [(&str, f64); 22] = [
    ("rh_FFJ4", 0.111791),
    ("rh_FFJ3", 1.033572),
    ("rh_FFJ2", 1.004618),
    ("rh_FFJ1", 1.414432),
    ("rh_MFJ4", 0.269114),
    ("rh_MFJ3", 0.533426),
    ("rh_MFJ2", 0.214427),
    ("rh_MFJ1", 1.359762),
    ("rh_RFJ4", 0.002874),
    ("rh_RFJ3", 1.226557),
    ("rh_RFJ2", 0.448414),
    ("rh_RFJ1", 1.400868),
    ("rh_LFJ5", 0.34007),
    ("rh_LFJ4", -0.141672),
    ("rh_LFJ3", 0.06887),
    ("rh_LFJ2", 0.523447),
    ("rh_LFJ1", 0.679874),
    ("rh_THJ5", 0.386732),
    ("rh_THJ4", 1.098947),
    ("rh_THJ3", -0.141055),
    ("rh_THJ2", 0.685493),
    ("rh_THJ1", -0.080523),
];

/// Golden case `random_0` (transcribed): a random in-range configuration, palm rotated and
/// translated.
#[test]
fn transcribed_random_case_matches_reference() {
    let hand = hand();
    let palm_in_world = palm(
        [-0.137971, 0.444123, -0.418049],
        [-0.46920357, -0.122272885, 0.035899426, -0.873847002],
    );
    let kin = hand.forward_kinematics(&pose_from(&hand, &RANDOM_0_JOINTS, palm_in_world));
    let case = "random_0";
    for (body, pos, q) in [
        (
            "rh_ffdistal",
            [-0.085013552, 0.484866309, -0.310154769],
            [0.241088309, -0.43436534, -0.864816378, 0.072772329],
        ),
        (
            "rh_rfmiddle",
            [-0.077223919, 0.439277988, -0.316354329],
            [-0.224176579, -0.429639307, -0.625788012, -0.6111827],
        ),
        (
            "rh_lfknuckle",
            [-0.095646137, 0.410668078, -0.343937958],
            [-0.330914652, -0.226475729, -0.009085718, -0.916035855],
        ),
        (
            "rh_lfdistal",
            [-0.057749532, 0.415238825, -0.287887235],
            [-0.131654853, -0.378764785, -0.551488194, -0.73148138],
        ),
        (
            "rh_thmiddle",
            [-0.115536069, 0.487618007, -0.362317344],
            [-0.757240401, -0.265288054, -0.193152559, -0.564713479],
        ),
        (
            "rh_thdistal",
            [-0.096587291, 0.481742104, -0.337209227],
            [-0.936058119, -0.013341386, -0.329383369, 0.122978867],
        ),
    ] {
        check_body(&hand, &kin, case, body, pos, q);
    }
    for (finger, tip) in [
        (Finger::Index, [-0.100388523, 0.487542009, -0.33811071]),
        (Finger::Middle, [-0.057322525, 0.457280488, -0.287761219]),
        (Finger::Ring, [-0.061038756, 0.460353462, -0.351206453]),
        (Finger::Little, [-0.035359102, 0.437877171, -0.284531989]),
        (Finger::Thumb, [-0.075121988, 0.478032831, -0.30981927]),
    ] {
        check_tip(&hand, &kin, case, finger, tip);
    }
}

/// Golden case `mid_range_translated` (transcribed): every joint at mid range, palm translated.
#[test]
fn transcribed_mid_range_case_matches_reference() {
    let hand = hand();
    let mut joints = Vec::new();
    for f in ["FF", "MF", "RF", "LF"] {
        joints.push((format!("rh_{f}J4"), 0.0));
        joints.push((format!("rh_{f}J3"), 0.6545004999999999));
        joints.push((format!("rh_{f}J2"), 0.7854));
        joints.push((format!("rh_{f}J1"), 0.7854));
    }
    joints.push(("rh_LFJ5".into(), 0.392699));
    joints.push(("rh_THJ4".into(), 0.610865));
    joints.push(("rh_THJ1".into(), 0.6545004999999999));
    let joints: Vec<(&str, f64)> = joints.iter().map(|(n, v)| (n.as_str(), *v)).collect();
    let kin = hand.forward_kinematics(&pose_from(
        &hand,
        &joints,
        palm([0.1, -0.2, 0.3], [1.0, 0.0, 0.0, 0.0]),
    ));
    let case = "mid_range_translated";
    for (body, pos, q) in [
        ("rh_ffdistal", [0.133, -0.252180471, 0.433963904], [0.442286132, 0.896874003, 0.0, 0.0]),
        ("rh_rfmiddle", [0.089, -0.227394337, 0.430700845], [0.751838533, 0.659347269, 0.0, 0.0]),
        (
            "rh_lfknuckle",
            [0.069352973, -0.214440777, 0.384852432],
            [0.980785288, 0.111899136, 0.0, 0.15980864],
        ),
        (
            "rh_lfdistal",
            [0.087103834, -0.271201749, 0.411387057],
            [0.333428306, 0.929132263, 0.143328215, 0.070681146],
        ),
        (
            "rh_thmiddle",
            [0.156010641, -0.230375897, 0.351010692],
            [0.881119815, 0.277815895, 0.36497118, -0.115074923],
        ),
        (
            "rh_thdistal",
            [0.174545917, -0.248730337, 0.369546011],
            [0.532738471, 0.115758938, 0.203969885, -0.813133369],
        ),
    ] {
        check_body(&hand, &kin, case, body, pos, q);
    }
    for (finger, tip) in [
        (Finger::Index, [0.133, -0.277581098, 0.414473087]),
        (Finger::Middle, [0.111, -0.277581098, 0.418473087]),
        (Finger::Ring, [0.089, -0.277581098, 0.414473087]),
        (Finger::Little, [0.094369232, -0.290390672, 0.386808958]),
        (Finger::Thumb, [0.175563265, -0.264655244, 0.400692279]),
    ] {
        check_tip(&hand, &kin, case, finger, tip);
    }
}

/// Zero pose: the reference's zero-pose fingertip points in the palm frame.
#[test]
fn transcribed_zero_pose_tips_match_reference() {
    let hand = hand();
    let kin = hand.forward_kinematics(&HandPose::new(Isometry3::identity(), vec![0.0; 22]));
    for (finger, tip) in [
        (Finger::Index, [0.033, 0.0, 0.19702]),
        (Finger::Middle, [0.011, 0.0, 0.20102]),
        (Finger::Ring, [-0.011, 0.0, 0.19702]),
        (Finger::Little, [-0.033, 0.0, 0.18852]),
        (Finger::Thumb, [0.10824, -0.00858, 0.10324]),
    ] {
        check_tip(&hand, &kin, "zero", finger, tip);
    }
}

fn reference_dir() -> PathBuf {
    match std::env::var_os("DEXGRASP_REFERENCE_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference"),
    }
}

/// Reference wrist chain (Menagerie `right_hand.xml`: rh_forearm → rh_wrist (rh_WRJ2 about y) →
/// rh_palm (rh_WRJ1 about x)), used only to turn forearm-rooted golden cases into palm poses.
fn palm_from_forearm(forearm: Isometry3<f64>, wrj2: f64, wrj1: f64) -> Isometry3<f64> {
    let wrist = Isometry3::from_parts(
        Translation3::new(0.01, 0.0, 0.21301),
        quat([0.707107, 0.0, 0.0, 0.707107])
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), wrj2),
    );
    let palm = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.034),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), wrj1),
    );
    forearm * wrist * palm
}

fn array<const N: usize>(v: &serde_json::Value) -> [f64; N] {
    let mut out = [0.0; N];
    for (i, x) in out.iter_mut().enumerate() {
        *x = v[i].as_f64().expect("golden numbers are numbers");
    }
    out
}

/// Replays every case of `fk_samples/menagerie.json`: every body of the model and every
/// fingertip within 0.1 mm, every orientation within 1e-4 rad.
#[test]
fn golden_file_replays_within_tolerance() {
    let path = reference_dir().join("fk_samples/menagerie.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        eprintln!(
            "WARNING: golden FK file {} not found (set DEXGRASP_REFERENCE_DIR); only the transcribed golden cases were checked",
            path.display()
        );
        // The transcribed cases still run here, so this test never passes on nothing.
        transcribed_random_case_matches_reference();
        transcribed_mid_range_case_matches_reference();
        transcribed_zero_pose_tips_match_reference();
        return;
    };
    let golden: serde_json::Value = serde_json::from_str(&text).expect("golden file is JSON");
    let hand = hand();
    let cases = golden["cases"].as_array().expect("cases array");
    assert!(!cases.is_empty());
    let mut worst: f64 = 0.0;
    let mut bodies_checked = 0;
    for case in cases {
        let name = case["name"].as_str().unwrap_or("?");
        let input = &case["input"];
        let output = &case["output"];
        let mut named = BTreeMap::new();
        if let Some(joints) = input["joints"].as_object() {
            for (k, v) in joints {
                named.insert(k.clone(), v.as_f64().expect("joint value"));
            }
        }
        let wrist = &input["wrist"];
        let wrist_pose = if wrist.is_null() {
            Isometry3::identity()
        } else {
            palm(array(&wrist["translation"]), array(&wrist["quat_wxyz"]))
        };
        let palm_in_world = if input["root"].as_str() == Some("forearm") {
            let wrj2 = named.get("rh_WRJ2").copied().unwrap_or(0.0);
            let wrj1 = named.get("rh_WRJ1").copied().unwrap_or(0.0);
            palm_from_forearm(wrist_pose, wrj2, wrj1)
        } else {
            wrist_pose
        };
        let joints = hand.joints_from_named(&named).expect("golden joint names are known");
        let kin = hand.forward_kinematics(&HandPose::new(palm_in_world, joints.joints));
        let mut found = 0;
        for body in output["bodies"].as_array().expect("bodies") {
            let body_name = body["name"].as_str().expect("body name");
            if hand.link_index(body_name).is_none() {
                // The forearm and wrist are outside the model (the palm is its root).
                assert!(
                    ["rh_forearm", "rh_wrist"].contains(&body_name),
                    "{name}: unexpected body {body_name}"
                );
                continue;
            }
            found += 1;
            worst = worst.max(check_body(
                &hand,
                &kin,
                name,
                body_name,
                array(&body["pos"]),
                array(&body["quat_wxyz"]),
            ));
        }
        assert_eq!(found, hand.links().len(), "{name}: every model body is in the golden case");
        bodies_checked += found;
        for (key, finger) in [
            ("th", Finger::Thumb),
            ("ff", Finger::Index),
            ("mf", Finger::Middle),
            ("rf", Finger::Ring),
            ("lf", Finger::Little),
        ] {
            worst = worst.max(check_tip(
                &hand,
                &kin,
                name,
                finger,
                array(&output["fingertips"][key]["tip"]),
            ));
        }
    }
    eprintln!(
        "golden FK: {} cases, {bodies_checked} body origins, worst position error {:.2e} m",
        cases.len(),
        worst
    );
}
