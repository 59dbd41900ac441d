//! Single-view RGB-D rendering by ray casting: one ray through each pixel's centre against the
//! object's exact triangles (parry's BVH) and the square table top.
//!
//! What a pixel gets:
//! * **depth**: the hit's z in the camera frame, metres (0 where the ray hits nothing), as a
//!   depth camera reports it: exact, with no holes or stereo shadows (an idealised sensor), to
//!   which [`add_depth_noise`] adds a stereo sensor's Gaussian error growing with `z²`;
//! * **label**: [`LABEL_BACKGROUND`], [`LABEL_TABLE`], or `2 + k` for part `k` of the object;
//! * **colour**: the label's base colour under a light at the camera, `0.35 + 0.65·|cos θ|` of it
//!   (θ between the surface normal and the ray): a flat-shaded synthetic image, not a
//!   photorealistic one.

use dexgrasp_mesh::PreparedObject;
use nalgebra::{Point3, Vector3};
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::{FeatureId, TriMesh};
use rayon::prelude::*;

use crate::camera::Camera;
use crate::stable::StablePose;
use crate::SceneError;

/// Label of pixels that see nothing.
pub const LABEL_BACKGROUND: u8 = 0;
/// Label of pixels that see the table.
pub const LABEL_TABLE: u8 = 1;
/// Most parts an object may have to be rendered (labels are 8-bit: `2 + k ≤ 255`).
pub const MAX_PARTS: usize = 254;

/// Base colours of the table and of the parts (cycled), sRGB.
const TABLE_COLOUR: [u8; 3] = [196, 184, 160];
const PART_COLOURS: [[u8; 3]; 8] = [
    [214, 69, 65],
    [66, 133, 214],
    [87, 178, 92],
    [240, 173, 58],
    [151, 97, 196],
    [70, 190, 190],
    [222, 110, 170],
    [140, 140, 140],
];

/// The base colour of a label.
pub fn label_colour(label: u8) -> [u8; 3] {
    match label {
        LABEL_BACKGROUND => [0, 0, 0],
        LABEL_TABLE => TABLE_COLOUR,
        part => PART_COLOURS[usize::from(part - 2) % PART_COLOURS.len()],
    }
}

/// An object placed on the table in one of its stable poses: its triangles in the table's frame.
pub struct PosedObject {
    mesh: TriMesh,
    face_parts: Vec<u32>,
    aabb: Aabb,
}

impl PosedObject {
    /// Places `object`'s mesh by `pose`.
    pub fn new(object: &PreparedObject, pose: &StablePose) -> Result<Self, SceneError> {
        let fail =
            |message: String| SceneError::Object { object: object.category.clone(), message };
        if object.parts.len() > MAX_PARTS {
            return Err(fail(format!(
                "{} parts are more than the {MAX_PARTS} an 8-bit label image can tell apart",
                object.parts.len()
            )));
        }
        let mesh = &object.mesh;
        if mesh.faces.is_empty() || mesh.face_parts.len() != mesh.faces.len() {
            return Err(fail("the mesh has no faces, or faces without a part".into()));
        }
        let iso = pose.isometry();
        let vertices: Vec<Point3<f64>> = mesh.vertices.iter().map(|v| iso * v).collect();
        let trimesh = TriMesh::new(vertices, mesh.faces.clone())
            .map_err(|e| fail(format!("cannot build its triangle mesh: {e}")))?;
        let aabb = trimesh.local_aabb();
        Ok(Self { mesh: trimesh, face_parts: mesh.face_parts.clone(), aabb })
    }

    /// The centre of the placed object's bounding box, where the cameras look.
    pub fn center(&self) -> Point3<f64> {
        self.aabb.center()
    }

    /// The placed object's bounding box in the table's frame.
    pub fn aabb(&self) -> &Aabb {
        &self.aabb
    }

    /// The first hit of `ray` within `max_t`: parameter, outward normal, label.
    fn cast(&self, ray: &Ray, max_t: f64) -> Option<(f64, Vector3<f64>, u8)> {
        self.aabb.cast_local_ray(ray, max_t, true)?;
        let hit = self.mesh.cast_local_ray_and_get_normal(ray, max_t, true)?;
        let face = match hit.feature {
            FeatureId::Face(id) => id as usize % self.face_parts.len(),
            _ => 0,
        };
        // Part counts are checked against MAX_PARTS, so the label fits in a byte.
        let label = 2 + self.face_parts[face].min(MAX_PARTS as u32 - 1) as u8;
        Some((hit.time_of_impact, hit.normal, label))
    }
}

