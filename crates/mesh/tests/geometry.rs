//! Numerical checks against analytic shapes: OBBs, exact and grid signed distances, repair.

mod common;

use dexgrasp_mesh::shapes::{combine, cuboid, cylinder, sphere};
use dexgrasp_mesh::{
    obb::fit_obb, prepare, topology, LoadedObject, PrepareConfig, PreparedObject, RawMesh,
};
use nalgebra::{Point3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn loaded(mesh: RawMesh) -> LoadedObject {
    LoadedObject::in_memory("shape", mesh)
}

/// Fast settings for tests that do not look at the decomposition.
fn test_cfg() -> PrepareConfig {
    PrepareConfig { vhacd_resolution: 24, samples_per_part: 256, ..PrepareConfig::default() }
}

#[test]
fn obb_of_a_rotated_box_is_the_box() {
    let half = Vector3::new(0.10, 0.04, 0.025);
    let mut b = cuboid("box", Point3::origin(), half);
    let rot = Rotation3::from_euler_angles(0.3, -0.7, 1.1);
    let shift = Vector3::new(0.01, -0.02, 0.03);
    for v in &mut b.vertices {
        *v = rot * *v + shift;
    }
    let obb = fit_obb(&b.vertices).unwrap();
    let expected = [0.20, 0.08, 0.05];
    for (i, want) in expected.iter().enumerate() {
        let rel = (obb.extents[i] - want).abs() / want;
        assert!(rel < 0.01, "extent {i}: {} vs {want}", obb.extents[i]);
    }
    assert!((obb.center.coords - shift).norm() < 0.002, "centre {:?}", obb.center);
    // The longest axis is the box's rotated x axis (up to sign).
    let x = rot * Vector3::x();
    assert!(obb.axes[0].dot(&x).abs() > 0.9999, "axis {:?} vs {x:?}", obb.axes[0]);
    assert!((obb.axes[0].cross(&obb.axes[1]) - obb.axes[2]).norm() < 1e-9);
}

/// Above `OBB_EXACT_POINTS` the orientation is searched on extreme points: a densely sampled
/// rotated box is still recovered, and the box of a fine sphere encloses every vertex
/// and is within half a per cent of the sphere's cube.
#[test]
fn obb_of_a_large_point_set_encloses_it_and_stays_tight() {
    use dexgrasp_mesh::obb::OBB_EXACT_POINTS;
    let half = Vector3::new(0.10, 0.04, 0.025);
    let rot = Rotation3::from_euler_angles(0.3, -0.7, 1.1);
    let shift = Vector3::new(0.01, -0.02, 0.03);
    // Points on the box's six faces, a 60 × 60 grid each.
    let mut points = Vec::new();
    for axis in 0..3 {
        for side in [-1.0, 1.0] {
            for i in 0..60 {
                for j in 0..60 {
                    let (a, b) = (i as f64 / 59.0 * 2.0 - 1.0, j as f64 / 59.0 * 2.0 - 1.0);
                    let mut local = Vector3::zeros();
                    local[axis] = side * half[axis];
                    local[(axis + 1) % 3] = a * half[(axis + 1) % 3];
                    local[(axis + 2) % 3] = b * half[(axis + 2) % 3];
                    points.push(Point3::from(rot * local + shift));
                }
            }
        }
    }
    assert!(points.len() > OBB_EXACT_POINTS);
    let obb = fit_obb(&points).unwrap();
    for (i, want) in [0.20, 0.08, 0.05].iter().enumerate() {
        // The orientation search stops at 1e-5 rad steps: some µm on a box of 0.2 m.
        let rel = (obb.extents[i] - want).abs() / want;
        assert!(rel < 1e-4, "extent {i}: {} vs {want}", obb.extents[i]);
    }
    assert!(obb.axes[0].dot(&(rot * Vector3::x())).abs() > 1.0 - 1e-8, "{:?}", obb.axes[0]);

    let fine = sphere("ball", Point3::origin(), 0.05, 200, 200);
    assert!(fine.vertices.len() > 5 * OBB_EXACT_POINTS);
    let obb = fit_obb(&fine.vertices).unwrap();
    for v in &fine.vertices {
        let local = v - obb.center;
        for k in 0..3 {
            let t = obb.axes[k].dot(&local).abs();
            assert!(t <= obb.extents[k] / 2.0 + 1e-12, "vertex {v:?} outside along axis {k}");
        }
    }
    // The tightest box of the sphere is its 0.1 m cube, which holds the tessellation too.
    let volume = obb.extents.x * obb.extents.y * obb.extents.z;
    assert!(volume < 1.005 * 0.1f64.powi(3), "volume {volume} against the 1e-3 m³ cube");
}

fn sdf_sphere(p: &Point3<f64>, c: &Point3<f64>, r: f64) -> f64 {
    (p - c).norm() - r
}

fn sdf_box(p: &Point3<f64>, c: &Point3<f64>, half: &Vector3<f64>) -> f64 {
    // Inigo Quilez's exact box distance: |max(q, 0)| + min(max_i q_i, 0), q = |p − c| − h.
    let q = (p - c).abs() - half;
    q.sup(&Vector3::zeros()).norm() + q.max().min(0.0)
}

fn sdf_cylinder(p: &Point3<f64>, base: &Point3<f64>, r: f64, h: f64) -> f64 {
    let d = p - base;
    let radial = (d.x * d.x + d.y * d.y).sqrt() - r;
    let axial = (d.z - h / 2.0).abs() - h / 2.0;
    let outside = Vector3::new(radial.max(0.0), axial.max(0.0), 0.0).norm();
    outside + radial.max(axial).min(0.0)
}

/// Random points within `band` of the surface, in the normalised frame.
fn near_surface_points(
    obj: &PreparedObject,
    truth: &dyn Fn(&Point3<f64>) -> f64,
    band: f64,
    n: usize,
) -> Vec<Point3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (lo, hi) = obj.mesh.bounds().unwrap();
    let mut out = Vec::new();
    while out.len() < n {
        let p = Point3::new(
            rng.gen_range(lo.x - band..hi.x + band),
            rng.gen_range(lo.y - band..hi.y + band),
            rng.gen_range(lo.z - band..hi.z + band),
        );
        if truth(&p).abs() < band {
            out.push(p);
        }
    }
    out
}

