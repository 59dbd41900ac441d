//! Adapters from the project's object and hand crates to the validator's own views of them
//! ([`ObjectGeometry`], [`HandSpec`]), and the convenience entry points on those types.

use dexgrasp_format::{GraspRecord, Validation};
use dexgrasp_hand::HandModel;
use dexgrasp_mesh::PreparedObject;
use nalgebra::Point3;

use crate::hand_spec::{HandSpec, JointSpec, LinkShape, LinkSpec};
use crate::object::{ObjectGeometry, SurfaceHit};
use crate::{validate_records_with, Report, ValidateConfig, ValidateError, Validator};

impl ObjectGeometry for PreparedObject {
    fn category(&self) -> &str {
        &self.category
    }

    fn part_count(&self) -> usize {
        self.parts.len()
    }

    fn part_name(&self, part: usize) -> &str {
        &self.parts[part].name
    }

    fn signed_distance(&self, point: &Point3<f64>) -> f64 {
        PreparedObject::signed_distance(self, point)
    }

    fn closest_surface_point(&self, point: &Point3<f64>) -> SurfaceHit {
        let hit = self.closest_point(point);
        SurfaceHit {
            point: hit.point,
            normal: hit.normal,
            part: hit.part as usize,
            signed_distance: hit.signed_distance,
        }
    }

    fn distance_to_part(&self, point: &Point3<f64>, part: usize) -> f64 {
        PreparedObject::distance_to_part(self, point, part)
    }

    fn convex_pieces(&self) -> Vec<Vec<Point3<f64>>> {
        self.convex_pieces.iter().map(|piece| piece.vertices.clone()).collect()
    }
}

impl HandSpec {
    /// The validator's view of a hand model: links with their joints, exact shapes and fingers,
    /// the fingertip links, and the adjacency used by the self-penetration check
    /// (`HandModel::adjacent`, plus pairs whose exact shapes already overlap with every joint at
    /// 0 clamped to its limits — they would collide in every pose).
    pub fn from_model(model: &HandModel) -> Result<HandSpec, ValidateError> {
        let links = model
            .links()
            .iter()
            .enumerate()
            .map(|(i, link)| LinkSpec {
                name: link.name.clone(),
                parent: link.parent,
                origin_in_parent: *model.link_in_parent(i),
                joint: link
                    .joint
                    .map(|j| JointSpec { index: j, axis_in_link: *model.joint_axis_in_link(j) }),
                finger: link.finger,
                shapes: model
                    .link_shapes(i)
                    .iter()
                    .map(|s| LinkShape { shape_in_link: s.shape_in_link, shape: s.shape.clone() })
                    .collect(),
            })
            .collect::<Vec<_>>();
        let n = links.len();
        let mut adjacent_pairs = Vec::new();
        for a in 0..n {
            for b in (a + 1)..n {
                if model.adjacent(a, b) {
                    adjacent_pairs.push((a, b));
                }
            }
        }
        let fingertips = dexgrasp_hand::Finger::DIGITS.map(|f| Some(model.fingertip(f).0));
        let mut spec = HandSpec {
            name: model.name().to_owned(),
            joint_names: model.joint_names().to_vec(),
            joint_limits: model.joint_limits().to_vec(),
            opening_direction: model.opening_direction().to_vec(),
            links,
            adjacent_pairs,
            fingertips,
        };
        spec.check()?;
        spec.normalise_adjacency();
        let mut rest = vec![0.0; spec.joint_names.len()];
        spec.clamp_to_limits(&mut rest);
        let poses = spec.link_poses(&nalgebra::Isometry3::identity(), &rest);
        let touching = crate::self_collision::overlapping_pairs(&spec, &poses);
        spec.adjacent_pairs.extend(touching);
        spec.normalise_adjacency();
        Ok(spec)
    }
}

/// Palm pose and joint vector of a hand pose.
fn pose_parts(pose: &dexgrasp_hand::HandPose) -> (nalgebra::Isometry3<f64>, Vec<f64>) {
    (pose.palm_in_object, pose.joints.clone())
}

/// Validates one grasp of `part` (index into the object's parts). Builds a [`Validator`] each
/// call: for many grasps, build one and call [`Validator::validate`].
pub fn validate_grasp(
    object: &PreparedObject,
    hand: &HandModel,
    part: usize,
    pose: &dexgrasp_hand::HandPose,
    config: &ValidateConfig,
) -> Result<Validation, ValidateError> {
    let validator = Validator::new(object, HandSpec::from_model(hand)?, config.clone())?;
    let (palm, joints) = pose_parts(pose);
    Ok(validator.validate(part, &palm, &joints))
}

/// Validates every record in place (in parallel with rayon; each result depends only on its
/// record, so the output is the same whatever the thread count) and returns the report.
/// See [`validate_records_with`] for how records are read.
pub fn validate_records(
    object: &PreparedObject,
    hand: &HandModel,
    records: &mut [GraspRecord],
    config: &ValidateConfig,
) -> Result<Report, ValidateError> {
    let validator = Validator::new(object, HandSpec::from_model(hand)?, config.clone())?;
    validate_records_with(&validator, records)
}
