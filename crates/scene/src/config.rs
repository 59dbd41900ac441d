//! Every constant of the tabletop stage, in one serialisable struct with documented defaults.
//! A partial JSON/TOML file fills the rest from the defaults; unknown fields are refused.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::SceneError;

/// Drops onto the table and the grouping of where they come to rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DropConfig {
    /// Drops from uniformly random orientations (1000, the design's number).
    pub drops: u32,
    /// Height of the object's lowest point above the table top at release, metres (10 cm).
    pub height_m: f64,
    /// Longest a drop is simulated before it counts as unsettled, seconds (5 s).
    pub settle_s: f64,
    /// Time step, seconds (1/240 s: a 10 cm object falling 10 cm moves 6 mm a step at impact).
    pub dt: f64,
    /// Coulomb friction coefficient of object and table (0.5, rapier's default).
    pub friction: f64,
    /// Restitution of object and table (0: no bounce; drops settle sooner and land on the face
    /// they first meet, as a real object with a damped impact does).
    pub restitution: f64,
    /// A drop has settled once its speed stays under `sleep_speed_m_s` and its angular speed
    /// under `sleep_rad_s` for `sleep_after_s` (rapier puts it to sleep): 5 mm/s, 0.05 rad/s, 0.5 s.
    pub sleep_speed_m_s: f64,
    /// See `sleep_speed_m_s`.
    pub sleep_rad_s: f64,
    /// See `sleep_speed_m_s`.
    pub sleep_after_s: f64,
    /// Resting orientations whose down directions (in the object's frame) are within this angle
    /// are one stable pose, degrees (10°).
    pub merge_deg: f64,
    /// Each stable pose is placed on the table at rest and simulated this long, seconds (1 s);
    /// one that tips over by more than `check_max_deg` (5°) is reported as unstable and dropped
    /// (a drop can end balanced on an edge by chance). 0 skips the check.
    pub check_s: f64,
    /// See `check_s`.
    pub check_max_deg: f64,
    /// Merge stable poses that are one another turned by a rotational symmetry of the object
    /// (a bottle lying on its side rests on any facet of its hull: one pose, not twenty), tested
    /// on the object's surface samples with a tolerance of `symmetry_tol_m` (1.5 mm). On by
    /// default.
    pub merge_symmetric: bool,
    /// See `merge_symmetric`.
    pub symmetry_tol_m: f64,
}

impl Default for DropConfig {
    fn default() -> Self {
        Self {
            drops: 1000,
            height_m: 0.10,
            settle_s: 5.0,
            dt: 1.0 / 240.0,
            friction: 0.5,
            restitution: 0.0,
            sleep_speed_m_s: 0.005,
            sleep_rad_s: 0.05,
            sleep_after_s: 0.5,
            merge_deg: 10.0,
            check_s: 1.0,
            check_max_deg: 5.0,
            merge_symmetric: true,
            symmetry_tol_m: 0.0015,
        }
    }
}

/// The cameras and what is rendered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RenderConfig {
    /// Image width and height, pixels (1280 × 720, the D415's colour stream).
    pub width: u32,
    /// See `width`.
    pub height: u32,
    /// Focal lengths, pixels: 925, from the D415 datasheet's colour field of view
    /// (69.4° × 42.5°: 640 / tan 34.7° = 924, 360 / tan 21.25° = 926). A calibrated unit's
    /// intrinsics differ by a few per cent; pass them here to match a real camera.
    pub fx: f64,
    /// See `fx`.
    pub fy: f64,
    /// Principal point, pixels (the image centre, 640, 360).
    pub cx: f64,
    /// See `cx`.
    pub cy: f64,
    /// Views per stable pose, evenly spaced on a circle round the object (8).
    pub views: u32,
    /// Distance from the camera to the object's centre, metres (0.8 m).
    pub distance_m: f64,
    /// Angle the cameras look down at the object's centre, degrees above the table (45°).
    pub elevation_deg: f64,
    /// Half the side of the square table top, metres (0.4 m: it fills the view's lower half).
    pub table_half_extent_m: f64,
    /// Points of each view's cloud (10 000); a view that sees fewer keeps all it sees.
    pub points: u32,
    /// Put visible table points in the cloud too (off: the cloud is the object's visible
    /// surface; the depth and label images always hold both).
    pub cloud_includes_table: bool,
    /// Depth noise: each seen pixel's depth `z` gets Gaussian noise of standard deviation
    /// `depth_noise_at_1m_m · z²` (metres), the way a stereo sensor's error grows with the
    /// square of the distance; the clouds are made from the noisy depth. 0 (the default) renders
    /// exact depth; e.g. 0.001 is 1 mm at 1 m, 0.64 mm at the default 80 cm.
    pub depth_noise_at_1m_m: f64,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            width: 1280,
            height: 720,
            fx: 925.0,
            fy: 925.0,
            cx: 640.0,
            cy: 360.0,
            views: 8,
            distance_m: 0.8,
            elevation_deg: 45.0,
            table_half_extent_m: 0.4,
            points: 10_000,
            cloud_includes_table: false,
            depth_noise_at_1m_m: 0.0,
        }
    }
}

