//! A compact point Jacobian for the optimiser's inner loop: the palm block and only the columns
//! of the joints on the point's chain, in fixed-size storage (no allocation, no zero columns).

use nalgebra::{DMatrix, Point3, Vector3};

use crate::{HandModel, Kinematics};

/// Longest kinematic chain (joints from the palm to a link) a model may have.
pub const MAX_CHAIN: usize = 8;

/// `∂(point_in_world)/∂(params)` of one point, without its zero columns.
///
/// The full `3 × (6 + n)` matrix is `[I | −[d]× | columns at 6 + joints[k]]` with
/// `d = point_in_world − palm origin` (see [`HandModel::point_jacobian`] for the conventions).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointJacobian {
    /// The point in the world frame (m).
    pub point_in_world: Point3<f64>,
    /// `d`: the point minus the palm origin, world frame (m).
    pub offset_from_palm: Vector3<f64>,
    /// Joint indices on the chain, root first; the first `len` are valid.
    pub joints: [usize; MAX_CHAIN],
    /// `a_j × (p − o_j)` for each chain joint (m/rad); the first `len` are valid.
    pub columns: [Vector3<f64>; MAX_CHAIN],
    /// Number of chain joints.
    pub len: usize,
}

impl PointJacobian {
    /// `grad += Jᵀ g` for a world-frame vector `g` (e.g. an energy's gradient with respect to
    /// the point); `grad` is laid out like the parameters, `6 + num_joints` long.
    pub fn add_transpose_times(&self, g: &Vector3<f64>, grad: &mut [f64]) {
        grad[0] += g.x;
        grad[1] += g.y;
        grad[2] += g.z;
        // (−[d]×)ᵀ g = [d]× g = d × g.
        let r = self.offset_from_palm.cross(g);
        grad[3] += r.x;
        grad[4] += r.y;
        grad[5] += r.z;
        for k in 0..self.len {
            grad[6 + self.joints[k]] += self.columns[k].dot(g);
        }
    }

    /// Writes the non-zero entries into rows `row .. row + 3` of a dense `… × (6 + n)` matrix
    /// (the caller zeroes it beforehand).
    pub fn write_dense_rows(&self, out: &mut DMatrix<f64>, row: usize) {
        let d = &self.offset_from_palm;
        out[(row, 0)] = 1.0;
        out[(row + 1, 1)] = 1.0;
        out[(row + 2, 2)] = 1.0;
        out[(row + 1, 3)] = -d.z;
        out[(row + 2, 3)] = d.y;
        out[(row, 4)] = d.z;
        out[(row + 2, 4)] = -d.x;
        out[(row, 5)] = -d.y;
        out[(row + 1, 5)] = d.x;
        for k in 0..self.len {
            let c = 6 + self.joints[k];
            out[(row, c)] = self.columns[k].x;
            out[(row + 1, c)] = self.columns[k].y;
            out[(row + 2, c)] = self.columns[k].z;
        }
    }
}

impl HandModel {
    /// The compact Jacobian of a point fixed on `link` (cross-product formula along the chain:
    /// `∂p/∂q_j = a_j × (p − o_j)`, Siciliano et al. 2009, Sec. 3.1.3).
    pub fn point_jacobian_sparse(
        &self,
        kin: &Kinematics,
        link: usize,
        point_in_link: &Point3<f64>,
    ) -> PointJacobian {
        let p = kin.link_in_world[link] * point_in_link;
        let mut out = PointJacobian {
            point_in_world: p,
            offset_from_palm: p.coords - kin.link_in_world[0].translation.vector,
            joints: [0; MAX_CHAIN],
            columns: [Vector3::zeros(); MAX_CHAIN],
            len: 0,
        };
        for &j in self.chain_joints(link) {
            let anchor = kin.link_in_world[self.joint_link[j]].translation.vector;
            out.joints[out.len] = j;
            out.columns[out.len] = kin.joint_axis_in_world[j].cross(&(p.coords - anchor));
            out.len += 1;
        }
        out
    }
}