/// Checks exact and grid SDF against `truth` (already in the normalised frame).
fn check_sdf(
    obj: &PreparedObject,
    truth: &dyn Fn(&Point3<f64>) -> f64,
    exact_tol: f64,
    name: &str,
) {
    let points = near_surface_points(obj, truth, 0.02, 3000);
    let mut worst_exact: f64 = 0.0;
    let mut worst_grid: f64 = 0.0;
    for p in &points {
        let t = truth(p);
        worst_exact = worst_exact.max((obj.signed_distance(p) - t).abs());
        worst_grid = worst_grid.max((obj.sdf_grid().eval(p) - t).abs());
    }
    assert!(worst_exact < exact_tol, "{name}: exact SDF error {worst_exact}");
    assert!(worst_grid < 1e-3, "{name}: grid SDF error {worst_grid} m");
    // Far outside the grid the fallback stays close (upper-bound extension).
    let far = Point3::new(1.0, 0.5, -0.7);
    let (g, e) = (obj.sdf_grid().eval(&far), truth(&far));
    assert!(g >= e - 1e-3 && g < e + 0.05, "{name}: far value {g} vs {e}");
}

#[test]
fn sdf_of_a_box() {
    let half = Vector3::new(0.08, 0.05, 0.04);
    let obj = prepare(loaded(cuboid("box", Point3::origin(), half)), &test_cfg()).unwrap();
    assert_eq!(obj.transform.scale, 1.0);
    let c = obj.transform.apply(&Point3::origin());
    check_sdf(&obj, &|p| sdf_box(p, &c, &half), 1e-9, "box");
}

