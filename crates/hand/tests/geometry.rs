//! Collision geometry, contact candidates and canonical configurations, checked against the
//! reference's figures and against exact geometry (parry shapes), not against the cover code.

// Reference figures are written as the reference writes them (1.5708, 0.785398).
#![allow(clippy::approx_constant)]

use dexgrasp_hand::{Finger, HandModel, HandPose, Kinematics, Style};
use nalgebra::{Isometry3, Point3};

fn hand() -> HandModel {
    HandModel::builtin("shadow_right").expect("built-in hand loads")
}

/// Signed-ish distance to a link's exact shapes: 0 inside, else the distance (m).
fn distance_to_link(hand: &HandModel, link: usize, p: &Point3<f64>) -> f64 {
    hand.link_shapes(link)
        .iter()
        .map(|s| s.shape.distance_to_point(&s.shape_in_link, p, true))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn model_has_the_reference_structure() {
    let hand = hand();
    assert_eq!(hand.name(), "shadow_right");
    assert_eq!(hand.num_joints(), 22);
    assert_eq!(hand.links().len(), 23);
    assert_eq!(hand.links()[0].name, "rh_palm");
    let expected: Vec<String> = ["FF", "MF", "RF"]
        .iter()
        .flat_map(|f| (1..=4).rev().map(move |k| format!("rh_{f}J{k}")))
        .chain((1..=5).rev().map(|k| format!("rh_LFJ{k}")))
        .chain((1..=5).rev().map(|k| format!("rh_THJ{k}")))
        .collect();
    assert_eq!(hand.joint_names(), expected.as_slice());
    // Limits from the reference table (Menagerie right_hand.xml).
    let limit = |n: &str| hand.joint_limits()[hand.joint_index(n).expect(n)];
    assert_eq!(limit("rh_FFJ3"), (-0.261799, 1.5708));
    assert_eq!(limit("rh_LFJ5"), (0.0, 0.785398));
    assert_eq!(limit("rh_THJ4"), (0.0, 1.22173));
    assert_eq!(limit("rh_THJ2"), (-0.698132, 0.698132));
    for (lo, hi) in hand.joint_limits() {
        assert!(lo <= hi);
    }
    assert_eq!(hand.chain_joints(hand.link_index("rh_thdistal").expect("thdistal")).len(), 5);
}

#[test]
fn exact_shapes_match_reference_bounds() {
    let hand = hand();
    // Distal hull vs the mesh bounds of f_distal_pst.obj / th_distal_pst.obj (reference table).
    for (link, lo, hi) in [
        ("rh_ffdistal", [-0.0086, -0.0073, 0.0047], [0.0085, 0.007, 0.032]),
        ("rh_thdistal", [-0.0106, -0.0088, 0.0033], [0.0106, 0.009, 0.035]),
    ] {
        let l = hand.link_index(link).expect(link);
        let shapes = hand.link_shapes(l);
        assert_eq!(shapes.len(), 1);
        let aabb = shapes[0].shape.compute_aabb(&shapes[0].shape_in_link);
        for k in 0..3 {
            assert!(
                (aabb.mins[k] - lo[k]).abs() < 5e-4,
                "{link} min[{k}] {} vs {}",
                aabb.mins[k],
                lo[k]
            );
            assert!(
                (aabb.maxs[k] - hi[k]).abs() < 5e-4,
                "{link} max[{k}] {} vs {}",
                aabb.maxs[k],
                hi[k]
            );
        }
    }
    // Proximal capsule: r = 9 mm, half length 20 mm, centred 25 mm up the link's z axis.
    let l = hand.link_index("rh_ffproximal").expect("ffproximal");
    let aabb = hand.link_shapes(l)[0].shape.compute_aabb(&hand.link_shapes(l)[0].shape_in_link);
    assert!((aabb.mins - Point3::new(-0.009, -0.009, -0.004)).norm() < 1e-9);
    assert!((aabb.maxs - Point3::new(0.009, 0.009, 0.054)).norm() < 1e-9);
    // Knuckle cylinder lies along the link's x axis: the point 8.9 mm along x is inside, the
    // point 9.1 mm along x is not (half length 9 mm, radius 9 mm).
    let l = hand.link_index("rh_ffknuckle").expect("ffknuckle");
    assert_eq!(distance_to_link(&hand, l, &Point3::new(0.0089, 0.0, 0.0)), 0.0);
    assert!(distance_to_link(&hand, l, &Point3::new(0.0091, 0.0, 0.0)) > 5e-5);
    // The palm has the reference's 8 boxes; its front (palmar) face is at y = -12 mm.
    let palm = 0;
    assert_eq!(hand.link_shapes(palm).len(), 8);
    assert_eq!(distance_to_link(&hand, palm, &Point3::new(0.0, -0.0119, 0.05)), 0.0);
    assert!((distance_to_link(&hand, palm, &Point3::new(0.0, -0.013, 0.05)) - 0.001).abs() < 1e-9);
}

#[test]
fn sphere_covers_contain_every_link_and_overestimate_boundedly() {
    let hand = hand();
    let report = hand.sphere_cover_report();
    assert_eq!(report.len(), 23, "every link has collision shapes");
    eprintln!("link               shapes spheres max_excess_mm mean_excess_mm volume_ratio");
    for r in &report {
        eprintln!(
            "{:<18} {:>6} {:>7} {:>13.2} {:>14.2} {:>12.2}",
            r.link,
            r.shapes,
            r.spheres,
            r.max_excess * 1e3,
            r.mean_excess * 1e3,
            r.volume_ratio
        );
        assert_eq!(r.uncovered_samples, 0, "{}: spheres must contain the exact shapes", r.link);
        assert!(r.volume_ratio >= 1.0);
        // Worst case, where spheres fit worst: the palm's single-layer plates at their narrow
        // side faces, the thick little-finger metacarpal box and the tapering fingertip domes; the
        // means are 1-4 mm.
        let boxes = ["rh_palm", "rh_lfmetacarpal"];
        let bound = if boxes.contains(&r.link.as_str()) { 9e-3 } else { 7e-3 };
        assert!(r.mean_excess < 4.5e-3, "{}: mean excess {:.2} mm", r.link, r.mean_excess * 1e3);
        assert!(r.max_excess < bound, "{}: max excess {:.2} mm", r.link, r.max_excess * 1e3);
    }
    eprintln!(
        "total spheres: {}, self-collision pairs: {}",
        hand.collision_spheres().len(),
        hand.self_collision_pairs().len()
    );
}

#[test]
fn contact_candidates_sit_on_the_front_surface_with_outward_normals() {
    let hand = hand();
    let wrap = hand.contact_candidates(Style::Wrap);
    let pinch = hand.contact_candidates(Style::Pinch);
    assert_eq!(wrap.len(), 7);
    assert_eq!(pinch.len(), 4);
    let names = |cs: &[dexgrasp_hand::ContactCandidate]| {
        cs.iter().map(|c| c.name.clone()).collect::<Vec<_>>()
    };
    assert_eq!(
        names(wrap),
        [
            "thumb_tip",
            "index_tip",
            "middle_tip",
            "ring_tip",
            "little_tip",
            "palm_center",
            "palm_base"
        ]
    );
    assert_eq!(names(pinch), ["thumb_tip", "index_tip", "middle_tip", "palm_center"]);
    let fingers: Vec<Finger> = wrap.iter().map(|c| c.finger).collect();
    assert_eq!(
        fingers,
        [
            Finger::Thumb,
            Finger::Index,
            Finger::Middle,
            Finger::Ring,
            Finger::Little,
            Finger::Palm,
            Finger::Palm
        ]
    );
    let kin = hand.forward_kinematics(&HandPose::new(Isometry3::identity(), vec![0.0; 22]));
    for c in wrap {
        let on = distance_to_link(&hand, c.link, &c.point_in_link);
        let out = c.point_in_link + c.normal_in_link.into_inner() * 0.002;
        let inside = c.point_in_link - c.normal_in_link.into_inner() * 0.002;
        assert!(on < 6e-4, "{} is {:.2} mm off its link's surface", c.name, on * 1e3);
        assert!(
            distance_to_link(&hand, c.link, &out) > 1.2e-3,
            "{}: normal must point out",
            c.name
        );
        assert_eq!(
            distance_to_link(&hand, c.link, &inside),
            0.0,
            "{}: -normal must point in",
            c.name
        );
        // Front surface: at the zero pose the finger and palm normals face the palmar side (-y of
        // the palm); the thumb, flat in the palm plane there, faces the way its tip moves when
        // rh_THJ1 flexes: (-0.0247, 0, 0.0247) m/rad in the reference's table.
        let normal_in_palm = kin.link_in_world[c.link].rotation * c.normal_in_link.into_inner();
        if c.finger == Finger::Thumb {
            let flexion = nalgebra::Vector3::new(-1.0, 0.0, 1.0).normalize();
            assert!(normal_in_palm.dot(&flexion) > 0.8, "thumb normal {normal_in_palm:?}");
        } else {
            assert!(normal_in_palm.y < -0.5, "{} normal {normal_in_palm:?} is not palmar", c.name);
        }
    }
}

fn tip(hand: &HandModel, kin: &Kinematics, finger: Finger) -> Point3<f64> {
    let (link, p) = hand.fingertip(finger);
    kin.point_in_world(link, &p)
}

fn self_collisions(hand: &HandModel, kin: &Kinematics) -> Vec<(String, String)> {
    let spheres = hand.collision_spheres();
    let mut out = Vec::new();
    for &(i, j) in hand.self_collision_pairs() {
        let (a, b) = (&spheres[i], &spheres[j]);
        let d = (kin.point_in_world(a.link, &a.center_in_link)
            - kin.point_in_world(b.link, &b.center_in_link))
        .norm();
        if d < a.radius + b.radius {
            out.push((hand.links()[a.link].name.clone(), hand.links()[b.link].name.clone()));
        }
    }
    out.sort();
    out.dedup();
    out
}

#[test]
fn canonical_configurations_are_in_limits_shaped_and_collision_free() {
    let hand = hand();
    let zero = hand.forward_kinematics(&HandPose::new(Isometry3::identity(), vec![0.0; 22]));
    let configurations = Style::ALL.into_iter().flat_map(|style| {
        [(style, hand.canonical_joints(style)), (style, hand.canonical_joints_thin(style))]
    });
    for (style, q) in configurations {
        assert_eq!(q.len(), 22);
        assert!(hand.out_of_limits(q, 0.0).is_empty(), "{style} within limits");
        let kin = hand.forward_kinematics(&HandPose::new(Isometry3::identity(), q.to_vec()));
        assert_eq!(
            self_collisions(&hand, &kin),
            Vec::<(String, String)>::new(),
            "{style} is self-collision free"
        );
        // Opposition: the thumb tip is closer to the index tip than with the hand flat.
        let d = (tip(&hand, &kin, Finger::Thumb) - tip(&hand, &kin, Finger::Index)).norm();
        let d0 = (tip(&hand, &zero, Finger::Thumb) - tip(&hand, &zero, Finger::Index)).norm();
        assert!(d < d0, "{style}: thumb-index {d:.3} m vs flat {d0:.3} m");
        // Curled fingers: the tips move to the palmar side (y < 0 in the palm frame).
        for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little, Finger::Thumb] {
            assert!(tip(&hand, &kin, f).y < 0.0, "{style}: {f} tip is not in front of the palm");
        }
    }
}

