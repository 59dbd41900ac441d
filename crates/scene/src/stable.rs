//! Stable poses on a table, from simulated drops.
//!
//! Each drop releases the object from a uniformly random orientation with its lowest point
//! `height_m` above a flat table and simulates it in rapier (the object a rigid body made of its
//! convex pieces, the table a fixed box, gravity 9.81 m/s²) until rapier puts it to sleep or
//! `settle_s` runs out. A settled drop rests on one face of the object; which face is told by the
//! direction that points down in the object's own frame, `d = Rᵀ·(0, 0, −1)`, whatever the
//! object's turn about the vertical and its place on the table. Drops whose `d` lie within
//! `merge_deg` of the first drop of a group join it (in drop order, so the grouping is
//! deterministic); a group's pose is the rotation taking its mean `d` to straight down, the
//! object lowered onto the table top with its centre of mass over the origin. That pose is then
//! placed on the table at rest and simulated for `check_s`: a group that tips over (a drop can
//! end balanced on an edge) is reported as unstable and not kept. Last, groups that are one
//! another turned by a rotation taking the object onto itself (a bottle lying on one facet of
//! its hull or the next) are merged into one pose (`merge_symmetric`).

use dexgrasp_mesh::PreparedObject;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rapier3d_f64::prelude::*;
use rayon::prelude::*;
use serde::Serialize;

use crate::config::DropConfig;
use crate::SceneError;

/// Domain tag of the drops' random streams ("tabletop"), so a seed shared with synthesis gives
/// unrelated numbers.
const DOMAIN: u64 = 0x7461_626c_6574_6f70;
/// Density of the simulated object, kg/m³ (a drop's outcome does not depend on it: every body
/// but the object is fixed).
const DENSITY: f64 = 500.0;
/// Below this height the object has fallen off the table, metres.
const FELL_BELOW_M: f64 = -0.05;
/// The table is a box this many metres on a side (its top at z = 0), much wider than any drop
/// strays.
const TABLE_SIDE_M: f64 = 4.0;

/// One way the object rests on the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StablePose {
    /// Object frame → table frame: rotation (the object's turn about the vertical is the one the
    /// shortest rotation from its down direction to straight down gives).
    pub rotation: UnitQuaternion<f64>,
    /// Object frame → table frame: translation, metres. The lowest point of the object's mesh is
    /// on the table top (z = 0) and its centre of mass above the origin.
    pub translation: Vector3<f64>,
    /// The direction that points down, in the object's frame (unit).
    pub down_in_object: Vector3<f64>,
    /// Fraction of the settled drops that ended in this pose.
    pub probability: f64,
    /// Settled drops that ended in this pose.
    pub drops: u32,
    /// How far the pose tipped in the stability check, degrees (0 when the check is off).
    pub check_tilt_deg: f64,
}

impl StablePose {
    /// Object frame → table frame.
    pub fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.translation), self.rotation)
    }
}

/// What became of the drops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct DropCounts {
    /// Drops simulated.
    pub drops: u32,
    /// Drops that came to rest on the table.
    pub settled: u32,
    /// Drops still moving after `settle_s`.
    pub unsettled: u32,
    /// Drops that left the table or whose simulation stopped being finite.
    pub fell: u32,
    /// Settled drops whose group failed the stability check.
    pub unstable: u32,
}

/// The stable poses of an object, most probable first, and what became of the drops.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StablePoses {
    /// The poses, by falling probability (ties: the one whose first drop came first).
    pub poses: Vec<StablePose>,
    /// What became of the drops.
    pub counts: DropCounts,
}

/// The object as the simulation holds it.
struct DropBody {
    pieces: Vec<SharedShape>,
    /// Vertices of the convex pieces (for the lowest point at release).
    piece_vertices: Vec<Point3<f64>>,
    /// Vertices of the mesh (for the lowest point of a stable pose).
    mesh_vertices: Vec<Point3<f64>>,
    center_of_mass: Point3<f64>,
    /// Area-weighted centroid of the mesh's surface: fixed by every symmetry of the mesh, where
    /// the centre of mass of the convex pieces (an approximation of the shape) may not be.
    surface_centroid: Point3<f64>,
}

