//! Every threshold and simulation constant of the validator, with its source. Serialisable so a
//! run can record exactly what it checked against; `docs/validation.md` lists the same values.

use serde::{Deserialize, Serialize};

/// Configuration of [`crate::Validator`]. `Default` gives the documented defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ValidateConfig {
    /// Maximum allowed depth of the hand's exact link shapes inside the object, millimetres
    /// (DexGraspNet 3.0 / DexVLG §4.4: 3 mm).
    pub max_penetration_mm: f64,
    /// Maximum allowed depth between non-adjacent links' exact shapes, millimetres (§4.4: 3 mm).
    pub max_self_penetration_mm: f64,
    /// A link closer than this to the object must be closer to the target part than to any other
    /// part, millimetres (§4.4: 2 mm).
    pub alignment_distance_mm: f64,
    /// A finger (or the palm) whose links come this close to the object is a *contacting finger*
    /// in the caption, millimetres. Chosen equal to the alignment distance so the caption names
    /// exactly the links the alignment check looked at.
    pub contact_distance_mm: f64,
    /// PTA/PGA: a finger *touches* the target part when within this distance of the object and
    /// closer to the target part than to any other, millimetres (the paper's benchmark: 1 cm).
    pub touch_distance_mm: f64,
    /// PGA: the part is *grasped* when at least this many fingers touch it (the paper: 3).
    pub grasp_min_fingers: usize,
    /// Spacing of the samples on the link surfaces (and along capsule axes) used for the
    /// penetration, alignment and contact distances, millimetres. The object's signed distance
    /// is 1-Lipschitz, so a depth between samples exceeds the sampled maximum by at most half
    /// the spacing.
    pub sample_spacing_mm: f64,
    /// Q1 (Ferrari–Canny) settings.
    pub q1: Q1Config,
    /// Pregrasp construction.
    pub pregrasp: PregraspConfig,
    /// Gravity test settings.
    pub sim: SimConfig,
}

impl Default for ValidateConfig {
    fn default() -> Self {
        Self {
            max_penetration_mm: 3.0,
            max_self_penetration_mm: 3.0,
            alignment_distance_mm: 2.0,
            contact_distance_mm: 2.0,
            touch_distance_mm: 10.0,
            grasp_min_fingers: 3,
            sample_spacing_mm: 1.0,
            q1: Q1Config::default(),
            pregrasp: PregraspConfig::default(),
            sim: SimConfig::default(),
        }
    }
}

/// Q1 as DexGraspBench computes it (`src/task/fc_metric/q1.py`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Q1Config {
    /// A fingertip within this distance of the object contributes a contact, millimetres
    /// (DexGraspBench: contacts on the fingertips within 5 mm).
    pub contact_distance_mm: f64,
    /// Coulomb friction coefficient of the linearised cone (DexGraspBench: μ = 0.3).
    pub friction: f64,
    /// Number of edges of the friction pyramid (DexGraspBench: 8).
    pub pyramid_edges: usize,
    /// Which links give contacts.
    pub links: Q1Links,
}

impl Default for Q1Config {
    fn default() -> Self {
        Self {
            contact_distance_mm: 5.0,
            friction: 0.3,
            pyramid_edges: 8,
            links: Q1Links::Fingertips,
        }
    }
}

/// The hand links whose contacts Q1 counts (each link within [`Q1Config::contact_distance_mm`]
/// gives one contact, at the object point closest to it).
///
/// [`Q1Links::Fingertips`] (the default) is the fingertip definition the dataset's Q1 is
/// specified with. It is 0 for most power grasps: on the bundled examples nearly every valid
/// wrap and pinch holds the part between its fingertips *and* the palm or the phalanges (a
/// bottle wrap's five fingertips all push the bottle towards the palm), so the fingertips
/// alone are no force closure. [`Q1Links::All`] counts every link, palm and phalanges
/// included, as DexGraspBench's evaluation does with the contacts of every hand body
/// (`src/task/eval_func/base.py`, which averages each body's contact points where this takes
/// the link's closest point); it ranks such grasps where the fingertip Q1 cannot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Q1Links {
    /// The fingertip (distal) link of each digit.
    Fingertips,
    /// Every link of the hand, the palm included.
    All,
}

