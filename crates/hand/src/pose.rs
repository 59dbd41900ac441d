//! Reading and checking poses given by joint name.

use std::collections::BTreeMap;

use crate::{HandError, HandModel};

/// Joint values gathered from a name → value map.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedJoints {
    /// Values in the model's joint order; unnamed joints are 0.
    pub joints: Vec<f64>,
    /// Names that were accepted but ignored (the model's [`HandModel::ignored_joints`]).
    pub ignored: Vec<String>,
}

impl HandModel {
    /// Builds a joint vector from `name → radians`. Unnamed joints are 0; names in
    /// [`HandModel::ignored_joints`] are skipped (and listed); any other unknown name is an
    /// error, as is a non-finite value.
    pub fn joints_from_named(
        &self,
        named: &BTreeMap<String, f64>,
    ) -> Result<NamedJoints, HandError> {
        let mut joints = vec![0.0; self.num_joints()];
        let mut ignored = Vec::new();
        for (name, &value) in named {
            match self.joint_index(name) {
                Some(j) => {
                    if !value.is_finite() {
                        return Err(HandError::NotFinite {
                            what: format!("value of joint `{name}`"),
                        });
                    }
                    joints[j] = value;
                }
                None if self.ignored_joints.iter().any(|n| n == name) => ignored.push(name.clone()),
                None => {
                    return Err(HandError::UnknownJoint {
                        joint: name.clone(),
                        known: self.joint_names.join(", "),
                    })
                }
            }
        }
        Ok(NamedJoints { joints, ignored })
    }

    /// Checks a joint vector's length and finiteness; returns the names of joints outside their
    /// limits (by more than 1e-9 rad), which FK still evaluates.
    pub fn check_joints(&self, joints: &[f64]) -> Result<Vec<String>, HandError> {
        if joints.len() != self.num_joints() {
            return Err(HandError::JointCount { expected: self.num_joints(), got: joints.len() });
        }
        if let Some(j) = joints.iter().position(|q| !q.is_finite()) {
            return Err(HandError::NotFinite {
                what: format!("value of joint `{}`", self.joint_names[j]),
            });
        }
        Ok(self
            .out_of_limits(joints, 1e-9)
            .into_iter()
            .map(|j| self.joint_names[j].clone())
            .collect())
    }
}
