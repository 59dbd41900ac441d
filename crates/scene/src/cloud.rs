//! A view's point cloud: the pixels that see the object (and, optionally, the table),
//! back-projected from their depth into the table's frame, sampled down to a fixed count.

use rand::Rng;
use serde::Serialize;

use crate::camera::Camera;
use crate::render::{Frame, LABEL_BACKGROUND, LABEL_TABLE};

/// Domain tag of the clouds' sampling streams ("pointcld").
const DOMAIN: u64 = 0x706f_696e_7463_6c64;

/// Points seen by one camera, in the table's frame.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct PointCloud {
    /// Positions, metres, table frame.
    pub points: Vec<[f32; 3]>,
    /// Rendered colour of each point.
    pub colors: Vec<[u8; 3]>,
    /// Label of each point (`2 + part`, or the table's).
    pub labels: Vec<u8>,
}

impl PointCloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether it holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// The cloud of `frame` seen by `camera`: every object pixel (and table pixel when
/// `include_table`), `count` of them drawn uniformly without replacement when there are more
/// (from the stream of `seed` and `stream`, so the same view gives the same cloud), in raster
/// order.
pub fn point_cloud(
    frame: &Frame,
    camera: &Camera,
    count: usize,
    include_table: bool,
    seed: u64,
    stream: u64,
) -> PointCloud {
    let mut pixels: Vec<usize> = frame
        .label
        .iter()
        .enumerate()
        .filter(|(_, &l)| l != LABEL_BACKGROUND && (include_table || l != LABEL_TABLE))
        .map(|(i, _)| i)
        .collect();
    if pixels.len() > count {
        // A partial Fisher–Yates shuffle: the first `count` are a uniform sample.
        let mut rng = crate::rng::stream(DOMAIN, seed, stream);
        for i in 0..count {
            let j = rng.gen_range(i..pixels.len());
            pixels.swap(i, j);
        }
        pixels.truncate(count);
        pixels.sort_unstable();
    }
    let width = frame.width as usize;
    let mut cloud = PointCloud {
        points: Vec::with_capacity(pixels.len()),
        colors: Vec::with_capacity(pixels.len()),
        labels: Vec::with_capacity(pixels.len()),
    };
    for i in pixels {
        let (u, v) = ((i % width) as u32, (i / width) as u32);
        let in_camera = camera.intrinsics.pixel_direction(u, v) * f64::from(frame.depth[i]);
        let p = camera.camera_in_world * nalgebra::Point3::from(in_camera);
        cloud.points.push([p.x as f32, p.y as f32, p.z as f32]);
        cloud.colors.push(frame.rgb[i]);
        cloud.labels.push(frame.label[i]);
    }
    cloud
}
