//! Every validation error of the description loader, on a small two-finger hand.

use dexgrasp_hand::{HandError, HandModel, Style};

/// A minimal valid description: palm, one two-link finger and a thumb link.
const BASE: &str = r#"
name = "toy"
exclude = []

[[link]]
name = "palm"
finger = "palm"
collision = [{ type = "box", half_extents = [0.04, 0.01, 0.05], pos = [0.0, 0.0, 0.05] }]

[[link]]
name = "f1"
parent = "palm"
finger = "index"
pos = [0.0, 0.0, 0.1]
joint = { name = "J1", axis = [1.0, 0.0, 0.0], range = [0.0, 1.5], opening = -1.0 }
collision = [{ type = "capsule", radius = 0.01, half_length = 0.02, pos = [0.0, 0.0, 0.02] }]

[[link]]
name = "f2"
parent = "f1"
finger = "index"
pos = [0.0, 0.0, 0.04]
joint = { name = "J2", axis = [1.0, 0.0, 0.0], range = [0.0, 1.5], opening = -1.0 }
collision = [{ type = "sphere", radius = 0.01, pos = [0.0, 0.0, 0.01] }]

[[link]]
name = "th"
parent = "palm"
finger = "thumb"
pos = [0.05, 0.0, 0.03]
joint = { name = "T1", axis = [0.0, 0.0, 1.0], range = [-1.0, 1.0] }
collision = [{ type = "cylinder", radius = 0.01, half_length = 0.02 }]

[fingertips]
thumb = { link = "th", point = [0.0, 0.0, 0.03] }
index = { link = "f2", point = [0.0, 0.0, 0.02] }
middle = { link = "f2", point = [0.0, 0.0, 0.02] }
ring = { link = "f2", point = [0.0, 0.0, 0.02] }
little = { link = "f2", point = [0.0, 0.0, 0.02] }

[[contact]]
name = "index_tip"
link = "f2"
point = [0.0, -0.01, 0.01]
normal = [0.0, -1.0, 0.0]
styles = ["wrap", "pinch"]

[canonical.wrap]
J1 = 0.5

[canonical.pinch]
J2 = 0.5
"#;

fn load(text: &str) -> Result<HandModel, HandError> {
    HandModel::from_toml_str(text)
}

fn with(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "test edit `{from}` must apply");
    BASE.replacen(from, to, 1)
}

#[test]
fn base_description_loads() {
    let hand = load(BASE).expect("base loads");
    assert_eq!(hand.num_joints(), 3);
    assert_eq!(hand.joint_names(), ["J1", "J2", "T1"]);
    assert_eq!(hand.links()[2].parent, Some(1));
    assert_eq!(hand.chain_joints(2), [0, 1]);
    assert_eq!(hand.contact_candidates(Style::Pinch).len(), 1);
    assert!(hand.adjacent(0, 1) && hand.adjacent(1, 2) && !hand.adjacent(0, 2));
}

#[test]
fn links_out_of_order_are_sorted_parents_first() {
    // Move the `f2` link before its parent: the loader reorders links but keeps joint order.
    let f2 = "[[link]]\nname = \"f2\"\nparent = \"f1\"\nfinger = \"index\"\npos = [0.0, 0.0, 0.04]\n\
              joint = { name = \"J2\", axis = [1.0, 0.0, 0.0], range = [0.0, 1.5], opening = -1.0 }\n\
              collision = [{ type = \"sphere\", radius = 0.01, pos = [0.0, 0.0, 0.01] }]\n";
    let start = BASE.find("[[link]]\nname = \"f2\"").expect("f2 block");
    let end = BASE.find("[[link]]\nname = \"th\"").expect("th block");
    let without = format!("{}{}", &BASE[..start], &BASE[end..]);
    let first_link = without.find("[[link]]").expect("palm block");
    let text = format!("{}{}\n{}", &without[..first_link], f2, &without[first_link..]);
    let hand = load(&text).expect("out-of-order links load");
    assert_eq!(hand.links()[0].name, "palm");
    let f1 = hand.link_index("f1").expect("f1");
    let f2 = hand.link_index("f2").expect("f2");
    assert!(f1 < f2);
    assert_eq!(hand.joint_names(), ["J2", "J1", "T1"], "joint order follows the file");
}

