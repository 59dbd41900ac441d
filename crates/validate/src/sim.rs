//! The gravity test in rapier (DexVLG §4.4, following DexGraspBench's `fc_mocap` protocol).
//!
//! * The palm is a fixed body at the grasp's palm pose; every finger link is a dynamic body joined
//!   to its parent by a rapier **impulse joint** (maximal coordinates), one revolute joint per
//!   finger joint, keeping its joint limits ([`Articulation::Impulse`], the default).
//! * Each joint is driven by a PD law with a torque limit, `τ = clamp(kp·(target − θ), ±τ_max)`,
//!   realised as a **torque-capped velocity servo**: before every step the joint's motor is set to
//!   the velocity `(target − θ)/T` (a rigid velocity constraint) with its force capped at
//!   `min(τ_max, kp·|target − θ|)`. A finger that is free moves to its target with time constant
//!   `T`; a finger blocked by the object presses with the PD torque, up to the limit.
//!   rapier's own soft PD motor (`MotorModel::ForceBased`) is not used on these joints: its
//!   implicit spring acts through the constraint's effective mass, and for 5–20 g finger links
//!   it never builds the PD torque within the solver's iterations (joint impulses are not
//!   warm-started from step to step) — the two-pad gripper of `tests/gripper.rs` held 2 N along
//!   its pads with it, 4 N with the servo (`sim::tests::gripper_holding_is_finite_and_torque_bound`).
//! * [`Articulation::Multibody`] (reduced coordinates, rapier's multibody PD motors) is kept for
//!   comparison: it is 4× slower on the Shadow hand (0.4 vs 1.6 candidates/s on one core, hammer
//!   handle) and squeezed objects blow up with friction above 1 (objects flung metres at μ = 3).
//! * The joint frames are built so the multibody's zero coordinate *is* the pregrasp:
//!   `frame₁ = origin_in_parent · R(axis, q_pre) · F`, `frame₂ = F` with `F` a rotation taking
//!   rapier's X axis to the joint axis; hand angle `q = q_pre + θ`.
//! * The object is one dynamic body made of its convex pieces, mass `object_mass_kg` spread
//!   uniformly by volume, at rest at the identity (its normalised frame is the world).
//! * Hand links collide with the object only (collision groups): hand–hand contacts are not
//!   simulated; the static self-penetration check covers them at the grasp. With the palm fixed,
//!   a finger touching nothing therefore cannot act on the object: once all of its links are at
//!   rest they sleep (`finger_sleep_after_s`; the solver skips them) until the object touches
//!   one. The object never sleeps.
//! * No gravity anywhere. Closing: the motor targets move from the pregrasp to the grasp in
//!   `closing_waypoints` linear waypoints of `steps_per_waypoint` steps, then to the squeeze the
//!   same way. Then for each of ±x, ±y, ±z, from a **clone of the post-closing world**, a constant
//!   force `m·g` along the direction acts on the object's centre of mass for `push_duration_s`.
//!   The six pushes are independent and run as parallel tasks ([`gravity_test`]).
//!   The simulation is deterministic (fixed `dt`, fixed iterations, single-threaded; which free
//!   finger links sleep, `finger_sleep_after_s`, is part of the cloned state), so a clone of the
//!   closed world evolves exactly like re-running the closing from a fresh start;
//!   `tests/gripper.rs::a_fresh_re_simulation_reproduces_the_cloned_world_bit_for_bit` checks
//!   the two are bit-identical.
//! * A direction passes when, relative to the object's pose before closing, its centre of mass
//!   moved less than `max_translation_mm` and it turned less than `max_rotation_deg`.

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;
use rayon::prelude::*;

use crate::config::{Articulation, SimConfig};
use crate::hand_spec::HandSpec;
use crate::ValidateError;

/// The six push directions with their record keys, in DexGraspBench's order.
pub const DIRECTIONS: [(&str, [f64; 3]); 6] = [
    ("-x", [-1.0, 0.0, 0.0]),
    ("+x", [1.0, 0.0, 0.0]),
    ("-y", [0.0, -1.0, 0.0]),
    ("+y", [0.0, 1.0, 0.0]),
    ("-z", [0.0, 0.0, -1.0]),
    ("+z", [0.0, 0.0, 1.0]),
];

/// Damping factor of the velocity servos, N·m·s/rad: large enough that the velocity constraint
/// is rigid (its softness `1/(dt·c)` is negligible next to a finger link's inverse inertia), so
/// the only limit on the servo's torque is its cap.
const SERVO_DAMPING: f64 = 1e3;

const HAND_GROUP: Group = Group::GROUP_1;
const OBJECT_GROUP: Group = Group::GROUP_2;

/// The object as the simulation holds it: convex hulls of its pieces.
#[derive(Clone)]
pub(crate) struct SimObject {
    pieces: Vec<SharedShape>,
    density: f64,
}

impl SimObject {
    /// Builds convex hulls of the pieces and the density giving `mass_kg`.
    pub(crate) fn new(
        name: &str,
        pieces: &[Vec<Point3<f64>>],
        mass_kg: f64,
    ) -> Result<Self, ValidateError> {
        let fail = |message: String| ValidateError::Object { object: name.to_owned(), message };
        let mut hulls = Vec::with_capacity(pieces.len());
        let mut volume = 0.0;
        for (i, piece) in pieces.iter().enumerate() {
            let hull = SharedShape::convex_hull(piece)
                .ok_or_else(|| fail(format!("convex piece {i} is degenerate (flat or empty)")))?;
            volume += hull.mass_properties(1.0).mass();
            hulls.push(hull);
        }
        if hulls.is_empty() || volume <= 0.0 {
            return Err(fail(
                "no convex pieces with volume (hint: prepare the object with a convex decomposition)"
                    .into(),
            ));
        }
        Ok(Self { pieces: hulls, density: mass_kg / volume })
    }
}

/// Outcome of one push direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PushOutcome {
    pub ok: bool,
    /// The simulation produced a non-finite body state (it failed numerically): the push fails
    /// and reports the object's motion at its last finite state.
    pub unstable: bool,
    pub translation_mm: f64,
    pub rotation_deg: f64,
    /// Steps simulated (fewer than the push's duration when it failed or settled early).
    pub steps: usize,
}

