//! The tabletop stage end to end on objects whose answers are known: a box rests on its six
//! faces, renders of it have exact depths, clouds lie on its surface, grasps through the table
//! are refused, and bad input is an error.

use dexgrasp_hand::{HandModel, HandPose, Style};
use dexgrasp_mesh::{examples, prepare, LoadedObject, PrepareConfig, PreparedObject, RawMesh};
use dexgrasp_scene::{
    add_depth_noise, point_cloud, render, stable_poses, table_safe, view_cameras, write_depth_png,
    write_ply, Camera, DropConfig, Intrinsics, PosedObject, RenderConfig, SceneError, StablePose,
    StablePoses, LABEL_TABLE,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// A closed box with sides `size`, centred at the origin, one part.
fn box_mesh(size: [f64; 3]) -> RawMesh {
    let h = size.map(|s| s / 2.0);
    let vertices = (0..8)
        .map(|i| {
            Point3::new(
                if i & 1 == 0 { -h[0] } else { h[0] },
                if i & 2 == 0 { -h[1] } else { h[1] },
                if i & 4 == 0 { -h[2] } else { h[2] },
            )
        })
        .collect();
    let mut faces = Vec::new();
    for q in [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]] {
        faces.push([q[0], q[1], q[2]]);
        faces.push([q[0], q[2], q[3]]);
    }
    RawMesh { vertices, face_parts: vec![0; faces.len()], faces, part_names: vec!["body".into()] }
}

fn prepared_box() -> PreparedObject {
    prepare(LoadedObject::in_memory("box", box_mesh([0.06, 0.10, 0.16])), &PrepareConfig::default())
        .expect("a box prepares")
}

fn mug() -> PreparedObject {
    prepare(LoadedObject::in_memory("mug", examples::mug()), &PrepareConfig::default()).unwrap()
}

fn drops(n: u32) -> DropConfig {
    DropConfig { drops: n, ..DropConfig::default() }
}

/// The axis (0, 1, 2) and sign a unit vector is within `deg` of, if any.
fn axis_of(v: &Vector3<f64>, deg: f64) -> Option<(usize, f64)> {
    (0..3).find_map(|k| {
        let c = v[k];
        (c.abs() >= deg.to_radians().cos()).then_some((k, c.signum()))
    })
}

#[test]
fn a_box_rests_on_its_faces_most_often_on_its_largest() {
    let object = prepared_box();
    let found = stable_poses(&object, &drops(96), 3).unwrap();
    let c = found.counts;
    assert_eq!(c.drops, 96);
    assert_eq!(c.settled + c.unsettled + c.fell, 96, "{c:?}");
    assert!(c.settled >= 90, "{c:?}");
    // Each face and the opposite one are the box turned half a turn: one pose per axis.
    assert_eq!(found.poses.len(), 3, "{:?}", found.poses);
    let mut by_axis = [0.0; 3];
    let mut total = 0.0;
    for pose in &found.poses {
        let (axis, _) = axis_of(&pose.down_in_object, 3.0)
            .unwrap_or_else(|| panic!("{:?} is not a face normal", pose.down_in_object));
        by_axis[axis] += pose.probability;
        total += pose.probability;
        assert!(pose.check_tilt_deg <= 5.0, "{pose:?}");
        // Resting on the table: the lowest vertex on the top, the centre of mass over the origin.
        let iso = pose.isometry();
        let low = object.mesh.vertices.iter().map(|v| (iso * v).z).fold(f64::MAX, f64::min);
        assert!(low.abs() < 1e-9, "{low}");
        let down = pose.rotation * pose.down_in_object;
        assert!((down + Vector3::z()).norm() < 1e-9, "{down}");
    }
    let kept = f64::from(c.settled - c.unstable) / f64::from(c.settled);
    assert!((total - kept).abs() < 1e-9, "{total} vs {kept}");
    assert!(by_axis.iter().all(|&p| p > 0.0), "one pose per axis: {by_axis:?}");
    // The faces normal to x are the largest (0.10 × 0.16), those normal to z the smallest.
    assert!(by_axis[0] > by_axis[2], "{by_axis:?}");
    // Most probable first.
    assert!(found.poses.windows(2).all(|w| w[0].drops >= w[1].drops));

    // Unmerged, the same drops give a pose per face (four to six of them) with the same drops.
    let apart = DropConfig { merge_symmetric: false, ..drops(96) };
    let faces = stable_poses(&object, &apart, 3).unwrap();
    assert_eq!(faces.counts, found.counts);
    assert!((4..=6).contains(&faces.poses.len()), "{:?}", faces.poses);
    let mut faces_by_axis = [0.0; 3];
    for pose in &faces.poses {
        let (axis, _) = axis_of(&pose.down_in_object, 3.0).unwrap();
        faces_by_axis[axis] += pose.probability;
    }
    for k in 0..3 {
        assert!((faces_by_axis[k] - by_axis[k]).abs() < 1e-9, "{faces_by_axis:?} vs {by_axis:?}");
    }
}