impl DropBody {
    fn new(object: &PreparedObject) -> Result<Self, SceneError> {
        let fail =
            |message: String| SceneError::Object { object: object.category.clone(), message };
        if object.mesh.vertices.iter().any(|v| !v.coords.iter().all(|c| c.is_finite())) {
            return Err(fail("the mesh has non-finite vertices".into()));
        }
        let mut pieces = Vec::with_capacity(object.convex_pieces.len());
        let mut piece_vertices = Vec::new();
        let mut mass = 0.0;
        let mut moment = Vector3::zeros();
        for (i, piece) in object.convex_pieces.iter().enumerate() {
            let degenerate = || fail(format!("convex piece {i} is degenerate (flat or empty)"));
            let hull = SharedShape::convex_hull(&piece.vertices).ok_or_else(degenerate)?;
            let props = hull.mass_properties(DENSITY);
            // A flat piece's hull has no volume (a cubic millimetre is far below any real piece).
            if props.mass().is_nan() || props.mass() <= DENSITY * 1e-9 {
                return Err(degenerate());
            }
            mass += props.mass();
            moment += props.local_com.coords * props.mass();
            piece_vertices.extend_from_slice(&piece.vertices);
            pieces.push(hull);
        }
        if pieces.is_empty() || mass <= 0.0 || !mass.is_finite() {
            return Err(fail(
                "no convex pieces with volume (hint: prepare the object with a convex decomposition)"
                    .into(),
            ));
        }
        if object.mesh.vertices.is_empty() {
            return Err(fail("the mesh has no vertices".into()));
        }
        let (mut area, mut weighted) = (0.0, Vector3::zeros());
        for face in &object.mesh.faces {
            let [a, b, c] = face.map(|i| object.mesh.vertices.get(i as usize));
            if let (Some(a), Some(b), Some(c)) = (a, b, c) {
                let da = (b - a).cross(&(c - a)).norm() / 2.0;
                area += da;
                weighted += (a.coords + b.coords + c.coords) * (da / 3.0);
            }
        }
        let center_of_mass = Point3::from(moment / mass);
        let surface_centroid =
            if area > 0.0 { Point3::from(weighted / area) } else { center_of_mass };
        Ok(Self {
            pieces,
            piece_vertices,
            mesh_vertices: object.mesh.vertices.clone(),
            center_of_mass,
            surface_centroid,
        })
    }

    /// The pose with rotation `rotation`, its centre of mass above the origin and the lowest of
    /// `vertices` at height `lowest`.
    fn placed(
        &self,
        rotation: UnitQuaternion<f64>,
        vertices: &[Point3<f64>],
        lowest: f64,
    ) -> Isometry3<f64> {
        let min_z = vertices.iter().map(|v| (rotation * v).z).fold(f64::INFINITY, f64::min);
        let com = rotation * self.center_of_mass;
        Isometry3::from_parts(Translation3::new(-com.x, -com.y, lowest - min_z), rotation)
    }
}

/// How one simulated drop (or check) ended.
#[derive(Debug, Clone, Copy)]
enum Ending {
    /// At rest, with this orientation.
    Settled(UnitQuaternion<f64>),
    /// Still moving when the time ran out, with this orientation then.
    Unsettled(UnitQuaternion<f64>),
    /// Off the table, or the simulation stopped being finite.
    Fell,
}

