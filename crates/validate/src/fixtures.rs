//! Analytic test objects and a simple articulated gripper, whose distances and contacts are known
//! in closed form: used by this crate's tests and benchmarks, and handy for anyone checking the
//! validator against independent truth.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::SharedShape;

use crate::hand_spec::{Finger, HandSpec, JointSpec, LinkShape, LinkSpec};
use crate::object::{ObjectGeometry, SurfaceHit};

/// An axis-aligned box centred at the origin, cut at `z = split_z` into two parts: `lower`
/// (part 0, the surface with `z ≤ split_z`) and `upper` (part 1). Exact distances.
#[derive(Debug, Clone)]
pub struct SplitBox {
    /// Half extents, metres.
    pub half_extents: Vector3<f64>,
    /// Height of the cut between the parts, metres (`|split_z| < half_extents.z`).
    pub split_z: f64,
    /// Category used in captions.
    pub category: String,
}

/// One face of the box: the coordinate `axis` fixed at `sign · h[axis]`.
#[derive(Clone, Copy)]
struct Face {
    axis: usize,
    sign: f64,
}

const FACES: [Face; 6] = [
    Face { axis: 0, sign: 1.0 },
    Face { axis: 0, sign: -1.0 },
    Face { axis: 1, sign: 1.0 },
    Face { axis: 1, sign: -1.0 },
    Face { axis: 2, sign: 1.0 },
    Face { axis: 2, sign: -1.0 },
];

impl SplitBox {
    /// A box of the given half extents split at `split_z`.
    pub fn new(half_extents: Vector3<f64>, split_z: f64, category: &str) -> Self {
        Self { half_extents, split_z, category: category.to_owned() }
    }

    /// The z-range of part `part`'s surface.
    fn part_z_range(&self, part: usize) -> (f64, f64) {
        let h = self.half_extents.z;
        if part == 0 {
            (-h, self.split_z)
        } else {
            (self.split_z, h)
        }
    }

    /// Closest point to `p` on face `face` clipped to `z ∈ [z_lo, z_hi]`, if that is non-empty.
    fn closest_on_face(
        &self,
        p: &Point3<f64>,
        face: Face,
        z_lo: f64,
        z_hi: f64,
    ) -> Option<Point3<f64>> {
        let h = self.half_extents;
        let mut lo = [-h.x, -h.y, z_lo.max(-h.z)];
        let mut hi = [h.x, h.y, z_hi.min(h.z)];
        let fixed = face.sign * h[face.axis];
        if fixed < lo[face.axis] || fixed > hi[face.axis] || (0..3).any(|i| lo[i] > hi[i]) {
            return None; // the face lies outside this z-range
        }
        lo[face.axis] = fixed;
        hi[face.axis] = fixed;
        Some(Point3::new(p.x.clamp(lo[0], hi[0]), p.y.clamp(lo[1], hi[1]), p.z.clamp(lo[2], hi[2])))
    }

    fn closest_on_range(&self, p: &Point3<f64>, z_lo: f64, z_hi: f64) -> (Point3<f64>, Face) {
        let mut best = (Point3::origin(), FACES[0], f64::INFINITY);
        for face in FACES {
            if let Some(q) = self.closest_on_face(p, face, z_lo, z_hi) {
                let d = (p - q).norm();
                if d < best.2 {
                    best = (q, face, d);
                }
            }
        }
        (best.0, best.1)
    }

    /// The 8 corners of the part of the box between `z_lo` and `z_hi`.
    fn slab_corners(&self, z_lo: f64, z_hi: f64) -> Vec<Point3<f64>> {
        let h = self.half_extents;
        let mut corners = Vec::with_capacity(8);
        for &z in &[z_lo, z_hi] {
            for &y in &[-h.y, h.y] {
                for &x in &[-h.x, h.x] {
                    corners.push(Point3::new(x, y, z));
                }
            }
        }
        corners
    }
}

impl ObjectGeometry for SplitBox {
    fn category(&self) -> &str {
        &self.category
    }

    fn part_count(&self) -> usize {
        2
    }

    fn part_name(&self, part: usize) -> &str {
        ["lower", "upper"][part]
    }

    fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        // Exact box SDF: q = |p| − h; outside ‖max(q, 0)‖, inside max(qᵢ) (< 0).
        let q = p.coords.abs() - self.half_extents;
        let outside = q.map(|v| v.max(0.0)).norm();
        let inside = q.x.max(q.y).max(q.z).min(0.0);
        outside + inside
    }

    fn closest_surface_point(&self, p: &Point3<f64>) -> SurfaceHit {
        let h = self.half_extents.z;
        let (point, face) = self.closest_on_range(p, -h, h);
        let mut normal = Vector3::zeros();
        normal[face.axis] = face.sign;
        let part = usize::from(point.z > self.split_z);
        SurfaceHit { point, normal, part, signed_distance: self.signed_distance(p) }
    }

    fn distance_to_part(&self, p: &Point3<f64>, part: usize) -> f64 {
        let (z_lo, z_hi) = self.part_z_range(part);
        let (point, _) = self.closest_on_range(p, z_lo, z_hi);
        (p - point).norm()
    }

    fn convex_pieces(&self) -> Vec<Vec<Point3<f64>>> {
        let h = self.half_extents.z;
        vec![self.slab_corners(-h, self.split_z), self.slab_corners(self.split_z, h)]
    }
}

