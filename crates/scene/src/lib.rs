//! Tabletop scenes for a prepared object: the poses it comes to rest in on a table, which of its
//! grasps stay clear of the table in each, and single-view RGB-D renders with their point clouds,
//! the data a grasp model is trained and benchmarked on.
//!
//! * [`stable_poses`]: the object is dropped `drops` times from random orientations onto a
//!   table in rapier and left to settle; the resting orientations are grouped by the direction
//!   that points down in the object's frame (which face it rests on), each group checked to stay
//!   put when placed on the table, groups that differ only by a rotational symmetry of the
//!   object merged, and each pose reported with the fraction of drops that ended in it.
//! * [`table_safe`]: a grasp (palm pose and joints in the object's frame) is kept for a stable
//!   pose when every collision sphere of the hand stays above the table top.
//! * [`render`] / [`point_cloud`]: a pinhole camera (a RealSense D415's colour stream by
//!   default) on a circle round the object looking down at it, ray cast against the object's
//!   exact triangles and the table: depth, part labels, shaded colour, and the visible surface as
//!   a point cloud in the table's frame.
//!
//! Every result is a function of the object, the configuration and the seed: drops run in
//! parallel but each draws from its own random stream and simulates alone, so the output does not
//! depend on the thread count. `docs/tabletop.md` documents the protocol and every constant.

mod camera;
mod cloud;
mod config;
mod error;
mod output;
mod render;
mod rng;
mod stable;
mod table;

pub use camera::{view_cameras, Camera, Intrinsics};
pub use cloud::{point_cloud, PointCloud};
pub use config::{DropConfig, RenderConfig, TabletopConfig};
pub use error::SceneError;
pub use output::{write_depth_png, write_label_png, write_ply, write_rgb_png};
pub use render::{add_depth_noise, render, Frame, PosedObject, LABEL_BACKGROUND, LABEL_TABLE};
pub use stable::{stable_poses, DropCounts, StablePose, StablePoses};
pub use table::{table_safe, TableClearance};