#[test]
fn sdf_of_a_sphere() {
    let r = 0.1;
    let obj = prepare(loaded(sphere("ball", Point3::origin(), r, 64, 128)), &test_cfg()).unwrap();
    assert_eq!(obj.transform.scale, 1.0);
    let c = obj.transform.apply(&Point3::origin());
    // Faceting: the chord sagitta r (1 − cos(π/128)) ≈ 30 µm along each of the two tessellation
    // directions; a triangle's interior deviates by up to about their sum (~60 µm), so the
    // mesh-vs-sphere gap, not the SDF code, sets this 0.1 mm tolerance.
    check_sdf(&obj, &|p| sdf_sphere(p, &c, r), 1e-4, "sphere");
}

#[test]
fn sdf_of_a_cylinder() {
    let (r, h) = (0.06, 0.2);
    let base = Point3::new(0.0, 0.0, -0.1);
    let obj = prepare(loaded(cylinder("can", base, r, h, 192)), &test_cfg()).unwrap();
    let b = obj.transform.apply(&base);
    check_sdf(&obj, &|p| sdf_cylinder(p, &b, r, h), 5e-5, "cylinder");
}

#[test]
fn grid_gradient_matches_finite_differences() {
    let cfg = PrepareConfig { sdf_spacing: 0.01, ..test_cfg() };
    let obj = prepare(loaded(sphere("ball", Point3::origin(), 0.1, 48, 96)), &cfg).unwrap();
    let grid = obj.sdf_grid();
    let eps = 1e-7;
    for p in [
        Point3::new(0.1113, 0.0237, -0.0311),
        Point3::new(-0.0412, 0.0519, 0.0613),
        Point3::new(0.3101, -0.2033, 0.0517), // outside the grid box
    ] {
        let (_, g) = grid.eval_with_gradient(&p);
        for a in 0..3 {
            let mut d = Vector3::zeros();
            d[a] = eps;
            let fd = (grid.eval(&(p + d)) - grid.eval(&(p - d))) / (2.0 * eps);
            assert!((fd - g[a]).abs() < 1e-5, "axis {a} at {p:?}: {fd} vs {}", g[a]);
        }
    }
}

#[test]
fn closest_point_and_nearest_part_on_two_boxes() {
    let a = cuboid("left", Point3::new(-0.06, 0.0, 0.0), Vector3::new(0.05, 0.05, 0.05));
    let b = cuboid("right", Point3::new(0.06, 0.0, 0.0), Vector3::new(0.05, 0.05, 0.05));
    let obj = prepare(loaded(combine(&[a, b])), &test_cfg()).unwrap();
    let t = obj.transform;
    // A point 3 cm above the right box's top face.
    let p = t.apply(&Point3::new(0.06, 0.0, 0.08));
    let cp = obj.closest_point(&p);
    assert!((cp.signed_distance - 0.03 * t.scale).abs() < 1e-9);
    assert!((cp.normal - Vector3::z()).norm() < 1e-9);
    assert_eq!(obj.part_index("right"), Some(cp.part as usize));
    let (part, dist) = obj.nearest_part(&p);
    assert_eq!(obj.mesh.part_names[part], "right");
    assert!((dist - 0.03 * t.scale).abs() < 1e-9);
    // Distance to the other part: from (0.06, 0, 0.08) to the left box edge at (-0.01, y, 0.05).
    let left = obj.part_index("left").unwrap();
    let on_left = obj.closest_point_on_part(&p, left);
    let expected = (0.07f64.powi(2) + 0.03f64.powi(2)).sqrt() * t.scale;
    assert!((on_left.signed_distance - expected).abs() < 1e-9);
    // Inside the left box: negative distance.
    let q = t.apply(&Point3::new(-0.06, 0.0, 0.0));
    assert!((obj.signed_distance(&q) + 0.05 * t.scale).abs() < 1e-9);
    assert_eq!(obj.samples_outside_part(left).filter(|s| s.part as usize == left).count(), 0);
}