#[test]
fn symmetric_poses_merge_and_mirror_images_do_not() {
    // The bottle is round: lying on its side it rests on any facet of its hull, all one pose.
    let bottle =
        prepare(LoadedObject::in_memory("bottle", examples::bottle()), &PrepareConfig::default())
            .unwrap();
    let apart = DropConfig { merge_symmetric: false, ..drops(64) };
    let facets = stable_poses(&bottle, &apart, 0).unwrap();
    let merged = stable_poses(&bottle, &drops(64), 0).unwrap();
    let lying =
        |poses: &StablePoses| poses.poses.iter().filter(|p| p.down_in_object.z.abs() < 0.1).count();
    assert!(lying(&facets) >= 5, "{:?}", facets.poses);
    assert_eq!(lying(&merged), 1, "{:?}", merged.poses);
    let total = |poses: &StablePoses| poses.poses.iter().map(|p| p.drops).sum::<u32>();
    assert_eq!(total(&facets), total(&merged));
    // The mug lying on the left of its handle is the mirror image of it lying on the right: no
    // rotation takes one to the other, so both stay.
    let mug = mug();
    let found = stable_poses(&mug, &drops(64), 0).unwrap();
    let sides: Vec<_> = found
        .poses
        .iter()
        .filter(|p| p.down_in_object.z.abs() < 0.1 && p.down_in_object.x > 0.3)
        .collect();
    assert_eq!(sides.len(), 2, "{:?}", found.poses);
    assert!(sides[0].down_in_object.y * sides[1].down_in_object.y < 0.0, "{sides:?}");
}

