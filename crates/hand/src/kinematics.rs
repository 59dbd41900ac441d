//! Forward kinematics and point Jacobians.
//!
//! Frames: `link_in_world = parent_in_world * link_in_parent * R(axis, q)`, where the joint
//! sits at the link origin and rotates about an axis fixed in the link frame (MuJoCo's hinge
//! convention, as in Menagerie's `right_hand.xml`). The root (palm) is placed at
//! `HandPose::palm_in_object`. Lengths in metres, angles in radians.
//!
//! Jacobian of a point `p` fixed on a link, with parameters
//! `[t_x, t_y, t_z, w_x, w_y, w_z, q_0 .. q_{n-1}]` (translation of the palm, a world-frame
//! rotation increment of the palm about its origin `t`, `R ← exp([w]×) R`, and the joints):
//! `∂p/∂t = I`, `∂p/∂w = −[p − t]×`, and for each joint `j` on the link's chain
//! `∂p/∂q_j = a_j × (p − o_j)` with `a_j` the joint's world axis and `o_j` its world anchor
//! (the standard geometric Jacobian of a revolute joint; e.g. Siciliano et al., *Robotics:
//! Modelling, Planning and Control*, 2009, Sec. 3.1.3). Columns of joints off the chain are 0.

use nalgebra::{DMatrix, Point3, UnitQuaternion};

use crate::{HandModel, HandPose, Kinematics};

impl HandModel {
    /// World pose of every link and world axis of every joint for one pose.
    ///
    /// Joint values beyond `num_joints` are ignored and missing ones count as 0; use
    /// [`HandModel::check_pose`] first when the pose comes from a user.
    pub fn forward_kinematics(&self, pose: &HandPose) -> Kinematics {
        let mut kin = Kinematics::with_sizes(self.links.len(), self.num_joints());
        self.forward_kinematics_into(pose, &mut kin);
        kin
    }

    /// [`HandModel::forward_kinematics`] into a reused buffer; does not allocate once `out` has
    /// the model's sizes (it is resized otherwise).
    pub fn forward_kinematics_into(&self, pose: &HandPose, out: &mut Kinematics) {
        let n_links = self.links.len();
        let n_joints = self.num_joints();
        if out.link_in_world.len() != n_links {
            out.link_in_world.resize(n_links, nalgebra::Isometry3::identity());
        }
        if out.joint_axis_in_world.len() != n_joints {
            out.joint_axis_in_world.resize(n_joints, nalgebra::Vector3::zeros());
        }
        for (i, link) in self.links.iter().enumerate() {
            let parent_in_world = match link.parent {
                Some(p) => out.link_in_world[p],
                None => pose.palm_in_object,
            };
            let mut link_in_world = parent_in_world * self.link_in_parent[i];
            if let Some(j) = link.joint {
                let q = pose.joints.get(j).copied().unwrap_or(0.0);
                let axis = &self.joint_axis_in_link[j];
                link_in_world.rotation *= UnitQuaternion::from_axis_angle(axis, q);
                out.joint_axis_in_world[j] = link_in_world.rotation * axis.into_inner();
            }
            out.link_in_world[i] = link_in_world;
        }
    }

    /// `∂(point_in_world)/∂(params)` for a point fixed on `link`: a `3 × (6 + num_joints)`
    /// matrix (resized if `out` has another shape), columns
    /// `[t_x, t_y, t_z, w_x, w_y, w_z, q_0 .. q_{n-1}]`, `w` a world-frame rotation increment
    /// of the palm about the palm origin (`R ← exp([w]×) R`). See the module docs for the
    /// formulas.
    pub fn point_jacobian(
        &self,
        kin: &Kinematics,
        link: usize,
        point_in_link: &Point3<f64>,
        out: &mut DMatrix<f64>,
    ) {
        let cols = self.num_params();
        if out.nrows() != 3 || out.ncols() != cols {
            *out = DMatrix::zeros(3, cols);
        } else {
            out.fill(0.0);
        }
        self.point_jacobian_rows(kin, link, point_in_link, out, 0);
    }

    /// Writes the Jacobian of a point fixed on `link` into rows `row .. row + 3` of `out`
    /// (which must have `6 + num_joints` columns and at least `row + 3` rows). Only the
    /// columns of the palm and of the link's chain are written: the caller zeroes `out` once
    /// beforehand. For the optimiser's inner loop prefer the compact
    /// [`HandModel::point_jacobian_sparse`], which skips the zero columns.
    pub fn point_jacobian_rows(
        &self,
        kin: &Kinematics,
        link: usize,
        point_in_link: &Point3<f64>,
        out: &mut DMatrix<f64>,
        row: usize,
    ) {
        self.point_jacobian_sparse(kin, link, point_in_link).write_dense_rows(out, row);
    }

    /// Jacobians of every collision-sphere centre, stacked: `out` becomes
    /// `3·num_spheres × (6 + num_joints)`, rows `3i .. 3i + 3` for sphere `i`.
    pub fn sphere_jacobians_into(&self, kin: &Kinematics, out: &mut DMatrix<f64>) {
        let rows = 3 * self.spheres.len();
        let cols = self.num_params();
        if out.nrows() != rows || out.ncols() != cols {
            *out = DMatrix::zeros(rows, cols);
        } else {
            out.fill(0.0);
        }
        for (i, s) in self.spheres.iter().enumerate() {
            self.point_jacobian_rows(kin, s.link, &s.center_in_link, out, 3 * i);
        }
    }

    /// Compact Jacobians of every collision-sphere centre into `out` (cleared first; no
    /// allocation once it has the capacity), in [`HandModel::collision_spheres`] order.
    pub fn sphere_jacobians_sparse_into(
        &self,
        kin: &Kinematics,
        out: &mut Vec<crate::PointJacobian>,
    ) {
        out.clear();
        out.extend(
            self.spheres.iter().map(|s| self.point_jacobian_sparse(kin, s.link, &s.center_in_link)),
        );
    }
}