/// How the pregrasp is made from the grasp.
///
/// [`PregraspMethod::Normal`] (the default) backs each fingertip's contact point out along the
/// object's surface normal there, as BODex's pregrasp does, by damped least-squares steps of the
/// digit's joints, until the fingertip clears the object by `clearance_mm`. The squeeze
/// `2·grasp − pregrasp` then presses each fingertip *into* the surface rather than dragging it
/// along: with [`PregraspMethod::Opening`] (every joint turned along the hand's opening
/// direction) the squeeze curls the fingers, their pads push tangentially, friction saturates and
/// the held object is dragged round in the grip even with no external load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PregraspConfig {
    /// How the fingers are backed off.
    pub method: PregraspMethod,
    /// Wanted fingertip clearance, millimetres (BODex / DexGraspBench: about 1 cm).
    pub clearance_mm: f64,
    /// `Normal`: length of one retreat step of the contact point, millimetres.
    pub step_mm: f64,
    /// `Normal`: damping λ of the least-squares step `Δq = Jᵀ(JJᵀ + λ²I)⁻¹·Δx`, metres per
    /// radian (keeps steps bounded near singular finger poses).
    pub damping: f64,
    /// `Opening`: step of the opening parameter, radians along the (unit-per-joint) opening
    /// direction.
    pub step_rad: f64,
    /// `Opening`: largest opening tried, radians.
    pub max_opening_rad: f64,
}

/// See [`PregraspConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PregraspMethod {
    /// Contact points retreat along the surface normal (BODex).
    Normal,
    /// Joints turn along the hand's opening direction.
    Opening,
}

impl Default for PregraspConfig {
    fn default() -> Self {
        Self {
            method: PregraspMethod::Normal,
            clearance_mm: 10.0,
            step_mm: 1.0,
            damping: 0.01,
            step_rad: 0.05,
            max_opening_rad: 1.0,
        }
    }
}