/// A complete rapier world holding the hand and the object.
#[derive(Clone)]
pub(crate) struct World {
    params: IntegrationParameters,
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    ccd: CCDSolver,
    object: RigidBodyHandle,
    /// `(joint index, joint handle)` of every driven joint.
    joints: Vec<(usize, DrivenJoint)>,
    pregrasp: Vec<f64>,
    /// Servo target of every joint, relative to the pregrasp (impulse articulation).
    targets: Vec<f64>,
    /// Object pose before closing (the identity: its normalised frame is the world).
    object_start: Isometry3<f64>,
    config: SimConfig,
    /// The object's pose after the last step that left every body finite.
    object_last_finite: Isometry3<f64>,
    /// Set when a step left a body with a non-finite pose or velocity; no step runs after it
    /// (rapier's broad phase would panic on it).
    unstable: bool,
}

/// A driven finger joint.
#[derive(Clone, Copy)]
enum DrivenJoint {
    Multibody(MultibodyJointHandle),
    Impulse(ImpulseJointHandle),
}

/// Rotation taking the X axis to `axis`.
fn x_to(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
        // `axis` is −X: half a turn about Z.
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}

impl World {
    /// Builds the world with the fingers at `pregrasp` and the object at rest.
    pub(crate) fn new(
        hand: &HandSpec,
        object: &SimObject,
        palm_in_object: &Isometry3<f64>,
        pregrasp: &[f64],
        config: &SimConfig,
    ) -> Self {
        let mut params = IntegrationParameters { dt: config.dt, ..Default::default() };
        params.num_solver_iterations = config.solver_iterations;
        params.num_internal_pgs_iterations = config.pgs_iterations;
        // Hand-scale scene: tolerances of rapier's defaults (1 mm slop at length unit 1 m)
        // scaled to 0.1 mm.
        params.length_unit = 0.1;
        // One Coulomb friction constraint per contact point: rapier's default "simplified" model
        // (one per group of four plus a twist constraint) lets a squeezed object creep.
        params.friction_model = FrictionModel::Coulomb;
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut multibody_joints = MultibodyJointSet::new();
        let mut impulse_joints = ImpulseJointSet::new();
        let link_poses = hand.link_poses(palm_in_object, pregrasp);
        let hand_groups =
            InteractionGroups::new(HAND_GROUP, OBJECT_GROUP, InteractionTestMode::And);
        let object_groups =
            InteractionGroups::new(OBJECT_GROUP, HAND_GROUP, InteractionTestMode::And);

        let mut handles = Vec::with_capacity(hand.links.len());
        let mut joints = Vec::new();
        for (i, link) in hand.links.iter().enumerate() {
            let builder = if link.parent.is_none() {
                RigidBodyBuilder::fixed()
            } else {
                RigidBodyBuilder::dynamic()
            };
            let builder = match link.joint {
                Some(joint) if config.joint_armature > 0.0 => {
                    // Inertia about the joint's axis (through the link frame's origin), no mass.
                    builder.additional_mass_properties(
                        MassProperties::with_principal_inertia_frame(
                            Point3::origin(),
                            0.0,
                            Vector3::new(config.joint_armature, 0.0, 0.0),
                            x_to(&joint.axis_in_link),
                        ),
                    )
                }
                _ => builder,
            };
            let mut body = builder.pose(link_poses[i]).can_sleep(false).build();
            // Sleeping is for impulse joints only: rapier 0.31's multibody joint solver indexes
            // out of bounds once a multibody link sleeps.
            let sleeps = link.parent.is_some()
                && config.finger_sleep_after_s > 0.0
                && config.articulation == Articulation::Impulse;
            if sleeps {
                // rapier compares linear speeds in length units (`params.length_unit`).
                *body.activation_mut() = RigidBodyActivation {
                    normalized_linear_threshold: config.finger_sleep_speed_mm_s * 1e-3
                        / params.length_unit,
                    angular_threshold: config.finger_sleep_rad_s,
                    time_until_sleep: config.finger_sleep_after_s,
                    ..RigidBodyActivation::active()
                };
            }
            let handle = bodies.insert(body);
            for shape in &link.shapes {
                let collider = ColliderBuilder::new(shape.shape.clone())
                    .position(shape.shape_in_link)
                    .density(config.link_density)
                    .friction(config.friction)
                    .collision_groups(hand_groups)
                    .build();
                colliders.insert_with_parent(collider, handle, &mut bodies);
            }
            if let Some(parent) = link.parent {
                let data = match link.joint {
                    Some(joint) => {
                        let q_pre = pregrasp[joint.index];
                        let (lo, hi) = hand.joint_limits[joint.index];
                        // Rapier's revolute coordinate turns the child by −θ about the
                        // frames' X axis (checked by `tests/gripper.rs`: the fingers close
                        // onto the box), so X is mapped to −axis to get `q = q_pre + θ`.
                        let frame = Isometry3::from_parts(
                            Translation3::identity(),
                            x_to(&joint.axis_in_link),
                        );
                        let at_pregrasp = link.origin_in_parent
                            * Isometry3::from_parts(
                                Translation3::identity(),
                                UnitQuaternion::from_axis_angle(&joint.axis_in_link, q_pre),
                            );
                        let mut data = GenericJoint::new(JointAxesMask::LOCKED_REVOLUTE_AXES);
                        data.set_local_frame1(at_pregrasp * frame)
                            .set_local_frame2(frame)
                            .set_limits(JointAxis::AngX, [lo - q_pre, hi - q_pre])
                            .set_motor_model(JointAxis::AngX, MotorModel::ForceBased)
                            .set_motor_position(
                                JointAxis::AngX,
                                0.0,
                                config.joint_stiffness,
                                config.joint_damping,
                            )
                            .set_motor_max_force(JointAxis::AngX, config.joint_max_torque);
                        data
                    }
                    None => {
                        let mut data = GenericJoint::new(JointAxesMask::LOCKED_FIXED_AXES);
                        data.set_local_frame1(link.origin_in_parent);
                        data
                    }
                };
                // Joints are inserted palm first (parents before children), and rapier solves
                // them in that order: inserted tip first the default budget kept 11 instead of
                // 32 of 96 hammer-handle wraps and 49 instead of 68 bottle-body pinches.
                let joint_handle = match config.articulation {
                    Articulation::Impulse => DrivenJoint::Impulse(impulse_joints.insert(
                        handles[parent],
                        handle,
                        data,
                        true,
                    )),
                    Articulation::Multibody => DrivenJoint::Multibody(
                        multibody_joints
                            .insert(handles[parent], handle, data, true)
                            .expect("a tree of links always forms a valid multibody"),
                    ),
                };
                if let Some(joint) = link.joint {
                    joints.push((joint.index, joint_handle));
                }
            }
            handles.push(handle);
        }

        let object_body = bodies.insert(RigidBodyBuilder::dynamic().can_sleep(false).build());
        for piece in &object.pieces {
            let collider = ColliderBuilder::new(piece.clone())
                .density(object.density)
                .friction(config.friction)
                .collision_groups(object_groups)
                .build();
            colliders.insert_with_parent(collider, object_body, &mut bodies);
        }
        let object_start = *bodies[object_body].position();

        Self {
            params,
            islands: IslandManager::new(),
            broad_phase: DefaultBroadPhase::default(),
            narrow_phase: NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints,
            multibody_joints,
            ccd: CCDSolver::new(),
            object: object_body,
            joints,
            pregrasp: pregrasp.to_vec(),
            targets: vec![0.0; pregrasp.len()],
            object_start,
            object_last_finite: object_start,
            unstable: false,
            config: config.clone(),
        }
    }

