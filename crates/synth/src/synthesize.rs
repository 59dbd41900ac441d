//! The public entry point: a shard of initial-pose indices in, optimised candidates out.

use std::borrow::Cow;
use std::ops::Range;
use std::sync::Arc;

use dexgrasp_hand::{HandModel, HandPose, Style};
use dexgrasp_mesh::{PreparedObject, SdfGrid};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{EnergyConfig, SynthConfig};
use crate::energy::barrier::BarrierField;
use crate::init::{
    back_off, clear_of_other_parts, grasp_point_candidates, initial_pose, other_part_directions,
    width_along, Anchor, PalmFrame,
};
use crate::optim::{minimise, PoseState};
use crate::problem::{EnergyTerms, GraspProblem, SelfCollisionGroups, TargetDistance};
use crate::rng::pose_rng;
use crate::SynthError;

/// One optimised grasp candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Index of its initial pose in the run.
    pub index: u64,
    /// Palm pose in the object's normalised frame and joint angles.
    #[serde(with = "pose_serde")]
    pub pose: HandPose,
    /// Final energy terms (forces re-solved at the final pose).
    pub energy: EnergyTerms,
    /// Iterations the optimiser ran.
    pub iterations: u32,
}

/// Everything a run needs that does not depend on the initial-pose index, built once.
pub struct SynthSetup<'a> {
    object: &'a PreparedObject,
    hand: &'a HandModel,
    part: usize,
    style: Style,
    /// The palm frame and the fingertip depth of the style's canonical configuration, which the
    /// palm anchor's retreat uses for thin-part starts too.
    frame: PalmFrame,
    barrier: BarrierField,
    grasp_points: Vec<(Point3<f64>, Vector3<f64>)>,
    part_field: Option<PartField>,
    /// The run's configuration, with `init` resolved for the style (`InitConfig::for_style`).
    config: SynthConfig,
    /// What initial poses placed by the palm (thin parts) start from and are optimised with.
    palm_start: StartSettings,
    /// The same for initial poses placed by the pads.
    pads_start: StartSettings,
    /// The hand's self-collision groups, shared by every initial pose's problem.
    spen_groups: SelfCollisionGroups,
}

/// What depends on an initial pose's [`Anchor`].
struct StartSettings {
    /// The joints before jitter: the hand's canonical configuration for the style (its
    /// thin-part variant, `HandModel::canonical_joints_thin`, for the palm anchor) with
    /// `InitConfig::joints` applied.
    joints: Vec<f64>,
    /// The energy configuration (`EnergyConfig::for_start`).
    energy: EnergyConfig,
}

/// The target part's distance grid, for the fingertips' `E_dis`.
struct PartField(Arc<SdfGrid>);

impl TargetDistance for PartField {
    fn distance_with_gradient(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        self.0.eval_with_gradient(p)
    }
}

impl<'a> SynthSetup<'a> {
    /// Validates the inputs and builds the barrier field and the grasp-point candidates.
    pub fn new(
        object: &'a PreparedObject,
        hand: &'a HandModel,
        part: usize,
        style: Style,
        config: &SynthConfig,
    ) -> Result<Self, SynthError> {
        config.validate()?;
        let target = object
            .parts
            .get(part)
            .ok_or(SynthError::UnknownPart { index: part, count: object.parts.len() })?;
        let samples: Vec<(Point3<f64>, Vector3<f64>)> =
            object.samples_of_part(part).map(|s| (s.point, s.normal)).collect();
        if samples.is_empty() {
            return Err(SynthError::NoSamplesOnPart { part: target.name.clone() });
        }
        // The other parts' samples: the barrier's points, and each part's centroid.
        let mut outside: Vec<Point3<f64>> = Vec::new();
        let mut sums = vec![(Vector3::zeros(), 0usize); object.parts.len()];
        for s in object.samples_outside_part(part) {
            outside.push(s.point);
            if let Some((sum, n)) = sums.get_mut(s.part as usize) {
                *sum += s.point.coords;
                *n += 1;
            }
        }
        let centroids =
            sums.into_iter().filter(|(_, n)| *n > 0).map(|(sum, n)| Point3::from(sum / n as f64));
        let away = other_part_directions(target, centroids);
        let clear = clear_of_other_parts(object, part, &samples, config.init.other_part_clearance);
        let chosen = grasp_point_candidates(target, &samples, &away, &clear, &config.init);
        let grasp_points = chosen.into_iter().map(|i| samples[i]).collect();
        let barrier = BarrierField::new(&outside, config.energy.barrier_threshold);
        let frame = PalmFrame::new(hand, style);
        let overrides = config.init.joint_overrides(hand)?;
        let start = |anchor: Anchor| {
            let mut joints = match anchor {
                Anchor::Palm => hand.canonical_joints_thin(style).to_vec(),
                Anchor::Pads => hand.canonical_joints(style).to_vec(),
            };
            for &(joint, value) in &overrides {
                joints[joint] = value;
            }
            StartSettings { joints, energy: config.energy.for_start(style, anchor) }
        };
        tracing::debug!(part = %target.name, category = target.category.as_str(), "synthesis set up");
        Ok(Self {
            object,
            hand,
            part,
            style,
            frame,
            barrier,
            grasp_points,
            part_field: config
                .energy
                .tips_to_part
                .then(|| PartField(object.part_distance_grid(part))),
            config: SynthConfig { init: config.init.for_style(style), ..config.clone() },
            palm_start: start(Anchor::Palm),
            pads_start: start(Anchor::Pads),
            spen_groups: SelfCollisionGroups::new(hand),
        })
    }