/// Constants of the rigid-body gravity test (DexVLG §4.4, protocol of DexGraspBench).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Run the simulation at all (when false, the grasp is judged on the static checks only and
    /// `gravity` stays empty).
    pub enabled: bool,
    /// Fixed time step, seconds. DexGraspBench steps MuJoCo at a few milliseconds; 4 ms here.
    pub dt: f64,
    /// Solver iterations (rapier substeps) per step; fixed for determinism.
    pub solver_iterations: usize,
    /// Object mass, kilograms (§4.4: 0.1 kg), spread uniformly over its convex pieces.
    pub object_mass_kg: f64,
    /// Friction coefficient of every hand and object collider (§4.4: 0.6).
    pub friction: f64,
    /// Density of the hand links' collision shapes, kg/m³. 2000 makes the Shadow Hand's moving
    /// links weigh what MuJoCo Menagerie's inertials give them in all (398 g against 394 g; each
    /// link within a factor of about two: distal 9 g against 13, proximal 26 against 30). At
    /// 1000 (links of 4.5–13 g) the simulation converged more slowly and its default budget kept
    /// 140 instead of 228 of the table's 672 candidates (`docs/validation.md`, "Link masses").
    pub link_density: f64,
    /// Armature (reflected rotor inertia) of every finger joint, kg·m²: added to the child
    /// link's inertia about the joint's axis. MuJoCo's armature adds to the joint coordinate's
    /// own inertia only; on the link it also adds to the parent chain's rotations about that axis,
    /// an approximation that maximal coordinates cannot avoid.
    pub joint_armature: f64,
    /// PD stiffness of every finger joint motor, N·m/rad. Menagerie's Shadow actuators use
    /// kp = 0.4–10; 10 is chosen so the squeeze offset yields a firm grip bounded by the torque
    /// limit. Below about kp = 10 with kd = 0.5 (e.g. kp = 5, kd = 0.1) rapier's force-based
    /// multibody motors settle short of their targets (0.1 rad at the proximal joints with no
    /// load), so the fingers never reach the grasp; `sim::tests` checks they do.
    pub joint_stiffness: f64,
    /// PD damping of the [`Articulation::Multibody`] motors, N·m·s/rad (over-damped for ~20 g
    /// links; see the stiffness for why not less). The impulse articulation's servos are damped
    /// by their time constant instead.
    pub joint_damping: f64,
    /// Torque limit of every finger joint motor, N·m. Menagerie's finger `forcerange` is ±1 N·m;
    /// 0.5 was chosen because at 1 N·m the squeeze made the multibody's contacts creep (the
    /// analytic two-pad gripper of `tests/gripper.rs`, a grasp that must hold, turned 17° under
    /// a push).
    pub joint_max_torque: f64,
    /// Interpolation waypoints of each closing phase (pregrasp → grasp, grasp → squeeze), as
    /// DexGraspBench's `_control_hand_with_interp` (10).
    pub closing_waypoints: usize,
    /// Steps per waypoint (DexGraspBench: 10).
    pub steps_per_waypoint: usize,
    /// Duration of each push, seconds (§4.4: 2 s).
    pub push_duration_s: f64,
    /// Gravitational acceleration of the push force `m · g`, m/s².
    pub gravity: f64,
    /// A direction fails when the object's centre of mass moved this much, millimetres (5 cm).
    pub max_translation_mm: f64,
    /// A direction fails when the object turned this much, degrees (15°).
    pub max_rotation_deg: f64,
    /// The thresholds are checked every this many steps; a direction that already failed stops
    /// early (DexGraspBench checks every 50 steps and stops too).
    pub check_every_steps: usize,
    /// How often a push asks whether the object has settled, in steps; it must divide
    /// [`check_every_steps`](Self::check_every_steps). Each time it looks at the check intervals
    /// (of `check_every_steps` steps) that end there, so a push that came to rest stops within
    /// this many steps of it rather than at the next multiple of `check_every_steps`. The
    /// thresholds and the intervals' length are the same whatever the stride; the object must
    /// be within them of the interval's first pose at every stride of it, so a finer stride also
    /// rejects a swing that turns back within an interval. Equal to `check_every_steps`, settled
    /// pushes stop only at the threshold checks and are judged by the intervals' endpoints.
    pub settle_every_steps: usize,
    /// A direction that has **settled** also stops early: when the object's centre of mass moved
    /// less than [`settle_translation_mm`](Self::settle_translation_mm) and it turned less than
    /// [`settle_rotation_deg`](Self::settle_rotation_deg) over each of the last this many check
    /// intervals, and going on at the last interval's rate for the rest of the push would still
    /// stay inside the thresholds, the push ends there and passes, reporting the motion
    /// extrapolated to the push's end at that interval's rate. 0
    /// simulates every push for its full duration (DexGraspBench's behaviour). An approximation:
    /// with a constant load and fixed motor targets a held object at rest stays at rest, so a
    /// settled grasp's verdict cannot change; `docs/validation.md` has the measured agreement.
    pub settle_checks: usize,
    /// Largest centre-of-mass motion over one check interval that counts as at rest, millimetres.
    pub settle_translation_mm: f64,
    /// Largest rotation over one check interval that counts as at rest, degrees.
    pub settle_rotation_deg: f64,
    /// A push settles only while the motion extrapolated to its end stays below this fraction
    /// of [`max_translation_mm`](Self::max_translation_mm) and
    /// [`max_rotation_deg`](Self::max_rotation_deg) (0.6: 30 mm and 9°); closer to a threshold
    /// it is simulated to the end. A held object can still slip late: one hammer-handle wrap
    /// rested at 12° after 0.4 s and turned to 21° by 2 s. In (0, 1].
    pub settle_margin: f64,
    /// A push that ends between [`settle_margin`](Self::settle_margin) and
    /// [`settle_near_margin`](Self::settle_near_margin) of the thresholds settles only once the
    /// object was still over this many consecutive check intervals (3: 0.6 s at rest); 0 never
    /// (such pushes run their full duration). Most passing pushes that end there do so because
    /// the closing had already turned the object by 9–14°: they are at rest from the push's
    /// start, and running each to 2 s cost a third of the push steps. `docs/validation.md` (the
    /// settled-stop row and "Speed") has the measured agreement with full pushes.
    pub settle_near_checks: usize,
    /// Upper bound of the near band, as a fraction of the thresholds (0.9: 45 mm and 13.5°):
    /// closer than this a push always runs to its end. In (0, 1]; at or below
    /// [`settle_margin`](Self::settle_margin) there is no near band.
    pub settle_near_margin: f64,
    /// How the finger links are joined and driven in rapier (see `sim.rs`).
    pub articulation: Articulation,
    /// Time constant `T` of the joint servos of [`Articulation::Impulse`], seconds: a free
    /// finger approaches its target as `e^(−t/T)`. 20 ms is half the time between closing
    /// waypoints (40 ms); `sim::tests` checks free fingers settle on their targets.
    pub servo_time_constant_s: f64,
    /// PGS iterations inside each solver substep. 4 instead of rapier's 1: the joint servos and
    /// the contacts they press are solved together, and with one iteration the two-pad gripper
    /// of `tests/gripper.rs` held half the load along its pads (2 N instead of 4 N).
    pub pgs_iterations: usize,
    /// Simulate all six directions even after one failed (per-direction pass rates in the report
    /// then count every candidate that reached the simulation, and every failed direction is a
    /// rejection reason). False (the default) stops at the first failed direction, as
    /// DexGraspBench's `fc_mocap` does: the verdict is the same (a grasp is valid only if every
    /// direction holds), candidates that fail cost fewer pushes, and directions after the first
    /// failure are neither recorded nor counted.
    pub all_directions: bool,
    /// A finger link that touches nothing falls asleep (rapier's sleeping: the solver skips it
    /// and its joints) once it and the rest of its finger moved slower than
    /// [`finger_sleep_speed_mm_s`](Self::finger_sleep_speed_mm_s) and turned slower than
    /// [`finger_sleep_rad_s`](Self::finger_sleep_rad_s) for this long, seconds; the object
    /// touching it or a new motor target wakes it. 0 never. With the palm fixed and the links
    /// colliding only with the object, a finger that touches nothing cannot act on the object,
    /// so a free finger at rest at its servo target costs solver work and changes nothing: in a
    /// pinch the ring and little fingers, in many wraps the thumb or the little finger. The
    /// approximation is that a sleeping finger stops where it is instead of creeping on below
    /// those speeds. On the 672 candidates of `docs/validation.md`'s results table it changed
    /// no verdict, and the validation took about 9 % less time (a quarter to a third less on
    /// the hammer handle's rows; "Speed" there). The object never sleeps, and neither do the
    /// links of [`Articulation::Multibody`] (rapier 0.31's multibody solver fails on sleeping
    /// links).
    pub finger_sleep_after_s: f64,
    /// Speed below which a finger link counts as at rest for
    /// [`finger_sleep_after_s`](Self::finger_sleep_after_s), millimetres per second.
    pub finger_sleep_speed_mm_s: f64,
    /// Angular speed below which a finger link counts as at rest, radians per second.
    pub finger_sleep_rad_s: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            dt: 0.004,
            solver_iterations: 8,
            object_mass_kg: 0.1,
            friction: 0.6,
            link_density: 2000.0,
            joint_armature: 0.0,
            joint_stiffness: 10.0,
            joint_damping: 0.5,
            joint_max_torque: 0.5,
            closing_waypoints: 10,
            steps_per_waypoint: 10,
            push_duration_s: 2.0,
            gravity: 9.81,
            max_translation_mm: 50.0,
            max_rotation_deg: 15.0,
            check_every_steps: 50,
            settle_every_steps: 10,
            settle_checks: 1,
            settle_translation_mm: 0.2,
            settle_rotation_deg: 0.2,
            settle_margin: 0.6,
            settle_near_checks: 3,
            settle_near_margin: 0.9,
            all_directions: false,
            articulation: Articulation::Impulse,
            servo_time_constant_s: 0.02,
            pgs_iterations: 4,
            finger_sleep_after_s: 0.04,
            finger_sleep_speed_mm_s: 2.0,
            finger_sleep_rad_s: 0.05,
        }
    }
}