fn on_threads(threads: usize, f: impl FnOnce() -> StablePoses + Send) -> StablePoses {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

#[test]
fn drops_are_a_function_of_the_seed_whatever_the_thread_count() {
    let object = mug();
    let config = drops(24);
    let one = on_threads(1, || stable_poses(&object, &config, 11).unwrap());
    let two = on_threads(2, || stable_poses(&object, &config, 11).unwrap());
    assert_eq!(one, two);
    assert!(!one.poses.is_empty());
    assert!(one.counts.settled >= 20, "{:?}", one.counts);
    let other = stable_poses(&object, &config, 12).unwrap();
    assert_ne!(one, other, "another seed drops from other orientations");
}

#[test]
fn a_straight_down_render_of_a_box_has_exact_depths() {
    let object = prepared_box();
    // Standing on its smallest face, exactly: the top is level.
    let low = object.mesh.vertices.iter().map(|v| v.z).fold(f64::MAX, f64::min);
    let pose = &StablePose {
        rotation: UnitQuaternion::identity(),
        translation: Vector3::new(0.0, 0.0, -low),
        down_in_object: -Vector3::z(),
        probability: 1.0,
        drops: 1,
        check_tilt_deg: 0.0,
    };
    let posed = PosedObject::new(&object, pose).unwrap();
    let top = object.mesh.vertices.iter().map(|v| (pose.isometry() * v).z).fold(f64::MIN, f64::max);
    let height = 0.6;
    let intrinsics = Intrinsics { width: 64, height: 48, fx: 60.0, fy: 60.0, cx: 32.0, cy: 24.0 };
    let camera = Camera::look_at(intrinsics, Point3::new(0.0, 0.0, height), Point3::origin());
    let frame = render(&posed, 0.4, &camera);
    let (mut object_pixels, mut table_pixels) = (0, 0);
    for (i, (&d, &l)) in frame.depth.iter().zip(&frame.label).enumerate() {
        let expected = if l == LABEL_TABLE {
            table_pixels += 1;
            height
        } else {
            assert_eq!(l, 2, "pixel {i}");
            object_pixels += 1;
            height - top
        };
        assert!((f64::from(d) - expected).abs() < 1e-5, "pixel {i}: {d} vs {expected}");
    }
    // The whole view is on the 80 cm table; the box's top covers about its area in pixels
    // (footprint × (f / depth)²).
    assert_eq!(table_pixels + object_pixels, 64 * 48);
    let aabb = posed.aabb();
    let footprint = (aabb.maxs.x - aabb.mins.x) * (aabb.maxs.y - aabb.mins.y);
    let predicted = footprint * (60.0 / (height - top)).powi(2);
    let ratio = f64::from(object_pixels) / predicted;
    assert!((0.85..1.15).contains(&ratio), "{object_pixels} pixels vs {predicted:.0}");
}

#[test]
fn depth_noise_grows_with_the_square_of_the_distance_and_is_seeded() {
    let object = prepared_box();
    let found = stable_poses(&object, &drops(8), 0).unwrap();
    let posed = PosedObject::new(&object, &found.poses[0]).unwrap();
    let intrinsics =
        Intrinsics { width: 160, height: 120, fx: 150.0, fy: 150.0, cx: 80.0, cy: 60.0 };
    let height = 0.9;
    let camera =
        Camera::look_at(intrinsics, Point3::new(0.2, 0.0, height), Point3::new(0.2, 0.0, 0.0));
    let exact = render(&posed, 0.4, &camera);
    let mut noisy = exact.clone();
    add_depth_noise(&mut noisy, 0.002, 5, 1);
    assert_eq!(noisy.label, exact.label);
    // Table pixels straight below the camera are all at depth `height`.
    let errors: Vec<f64> = exact
        .depth
        .iter()
        .zip(&noisy.depth)
        .zip(&exact.label)
        .filter(|(_, &l)| l == LABEL_TABLE)
        .map(|((&e, &n), _)| f64::from(n) - f64::from(e))
        .collect();
    assert!(errors.len() > 10_000, "{}", errors.len());
    let n = errors.len() as f64;
    let mean = errors.iter().sum::<f64>() / n;
    let std = (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n).sqrt();
    let expected = 0.002 * height * height;
    assert!((std / expected - 1.0).abs() < 0.05, "std {std} vs {expected}");
    assert!(mean.abs() < 0.05 * expected, "mean {mean}");
    // Seeded: the same stream again gives the same frame, another stream another.
    let mut again = exact.clone();
    add_depth_noise(&mut again, 0.002, 5, 1);
    assert_eq!(again, noisy);
    let mut other = exact.clone();
    add_depth_noise(&mut other, 0.002, 5, 2);
    assert_ne!(other, noisy);
    // None asked, none added.
    let mut untouched = exact.clone();
    add_depth_noise(&mut untouched, 0.0, 5, 1);
    assert_eq!(untouched, exact);
}

#[test]
fn clouds_lie_on_the_surface_they_are_labelled_with() {
    let object = mug();
    let found = stable_poses(&object, &drops(16), 1).unwrap();
    let pose = &found.poses[0];
    let posed = PosedObject::new(&object, pose).unwrap();
    let config = RenderConfig {
        width: 320,
        height: 180,
        fx: 231.25,
        fy: 231.25,
        cx: 160.0,
        cy: 90.0,
        ..RenderConfig::default()
    };
    let cameras = view_cameras(&config, posed.center());
    let back = pose.isometry().inverse();
    for (k, camera) in cameras.iter().enumerate().step_by(3) {
        let frame = render(&posed, config.table_half_extent_m, camera);
        let visible = frame.label.iter().filter(|&&l| l >= 2).count();
        let cloud = point_cloud(&frame, camera, 500, false, 7, k as u64);
        assert_eq!(cloud.len(), visible.min(500), "view {k}");
        assert!(cloud.len() == 500, "the mug fills more than 500 pixels of view {k}");
        let mut agree = 0;
        for (p, &label) in cloud.points.iter().zip(&cloud.labels) {
            let in_object = back * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let hit = object.closest_point(&in_object);
            assert!(
                hit.signed_distance.abs() < 1e-5,
                "view {k}: {p:?} is {} m off",
                hit.signed_distance
            );
            agree += usize::from(u32::from(label - 2) == hit.part);
        }
        // Points on an edge between two parts may be nearest the other one.
        assert!(agree * 100 >= cloud.len() * 98, "view {k}: {agree} of {}", cloud.len());
        // The same view samples the same cloud; another stream another.
        assert_eq!(cloud, point_cloud(&frame, camera, 500, false, 7, k as u64));
        assert_ne!(cloud, point_cloud(&frame, camera, 500, false, 7, k as u64 + 100));
        let with_table = point_cloud(&frame, camera, usize::MAX, true, 7, 0);
        assert!(with_table.labels.contains(&LABEL_TABLE));
        for (p, _) in
            with_table.points.iter().zip(&with_table.labels).filter(|(_, &l)| l == LABEL_TABLE)
        {
            assert!(p[2].abs() < 1e-5, "a table point at z = {}", p[2]);
        }
    }
}

#[test]
fn depth_pngs_and_ply_clouds_read_back() {
    let object = prepared_box();
    let found = stable_poses(&object, &drops(8), 0).unwrap();
    let posed = PosedObject::new(&object, &found.poses[0]).unwrap();
    let config = RenderConfig {
        width: 160,
        height: 90,
        fx: 115.6,
        fy: 115.6,
        cx: 80.0,
        cy: 45.0,
        ..RenderConfig::default()
    };
    let camera = view_cameras(&config, posed.center())[2];
    let frame = render(&posed, config.table_half_extent_m, &camera);
    let dir = tempfile::tempdir().unwrap();

    let depth_path = dir.path().join("depth.png");
    write_depth_png(&depth_path, &frame).unwrap();
    let decoder =
        png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&depth_path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height, info.bit_depth), (160, 90, png::BitDepth::Sixteen));
    for (i, &d) in frame.depth.iter().enumerate() {
        let mm = u16::from_be_bytes([buf[2 * i], buf[2 * i + 1]]);
        assert_eq!(mm, (f64::from(d) * 1000.0).round() as u16, "pixel {i}");
    }

    let cloud = point_cloud(&frame, &camera, 300, false, 0, 0);
    let ply_path = dir.path().join("cloud.ply");
    write_ply(&ply_path, &cloud).unwrap();
    let parser = ply_rs_bw::parser::Parser::<ply_rs_bw::ply::DefaultElement>::new();
    let ply = parser.read_ply(&mut std::fs::File::open(&ply_path).unwrap()).unwrap();
    let vertices = &ply.payload["vertex"];
    assert_eq!(vertices.len(), cloud.len());
    for (row, (p, l)) in vertices.iter().zip(cloud.points.iter().zip(&cloud.labels)) {
        assert_eq!(row["x"], ply_rs_bw::ply::Property::Float(p[0]));
        assert_eq!(row["z"], ply_rs_bw::ply::Property::Float(p[2]));
        assert_eq!(row["label"], ply_rs_bw::ply::Property::UChar(*l));
    }

    let unwritable = dir.path().join("missing").join("depth.png");
    let err = write_depth_png(&unwritable, &frame).unwrap_err();
    assert!(matches!(err, SceneError::Write { .. }), "{err}");
}