    /// Sets every joint's target to the hand configuration `target`.
    fn set_targets(&mut self, target: &[f64]) {
        let before = self.targets.clone();
        for (t, (a, p)) in self.targets.iter_mut().zip(target.iter().zip(&self.pregrasp)) {
            *t = a - p;
        }
        // A sleeping finger whose target moves must follow it: wake the links of every joint
        // whose target changed (the servo updates between steps do not wake anything).
        for &(index, handle) in &self.joints {
            if let DrivenJoint::Impulse(handle) = handle {
                if self.targets[index] != before[index] {
                    self.impulse_joints.get_mut(handle, true);
                }
            }
        }
        for &(index, handle) in &self.joints {
            let DrivenJoint::Multibody(handle) = handle else { continue };
            if let Some((multibody, link_id)) = self.multibody_joints.get_mut(handle) {
                if let Some(link) = multibody.link_mut(link_id) {
                    link.joint.data.set_motor_position(
                        JointAxis::AngX,
                        self.targets[index],
                        self.config.joint_stiffness,
                        self.config.joint_damping,
                    );
                }
            }
        }
    }

    /// Re-aims every impulse joint's servo at its target from the joint's current angle.
    fn update_servos(&mut self) {
        let kp = self.config.joint_stiffness;
        let tau_max = self.config.joint_max_torque;
        let time_constant = self.config.servo_time_constant_s;
        for &(index, handle) in &self.joints {
            let DrivenJoint::Impulse(handle) = handle else { continue };
            let Some(joint) = self.impulse_joints.get(handle) else { continue };
            let frame1 = self.bodies[joint.body1].position() * joint.data.local_frame1;
            let frame2 = self.bodies[joint.body2].position() * joint.data.local_frame2;
            let relative = (frame1.rotation.inverse() * frame2.rotation).into_inner();
            // Twist of the relative rotation about the joint's X axis (the locked axes keep the
            // swing at solver tolerance).
            let theta = 2.0 * relative.i.atan2(relative.w);
            let error = self.targets[index] - theta;
            if let Some(joint) = self.impulse_joints.get_mut(handle, false) {
                joint.data.set_motor_velocity(
                    JointAxis::AngX,
                    error / time_constant,
                    SERVO_DAMPING,
                );
                joint.data.set_motor_max_force(JointAxis::AngX, (kp * error.abs()).min(tau_max));
            }
        }
    }

    fn step(&mut self, pipeline: &mut PhysicsPipeline, steps: usize) {
        let gravity = Vector3::zeros();
        let servos = self.config.articulation == Articulation::Impulse;
        for _ in 0..steps {
            if self.unstable {
                return;
            }
            if servos {
                self.update_servos();
            }
            pipeline.step(
                &gravity,
                &self.params,
                &mut self.islands,
                &mut self.broad_phase,
                &mut self.narrow_phase,
                &mut self.bodies,
                &mut self.colliders,
                &mut self.impulse_joints,
                &mut self.multibody_joints,
                &mut self.ccd,
                &(),
                &(),
            );
            if self.bodies.iter().all(|(_, b)| finite_state(b)) {
                self.object_last_finite = *self.bodies[self.object].position();
            } else {
                self.unstable = true;
            }
        }
    }

    /// Drives the motors from `from` to `to` through the configured waypoints.
    fn drive(&mut self, pipeline: &mut PhysicsPipeline, from: &[f64], to: &[f64]) {
        let waypoints = self.config.closing_waypoints;
        let mut target = from.to_vec();
        for w in 1..=waypoints {
            let s = w as f64 / waypoints as f64;
            for (t, (a, b)) in target.iter_mut().zip(from.iter().zip(to)) {
                *t = a + (b - a) * s;
            }
            self.set_targets(&target);
            self.step(pipeline, self.config.steps_per_waypoint);
        }
    }

    /// Closes the hand: pregrasp → grasp → squeeze.
    pub(crate) fn close(&mut self, grasp: &[f64], squeeze: &[f64]) {
        let mut pipeline = PhysicsPipeline::new();
        let pregrasp = self.pregrasp.clone();
        self.drive(&mut pipeline, &pregrasp, grasp);
        self.drive(&mut pipeline, grasp, squeeze);
    }

    /// Object displacement since the start: centre-of-mass translation (mm) and rotation (deg).
    /// After a numerical failure, the displacement at the last finite state.
    pub(crate) fn object_motion(&self) -> (f64, f64) {
        let body = &self.bodies[self.object];
        let now = if self.unstable { &self.object_last_finite } else { body.position() };
        motion_between(&self.object_com_in_body(), &self.object_start, now)
    }

    /// The object's centre of mass in its body frame.
    fn object_com_in_body(&self) -> Point3<f64> {
        self.bodies[self.object].mass_properties().local_mprops.local_com
    }

    /// Whether a motion is finite and inside the pass thresholds.
    fn within_thresholds(&self, translation_mm: f64, rotation_deg: f64) -> bool {
        translation_mm.is_finite()
            && rotation_deg.is_finite()
            && translation_mm < self.config.max_translation_mm
            && rotation_deg < self.config.max_rotation_deg
    }

    /// Pushes the object along `direction` (unit) with its weight for the configured duration,
    /// stopping early once it has failed or settled ([`SimConfig::settle_checks`]).
    ///
    /// The thresholds are checked every [`SimConfig::check_every_steps`] steps. Whether the
    /// object has settled is asked every [`SimConfig::settle_every_steps`] steps, of the check
    /// intervals that end there (windows of `check_every_steps` that slide by
    /// `settle_every_steps`): a push comes to rest at any multiple of `settle_every_steps` and
    /// stops there, not only at the next multiple of `check_every_steps`.
    pub(crate) fn push(self, direction: Vector3<f64>) -> PushOutcome {
        // A push that is never abandoned runs to its verdict.
        self.push_unless(direction, || false).expect("an uncancelled push has an outcome")
    }