/// How the simulated hand's links are joined and driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Articulation {
    /// Dynamic link bodies joined by impulse (maximal-coordinate) revolute joints, each driven
    /// by a torque-capped velocity servo realising the PD law (the default).
    Impulse,
    /// One rapier multibody (reduced coordinates) rooted at the palm, driven by rapier's
    /// force-based PD motors.
    Multibody,
}

impl ValidateConfig {
    /// Checks that every value is usable (finite, positive where it must be).
    pub fn check(&self) -> Result<(), crate::ValidateError> {
        let positive = [
            ("max_penetration_mm", self.max_penetration_mm),
            ("max_self_penetration_mm", self.max_self_penetration_mm),
            ("alignment_distance_mm", self.alignment_distance_mm),
            ("contact_distance_mm", self.contact_distance_mm),
            ("touch_distance_mm", self.touch_distance_mm),
            ("sample_spacing_mm", self.sample_spacing_mm),
            ("q1.contact_distance_mm", self.q1.contact_distance_mm),
            ("pregrasp.clearance_mm", self.pregrasp.clearance_mm),
            ("pregrasp.step_rad", self.pregrasp.step_rad),
            ("pregrasp.step_mm", self.pregrasp.step_mm),
            ("pregrasp.damping", self.pregrasp.damping),
            ("sim.dt", self.sim.dt),
            ("sim.object_mass_kg", self.sim.object_mass_kg),
            ("sim.link_density", self.sim.link_density),
            ("sim.joint_stiffness", self.sim.joint_stiffness),
            ("sim.joint_max_torque", self.sim.joint_max_torque),
            ("sim.push_duration_s", self.sim.push_duration_s),
            ("sim.servo_time_constant_s", self.sim.servo_time_constant_s),
            ("sim.max_translation_mm", self.sim.max_translation_mm),
            ("sim.max_rotation_deg", self.sim.max_rotation_deg),
            ("sim.settle_translation_mm", self.sim.settle_translation_mm),
            ("sim.settle_rotation_deg", self.sim.settle_rotation_deg),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(crate::ValidateError::Config {
                    field: name.to_owned(),
                    message: format!("must be a finite positive number, got {value:?}"),
                });
            }
        }
        let non_negative = [
            ("q1.friction", self.q1.friction),
            ("pregrasp.max_opening_rad", self.pregrasp.max_opening_rad),
            ("sim.friction", self.sim.friction),
            ("sim.joint_damping", self.sim.joint_damping),
            ("sim.joint_armature", self.sim.joint_armature),
            ("sim.gravity", self.sim.gravity),
            ("sim.finger_sleep_after_s", self.sim.finger_sleep_after_s),
            ("sim.finger_sleep_speed_mm_s", self.sim.finger_sleep_speed_mm_s),
            ("sim.finger_sleep_rad_s", self.sim.finger_sleep_rad_s),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(crate::ValidateError::Config {
                    field: name.to_owned(),
                    message: format!("must be a finite non-negative number, got {value:?}"),
                });
            }
        }
        // Sleeping is for links at rest: above these a finger moving to its target could be put
        // to sleep mid-motion.
        let at_rest = [
            ("sim.finger_sleep_speed_mm_s", self.sim.finger_sleep_speed_mm_s, MAX_REST_SPEED_MM_S),
            ("sim.finger_sleep_rad_s", self.sim.finger_sleep_rad_s, MAX_REST_RAD_S),
        ];
        for (name, value, max) in at_rest {
            if value > max {
                return Err(crate::ValidateError::Config {
                    field: name.to_owned(),
                    message: format!("must be at most {max} (a link at rest), got {value:?}"),
                });
            }
        }
        let fractions = [
            ("sim.settle_margin", self.sim.settle_margin),
            ("sim.settle_near_margin", self.sim.settle_near_margin),
        ];
        for (name, value) in fractions {
            if !(value > 0.0 && value <= 1.0) {
                return Err(crate::ValidateError::Config {
                    field: name.to_owned(),
                    message: format!("must be in (0, 1], got {value:?}"),
                });
            }
        }
        let counts = [
            ("q1.pyramid_edges", self.q1.pyramid_edges, 3),
            ("sim.solver_iterations", self.sim.solver_iterations, 1),
            ("sim.closing_waypoints", self.sim.closing_waypoints, 1),
            ("sim.steps_per_waypoint", self.sim.steps_per_waypoint, 1),
            ("sim.check_every_steps", self.sim.check_every_steps, 1),
            ("sim.pgs_iterations", self.sim.pgs_iterations, 1),
        ];
        for (name, value, min) in counts {
            if value < min {
                return Err(crate::ValidateError::Config {
                    field: name.to_owned(),
                    message: format!("must be at least {min}, got {value}"),
                });
            }
        }
        let (stride, interval) = (self.sim.settle_every_steps, self.sim.check_every_steps);
        if stride == 0 || interval % stride != 0 {
            return Err(crate::ValidateError::Config {
                field: "sim.settle_every_steps".to_owned(),
                message: format!(
                    "must divide sim.check_every_steps ({interval}) and be at least 1, got {stride}"
                ),
            });
        }
        self.check_work()
    }

    /// Bounds on how much work one candidate may ask for, so that a configuration cannot make
    /// a validator (a worker) run for days or allocate without end: each bound lies far beyond
    /// the converged settings the documentation uses.
    fn check_work(&self) -> Result<(), crate::ValidateError> {
        let too_much = |field: &str, message: String| {
            Err(crate::ValidateError::Config { field: field.to_owned(), message })
        };
        // Link samples grow with 1/spacing²: 143 000 for the palm alone at the default 1 mm.
        if self.sample_spacing_mm < MIN_SAMPLE_SPACING_MM {
            return too_much(
                "sample_spacing_mm",
                format!(
                    "must be at least {MIN_SAMPLE_SPACING_MM}, got {:?}",
                    self.sample_spacing_mm
                ),
            );
        }
        let bounded = [
            ("q1.pyramid_edges", self.q1.pyramid_edges, MAX_PYRAMID_EDGES),
            ("sim.solver_iterations", self.sim.solver_iterations, MAX_SOLVER_ITERATIONS),
            ("sim.pgs_iterations", self.sim.pgs_iterations, MAX_SOLVER_ITERATIONS),
        ];
        for (name, value, max) in bounded {
            if value > max {
                return too_much(name, format!("must be at most {max}, got {value}"));
            }
        }
        // Step counts, each refused under the setting it is bounded by and told with the
        // settings it comes from (`{:?}` shows a hostile 1e300 as such, not as 301 digits).
        let (sim, pregrasp) = (&self.sim, &self.pregrasp);
        let step_counts = [
            (
                "sim.push_duration_s",
                sim.push_duration_s / sim.dt,
                MAX_SIMULATION_STEPS,
                format!("{:?} s at sim.dt = {:?} s", sim.push_duration_s, sim.dt),
            ),
            (
                "sim.closing_waypoints",
                2.0 * sim.closing_waypoints as f64 * sim.steps_per_waypoint as f64,
                MAX_SIMULATION_STEPS,
                format!(
                    "{} waypoints of sim.steps_per_waypoint = {} (at sim.dt = {:?} s)",
                    sim.closing_waypoints, sim.steps_per_waypoint, sim.dt
                ),
            ),
            // The pregrasp backs a fingertip out over at most three clearances.
            (
                "pregrasp.step_mm",
                3.0 * pregrasp.clearance_mm / pregrasp.step_mm,
                MAX_PREGRASP_STEPS,
                format!(
                    "{:?} mm with pregrasp.clearance_mm = {:?}",
                    pregrasp.step_mm, pregrasp.clearance_mm
                ),
            ),
            (
                "pregrasp.step_rad",
                pregrasp.max_opening_rad / pregrasp.step_rad,
                MAX_PREGRASP_STEPS,
                format!(
                    "{:?} rad with pregrasp.max_opening_rad = {:?}",
                    pregrasp.step_rad, pregrasp.max_opening_rad
                ),
            ),
        ];
        for (field, steps, max, from) in step_counts {
            if steps > max {
                let steps =
                    if steps < 1e12 { format!("{steps:.0}") } else { format!("{steps:.2e}") };
                return too_much(field, format!("{from} makes {steps} steps, more than {max}"));
            }
        }
        Ok(())
    }
}