/// Simulates the object released at `start` until it sleeps or `limit_s` runs out.
fn simulate(body: &DropBody, start: Isometry3<f64>, config: &DropConfig, limit_s: f64) -> Ending {
    let mut params = IntegrationParameters { dt: config.dt, ..Default::default() };
    // Object-scale tolerances: rapier's defaults (1 mm slop at length unit 1 m) scaled to 0.1 mm.
    params.length_unit = 0.1;
    let mut bodies = RigidBodySet::new();
    let mut colliders = ColliderSet::new();
    let half = TABLE_SIDE_M / 2.0;
    let table = bodies.insert(RigidBodyBuilder::fixed().translation(vector![0.0, 0.0, -0.05]));
    colliders.insert_with_parent(
        ColliderBuilder::cuboid(half, half, 0.05)
            .friction(config.friction)
            .restitution(config.restitution),
        table,
        &mut bodies,
    );
    let mut object = RigidBodyBuilder::dynamic().pose(start).can_sleep(true).build();
    // rapier compares linear speeds in length units (`params.length_unit`).
    *object.activation_mut() = RigidBodyActivation {
        normalized_linear_threshold: config.sleep_speed_m_s / params.length_unit,
        angular_threshold: config.sleep_rad_s,
        time_until_sleep: config.sleep_after_s,
        ..RigidBodyActivation::active()
    };
    let handle = bodies.insert(object);
    for piece in &body.pieces {
        let collider = ColliderBuilder::new(piece.clone())
            .density(DENSITY)
            .friction(config.friction)
            .restitution(config.restitution)
            .build();
        colliders.insert_with_parent(collider, handle, &mut bodies);
    }
    let mut pipeline = PhysicsPipeline::new();
    let mut islands = IslandManager::new();
    let mut broad_phase = DefaultBroadPhase::default();
    let mut narrow_phase = NarrowPhase::new();
    let mut impulse_joints = ImpulseJointSet::new();
    let mut multibody_joints = MultibodyJointSet::new();
    let mut ccd = CCDSolver::new();
    let gravity = vector![0.0, 0.0, -9.81];
    let steps = (limit_s / config.dt).ceil() as usize;
    for _ in 0..steps {
        pipeline.step(
            &gravity,
            &params,
            &mut islands,
            &mut broad_phase,
            &mut narrow_phase,
            &mut bodies,
            &mut colliders,
            &mut impulse_joints,
            &mut multibody_joints,
            &mut ccd,
            &(),
            &(),
        );
        let b = &bodies[handle];
        let pose = b.position();
        let finite = pose
            .translation
            .vector
            .iter()
            .chain(pose.rotation.coords.iter())
            .all(|c| c.is_finite());
        if !finite || pose.translation.vector.z < FELL_BELOW_M {
            return Ending::Fell;
        }
        if b.is_sleeping() {
            return Ending::Settled(pose.rotation);
        }
    }
    Ending::Unsettled(bodies[handle].position().rotation)
}

/// A uniformly random rotation: a normalised 4-vector of independent standard normals.
fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    loop {
        let q: [f64; 4] = std::array::from_fn(|_| rng.sample(StandardNormal));
        let quaternion = nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]);
        if quaternion.norm() > 1e-6 {
            return UnitQuaternion::from_quaternion(quaternion);
        }
    }
}

/// The shortest rotation taking `down` (unit, object frame) to straight down.
fn resting_rotation(down: &Vector3<f64>) -> UnitQuaternion<f64> {
    let target = -Vector3::z();
    UnitQuaternion::rotation_between(down, &target).unwrap_or_else(|| {
        // `down` points straight up: turn half a turn about x.
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    })
}