    /// [`World::push`], abandoned (`None`) as soon as `abandon` says so; it is asked before the
    /// first step and after every [`SimConfig::settle_every_steps`] steps. Abandoning only
    /// discards work: a push that is not abandoned gives exactly [`World::push`]'s outcome.
    pub(crate) fn push_unless(
        mut self,
        direction: Vector3<f64>,
        abandon: impl Fn() -> bool,
    ) -> Option<PushOutcome> {
        if abandon() {
            return None;
        }
        let mut pipeline = PhysicsPipeline::new();
        let force = direction * (self.config.object_mass_kg * self.config.gravity);
        self.bodies[self.object].add_force(force, true);
        let total = (self.config.push_duration_s / self.config.dt).round() as usize;
        let interval = self.config.check_every_steps;
        // `ValidateConfig::check` makes the stride divide the interval; the fallback keeps an
        // unchecked config on whole intervals.
        let stride = match self.config.settle_every_steps {
            s if s > 0 && interval % s == 0 => s,
            _ => interval,
        };
        let per_interval = interval / stride;
        let windows = self.config.settle_checks.max(self.config.settle_near_checks);
        // The object's poses at the last `windows` intervals' worth of strides, oldest first
        // (a push has at most `total / stride + 1` of them, whatever the windows ask for).
        let keep = windows.saturating_mul(per_interval).saturating_add(1);
        let mut poses = VecDeque::with_capacity(keep.min(total / stride.max(1) + 2));
        let com = self.object_com_in_body();
        let limits = (self.config.settle_translation_mm, self.config.settle_rotation_deg);
        poses.push_back(*self.bodies[self.object].position());
        let mut done = 0;
        let mut settled = None;
        // The closing alone may have carried the object out of bounds (the motion is measured
        // from its pose before closing): such a push fails before its first step.
        let (t, r) = self.object_motion();
        if !self.unstable && self.within_thresholds(t, r) {
            while done < total {
                let chunk = stride.min(total - done);
                self.step(&mut pipeline, chunk);
                done += chunk;
                if abandon() {
                    return None;
                }
                let (t, r) = self.object_motion();
                if self.unstable || (done % interval == 0 && !self.within_thresholds(t, r)) {
                    break;
                }
                if self.config.settle_checks == 0 {
                    continue;
                }
                if poses.len() == keep {
                    poses.pop_front();
                }
                poses.push_back(*self.bodies[self.object].position());
                let (still, last) = still_intervals(&poses, per_interval, windows, &com, limits);
                let Some((step_mm, step_deg)) = last else { continue };
                // The motion at the push's end if it went on at the newest interval's rate.
                let intervals_left = (total - done) as f64 / interval as f64;
                let end = (t + step_mm * intervals_left, r + step_deg * intervals_left);
                let below = |fraction: f64| {
                    end.0 < fraction * self.config.max_translation_mm
                        && end.1 < fraction * self.config.max_rotation_deg
                };
                // Far from the thresholds one still interval will do; in the near band the
                // object must have been still for longer (a held object can still slip late).
                let far = still >= self.config.settle_checks && below(self.config.settle_margin);
                let near_checks = self.config.settle_near_checks;
                let near = near_checks > 0
                    && still >= near_checks.max(self.config.settle_checks)
                    && below(self.config.settle_near_margin);
                if far || near {
                    settled = Some(end);
                    break;
                }
            }
        }
        // A settled push reports the motion extrapolated to its end, not the motion so far.
        let (translation_mm, rotation_deg) = settled.unwrap_or_else(|| self.object_motion());
        Some(PushOutcome {
            ok: !self.unstable && self.within_thresholds(translation_mm, rotation_deg),
            unstable: self.unstable,
            translation_mm,
            rotation_deg,
            steps: done,
        })
    }
}

/// Displacement of a body between its poses `from` and `to`: travel of the point `com_in_body`
/// (its centre of mass; mm) and rotation (deg).
fn motion_between(
    com_in_body: &Point3<f64>,
    from: &Isometry3<f64>,
    to: &Isometry3<f64>,
) -> (f64, f64) {
    let moved = to * com_in_body - from * com_in_body;
    let turned = from.rotation.inverse() * to.rotation;
    (moved.norm() * 1e3, turned.angle().to_degrees())
}

/// The consecutive still intervals that end at the newest of `poses` (a body's poses one stride
/// apart, oldest first; an interval is `per_interval` strides), counted newest first up to
/// `windows`, and the motion (mm, deg; [`motion_between`]) over the newest interval, `None`
/// before a whole interval has passed.
///
/// Motion is the centre of mass's travel and the rotation, not the change of the distances from
/// the push's start, which a circling object would keep constant. An interval is still when the
/// body stayed within `limits` (mm, deg) of its pose at the interval's start at every stride of
/// it, not only at its end: a slow swing that turns back within the interval is not at rest.
fn still_intervals(
    poses: &VecDeque<Isometry3<f64>>,
    per_interval: usize,
    windows: usize,
    com_in_body: &Point3<f64>,
    limits: (f64, f64),
) -> (usize, Option<(f64, f64)>) {
    let Some(newest) = poses.len().checked_sub(1) else { return (0, None) };
    let within = |(mm, deg): (f64, f64)| mm < limits.0 && deg < limits.1;
    let mut still = 0;
    let mut last = None;
    while still < windows && (still + 1) * per_interval <= newest {
        let end = newest - still * per_interval;
        let from = &poses[end - per_interval];
        last.get_or_insert_with(|| motion_between(com_in_body, from, &poses[end]));
        let at_rest = (end - per_interval + 1..=end)
            .all(|k| within(motion_between(com_in_body, from, &poses[k])));
        if !at_rest {
            break;
        }
        still += 1;
    }
    (still, last)
}

/// Whether a body's pose and velocities are all finite.
fn finite_state(body: &RigidBody) -> bool {
    let pose = body.position();
    pose.translation.vector.iter().all(|v| v.is_finite())
        && pose.rotation.coords.iter().all(|v| v.is_finite())
        && body.linvel().iter().all(|v| v.is_finite())
        && body.angvel().iter().all(|v| v.is_finite())
}