/// Finest link sample spacing a configuration may ask for, millimetres (16× the default's
/// samples).
pub const MIN_SAMPLE_SPACING_MM: f64 = 0.25;
/// Most friction-pyramid edges of Q1 (DexGraspBench uses 8).
pub const MAX_PYRAMID_EDGES: usize = 64;
/// Most substeps (`sim.solver_iterations`) and PGS iterations per substep (`sim.pgs_iterations`)
/// each: the documented converged budget is 96 × 4.
pub const MAX_SOLVER_ITERATIONS: usize = 1000;
/// Most simulation steps of one push, and of the closing (the defaults: 500 and 200).
pub const MAX_SIMULATION_STEPS: f64 = 1e6;
/// Most steps of one digit's pregrasp (the default: 30 of 1 mm, or 20 of 0.05 rad).
pub const MAX_PREGRASP_STEPS: f64 = 10_000.0;
/// Largest speed a finger link may have and still count as at rest for sleeping, millimetres per
/// second (the default is 2).
pub const MAX_REST_SPEED_MM_S: f64 = 100.0;
/// Largest angular speed a finger link may have and still count as at rest, radians per second
/// (the default is 0.05).
pub const MAX_REST_RAD_S: f64 = 1.0;

#[cfg(test)]
mod tests {
    use super::*;