/// The part distance grid: near the part it is the object's signed distance, near the other
/// part it is the distance to the part (not to the nearby surface), and it matches the exact
/// part distance wherever it is exact.
#[test]
fn the_part_distance_grid_measures_to_its_part_only() {
    let a = cuboid("left", Point3::new(-0.06, 0.0, 0.0), Vector3::new(0.05, 0.05, 0.05));
    let b = cuboid("right", Point3::new(0.06, 0.0, 0.0), Vector3::new(0.05, 0.05, 0.05));
    let obj = prepare(loaded(combine(&[a, b])), &test_cfg()).unwrap();
    let t = obj.transform;
    let right = obj.part_index("right").unwrap();
    let grid = obj.part_distance_grid(right);
    assert!(std::sync::Arc::ptr_eq(&grid, &obj.part_distance_grid(right)), "built once");
    assert!(grid.is_consistent());
    let s = t.scale;
    let tolerance = 2.0 * grid.spacing;
    // Above the right box's top face, 1 cm out, and 1 cm inside it: ±1 cm.
    let above = t.apply(&Point3::new(0.06, 0.0, 0.06));
    assert!((grid.eval(&above) - 0.01 * s).abs() < tolerance, "{}", grid.eval(&above));
    let inside = t.apply(&Point3::new(0.06, 0.0, 0.04));
    assert!((grid.eval(&inside) + 0.01 * s).abs() < tolerance, "{}", grid.eval(&inside));
    // 1 cm above the left box: the object is 1 cm away, the right part 7.07 cm.
    let over_left = t.apply(&Point3::new(-0.06, 0.0, 0.06));
    let to_right = (0.07f64.powi(2) + 0.01f64.powi(2)).sqrt() * s;
    assert!((obj.signed_distance(&over_left) - 0.01 * s).abs() < 1e-9);
    assert!(
        (grid.eval(&over_left) - to_right).abs() < 4.0 * tolerance,
        "{}",
        grid.eval(&over_left)
    );
    // Grid nodes within the band are the exact part distance.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut checked = 0;
    for _ in 0..200 {
        let node = [0, 1, 2].map(|a| rng.gen_range(0..grid.dims[a]));
        let p = grid.origin
            + Vector3::new(node[0] as f64, node[1] as f64, node[2] as f64) * grid.spacing;
        let exact = obj.distance_to_part(&p, right);
        if exact > 0.02 {
            continue;
        }
        assert!((grid.eval(&p).abs() - exact).abs() < 1e-6, "node {node:?}");
        checked += 1;
    }
    assert!(checked > 0, "some sampled node lies within the band");
}

#[test]
fn hole_is_repaired_into_a_closed_surface() {
    let r = 0.1;
    // A hole: every face with a corner above z = 0.9 r dropped.
    let ball = common::open_ball(r, 32, 64);
    assert!(!topology::is_watertight(&ball));
    let cfg = PrepareConfig { remesh_resolution: 64, sdf_spacing: 0.01, ..test_cfg() };
    let obj = prepare(loaded(ball), &cfg).unwrap();
    assert!(!obj.watertight);
    assert_eq!(obj.repair_path, "voxel-winding-remesh");
    assert!(topology::is_watertight(&obj.mesh), "the rebuilt surface is closed");
    let c = obj.transform.apply(&Point3::origin());
    // The hole (rim at z = 0.9 r) is closed by a cap near the rim's plane.
    assert!(obj.signed_distance(&c) < -0.85 * r * obj.transform.scale);
    // Away from the hole the rebuilt surface follows the sphere within about a voxel.
    let (lo, hi) = obj.mesh.bounds().unwrap();
    let voxel = (hi - lo).max() / cfg.remesh_resolution as f64;
    for v in obj.mesh.vertices.iter().filter(|v| (*v - c).z < 0.8 * r * obj.transform.scale) {
        let err = ((v - c).norm() - r * obj.transform.scale).abs();
        assert!(err < 1.5 * voxel, "vertex off the sphere by {err}");
    }
}