#[test]
fn bad_toml_is_reported() {
    assert!(matches!(load("name = "), Err(HandError::Toml { .. })));
    assert!(matches!(
        load(&with("finger = \"thumb\"", "finger = \"toe\"")),
        Err(HandError::Toml { .. })
    ));
    assert!(matches!(
        load(&with("type = \"sphere\"", "type = \"torus\"")),
        Err(HandError::Toml { .. })
    ));
}

#[test]
fn unknown_parent() {
    let err = load(&with("parent = \"f1\"", "parent = \"nope\"")).unwrap_err();
    assert_eq!(err, HandError::UnknownParent { link: "f2".into(), parent: "nope".into() });
    assert!(err.to_string().contains("hint"));
}

#[test]
fn cycle() {
    // f1's parent becomes f2 while f2's parent is f1.
    let err =
        load(&with("parent = \"palm\"\nfinger = \"index\"", "parent = \"f2\"\nfinger = \"index\""))
            .unwrap_err();
    match err {
        HandError::Cycle { links } => assert_eq!(links, ["f1", "f2"]),
        other => panic!("expected a cycle, got {other}"),
    }
}

#[test]
fn root_count() {
    let err =
        load(&with("parent = \"palm\"\nfinger = \"thumb\"", "finger = \"thumb\"")).unwrap_err();
    assert_eq!(err, HandError::RootCount { found: vec!["palm".into(), "th".into()] });
}

#[test]
fn duplicate_names() {
    assert_eq!(
        load(&with("name = \"f2\"", "name = \"f1\"")).unwrap_err(),
        HandError::DuplicateLink { name: "f1".into() }
    );
    assert_eq!(
        load(&with("name = \"J2\"", "name = \"J1\"")).unwrap_err(),
        HandError::DuplicateJoint { name: "J1".into() }
    );
}

#[test]
fn bad_axis() {
    let err = load(&with("axis = [0.0, 0.0, 1.0]", "axis = [0.0, 0.0, 0.0]")).unwrap_err();
    assert_eq!(err, HandError::BadAxis { joint: "T1".into(), axis: [0.0; 3] });
    assert!(matches!(
        load(&with("axis = [0.0, 0.0, 1.0]", "axis = [0.0, nan, 1.0]")),
        Err(HandError::BadAxis { .. })
    ));
}

#[test]
fn limits_out_of_order() {
    let err = load(&with("range = [-1.0, 1.0]", "range = [1.0, -1.0]")).unwrap_err();
    assert_eq!(err, HandError::LimitsOutOfOrder { joint: "T1".into(), lower: 1.0, upper: -1.0 });
}