    fn rejected_field(config: &ValidateConfig) -> Option<String> {
        match config.check() {
            Err(crate::ValidateError::Config { field, .. }) => Some(field),
            _ => None,
        }
    }

    /// Asserts that each of `values`, set by `set` on the default simulation settings, is
    /// rejected with `field` named.
    fn assert_rejected<T: Copy + std::fmt::Debug>(
        field: &str,
        values: &[T],
        set: fn(&mut SimConfig, T),
    ) {
        for &value in values {
            let mut config = ValidateConfig::default();
            set(&mut config.sim, value);
            assert_eq!(rejected_field(&config).as_deref(), Some(field), "{value:?}");
        }
    }

    #[test]
    fn the_defaults_pass_and_unusable_values_name_their_field() {
        assert!(ValidateConfig::default().check().is_ok());
        assert_rejected("sim.settle_margin", &[0.0, -0.5, 1.5, f64::NAN], |s, v| {
            s.settle_margin = v
        });
        assert_rejected("sim.settle_near_margin", &[0.0, 1.01, f64::NAN], |s, v| {
            s.settle_near_margin = v
        });
        let mut whole = ValidateConfig::default();
        whole.sim.settle_margin = 1.0;
        assert!(whole.check().is_ok(), "a near band below the margin is empty, not an error");
        let mut config = ValidateConfig::default();
        config.sim.dt = f64::INFINITY;
        assert_eq!(rejected_field(&config).as_deref(), Some("sim.dt"));
        let mut config = ValidateConfig::default();
        config.sim.check_every_steps = 0;
        assert_eq!(rejected_field(&config).as_deref(), Some("sim.check_every_steps"));
        // 7 and 60 do not divide the 50-step check interval.
        assert_rejected("sim.settle_every_steps", &[0, 7, 60], |s, v| s.settle_every_steps = v);
        let mut aligned = ValidateConfig::default();
        aligned.sim.settle_every_steps = aligned.sim.check_every_steps;
        assert!(aligned.check().is_ok(), "settling only at the threshold checks");
        assert_rejected("sim.finger_sleep_after_s", &[-0.01, f64::NAN, f64::INFINITY], |s, v| {
            s.finger_sleep_after_s = v
        });
        let mut never = ValidateConfig::default();
        never.sim.finger_sleep_after_s = 0.0;
        assert!(never.check().is_ok(), "0 turns sleeping off");
        assert_rejected("sim.finger_sleep_speed_mm_s", &[1e300], |s, v| {
            s.finger_sleep_speed_mm_s = v
        });
        assert_rejected("sim.finger_sleep_rad_s", &[2.0], |s, v| s.finger_sleep_rad_s = v);
    }