#[test]
fn samples_are_on_the_surface_outward_and_deterministic() {
    let ball = sphere("ball", Point3::origin(), 0.1, 24, 48);
    let cfg = test_cfg();
    let a = prepare(loaded(ball.clone()), &cfg).unwrap();
    let b = prepare(loaded(ball.clone()), &cfg).unwrap();
    assert_eq!(a.samples, b.samples);
    assert_eq!(a.samples.len(), cfg.samples_per_part);
    let c = a.transform.apply(&Point3::origin());
    for s in &a.samples {
        assert!(a.signed_distance(&s.point).abs() < 1e-9);
        assert!(s.normal.dot(&(s.point - c)) > 0.0, "normal points outward");
    }
    let other = prepare(loaded(ball), &PrepareConfig { seed: 1, ..cfg.clone() }).unwrap();
    assert_ne!(a.samples, other.samples);
}

#[test]
fn bytes_round_trip_and_thread_count_independence() {
    let mesh = combine(&[
        cuboid("a", Point3::new(0.0, 0.0, 0.0), Vector3::new(0.05, 0.04, 0.03)),
        cylinder("b", Point3::new(0.0, 0.0, 0.03), 0.02, 0.1, 32),
    ]);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| prepare(loaded(mesh.clone()), &test_cfg()).unwrap())
    };
    let one = run(1);
    let two = run(2);
    let bytes = one.to_bytes();
    assert_eq!(bytes, two.to_bytes(), "same output whatever the thread count");
    let back = PreparedObject::from_bytes(&bytes).unwrap();
    assert_eq!(back.to_bytes(), bytes);
    let p = Point3::new(0.03, 0.01, 0.2);
    assert_eq!(back.signed_distance(&p), one.signed_distance(&p));
    assert!(PreparedObject::from_bytes(&bytes[..bytes.len() / 2]).is_err());
}

#[test]
fn distances_from_far_and_non_finite_points_are_answers_not_panics() {
    let half = Vector3::new(0.05, 0.03, 0.02);
    let obj = prepare(loaded(cuboid("box", Point3::origin(), half)), &test_cfg()).unwrap();
    let s = obj.transform.scale;
    let face = half.x * s; // the +x face's distance from the origin, normalised frame
    for x in [10.0, 1e7, 1e154, 1e300, f64::MAX] {
        let p = Point3::new(x, 0.0, 0.0);
        let expected = x - face;
        let tolerance = 1e-12 * x + 1e-6;
        let d = obj.signed_distance(&p);
        assert!((d - expected).abs() <= tolerance, "at x = {x:e}: {d:e}, expected {expected:e}");
        let cp = obj.closest_point(&p);
        assert!((cp.point.x - face).abs() < 1e-6, "at x = {x:e}: closest point {:?}", cp.point);
        let on_part = obj.closest_point_on_part(&p, 0);
        assert!((on_part.signed_distance - expected).abs() <= tolerance, "at x = {x:e}");
        let (part, to_part) = obj.nearest_part(&p);
        assert_eq!(part, 0);
        assert!((to_part - expected).abs() <= tolerance, "at x = {x:e}: {to_part:e}");
        assert!((obj.distance_to_part(&p, 0) - expected).abs() <= tolerance, "at x = {x:e}");
    }
    let inf = Point3::new(f64::INFINITY, 0.0, 0.0);
    assert_eq!(obj.signed_distance(&inf), f64::INFINITY);
    assert_eq!(obj.nearest_part(&inf).1, f64::INFINITY);
    let nan = Point3::new(f64::NAN, 0.0, 0.0);
    assert!(obj.signed_distance(&nan).is_nan());
    assert!(obj.distance_to_part(&nan, 0).is_nan());
}
