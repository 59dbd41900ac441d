//! Writing renders and clouds: 16-bit depth PNG in millimetres (the RealSense convention, depth
//! scale 0.001; 0 = no data), 8-bit label PNG, 8-bit RGB PNG, and binary little-endian PLY
//! clouds (`x y z` float, `red green blue` uchar, `label` uchar).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::cloud::PointCloud;
use crate::render::Frame;
use crate::SceneError;

fn write_error(path: &Path, e: impl std::fmt::Display) -> SceneError {
    SceneError::Write { path: path.display().to_string(), message: e.to_string() }
}

fn write_png(
    path: &Path,
    frame: &Frame,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<(), SceneError> {
    let file = File::create(path).map_err(|e| write_error(path, e))?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), frame.width, frame.height);
    encoder.set_color(color);
    encoder.set_depth(depth);
    let mut writer = encoder.write_header().map_err(|e| write_error(path, e))?;
    writer.write_image_data(data).map_err(|e| write_error(path, e))?;
    writer.finish().map_err(|e| write_error(path, e))
}

/// Depth as a 16-bit greyscale PNG, millimetres (rounded; depths past 65.535 m clamp).
pub fn write_depth_png(path: &Path, frame: &Frame) -> Result<(), SceneError> {
    let data: Vec<u8> = frame
        .depth
        .iter()
        .flat_map(|&d| ((f64::from(d) * 1000.0).round().clamp(0.0, 65535.0) as u16).to_be_bytes())
        .collect();
    write_png(path, frame, png::ColorType::Grayscale, png::BitDepth::Sixteen, &data)
}

/// Labels as an 8-bit greyscale PNG.
pub fn write_label_png(path: &Path, frame: &Frame) -> Result<(), SceneError> {
    write_png(path, frame, png::ColorType::Grayscale, png::BitDepth::Eight, &frame.label)
}

/// Colour as an 8-bit RGB PNG.
pub fn write_rgb_png(path: &Path, frame: &Frame) -> Result<(), SceneError> {
    let data: Vec<u8> = frame.rgb.iter().flatten().copied().collect();
    write_png(path, frame, png::ColorType::Rgb, png::BitDepth::Eight, &data)
}

/// The cloud as a binary little-endian PLY file.
pub fn write_ply(path: &Path, cloud: &PointCloud) -> Result<(), SceneError> {
    let file = File::create(path).map_err(|e| write_error(path, e))?;
    let mut w = BufWriter::new(file);
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment dexgrasp tabletop view, table frame, metres\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar label\n\
         end_header\n",
        cloud.len()
    );
    let mut bytes = header.into_bytes();
    bytes.reserve(cloud.len() * 16);
    for ((p, c), l) in cloud.points.iter().zip(&cloud.colors).zip(&cloud.labels) {
        for x in p {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
        bytes.extend_from_slice(c);
        bytes.push(*l);
    }
    w.write_all(&bytes).map_err(|e| write_error(path, e))?;
    w.flush().map_err(|e| write_error(path, e))
}