#[test]
fn grasps_through_the_table_are_not_table_safe() {
    let object = prepared_box();
    let found = stable_poses(&object, &drops(8), 0).unwrap();
    let pose = &found.poses[0];
    let hand = HandModel::builtin("shadow_right").unwrap();
    let canonical = hand.canonical_pose(Style::Wrap);
    // The hand as it is in its own frame, lifted so that its lowest sphere is 5 cm above the
    // object's highest point, then lowered through the table.
    let in_table = |lift: f64| {
        let palm_in_table =
            Isometry3::from_parts(Translation3::new(0.0, 0.0, lift), UnitQuaternion::identity());
        HandPose::new(pose.isometry().inverse() * palm_in_table, canonical.joints.clone())
    };
    let at_zero = table_safe(&hand, pose, &in_table(0.0), 0.0);
    let lift = 0.05 - at_zero.lowest_m;
    let above = table_safe(&hand, pose, &in_table(lift), 0.0);
    assert!(above.safe && (above.lowest_m - 0.05).abs() < 1e-9, "{above:?}");
    assert!(!table_safe(&hand, pose, &in_table(lift), 0.06).safe, "clearance counts");
    let through = table_safe(&hand, pose, &in_table(lift - 0.06), 0.0);
    assert!(!through.safe && (through.lowest_m + 0.01).abs() < 1e-9, "{through:?}");
}

#[test]
fn bad_objects_and_configurations_are_errors_not_panics() {
    let object = prepared_box();
    let err =
        stable_poses(&object, &DropConfig { drops: 0, ..DropConfig::default() }, 0).unwrap_err();
    assert!(err.to_string().contains("drops.drops"), "{err}");
    let err = stable_poses(&object, &DropConfig { dt: f64::NAN, ..drops(4) }, 0).unwrap_err();
    assert!(err.to_string().contains("drops.dt"), "{err}");

    let mut no_pieces = prepared_box();
    no_pieces.convex_pieces.clear();
    let err = stable_poses(&no_pieces, &drops(4), 0).unwrap_err();
    assert!(
        matches!(err, SceneError::Object { .. }) && err.to_string().contains("convex"),
        "{err}"
    );

    let mut flat = prepared_box();
    for v in &mut flat.convex_pieces[0].vertices {
        v.z = 0.0;
    }
    let err = stable_poses(&flat, &drops(4), 0).unwrap_err();
    assert!(err.to_string().contains("degenerate"), "{err}");

    let mut nan = prepared_box();
    nan.mesh.vertices[0].x = f64::NAN;
    let err = stable_poses(&nan, &drops(4), 0).unwrap_err();
    assert!(err.to_string().contains("non-finite"), "{err}");

    let found = stable_poses(&object, &drops(4), 0).unwrap();
    let mut faceless = prepared_box();
    faceless.mesh.faces.clear();
    faceless.mesh.face_parts.clear();
    assert!(PosedObject::new(&faceless, &found.poses[0]).is_err());
}