/// Finds the stable poses of `object` by `config.drops` drops seeded with `seed`.
pub fn stable_poses(
    object: &PreparedObject,
    config: &DropConfig,
    seed: u64,
) -> Result<StablePoses, SceneError> {
    crate::TabletopConfig { drops: config.clone(), ..Default::default() }.validate()?;
    let body = DropBody::new(object)?;
    let endings: Vec<Ending> = (0..u64::from(config.drops))
        .into_par_iter()
        .map(|index| {
            let rotation = random_rotation(&mut crate::rng::stream(DOMAIN, seed, index));
            let start = body.placed(rotation, &body.piece_vertices, config.height_m);
            simulate(&body, start, config, config.settle_s)
        })
        .collect();

    let mut counts = DropCounts { drops: config.drops, ..DropCounts::default() };
    // Groups in order of their first drop: (first member's down direction, sum of members'
    // down directions, members).
    let mut groups: Vec<(Vector3<f64>, Vector3<f64>, u32)> = Vec::new();
    let merge_cos = config.merge_deg.to_radians().cos();
    for ending in &endings {
        match *ending {
            Ending::Settled(rotation) => {
                counts.settled += 1;
                let down = rotation.inverse() * -Vector3::z();
                match groups.iter_mut().find(|(first, _, _)| first.dot(&down) >= merge_cos) {
                    Some((_, sum, members)) => {
                        *sum += down;
                        *members += 1;
                    }
                    None => groups.push((down, down, 1)),
                }
            }
            Ending::Unsettled(_) => counts.unsettled += 1,
            Ending::Fell => counts.fell += 1,
        }
    }

    // The groups' checks are independent simulations: run them in parallel, keep their order.
    let checked: Vec<(StablePose, bool)> = groups
        .par_iter()
        .map(|(first, sum, members)| {
            let down = sum.try_normalize(1e-12).unwrap_or(*first);
            let rotation = resting_rotation(&down);
            let pose = body.placed(rotation, &body.mesh_vertices, 0.0);
            let (tilt, stable) = if config.check_s > 0.0 {
                // Released 0.5 mm above the table top so it starts out of contact.
                let start = body.placed(rotation, &body.piece_vertices, 5e-4);
                match simulate(&body, start, config, config.check_s) {
                    Ending::Fell => (180.0, false),
                    // Still moving at the end of the check or at rest: where did it get to?
                    Ending::Settled(end) | Ending::Unsettled(end) => {
                        let now_down = end.inverse() * -Vector3::z();
                        let tilt = now_down.dot(&down).clamp(-1.0, 1.0).acos().to_degrees();
                        (tilt, tilt <= config.check_max_deg)
                    }
                }
            } else {
                (0.0, true)
            };
            let pose = StablePose {
                rotation,
                translation: pose.translation.vector,
                down_in_object: down,
                probability: 0.0,
                drops: *members,
                check_tilt_deg: tilt,
            };
            (pose, stable)
        })
        .collect();

    let mut poses = Vec::new();
    for (mut pose, stable) in checked {
        if stable {
            pose.probability = f64::from(pose.drops) / f64::from(counts.settled.max(1));
            poses.push(pose);
        } else {
            counts.unstable += pose.drops;
        }
    }
    // Stable sort: ties keep the order of their first drop.
    poses.sort_by_key(|pose| std::cmp::Reverse(pose.drops));
    if config.merge_symmetric && poses.len() > 1 {
        poses = merge_symmetric(object, &body, poses, config.symmetry_tol_m, counts.settled);
    }
    Ok(StablePoses { poses, counts })
}

/// Surface samples the symmetry test uses, at most.
const SYMMETRY_SAMPLES: usize = 384;
/// Fraction of the samples whose signed distance a turn must keep for two poses to be one.
const SYMMETRY_AGREEMENT: f64 = 0.97;
/// Turns about the vertical of the coarse search (every 2°), and the samples it uses at most.
const SYMMETRY_COARSE_TURNS: usize = 180;
const SYMMETRY_COARSE_SAMPLES: usize = 48;

