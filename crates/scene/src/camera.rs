//! Pinhole cameras in OpenCV's convention (x right, y down, z forward out of the lens), placed on
//! a circle round the object and looking down at it.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::config::RenderConfig;

/// Pinhole intrinsics, pixels. Pixel `(u, v)` (column, row) covers `[u, u+1) × [v, v+1)`; its
/// centre `(u + ½, v + ½)` sees the ray through `((u + ½ − cx)/fx, (v + ½ − cy)/fy, 1)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Intrinsics {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

impl Intrinsics {
    /// The intrinsics of a render configuration.
    pub fn of(config: &RenderConfig) -> Self {
        Self {
            width: config.width,
            height: config.height,
            fx: config.fx,
            fy: config.fy,
            cx: config.cx,
            cy: config.cy,
        }
    }

    /// Where the camera-frame point `p` (z > 0) projects, pixels (column, row).
    pub fn project(&self, p: &Point3<f64>) -> (f64, f64) {
        (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy)
    }

    /// The camera-frame direction through the centre of pixel `(u, v)`, scaled to z = 1 (so a
    /// ray's parameter at a hit is the hit's depth).
    pub fn pixel_direction(&self, u: u32, v: u32) -> Vector3<f64> {
        Vector3::new(
            (f64::from(u) + 0.5 - self.cx) / self.fx,
            (f64::from(v) + 0.5 - self.cy) / self.fy,
            1.0,
        )
    }
}

/// A camera: intrinsics and its pose in the table's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Camera {
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Camera frame → table frame (OpenCV axes: x right, y down, z forward).
    pub camera_in_world: Isometry3<f64>,
}

impl Camera {
    /// A camera at `eye` looking at `target`, the image's "up" towards the table's +z (or, when
    /// it looks straight down, towards +x).
    pub fn look_at(intrinsics: Intrinsics, eye: Point3<f64>, target: Point3<f64>) -> Self {
        let forward = (target - eye).try_normalize(1e-12).unwrap_or(-Vector3::z());
        let right = forward
            .cross(&Vector3::z())
            .try_normalize(1e-9)
            .unwrap_or_else(|| forward.cross(&Vector3::x()).normalize());
        let down = forward.cross(&right);
        let rotation =
            Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[right, down, forward]));
        Self {
            intrinsics,
            camera_in_world: Isometry3::from_parts(
                Translation3::from(eye.coords),
                UnitQuaternion::from_rotation_matrix(&rotation),
            ),
        }
    }

    /// The camera's centre in the table's frame.
    pub fn eye(&self) -> Point3<f64> {
        Point3::from(self.camera_in_world.translation.vector)
    }
}

/// The configuration's `views` cameras, evenly spaced in azimuth (the first on the table's +x
/// side) at `distance_m` from `target`, looking down at it at `elevation_deg`.
pub fn view_cameras(config: &RenderConfig, target: Point3<f64>) -> Vec<Camera> {
    let intrinsics = Intrinsics::of(config);
    let elevation = config.elevation_deg.to_radians();
    (0..config.views)
        .map(|k| {
            let azimuth = std::f64::consts::TAU * f64::from(k) / f64::from(config.views);
            let offset = Vector3::new(
                elevation.cos() * azimuth.cos(),
                elevation.cos() * azimuth.sin(),
                elevation.sin(),
            ) * config.distance_m;
            Camera::look_at(intrinsics, target + offset, target)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn a_camera_sees_its_target_at_the_principal_point_and_the_table_up_as_image_up() {
        let config = RenderConfig::default();
        let target = Point3::new(0.01, -0.02, 0.05);
        let cameras = view_cameras(&config, target);
        assert_eq!(cameras.len(), 8);
        for camera in &cameras {
            let to_camera = camera.camera_in_world.inverse();
            let t = to_camera * target;
            assert_relative_eq!(t.z, config.distance_m, epsilon = 1e-12);
            let (u, v) = camera.intrinsics.project(&t);
            assert_relative_eq!(u, config.cx, epsilon = 1e-9);
            assert_relative_eq!(v, config.cy, epsilon = 1e-9);
            // A point above the target is higher in the image (smaller row).
            let (_, v_above) =
                camera.intrinsics.project(&(to_camera * (target + Vector3::z() * 0.05)));
            assert!(v_above < v, "{v_above} !< {v}");
            // Looking down 45°.
            let forward = camera.camera_in_world.rotation * Vector3::z();
            assert_relative_eq!(forward.z, -(45f64.to_radians().sin()), epsilon = 1e-12);
            assert!(camera.eye().z > target.z);
        }
        // Straight down still gives a proper rotation.
        let top =
            Camera::look_at(Intrinsics::of(&config), Point3::new(0.0, 0.0, 1.0), Point3::origin());
        let r = top.camera_in_world.rotation.to_rotation_matrix();
        assert_relative_eq!(r.matrix().determinant(), 1.0, epsilon = 1e-12);
        assert_relative_eq!(r * Vector3::z(), -Vector3::z(), epsilon = 1e-12);
    }
}