    #[test]
    fn configurations_asking_for_unbounded_work_name_their_field() {
        type Edit = fn(&mut ValidateConfig);
        let cases: [(&str, Edit); 7] = [
            ("sample_spacing_mm", |c| c.sample_spacing_mm = 1e-9),
            ("q1.pyramid_edges", |c| c.q1.pyramid_edges = 100_000_000),
            ("sim.solver_iterations", |c| c.sim.solver_iterations = 4_000_000_000),
            ("sim.pgs_iterations", |c| c.sim.pgs_iterations = 1_000_000),
            ("sim.push_duration_s", |c| c.sim.push_duration_s = 1e12),
            ("sim.closing_waypoints", |c| c.sim.closing_waypoints = 1 << 40),
            ("pregrasp.step_mm", |c| c.pregrasp.step_mm = 1e-12),
        ];
        for (field, edit) in cases {
            let mut config = ValidateConfig::default();
            edit(&mut config);
            assert_eq!(rejected_field(&config).as_deref(), Some(field));
        }
        // A bound on a product or a ratio names both its settings, and a hostile count prints
        // as a number one can read.
        type Partner = (&'static str, Edit);
        let partners: [Partner; 4] = [
            ("sim.dt", |c| c.sim.dt = 1e-300),
            ("sim.steps_per_waypoint", |c| c.sim.steps_per_waypoint = usize::MAX),
            ("pregrasp.clearance_mm", |c| c.pregrasp.clearance_mm = 1e300),
            ("pregrasp.max_opening_rad", |c| c.pregrasp.max_opening_rad = 1e300),
        ];
        for (partner, edit) in partners {
            let mut config = ValidateConfig::default();
            edit(&mut config);
            let message = config.check().unwrap_err().to_string();
            assert!(message.contains(partner) && message.len() < 300, "{partner}: {message}");
        }
        // The documented converged budget and a fine spacing stay usable.
        let mut converged = ValidateConfig::default();
        converged.sim.solver_iterations = 96;
        converged.sample_spacing_mm = MIN_SAMPLE_SPACING_MM;
        assert!(converged.check().is_ok());
    }
}