#[test]
fn bad_quaternion_and_shape() {
    let err = load(&with(
        "pos = [0.05, 0.0, 0.03]",
        "pos = [0.05, 0.0, 0.03]\nquat_wxyz = [0.0, 0.0, 0.0, 0.0]",
    ))
    .unwrap_err();
    assert!(matches!(err, HandError::BadQuaternion { .. }), "{err}");
    let err =
        load(&with("radius = 0.01, half_length = 0.02 }", "radius = -0.01, half_length = 0.02 }"))
            .unwrap_err();
    assert!(matches!(err, HandError::BadShape { ref link, .. } if link == "th"), "{err}");
    let flat = r#"{ type = "convex_hull", points = [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]] }"#;
    let err = load(&with(r#"{ type = "sphere", radius = 0.01, pos = [0.0, 0.0, 0.01] }"#, flat))
        .unwrap_err();
    assert!(matches!(err, HandError::BadShape { ref link, .. } if link == "f2"), "{err}");
    let err = load(&with(
        r#"{ type = "sphere", radius = 0.01, pos = [0.0, 0.0, 0.01] }"#,
        r#"{ type = "slices", profile = "nope" }"#,
    ))
    .unwrap_err();
    assert_eq!(err, HandError::UnknownProfile { link: "f2".into(), profile: "nope".into() });
}

#[test]
fn unknown_links_in_references() {
    let err = load(&with("link = \"th\", point", "link = \"gone\", point")).unwrap_err();
    assert_eq!(
        err,
        HandError::UnknownLink { what: "fingertip `thumb`".into(), link: "gone".into() }
    );
    let err = load(&with("link = \"f2\"\npoint", "link = \"gone\"\npoint")).unwrap_err();
    assert!(matches!(err, HandError::UnknownLink { ref link, .. } if link == "gone"), "{err}");
    let err = load(&with("exclude = []", "exclude = [[\"palm\", \"gone\"]]")).unwrap_err();
    assert!(matches!(err, HandError::UnknownLink { ref link, .. } if link == "gone"), "{err}");
}

#[test]
fn contacts_fingertips_and_canonical() {
    let err = load(&with("normal = [0.0, -1.0, 0.0]", "normal = [0.0, 0.0, 0.0]")).unwrap_err();
    assert!(matches!(err, HandError::BadNormal { .. }), "{err}");
    let err = load(&with("styles = [\"wrap\", \"pinch\"]", "styles = [\"wrap\"]")).unwrap_err();
    assert_eq!(err, HandError::NoContacts { style: "pinch".into() });
    let err = load(&with("ring = { link = \"f2\", point = [0.0, 0.0, 0.02] }\n", "")).unwrap_err();
    assert_eq!(err, HandError::MissingFingertip { finger: "ring".into() });
    let err = load(&with("[canonical.pinch]\nJ2 = 0.5", "")).unwrap_err();
    assert_eq!(err, HandError::MissingCanonical { style: "pinch".into() });
    let err = load(&with("J1 = 0.5", "J9 = 0.5")).unwrap_err();
    assert!(matches!(err, HandError::UnknownJoint { ref joint, .. } if joint == "J9"), "{err}");
    let err = load(&with("J1 = 0.5", "J1 = 2.0")).unwrap_err();
    assert!(
        matches!(err, HandError::CanonicalOutOfLimits { ref joint, .. } if joint == "J1"),
        "{err}"
    );
}

/// `[canonical_thin.STYLE]` replaces the named joints of that style's canonical configuration
/// and nothing else; a style without such a table keeps its canonical configuration; unknown
/// joints and values outside the limits are refused as in `[canonical.STYLE]`.
#[test]
fn thin_part_configurations_override_the_named_joints_only() {
    let thin = load(&format!("{BASE}\n[canonical_thin.pinch]\nT1 = -0.4\n")).expect("loads");
    assert_eq!(thin.canonical_joints_thin(Style::Pinch), [0.0, 0.5, -0.4]);
    assert_eq!(thin.canonical_joints(Style::Pinch), [0.0, 0.5, 0.0]);
    assert_eq!(thin.canonical_joints_thin(Style::Wrap), thin.canonical_joints(Style::Wrap));
    let base = load(BASE).expect("base loads");
    for style in Style::ALL {
        assert_eq!(base.canonical_joints_thin(style), base.canonical_joints(style), "{style}");
    }

    let err = load(&format!("{BASE}\n[canonical_thin.wrap]\nJ9 = 0.1\n")).unwrap_err();
    assert!(matches!(err, HandError::UnknownJoint { ref joint, .. } if joint == "J9"), "{err}");
    let err = load(&format!("{BASE}\n[canonical_thin.wrap]\nT1 = 1.5\n")).unwrap_err();
    assert!(
        matches!(err, HandError::CanonicalOutOfLimits { ref style, ref joint, .. }
            if style == "thin wrap" && joint == "T1"),
        "{err}"
    );
    assert!(err.to_string().contains("thin wrap"), "{err}");
}

#[test]
fn no_links_and_unknown_builtin() {
    assert_eq!(load("name = \"empty\"").unwrap_err(), HandError::NoLinks);
    let err = HandModel::builtin("allegro").unwrap_err();
    assert!(err.to_string().contains("shadow_right"), "{err}");
}

#[test]
fn named_joints_reject_unknown_names_and_accept_ignored_ones() {
    let hand = HandModel::builtin("shadow_right").expect("built-in");
    let mut named = std::collections::BTreeMap::new();
    named.insert("rh_FFJ3".to_string(), 0.5);
    named.insert("rh_WRJ1".to_string(), 0.1);
    let got = hand.joints_from_named(&named).expect("known + ignored names");
    assert_eq!(got.joints[hand.joint_index("rh_FFJ3").expect("FFJ3")], 0.5);
    assert_eq!(got.ignored, ["rh_WRJ1"]);
    named.insert("rh_XXJ1".to_string(), 0.0);
    assert!(matches!(hand.joints_from_named(&named), Err(HandError::UnknownJoint { .. })));
    let mut joints = vec![0.0; 22];
    joints[hand.joint_index("rh_FFJ2").expect("FFJ2")] = -0.5;
    assert_eq!(hand.check_joints(&joints).expect("finite"), ["rh_FFJ2"]);
    assert!(matches!(
        hand.check_joints(&[0.0; 3]),
        Err(HandError::JointCount { expected: 22, got: 3 })
    ));
}