#[test]
fn opening_direction_moves_fingertips_away_from_the_palm() {
    let hand = hand();
    let palm_center = hand
        .contact_candidates(Style::Wrap)
        .iter()
        .find(|c| c.name == "palm_center")
        .expect("palm_center")
        .point_in_link;
    for style in Style::ALL {
        let closed = hand.canonical_joints(style).to_vec();
        let mut open = closed.clone();
        for (q, d) in open.iter_mut().zip(hand.opening_direction()) {
            *q += 0.3 * d;
        }
        hand.clamp_to_limits(&mut open);
        let k0 = hand.forward_kinematics(&HandPose::new(Isometry3::identity(), closed));
        let k1 = hand.forward_kinematics(&HandPose::new(Isometry3::identity(), open));
        for f in Finger::DIGITS {
            let before = (tip(&hand, &k0, f) - palm_center).norm();
            let after = (tip(&hand, &k1, f) - palm_center).norm();
            assert!(
                after > before,
                "{style}: opening moves the {f} tip from {before:.3} to {after:.3} m"
            );
        }
    }
}

#[test]
fn self_collision_pairs_skip_adjacent_links_and_catch_crossed_fingers() {
    let hand = hand();
    let spheres = hand.collision_spheres();
    for &(i, j) in hand.self_collision_pairs() {
        assert!(i < j);
        assert!(!hand.adjacent(spheres[i].link, spheres[j].link));
    }
    let th_prox = hand.link_index("rh_thproximal").expect("thproximal");
    let th_mid = hand.link_index("rh_thmiddle").expect("thmiddle");
    assert!(hand.adjacent(th_prox, th_mid), "Menagerie's exclusion");
    // At rest no tested pair overlaps, yet links that touch at rest keep their other sphere
    // pairs under test (the exclusion is per sphere pair, not per link pair).
    let mut rest = vec![0.0; 22];
    hand.clamp_to_limits(&mut rest);
    let rest_kin = hand.forward_kinematics(&HandPose::new(Isometry3::identity(), rest));
    assert_eq!(self_collisions(&hand, &rest_kin), Vec::<(String, String)>::new());
    let still_tested: Vec<_> = hand
        .touching_at_rest()
        .iter()
        .filter(|&&(la, lb)| {
            hand.self_collision_pairs().iter().any(|&(i, j)| {
                let (a, b) = (spheres[i].link, spheres[j].link);
                (a.min(b), a.max(b)) == (la, lb)
            })
        })
        .collect();
    assert!(
        !still_tested.is_empty(),
        "some of the {} link pairs touching at rest keep sphere pairs under test",
        hand.touching_at_rest().len()
    );
    // Index abducted toward the middle finger and the middle finger toward the index: the
    // fingers cross (index tip moves -x for +FFJ4, middle tip +x for -MFJ4).
    let mut q = vec![0.0; 22];
    q[hand.joint_index("rh_FFJ4").expect("FFJ4")] = 0.349066;
    q[hand.joint_index("rh_MFJ4").expect("MFJ4")] = -0.349066;
    let kin = hand.forward_kinematics(&HandPose::new(Isometry3::identity(), q));
    let hits = self_collisions(&hand, &kin);
    assert!(
        hits.iter().any(|(a, b)| a.starts_with("rh_ff") && b.starts_with("rh_mf")),
        "crossed index and middle fingers must collide, got {hits:?}"
    );
    eprintln!(
        "excluded (touching at rest): {:?}",
        hand.touching_at_rest()
            .iter()
            .map(|&(a, b)| (&hand.links()[a].name, &hand.links()[b].name))
            .collect::<Vec<_>>()
    );
}