/// One row of a frame: depth, labels, colours.
type Row = (Vec<f32>, Vec<u8>, Vec<[u8; 3]>);

/// One rendered view, row-major, `width × height` pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Depth along the optical axis, metres; 0 where the pixel sees nothing.
    pub depth: Vec<f32>,
    /// Label per pixel ([`LABEL_BACKGROUND`], [`LABEL_TABLE`], `2 + part`).
    pub label: Vec<u8>,
    /// Colour per pixel, RGB.
    pub rgb: Vec<[u8; 3]>,
}

/// Renders `object` on a square table top of half-side `table_half_extent` (centred at the
/// origin, at z = 0) from `camera`.
pub fn render(object: &PosedObject, table_half_extent: f64, camera: &Camera) -> Frame {
    let intr = camera.intrinsics;
    let (width, height) = (intr.width, intr.height);
    let eye = camera.eye();
    let rotation = camera.camera_in_world.rotation;
    // The pixels the object's bounding box covers; outside them a ray can only meet the table.
    let to_camera = camera.camera_in_world.inverse();
    let corners: Vec<Point3<f64>> = object.aabb.vertices().iter().map(|c| to_camera * c).collect();
    let window = if corners.iter().all(|c| c.z > 1e-9) {
        let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for c in &corners {
            let (u, v) = intr.project(c);
            u0 = u0.min(u);
            u1 = u1.max(u);
            v0 = v0.min(v);
            v1 = v1.max(v);
        }
        (u0.floor() - 1.0, u1.ceil() + 1.0, v0.floor() - 1.0, v1.ceil() + 1.0)
    } else {
        (f64::MIN, f64::MAX, f64::MIN, f64::MAX)
    };
    let rows: Vec<Row> = (0..height)
        .into_par_iter()
        .map(|v| {
            let mut depth = vec![0f32; width as usize];
            let mut label = vec![LABEL_BACKGROUND; width as usize];
            let mut rgb = vec![[0u8; 3]; width as usize];
            let row_in_window = f64::from(v) >= window.2 && f64::from(v) <= window.3;
            for u in 0..width {
                let dir = rotation * intr.pixel_direction(u, v);
                let mut best: Option<(f64, Vector3<f64>, u8)> = None;
                if dir.z < 0.0 {
                    let t = -eye.z / dir.z;
                    let p = eye + dir * t;
                    if p.x.abs() <= table_half_extent && p.y.abs() <= table_half_extent {
                        best = Some((t, Vector3::z(), LABEL_TABLE));
                    }
                }
                let in_window =
                    row_in_window && f64::from(u) >= window.0 && f64::from(u) <= window.1;
                if in_window {
                    let ray = Ray::new(eye, dir);
                    let max_t = best.map_or(f64::MAX, |b| b.0);
                    if let Some(hit) = object.cast(&ray, max_t) {
                        best = Some(hit);
                    }
                }
                if let Some((t, normal, l)) = best {
                    let i = u as usize;
                    depth[i] = t as f32;
                    label[i] = l;
                    let cos = normal.dot(&dir.normalize()).abs();
                    let shade = 0.35 + 0.65 * cos;
                    rgb[i] = label_colour(l).map(|c| (f64::from(c) * shade).round() as u8);
                }
            }
            (depth, label, rgb)
        })
        .collect();
    let n = width as usize * height as usize;
    let mut frame = Frame {
        width,
        height,
        depth: Vec::with_capacity(n),
        label: Vec::with_capacity(n),
        rgb: Vec::with_capacity(n),
    };
    for (d, l, c) in rows {
        frame.depth.extend(d);
        frame.label.extend(l);
        frame.rgb.extend(c);
    }
    frame
}

/// Domain tag of the depth-noise streams ("depthnoi").
const NOISE_DOMAIN: u64 = 0x6465_7074_686e_6f69;

/// Adds Gaussian depth noise of standard deviation `at_1m · z²` to every seen pixel of `frame`
/// (depth `z` in metres), drawn in raster order from the stream of `seed` and `stream`, so the
/// same view gets the same noise. Depths stay positive; labels and colours are untouched.
pub fn add_depth_noise(frame: &mut Frame, at_1m: f64, seed: u64, stream: u64) {
    if at_1m <= 0.0 {
        return;
    }
    let mut rng = crate::rng::stream(NOISE_DOMAIN, seed, stream);
    for depth in frame.depth.iter_mut().filter(|d| **d > 0.0) {
        let z = f64::from(*depth);
        let noise: f64 = rand::Rng::sample(&mut rng, rand_distr::StandardNormal);
        *depth = (z + noise * at_1m * z * z).max(1e-6) as f32;
    }
}