/// The tabletop stage's whole configuration.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TabletopConfig {
    /// Drops and stable poses.
    pub drops: DropConfig,
    /// Cameras, images and clouds.
    pub render: RenderConfig,
    /// A grasp is table-safe in a stable pose when every collision sphere of the hand is at
    /// least this far above the table top, metres (0: the spheres, which bulge 3–4 mm past the
    /// links, may rest on it but not go through it).
    pub table_clearance_m: f64,
}

/// Most drops a configuration may ask for.
pub const MAX_DROPS: u32 = 100_000;
/// Most pixels of one image (a 4K frame).
pub const MAX_PIXELS: u64 = 3840 * 2160;
/// Most views per stable pose.
pub const MAX_VIEWS: u32 = 64;

impl TabletopConfig {
    /// Short hex hash of the configuration, recorded with every output.
    pub fn config_hash(&self) -> String {
        // Serialising a plain struct of numbers cannot fail.
        let json = serde_json::to_vec(self).unwrap_or_default();
        hex::encode(&Sha256::digest(&json)[..8])
    }

    /// Checks every value is in its valid range.
    pub fn validate(&self) -> Result<(), SceneError> {
        let d = &self.drops;
        let r = &self.render;
        let bad = |field: &str, value: f64, range: &str| {
            SceneError::InvalidConfig(format!("{field} = {value:?} must be {range}"))
        };
        let within = |field: &str, value: f64, lo: f64, hi: f64| {
            if value.is_finite() && value > lo && value <= hi {
                Ok(())
            } else {
                Err(bad(field, value, &format!("in ({lo}, {hi}]")))
            }
        };
        if d.drops == 0 || d.drops > MAX_DROPS {
            return Err(bad("drops.drops", f64::from(d.drops), &format!("in 1..={MAX_DROPS}")));
        }
        within("drops.height_m", d.height_m, 0.0, 2.0)?;
        within("drops.settle_s", d.settle_s, 0.0, 60.0)?;
        within("drops.dt", d.dt, 0.0, 0.05)?;
        if d.settle_s / d.dt > 1e6 {
            return Err(SceneError::InvalidConfig(format!(
                "drops.settle_s / drops.dt = {} steps is more than a million",
                d.settle_s / d.dt
            )));
        }
        within("drops.friction", d.friction, 0.0, 10.0)?;
        if !(d.restitution.is_finite() && (0.0..=1.0).contains(&d.restitution)) {
            return Err(bad("drops.restitution", d.restitution, "in [0, 1]"));
        }
        within("drops.sleep_speed_m_s", d.sleep_speed_m_s, 0.0, 1.0)?;
        within("drops.sleep_rad_s", d.sleep_rad_s, 0.0, 10.0)?;
        within("drops.sleep_after_s", d.sleep_after_s, 0.0, 10.0)?;
        within("drops.merge_deg", d.merge_deg, 0.0, 90.0)?;
        if !(d.check_s.is_finite() && (0.0..=60.0).contains(&d.check_s)) {
            return Err(bad("drops.check_s", d.check_s, "in [0, 60]"));
        }
        within("drops.check_max_deg", d.check_max_deg, 0.0, 180.0)?;
        within("drops.symmetry_tol_m", d.symmetry_tol_m, 0.0, 0.1)?;

        if r.width == 0 || r.height == 0 || u64::from(r.width) * u64::from(r.height) > MAX_PIXELS {
            return Err(SceneError::InvalidConfig(format!(
                "render.width × render.height = {} × {} must be at least 1 × 1 and at most \
                 {MAX_PIXELS} pixels",
                r.width, r.height
            )));
        }
        within("render.fx", r.fx, 0.0, 1e5)?;
        within("render.fy", r.fy, 0.0, 1e5)?;
        if !(r.cx.is_finite() && r.cy.is_finite()) {
            return Err(SceneError::InvalidConfig(format!(
                "render.cx, render.cy = {:?}, {:?} must be finite",
                r.cx, r.cy
            )));
        }
        if r.views == 0 || r.views > MAX_VIEWS {
            return Err(bad("render.views", f64::from(r.views), &format!("in 1..={MAX_VIEWS}")));
        }
        within("render.distance_m", r.distance_m, 0.0, 10.0)?;
        within("render.elevation_deg", r.elevation_deg, 0.0, 90.0)?;
        within("render.table_half_extent_m", r.table_half_extent_m, 0.0, 100.0)?;
        if r.points == 0 || u64::from(r.points) > MAX_PIXELS {
            return Err(bad("render.points", f64::from(r.points), &format!("in 1..={MAX_PIXELS}")));
        }
        if !(r.depth_noise_at_1m_m.is_finite() && (0.0..=0.1).contains(&r.depth_noise_at_1m_m)) {
            return Err(bad("render.depth_noise_at_1m_m", r.depth_noise_at_1m_m, "in [0, 0.1]"));
        }
        if !(self.table_clearance_m.is_finite() && (0.0..=0.1).contains(&self.table_clearance_m)) {
            return Err(bad("table_clearance_m", self.table_clearance_m, "in [0, 0.1]"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_the_hash_follows_the_values() {
        let config = TabletopConfig::default();
        config.validate().unwrap();
        let back: TabletopConfig =
            serde_json::from_str(&serde_json::to_string(&config).unwrap()).unwrap();
        assert_eq!(config.config_hash(), back.config_hash());
        let mut other = config.clone();
        other.drops.drops = 999;
        assert_ne!(config.config_hash(), other.config_hash());
    }

    #[test]
    fn partial_files_fill_defaults_and_unknown_fields_are_refused() {
        let c: TabletopConfig = serde_json::from_str(r#"{"drops":{"drops":7}}"#).unwrap();
        assert_eq!(c.drops.drops, 7);
        assert_eq!(c.render, RenderConfig::default());
        assert!(serde_json::from_str::<TabletopConfig>(r#"{"drops":{"n":7}}"#).is_err());
    }

    #[test]
    fn out_of_range_values_are_refused_with_the_field_named() {
        type Mutation = Box<dyn Fn(&mut TabletopConfig)>;
        let cases: Vec<(&str, Mutation)> = vec![
            ("drops.drops", Box::new(|c| c.drops.drops = 0)),
            ("drops.drops", Box::new(|c| c.drops.drops = MAX_DROPS + 1)),
            ("drops.height_m", Box::new(|c| c.drops.height_m = f64::NAN)),
            ("drops.dt", Box::new(|c| c.drops.dt = -1.0)),
            ("drops.settle_s", Box::new(|c| c.drops.settle_s = f64::INFINITY)),
            ("steps", Box::new(|c| c.drops.dt = 1e-7)),
            ("drops.restitution", Box::new(|c| c.drops.restitution = 2.0)),
            ("drops.merge_deg", Box::new(|c| c.drops.merge_deg = 0.0)),
            ("drops.check_s", Box::new(|c| c.drops.check_s = -0.5)),
            ("render.width", Box::new(|c| c.render.width = 0)),
            ("render.width", Box::new(|c| c.render.height = 100_000)),
            ("render.fx", Box::new(|c| c.render.fx = 0.0)),
            ("render.cx", Box::new(|c| c.render.cy = f64::NAN)),
            ("render.views", Box::new(|c| c.render.views = 0)),
            ("render.elevation_deg", Box::new(|c| c.render.elevation_deg = 95.0)),
            ("render.points", Box::new(|c| c.render.points = 0)),
            ("table_clearance_m", Box::new(|c| c.table_clearance_m = -0.01)),
            ("render.depth_noise_at_1m_m", Box::new(|c| c.render.depth_noise_at_1m_m = f64::NAN)),
        ];
        for (field, mutate) in cases {
            let mut c = TabletopConfig::default();
            mutate(&mut c);
            let message = c.validate().expect_err(field).to_string();
            assert!(message.contains(field), "{field}: {message}");
        }
    }
}