    /// The initial pose of `index` for `seed`.
    pub fn initial_pose(&self, seed: u64, index: u64) -> HandPose {
        self.start(seed, index).0
    }

    /// What an initial pose placed by `anchor` starts from and is optimised with.
    fn settings(&self, anchor: Anchor) -> &StartSettings {
        match anchor {
            Anchor::Palm => &self.palm_start,
            Anchor::Pads => &self.pads_start,
        }
    }

    /// The initial pose of `index` for `seed`, with the anchor that placed it.
    pub fn start(&self, seed: u64, index: u64) -> (HandPose, Anchor) {
        let mut rng = pose_rng(seed, index);
        let pick = rand::Rng::gen_range(&mut rng, 0..self.grasp_points.len());
        let (point, normal) = self.grasp_points[pick];
        let unit = normal.try_normalize(1e-9).unwrap_or_else(Vector3::z);
        let target = &self.object.parts[self.part];
        let anchor = Anchor::for_width(width_along(target, &unit), self.config.init.pad_thickness);
        let settings = self.settings(anchor);
        let mut pose = initial_pose(
            self.hand,
            &settings.joints,
            &self.frame,
            target,
            (point, normal),
            anchor,
            index,
            &mut rng,
            &self.config.init,
        );
        let init = &self.config.init;
        if init.backoff_max > 0.0 {
            let grid = self.object.sdf_grid();
            back_off(
                self.hand,
                &mut pose,
                &unit,
                |p| grid.eval_with_gradient(p).0,
                settings.energy.pen_allowance,
                init.backoff_step,
                init.backoff_max,
            );
        }
        (pose, anchor)
    }

    /// A fresh energy evaluator for this part and style, for initial poses placed by the palm.
    pub fn problem(&self) -> Result<GraspProblem<'_, dexgrasp_mesh::SdfGrid>, SynthError> {
        self.problem_for(Anchor::Palm)
    }

    /// A fresh energy evaluator for this part and style, for initial poses placed by `anchor`
    /// ([`EnergyConfig::for_start`]).
    pub fn problem_for(
        &self,
        anchor: Anchor,
    ) -> Result<GraspProblem<'_, dexgrasp_mesh::SdfGrid>, SynthError> {
        let problem = GraspProblem::with_groups(
            self.hand,
            self.hand.contact_candidates(self.style),
            self.object.sdf_grid(),
            &self.barrier,
            self.object.parts[self.part].obb.center,
            &self.settings(anchor).energy,
            Cow::Borrowed(&self.spen_groups),
        )?;
        Ok(match &self.part_field {
            Some(field) => problem.with_tip_target(field),
            None => problem,
        })
    }

    /// Optimises initial pose `index` of `seed`.
    pub fn run_one(&self, seed: u64, index: u64) -> Result<Candidate, SynthError> {
        let (start, anchor) = self.start(seed, index);
        let mut problem = self.problem_for(anchor)?;
        let state = to_state(&start);
        let outcome = minimise(state, &mut problem, self.hand.joint_limits(), &self.config.optim);
        let pose = to_pose(&outcome.best);
        // The recorded energy is a function of the recorded pose alone, evaluated by a fresh
        // problem: the optimisation's carries its force QP's warm start, which rounds the forces
        // differently.
        let energy = self.problem_for(anchor)?.terms(&to_state(&pose), true, None);
        Ok(Candidate { index, pose, energy, iterations: outcome.iterations })
    }
}

/// Optimises the initial poses `indices` of a run seeded with `seed`, in parallel on the
/// current rayon pool, results in index order. The same inputs give byte-identical candidates
/// whatever the thread count and however the indices are split into shards.
pub fn synthesize(
    object: &PreparedObject,
    hand: &HandModel,
    part: usize,
    style: Style,
    indices: Range<u64>,
    seed: u64,
    config: &SynthConfig,
) -> Result<Vec<Candidate>, SynthError> {
    let setup = SynthSetup::new(object, hand, part, style, config)?;
    indices.into_par_iter().map(|i| setup.run_one(seed, i)).collect()
}

/// The optimisation state of a hand pose.
pub fn to_state(pose: &HandPose) -> PoseState {
    PoseState {
        translation: pose.palm_in_object.translation.vector,
        rotation: pose.palm_in_object.rotation,
        joints: pose.joints.clone(),
    }
}

/// The hand pose of an optimisation state.
pub fn to_pose(state: &PoseState) -> HandPose {
    HandPose::new(
        Isometry3::from_parts(Translation3::from(state.translation), state.rotation),
        state.joints.clone(),
    )
}

mod pose_serde {
    use dexgrasp_hand::HandPose;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    struct Plain {
        palm_in_object: nalgebra::Isometry3<f64>,
        joints: Vec<f64>,
    }

    pub fn serialize<S: Serializer>(pose: &HandPose, s: S) -> Result<S::Ok, S::Error> {
        Plain { palm_in_object: pose.palm_in_object, joints: pose.joints.clone() }.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<HandPose, D::Error> {
        let plain = Plain::deserialize(d)?;
        Ok(HandPose::new(plain.palm_in_object, plain.joints))
    }
}