/// Merges poses that are the same resting configuration up to a rotational symmetry of the
/// object: poses `A` and `B` (object → table) are one when some turn `Rz(θ)` about the vertical
/// through the posed surface centroid makes `B⁻¹·Rz(θ)·A` keep the signed distance of the
/// object's surface samples, that is, it is a rotation taking the object onto itself. Poses are
/// taken most probable first; each joins the first earlier pose it matches, which keeps its
/// orientation and gains its drops.
fn merge_symmetric(
    object: &PreparedObject,
    body: &DropBody,
    poses: Vec<StablePose>,
    tol: f64,
    settled: u32,
) -> Vec<StablePose> {
    let step = object.samples.len().div_ceil(SYMMETRY_SAMPLES).max(1);
    let samples: Vec<Point3<f64>> = object.samples.iter().step_by(step).map(|s| s.point).collect();
    // A symmetry keeps every point's signed distance (samples of parts that overlap lie inside
    // the object's surface, not on it).
    let distances: Vec<f64> = samples.iter().map(|p| object.signed_distance(p)).collect();
    if samples.is_empty() {
        return poses;
    }
    // Each pose's samples relative to its posed surface centroid, and its object → table map.
    let placed: Vec<(Isometry3<f64>, Vec<Vector3<f64>>)> = poses
        .iter()
        .map(|pose| {
            let iso = body.placed(pose.rotation, &body.mesh_vertices, 0.0);
            let centroid = iso * body.surface_centroid;
            (iso, samples.iter().map(|p| iso * p - centroid).collect())
        })
        .collect();
    let top = |cloud: &[Vector3<f64>]| cloud.iter().map(|p| p.z).fold(f64::MIN, f64::max);
    let mut kept: Vec<(usize, StablePose)> = Vec::new();
    for (i, pose) in poses.into_iter().enumerate() {
        let same = kept.iter().position(|(j, _)| {
            let (a, b) = (&placed[i], &placed[*j]);
            (top(&a.1) - top(&b.1)).abs() <= tol
                && congruent(object, &a.1, &distances, &(b.0, b.0 * body.surface_centroid), tol)
        });
        match same {
            Some(k) => kept[k].1.drops += pose.drops,
            None => kept.push((i, pose)),
        }
    }
    let mut merged: Vec<StablePose> = kept.into_iter().map(|(_, p)| p).collect();
    for pose in &mut merged {
        pose.probability = f64::from(pose.drops) / f64::from(settled.max(1));
    }
    merged.sort_by_key(|pose| std::cmp::Reverse(pose.drops));
    merged
}

/// Whether the samples `a` of one pose (relative to its posed surface centroid, with their signed
/// distances `distances`) turned about the vertical by some `θ` keep their signed distances in
/// pose `b` (object → table map and posed centroid), at least [`SYMMETRY_AGREEMENT`] of them
/// within `tol`. `θ` is searched coarse to fine on a subset of the samples: every 2°, then
/// every 0.1° within 2° of the three best, then the best is checked on all of them.
fn congruent(
    object: &PreparedObject,
    a: &[Vector3<f64>],
    distances: &[f64],
    b: &(Isometry3<f64>, Point3<f64>),
    tol: f64,
) -> bool {
    let to_b = b.0.inverse();
    let gap = |theta: f64, i: usize| {
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
        (object.signed_distance(&(to_b * (b.1 + turn * a[i]))) - distances[i]).abs()
    };
    let stride = a.len().div_ceil(SYMMETRY_COARSE_SAMPLES).max(1);
    // A robust score: the mean gap of the subset, each gap capped at ten tolerances.
    let score = |theta: f64| {
        let (sum, n) = (0..a.len())
            .step_by(stride)
            .fold((0.0, 0.0), |(sum, n), i| (sum + gap(theta, i).min(10.0 * tol), n + 1.0));
        sum / n
    };
    let coarse_step = std::f64::consts::TAU / SYMMETRY_COARSE_TURNS as f64;
    let mut coarse: Vec<(f64, f64)> = (0..SYMMETRY_COARSE_TURNS)
        .map(|k| {
            let theta = k as f64 * coarse_step;
            (score(theta), theta)
        })
        .collect();
    coarse.sort_by(|x, y| x.0.total_cmp(&y.0));
    let fine_step = coarse_step / 20.0;
    let best = coarse
        .iter()
        .take(3)
        .flat_map(|&(_, theta)| (-20..=20).map(move |k| theta + f64::from(k) * fine_step))
        .map(|theta| (score(theta), theta))
        .min_by(|x, y| x.0.total_cmp(&y.0));
    let Some((_, theta)) = best else { return false };
    let needed = (SYMMETRY_AGREEMENT * a.len() as f64).ceil() as usize;
    (0..a.len()).filter(|&i| gap(theta, i) <= tol).count() >= needed
}