/// Dimensions of [`gripper`], metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperDims {
    /// Distance of each finger's hinge axis from the palm centre, along x.
    pub hinge_x: f64,
    /// Length of each of the two phalanges (joint to joint / joint to tip segment end).
    pub phalanx: f64,
    /// Half thickness of each finger pad (along x).
    pub radius: f64,
}

impl Default for GripperDims {
    fn default() -> Self {
        Self { hinge_x: 0.04, phalanx: 0.025, radius: 0.01 }
    }
}

/// A two-finger, four-joint gripper. Palm frame: fingers extend along +z from hinges at
/// `(±hinge_x, 0, 0)`; the palm is a 10 × 4 × 1 cm plate just below `z = 0`. The "thumb" is the
/// finger at −x, the "index" the one at +x; each has a proximal and a distal phalanx: a pad (box)
/// `2·radius` thick along x, 3 cm wide along y and `phalanx` long along the link's z axis. Positive joint angles close
/// the fingers towards x = 0; limits −0.8..1.2 rad; the opening direction is −1 for every joint.
pub fn gripper(dims: GripperDims) -> HandSpec {
    // Each phalanx is a pad: a box 2·radius thick (x), 3 cm wide (y), `phalanx` long (z).
    let pad = SharedShape::cuboid(dims.radius, 0.015, dims.phalanx / 2.0);
    let pad_in_link = Isometry3::translation(0.0, 0.0, dims.phalanx / 2.0);
    let palm_plate = LinkShape {
        shape_in_link: Isometry3::translation(0.0, 0.0, -0.005),
        shape: SharedShape::cuboid(0.05, 0.02, 0.005),
    };
    let phalanx =
        |name: &str, parent: usize, origin: Isometry3<f64>, axis: Vector3<f64>, index, finger| {
            LinkSpec {
                name: name.to_owned(),
                parent: Some(parent),
                origin_in_parent: origin,
                joint: Some(JointSpec { index, axis_in_link: nalgebra::Unit::new_normalize(axis) }),
                finger,
                shapes: vec![LinkShape { shape_in_link: pad_in_link, shape: pad.clone() }],
            }
        };
    let up = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, dims.phalanx),
        UnitQuaternion::identity(),
    );
    let links = vec![
        LinkSpec {
            name: "palm".into(),
            parent: None,
            origin_in_parent: Isometry3::identity(),
            joint: None,
            finger: Finger::Palm,
            shapes: vec![palm_plate],
        },
        // R_y(θ) turns +z towards +x: closes the −x finger. The +x finger turns about −y.
        phalanx(
            "thumb_proximal",
            0,
            Isometry3::translation(-dims.hinge_x, 0.0, 0.0),
            Vector3::y(),
            0,
            Finger::Thumb,
        ),
        phalanx("thumb_distal", 1, up, Vector3::y(), 1, Finger::Thumb),
        phalanx(
            "index_proximal",
            0,
            Isometry3::translation(dims.hinge_x, 0.0, 0.0),
            -Vector3::y(),
            2,
            Finger::Index,
        ),
        phalanx("index_distal", 3, up, -Vector3::y(), 3, Finger::Index),
    ];
    let mut hand = HandSpec {
        name: "test_gripper".into(),
        joint_names: ["thumb_j1", "thumb_j2", "index_j1", "index_j2"].map(String::from).to_vec(),
        joint_limits: vec![(-0.8, 1.2); 4],
        opening_direction: vec![-1.0; 4],
        links,
        adjacent_pairs: Vec::new(),
        fingertips: [Some(2), Some(4), None, None, None],
    };
    hand.normalise_adjacency();
    hand
}

/// Palm pose that holds a [`SplitBox`] from above: palm `gap` above the top face, fingers pointing
/// down (−z) along the ±x faces. With `hinge_x = half_extents.x + radius` and joints at 0 the
/// finger pads touch the faces exactly.
pub fn top_grasp_palm(object: &SplitBox, gap: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.0, 0.0, object.half_extents.z + gap),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    )
}

/// The scene the tests and benchmarks share: a 6 × 6 × 12 cm box whose `lower` part is its
/// bottom centimetre (the cut at z = −5 cm), and a gripper with 5 cm phalanges hanging 1 cm
/// above it whose pads touch the ±x faces from z = −3 cm to the top, spanning the centre of
/// mass — so at joints 0 it holds the `upper` part, and no link comes within 1 cm of `lower`.
pub fn holding_scene() -> (SplitBox, HandSpec, Isometry3<f64>) {
    let object = SplitBox::new(Vector3::new(0.03, 0.03, 0.06), -0.05, "box");
    let hand = gripper(GripperDims { hinge_x: 0.04, phalanx: 0.05, radius: 0.01 });
    let palm = top_grasp_palm(&object, 0.01);
    (object, hand, palm)
}
