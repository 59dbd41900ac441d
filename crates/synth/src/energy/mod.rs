//! The grasp energies of DexVLG §4.3 / appendix A, one file per term, each written on plain
//! arrays of points, normals and signed distances so it can be tested on analytic shapes.

pub mod barrier;
pub mod direction;
pub mod distance;
pub mod fc;
pub mod fc_clarabel;
pub mod fc_qp;
pub mod limit;
pub mod penetration;
pub mod self_penetration;