/// Runs the whole gravity test: closing, then each direction from a clone of the closed world.
/// With `config.all_directions == false`, stops after the first failed direction.
///
/// The directions are independent (each starts from its own clone, and a clone evolves the same
/// on any thread), so they run as parallel tasks on rayon's pool: a thread with nothing else to
/// do takes the later directions while this one simulates the first. In the first-failure mode
/// a direction is abandoned as soon as an earlier one has failed, and the outcomes are read in
/// [`DIRECTIONS`] order up to the first failure, so the result is the sequential loop's whatever
/// the thread count or timing; on one thread the directions run in order and none is abandoned
/// after it started. Only the work spent on directions after the first failure, when another
/// thread was free to start them, is extra.
pub(crate) fn gravity_test(
    hand: &HandSpec,
    object: &SimObject,
    palm_in_object: &Isometry3<f64>,
    pregrasp: &[f64],
    grasp: &[f64],
    squeeze: &[f64],
    config: &SimConfig,
) -> BTreeMap<String, PushOutcome> {
    let mut world = World::new(hand, object, palm_in_object, pregrasp, config);
    world.close(grasp, squeeze);
    // The index of the earliest direction known to have failed (first-failure mode only).
    let first_failed = AtomicUsize::new(usize::MAX);
    let outcomes: Vec<Option<PushOutcome>> = DIRECTIONS
        .par_iter()
        .enumerate()
        .map(|(i, (_, dir))| {
            let abandon = || !config.all_directions && first_failed.load(Ordering::Relaxed) < i;
            let outcome = world.clone().push_unless(Vector3::from(*dir), abandon)?;
            if !outcome.ok {
                first_failed.fetch_min(i, Ordering::Relaxed);
            }
            Some(outcome)
        })
        .collect();
    directions_until_failure(outcomes, config.all_directions)
}

/// The pushes' outcomes by direction name, in [`DIRECTIONS`] order, up to and including the
/// first failure unless `all_directions`. Every direction before the first failure has an
/// outcome (it is abandoned only after an earlier failure).
fn directions_until_failure(
    outcomes: Vec<Option<PushOutcome>>,
    all_directions: bool,
) -> BTreeMap<String, PushOutcome> {
    let mut results = BTreeMap::new();
    for ((name, _), outcome) in DIRECTIONS.iter().zip(outcomes) {
        let Some(outcome) = outcome else { break };
        results.insert((*name).to_owned(), outcome);
        if !outcome.ok && !all_directions {
            break;
        }
    }
    results
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Largest distance between a link body and its pose in `expected` (every link's, in link
    /// order), metres. The link bodies were inserted first, in link order, and nothing was
    /// removed, so the arena iterates them in that order.
    fn farthest_link_from(world: &World, expected: &[Isometry3<f64>]) -> f64 {
        let links: Vec<_> =
            world.bodies.iter().filter(|(h, _)| *h != world.object).map(|(_, b)| b).collect();
        assert_eq!(links.len(), expected.len());
        links
            .iter()
            .zip(expected)
            .map(|(body, pose)| {
                (body.position().translation.vector - pose.translation.vector).norm()
            })
            .fold(0.0, f64::max)
    }

    /// The simulated fingers go where forward kinematics says: driving the motors from the
    /// pregrasp to a target and letting them settle (no contact, no gravity) puts every link
    /// body at the hand model's pose for that target. Catches a sign or frame error in the
    /// joint construction, which would make the fingers open when told to close, and motor gains
    /// too soft for rapier's multibody solver (kp 5, kd 0.1 settled 0.1 rad short at the
    /// proximal joints, 19 mm at the little fingertip).
    #[test]
    fn driven_links_settle_at_the_forward_kinematics_of_their_target() {
        let model = dexgrasp_hand::HandModel::builtin("shadow_right").expect("built-in hand");
        let hand = HandSpec::from_model(&model).expect("hand spec");
        // A small cube a metre away: present, never touched.
        let cube: Vec<Point3<f64>> = (0..8)
            .map(|i| {
                Point3::new(
                    1.0 + 0.01 * f64::from(i & 1),
                    0.01 * f64::from((i >> 1) & 1),
                    0.01 * f64::from((i >> 2) & 1),
                )
            })
            .collect();
        let object = SimObject::new("cube", &[cube], 0.1).expect("object");
        let palm = Isometry3::identity();
        let mut pregrasp = vec![0.0; hand.joint_names.len()];
        hand.clamp_to_limits(&mut pregrasp);
        let mut target: Vec<f64> = pregrasp
            .iter()
            .zip(&hand.joint_limits)
            .map(|(q, (lo, hi))| (q + 0.4).clamp(*lo, *hi))
            .collect();
        hand.clamp_to_limits(&mut target);
        for articulation in [Articulation::Impulse, Articulation::Multibody] {
            let config = SimConfig { articulation, ..SimConfig::default() };
            let mut world = World::new(&hand, &object, &palm, &pregrasp, &config);
            let mut pipeline = PhysicsPipeline::new();
            world.drive(&mut pipeline, &pregrasp, &target);
            world.step(&mut pipeline, 250);
            let worst = farthest_link_from(&world, &hand.link_poses(&palm, &target));
            assert!(
                worst < 5e-4,
                "{articulation:?}: a link settled {:.2} mm from its FK pose",
                worst * 1e3
            );
        }
    }

    /// The two-pad gripper of [`crate::fixtures::holding_scene`] closed on its box: from 0.2 rad
    /// open to a squeeze 0.2 rad past the touching pose.
    fn closed_gripper(config: &SimConfig) -> World {
        use crate::object::ObjectGeometry;
        let (object, hand, palm) = crate::fixtures::holding_scene();
        let sim_object = SimObject::new("box", &object.convex_pieces(), 0.1).expect("box");
        let mut world = World::new(&hand, &sim_object, &palm, &[-0.2; 4], config);
        world.close(&[0.0; 4], &[0.2; 4]);
        world
    }

    /// The six pushes of the closed gripper's box, in [`DIRECTIONS`] order.
    fn gripper_pushes(config: &SimConfig) -> [PushOutcome; 6] {
        let world = closed_gripper(config);
        DIRECTIONS.map(|(_, dir)| world.clone().push(Vector3::from(dir)))
    }

    /// Largest load (of 0.5, 1, 2, …, 32 N) along the pads that the two-pad gripper of
    /// [`crate::fixtures::holding_scene`] holds within 5 mm for 0.5 s after closing from 0.2 rad
    /// open to a squeeze 0.2 rad past the touching pose.
    fn gripper_holding_load(config: &SimConfig) -> f64 {
        let world = closed_gripper(config);
        let mut held = 0.0;
        for load in [0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0] {
            let mut w = world.clone();
            let start = *w.bodies[w.object].translation();
            w.bodies[w.object].add_force(Vector3::new(0.0, 0.0, -load), true);
            w.step(&mut PhysicsPipeline::new(), 125);
            if (w.bodies[w.object].translation() - start).norm() >= 0.005 {
                break;
            }
            held = load;
        }
        held
    }

    /// The grip is real and bounded by the motors: with the defaults the gripper holds a few
    /// newtons along its pads (the whole object weighs 0.98 N), and the load it holds rises with
    /// the torque limit and falls without friction. Measured: 4 N at 0.5 N·m, 8 N at 2 N·m;
    /// with rapier's own PD motors on the same impulse joints it held 2 N (1 N with one PGS
    /// iteration per substep).
    #[test]
    fn gripper_holding_is_finite_and_torque_bound() {
        let defaults = SimConfig::default();
        let held = gripper_holding_load(&defaults);
        assert!((4.0..=8.0).contains(&held), "held {held} N with the defaults");
        let strong = gripper_holding_load(&SimConfig { joint_max_torque: 2.0, ..defaults.clone() });
        assert!(strong > held, "4× the torque limit held {strong} N, the default {held} N");
        let slippery = gripper_holding_load(&SimConfig { friction: 0.0, ..defaults });
        assert_eq!(slippery, 0.0, "without friction nothing holds a load along the pads");
    }

    /// `sim.joint_armature` adds its inertia to each driven link about that link's joint axis,
    /// and nothing about the perpendicular axes or to the mass.
    #[test]
    fn joint_armature_adds_inertia_about_the_joint_axis_only() {
        let (object, hand, palm) = crate::fixtures::holding_scene();
        use crate::object::ObjectGeometry;
        let sim_object = SimObject::new("box", &object.convex_pieces(), 0.1).expect("box");
        let plain = SimConfig::default();
        let armature = 1e-3;
        let geared = SimConfig { joint_armature: armature, ..plain.clone() };
        // rapier folds the colliders' and the additional mass properties together when it
        // next steps; do it now.
        let settled = |config: &SimConfig| {
            let mut world = World::new(&hand, &sim_object, &palm, &[0.0; 4], config);
            let handles: Vec<RigidBodyHandle> = world.bodies.iter().map(|(h, _)| h).collect();
            for h in handles {
                world.bodies[h].recompute_mass_properties_from_colliders(&world.colliders);
            }
            world
        };
        let (a, b) = (settled(&plain), settled(&geared));
        let mut checked = 0;
        // Bodies in insertion order: the links, then the object.
        for (link, ((_, body_a), (_, body_b))) in
            hand.links.iter().zip(a.bodies.iter().zip(b.bodies.iter()))
        {
            let Some(joint) = link.joint else { continue };
            let (pa, pb) = (body_a.mass_properties(), body_b.mass_properties());
            assert!((pa.local_mprops.mass() - pb.local_mprops.mass()).abs() < 1e-12);
            let (ia, ib) = (
                pa.local_mprops.reconstruct_inertia_matrix(),
                pb.local_mprops.reconstruct_inertia_matrix(),
            );
            // The axis through the link frame's origin, in the body's local frame.
            let axis = joint.axis_in_link.into_inner();
            let about_axis = (axis.transpose() * (ib - ia) * axis)[0];
            assert!(
                (about_axis - armature).abs() < 1e-9 * armature.max(1.0),
                "{}: {about_axis}",
                link.name
            );
            let across = axis.cross(&Vector3::new(0.3, 0.5, 0.8)).normalize();
            let about_across = (across.transpose() * (ib - ia) * across)[0];
            assert!(about_across.abs() < 1e-9, "{}: {about_across}", link.name);
            checked += 1;
        }
        assert_eq!(checked, 4, "every gripper joint checked");
    }

    /// The defaults with the gripper's pads at 1000 kg/m³, the density the settle-stop tests below
    /// were calibrated at (their thresholds sit between the gripper's measured motions; the
    /// default density is chosen for the Shadow Hand's masses, not the fixture's).
    fn settle_test_config() -> SimConfig {
        SimConfig { link_density: 1000.0, ..SimConfig::default() }
    }

    /// How far the motion a settled push reports (extrapolated from the newest still interval)
    /// may lie from its full push's on the gripper. Measured: 0.5–1.2 mm and −0.6–+0.7° with the
    /// default stride, 0–0.9 mm and −0.1–+0.6° with the settle test asked only at the threshold
    /// checks: a sliding test stops earlier in a slowing creep, whose rate then runs on longer.
    const SETTLED_MM: f64 = 1.5;
    const SETTLED_DEG: f64 = 1.0;

    /// A held object settles: with the settle stop (the default) the pushes of the gripper's box
    /// that come to rest end well before their 2 s, each with the verdict of the full push and
    /// nearly its final motion (extrapolated); a push that keeps creeping runs its duration.
    #[test]
    fn a_settled_push_stops_early_with_the_full_push_verdict() {
        assert!(SimConfig::default().settle_checks > 0, "settling is on by default");
        let settling = settle_test_config();
        let full = SimConfig { settle_checks: 0, ..settling.clone() };
        let total = (full.push_duration_s / full.dt).round() as usize;
        let mut early = 0;
        for (i, (a, b)) in
            gripper_pushes(&settling).iter().zip(gripper_pushes(&full).iter()).enumerate()
        {
            let name = DIRECTIONS[i].0;
            assert!(a.ok && b.ok, "{name}: the gripper holds the box: {a:?}, full {b:?}");
            assert_eq!(b.steps, total, "{name}: the full push runs its duration");
            if a.steps < total {
                early += 1;
                assert!(a.steps <= total / 2, "{name}: settled only after {} steps", a.steps);
                // The extrapolation runs the last interval's travel on, in whatever direction:
                // an upper estimate of a slowing creep.
                assert!(
                    (a.translation_mm - b.translation_mm).abs() < SETTLED_MM,
                    "{name}: {a:?} vs {b:?}"
                );
                assert!(
                    (a.rotation_deg - b.rotation_deg).abs() < SETTLED_DEG,
                    "{name}: {a:?} vs {b:?}"
                );
            } else {
                assert_eq!(a, b, "{name}: a push that never settled is the full push");
            }
        }
        assert!(early >= 3, "{early} of 6 pushes settled early");
    }

    /// Still intervals are counted from the newest back, each still at every stride of it: an
    /// object at rest, one that moved before its last interval, a creep below the limits, a
    /// swing that comes back to where the interval started (still by its endpoints alone) and a
    /// turn.
    #[test]
    fn still_intervals_need_rest_at_every_stride() {
        let at = |mm: &[f64]| -> VecDeque<Isometry3<f64>> {
            mm.iter().map(|&x| Isometry3::translation(x * 1e-3, 0.0, 0.0)).collect()
        };
        let com = Point3::new(0.0, 0.01, 0.0);
        let limits = (0.2, 0.2);
        let count = |poses: &VecDeque<Isometry3<f64>>| still_intervals(poses, 5, 3, &com, limits);
        assert_eq!(count(&at(&[0.0; 5])), (0, None), "less than an interval");
        assert_eq!(count(&at(&[0.0; 16])), (3, Some((0.0, 0.0))), "at rest, up to `windows`");
        let moved_before = [0.0, 0.3, 0.6, 0.9, 1.2, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5];
        assert_eq!(count(&at(&moved_before)), (1, Some((0.0, 0.0))));
        let creep: Vec<f64> = (0..16).map(|i| 0.03 * f64::from(i)).collect();
        let (still, last) = count(&at(&creep));
        assert_eq!(still, 3, "0.15 mm per interval is below the limit");
        assert!((last.expect("an interval").0 - 0.15).abs() < 1e-9, "{last:?}");
        let swing = [0.0, 0.25, 0.4, 0.4, 0.25, 0.0];
        assert_eq!(count(&at(&swing)), (0, Some((0.0, 0.0))), "back where it started, not still");
        let mut turning = at(&[0.0; 6]);
        turning[5] = Isometry3::rotation(Vector3::z() * 0.3_f64.to_radians());
        let (still, last) = count(&turning);
        assert_eq!(still, 0);
        let (mm, deg) = last.expect("an interval");
        // The centre of mass, 1 cm off the origin, travels 10 mm · 0.3° in radians.
        assert!((deg - 0.3).abs() < 1e-9 && (mm - 10.0 * 0.3_f64.to_radians()).abs() < 1e-6);
    }

    /// The settle test slides: asked every `settle_every_steps` of the check intervals ending
    /// there, a push of the gripper that comes to rest stops at the first stride after a whole
    /// still interval, no later than when asked only at the threshold checks (in general a finer
    /// stride can also wait longer: it rejects swings that the endpoints miss), with the full
    /// push's verdict and (within [`SETTLED_MM`] and [`SETTLED_DEG`]) its motion. Every early
    /// stop follows at least one whole interval of the push.
    #[test]
    fn the_settle_test_slides_by_its_stride() {
        let sliding = settle_test_config();
        assert!(sliding.settle_every_steps < sliding.check_every_steps, "the default slides");
        let aligned =
            SimConfig { settle_every_steps: sliding.check_every_steps, ..sliding.clone() };
        let full = SimConfig { settle_checks: 0, ..sliding.clone() };
        let total = (full.push_duration_s / full.dt).round() as usize;
        let pushes = gripper_pushes(&sliding);
        let mut sooner = 0;
        for (i, ((s, a), f)) in
            pushes.iter().zip(&gripper_pushes(&aligned)).zip(&gripper_pushes(&full)).enumerate()
        {
            let name = DIRECTIONS[i].0;
            assert_eq!((s.ok, a.ok), (f.ok, f.ok), "{name}: {s:?} / {a:?} / full {f:?}");
            assert!(s.steps <= a.steps, "{name}: sliding {s:?} after aligned {a:?}");
            assert_eq!(a.steps % sliding.check_every_steps, 0, "{name}: {a:?}");
            assert_eq!(s.steps % sliding.settle_every_steps, 0, "{name}: {s:?}");
            if s.steps < total {
                assert!(s.steps >= sliding.check_every_steps, "{name}: {s:?}");
                let (mm, deg) =
                    (s.translation_mm - f.translation_mm, s.rotation_deg - f.rotation_deg);
                assert!(mm.abs() < SETTLED_MM && deg.abs() < SETTLED_DEG, "{name}: {s:?} {f:?}");
            }
            sooner += usize::from(s.steps < a.steps);
        }
        assert!(sooner >= 1, "no push settled sooner: {pushes:?}");
    }

    /// A push whose extrapolated motion ends near a threshold settles only after a longer rest:
    /// with a 4 mm translation limit the gripper's pushes (2.5–2.9 mm at 2 s) are past 60 % of
    /// it. Without the near band none stops early; with it (up to 90 %: 3.6 mm) those that stop
    /// do so only after three still intervals, with the full push's verdict; with the whole
    /// limit as margin one interval will do.
    #[test]
    fn a_push_near_a_threshold_settles_only_after_a_longer_rest() {
        let tight = SimConfig { max_translation_mm: 4.0, ..settle_test_config() };
        let total = (tight.push_duration_s / tight.dt).round() as usize;
        let interval = tight.check_every_steps;
        let full = gripper_pushes(&SimConfig { settle_checks: 0, ..tight.clone() });
        let no_band = gripper_pushes(&SimConfig { settle_near_checks: 0, ..tight.clone() });
        assert!(no_band.iter().all(|p| p.steps == total), "{no_band:?}");
        let empty_band = gripper_pushes(&SimConfig { settle_near_margin: 0.5, ..tight.clone() });
        assert_eq!(empty_band, no_band, "a near band below the margin is empty");

        let near_checks = tight.settle_near_checks;
        assert!(near_checks > tight.settle_checks, "the near band asks for a longer rest");
        let banded = gripper_pushes(&tight);
        assert!(banded.iter().any(|p| p.steps < total), "{banded:?}");
        for ((name, _), (p, f)) in DIRECTIONS.iter().zip(banded.iter().zip(&full)) {
            assert_eq!(p.ok, f.ok, "{name}: {p:?} vs the full push {f:?}");
            if p.steps < total {
                assert!(p.steps >= near_checks * interval, "{name}: stopped after {}", p.steps);
                assert!(
                    p.translation_mm >= tight.settle_margin * tight.max_translation_mm,
                    "{name}: {p:?} is not in the band"
                );
            }
        }
        let loose = gripper_pushes(&SimConfig { settle_margin: 1.0, ..tight });
        assert!(loose.iter().any(|p| p.steps < near_checks * interval), "{loose:?}");
    }

    /// The directions run as parallel tasks, yet the test reports what the sequential loop
    /// does, on any number of threads: the directions in order up to the first failure, each
    /// with the outcome it has when all six are simulated. The gripper holds a 0.3 kg box
    /// against ±x and fails −y, the third direction, so the later three are either abandoned or
    /// simulated and dropped.
    #[test]
    fn parallel_directions_report_the_sequential_loops_outcomes() {
        use crate::object::ObjectGeometry;
        let (object, hand, palm) = crate::fixtures::holding_scene();
        let mass = 0.3;
        let sim_object = SimObject::new("box", &object.convex_pieces(), mass).expect("box");
        let config = SimConfig { object_mass_kg: mass, ..SimConfig::default() };
        let run = |config: &SimConfig| {
            gravity_test(&hand, &sim_object, &palm, &[-0.2; 4], &[0.0; 4], &[0.2; 4], config)
        };
        let all = run(&SimConfig { all_directions: true, ..config.clone() });
        assert_eq!(all.len(), 6);
        let mut expected = BTreeMap::new();
        for (name, _) in DIRECTIONS {
            expected.insert(name.to_owned(), all[name]);
            if !all[name].ok {
                break;
            }
        }
        let order: Vec<bool> = DIRECTIONS.iter().map(|(name, _)| all[*name].ok).collect();
        assert_eq!(&order[..3], [true, true, false], "the scene fails its third direction");
        for threads in [1, 2, 4] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let first_failure = pool.install(|| run(&config));
            assert_eq!(first_failure, expected, "{threads} threads");
        }
    }

    /// A simulation that fails numerically fails the push instead of panicking: with a
    /// non-finite velocity on the held box the push stops after the step that produced the
    /// non-finite pose, reports the box's motion at its last finite state (finite, so records
    /// stay valid JSON) and runs no further step; its clones fail without stepping.
    #[test]
    fn a_numerical_blow_up_fails_the_push_with_finite_figures() {
        let world = closed_gripper(&SimConfig::default());
        let mut broken = world.clone();
        let body = broken.object;
        broken.bodies[body].set_linvel(Vector3::new(f64::NAN, 0.0, 0.0), true);
        for (name, dir) in DIRECTIONS {
            let outcome = broken.clone().push(Vector3::from(dir));
            assert!(outcome.unstable && !outcome.ok, "{name}: {outcome:?}");
            assert!(outcome.steps <= world.config.check_every_steps, "{name}: {outcome:?}");
            assert!(
                outcome.translation_mm.is_finite() && outcome.rotation_deg.is_finite(),
                "{name}: {outcome:?}"
            );
            let held = world.clone().push(Vector3::from(dir));
            assert!(held.ok && !held.unstable, "{name}: the intact world holds: {held:?}");
        }
        let mut after = broken.clone();
        after.step(&mut PhysicsPipeline::new(), 1);
        assert!(after.unstable);
        let again = after.clone().push(Vector3::x());
        assert!(again.unstable && again.steps == 0, "{again:?}");
    }

    /// An object the closing already carried out of bounds fails every push before its first
    /// step, reporting where it is.
    #[test]
    fn an_object_out_of_bounds_after_closing_fails_without_a_step() {
        let world = closed_gripper(&SimConfig::default());
        let mut moved = world.clone();
        let body = moved.object;
        moved.bodies[body].set_translation(Vector3::new(0.0, 0.06, 0.0), true);
        for (name, dir) in DIRECTIONS {
            let outcome = moved.clone().push(Vector3::from(dir));
            assert!(!outcome.ok && outcome.steps == 0, "{name}: {outcome:?}");
            assert!((outcome.translation_mm - 60.0).abs() < 1.0, "{name}: {outcome:?}");
            assert!(world.clone().push(Vector3::from(dir)).ok, "{name}: the held box passes");
        }
    }

    /// The finger links' bodies (every dynamic body but the object).
    fn finger_bodies(world: &World) -> Vec<&RigidBody> {
        world
            .bodies
            .iter()
            .filter(|(h, b)| *h != world.object && b.is_dynamic())
            .map(|(_, b)| b)
            .collect()
    }

    /// A sleeping finger follows a new target: the links of the free gripper, asleep at its
    /// open pose, settle on the forward kinematics of the closed pose they are then driven to.
    #[test]
    fn a_sleeping_finger_wakes_for_a_new_target() {
        use crate::object::ObjectGeometry;
        let (object, hand, palm) = crate::fixtures::holding_scene();
        let sim_object = SimObject::new("box", &object.convex_pieces(), 0.1).expect("box");
        // Far from the box: the fingers touch nothing.
        let away = Isometry3::translation(0.0, 0.0, 1.0) * palm;
        let (open, closed) = ([-0.2; 4], [-0.1; 4]);
        let mut world = World::new(&hand, &sim_object, &away, &open, &SimConfig::default());
        let mut pipeline = PhysicsPipeline::new();
        world.set_targets(&open);
        world.step(&mut pipeline, 75);
        assert!(finger_bodies(&world).iter().all(|b| b.is_sleeping()), "asleep at rest");
        world.drive(&mut pipeline, &open, &closed);
        world.step(&mut pipeline, 100);
        let worst = farthest_link_from(&world, &hand.link_poses(&away, &closed));
        assert!(worst < 5e-4, "a link settled {:.2} mm from its target pose", worst * 1e3);
    }

    /// Free fingers at rest fall asleep (and never with `finger_sleep_after_s = 0`), and the
    /// object running into a sleeping finger wakes it: the object moves as it does with
    /// sleeping off.
    #[test]
    fn resting_free_fingers_sleep_and_the_object_wakes_them() {
        use crate::object::ObjectGeometry;
        let (object, hand, palm) = crate::fixtures::holding_scene();
        let sim_object = SimObject::new("box", &object.convex_pieces(), 0.1).expect("box");
        // The gripper held open (0.2 rad) around the box, touching nothing, for 0.3 s; then
        // 2 N along +x drives the box into the +x finger, which it pushes aside.
        let run = |config: &SimConfig| {
            let open = [-0.2; 4];
            let mut world = World::new(&hand, &sim_object, &palm, &open, config);
            let mut pipeline = PhysicsPipeline::new();
            world.set_targets(&open);
            world.step(&mut pipeline, 75);
            let asleep_before = finger_bodies(&world).iter().filter(|b| b.is_sleeping()).count();
            let start = *world.bodies[world.object].translation();
            world.bodies[world.object].add_force(Vector3::new(2.0, 0.0, 0.0), true);
            let mut most_awake = 0;
            for _ in 0..125 {
                world.step(&mut pipeline, 1);
                let awake = finger_bodies(&world).iter().filter(|b| !b.is_sleeping()).count();
                most_awake = most_awake.max(awake);
            }
            let moved = world.bodies[world.object].translation() - start;
            (asleep_before, most_awake, moved)
        };
        let links = hand.links.iter().filter(|l| l.parent.is_some()).count();
        let (asleep, woken, moved) = run(&SimConfig::default());
        assert_eq!(asleep, links, "every free finger link at rest sleeps");
        assert!(woken >= 2, "the box woke the finger it ran into: {woken} links awake");
        let never = SimConfig { finger_sleep_after_s: 0.0, ..SimConfig::default() };
        let (asleep_never, _, moved_never) = run(&never);
        assert_eq!(asleep_never, 0);
        // Free, the box would have moved ½ · (2 N / 0.1 kg) · (0.5 s)² = 2.5 m along x; the
        // finger deflects it (down and short of that), the same way whether it slept or not.
        assert!(moved.x < 2.0 && moved.z < -0.01, "{moved:?}");
        assert!((moved - moved_never).norm() < 1e-4, "{moved:?} vs {moved_never:?}");
    }
}
