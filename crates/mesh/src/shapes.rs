//! Closed, outward-oriented triangle meshes of simple solids, used by the example objects and
//! the tests. Units are metres; the axis of revolution is z.

use std::f64::consts::TAU;

use nalgebra::{Point3, Vector3};

use crate::RawMesh;

/// A single-part mesh named `name`.
fn single(name: &str, vertices: Vec<Point3<f64>>, faces: Vec<[u32; 3]>) -> RawMesh {
    let mut m = RawMesh {
        face_parts: vec![0; faces.len()],
        vertices,
        faces,
        part_names: vec![name.to_string()],
    };
    if m.signed_volume() < 0.0 {
        m.faces.iter_mut().for_each(|f| f.swap(1, 2));
    }
    m
}

/// Axis-aligned box with the given centre and half-extents.
pub fn cuboid(name: &str, center: Point3<f64>, half: Vector3<f64>) -> RawMesh {
    let vertices = (0..8)
        .map(|k| {
            let s = |bit: usize| if k & bit != 0 { 1.0 } else { -1.0 };
            center + Vector3::new(s(1) * half.x, s(2) * half.y, s(4) * half.z)
        })
        .collect();
    let quads =
        [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let faces = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    single(name, vertices, faces)
}

/// Surface of revolution about the vertical axis through `base`: `profile` is a closed loop of
/// `(radius, height)` points; points with radius 0 become poles. Ring vertices sit at angles
/// `(s + ½) · 2π / segments`, so for `segments` divisible by 4 the polygon has flat sides facing
/// ±x and ±y and its tightest box is axis-aligned, with half-width `radius · cos(π / segments)`.
pub fn revolve(name: &str, base: Point3<f64>, profile: &[(f64, f64)], segments: usize) -> RawMesh {
    let mut vertices = Vec::new();
    // Vertex ids of each profile point: one pole or a ring of `segments`.
    let rings: Vec<Vec<u32>> = profile
        .iter()
        .map(|&(r, z)| {
            if r <= 0.0 {
                vertices.push(base + Vector3::new(0.0, 0.0, z));
                vec![(vertices.len() - 1) as u32]
            } else {
                (0..segments)
                    .map(|s| {
                        let t = TAU * (s as f64 + 0.5) / segments as f64;
                        vertices.push(base + Vector3::new(r * t.cos(), r * t.sin(), z));
                        (vertices.len() - 1) as u32
                    })
                    .collect()
            }
        })
        .collect();
    let mut faces = Vec::new();
    for i in 0..profile.len() {
        let (a, b) = (&rings[i], &rings[(i + 1) % profile.len()]);
        for s in 0..segments {
            let t = (s + 1) % segments;
            match (a.len(), b.len()) {
                (1, 1) => {}
                (1, _) => faces.push([a[0], b[s], b[t]]),
                (_, 1) => faces.push([a[s], b[0], a[t]]),
                _ => {
                    faces.push([a[s], b[s], b[t]]);
                    faces.push([a[s], b[t], a[t]]);
                }
            }
        }
    }
    single(name, vertices, faces)
}

/// Solid vertical cylinder standing on `base`.
pub fn cylinder(
    name: &str,
    base: Point3<f64>,
    radius: f64,
    height: f64,
    segments: usize,
) -> RawMesh {
    revolve(name, base, &[(0.0, 0.0), (radius, 0.0), (radius, height), (0.0, height)], segments)
}

/// UV sphere.
pub fn sphere(
    name: &str,
    center: Point3<f64>,
    radius: f64,
    stacks: usize,
    segments: usize,
) -> RawMesh {
    let profile: Vec<(f64, f64)> = (0..=stacks)
        .map(|i| {
            let a = std::f64::consts::PI * i as f64 / stacks as f64;
            // Exact poles: sin(π) is not 0 in floating point.
            let r = if i == 0 || i == stacks { 0.0 } else { radius * a.sin() };
            (r, -radius * a.cos())
        })
        .collect();
    revolve(name, center, &profile, segments)
}

/// A tube of radius `tube` swept along a half circle of radius `arc` in the x-z plane around
/// `center`, from straight below to straight above it through +x, with flat end caps.
pub fn half_ring(
    name: &str,
    center: Point3<f64>,
    arc: f64,
    tube: f64,
    steps: usize,
    segments: usize,
) -> RawMesh {
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for i in 0..=steps {
        let phi = -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * i as f64 / steps as f64;
        let radial = Vector3::new(phi.cos(), 0.0, phi.sin());
        let p = center + radial * arc;
        for s in 0..segments {
            let t = TAU * s as f64 / segments as f64;
            vertices.push(p + radial * (tube * t.cos()) + Vector3::y() * (tube * t.sin()));
        }
    }
    let ring = |i: usize, s: usize| (i * segments + s % segments) as u32;
    for i in 0..steps {
        for s in 0..segments {
            faces.push([ring(i, s), ring(i + 1, s), ring(i + 1, s + 1)]);
            faces.push([ring(i, s), ring(i + 1, s + 1), ring(i, s + 1)]);
        }
    }
    for (i, flip) in [(0usize, true), (steps, false)] {
        let c = vertices.len() as u32;
        let phi = -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * i as f64 / steps as f64;
        vertices.push(center + Vector3::new(phi.cos(), 0.0, phi.sin()) * arc);
        for s in 0..segments {
            let f = [c, ring(i, s + 1), ring(i, s)];
            faces.push(if flip { [f[0], f[2], f[1]] } else { f });
        }
    }
    single(name, vertices, faces)
}

/// Concatenates meshes; part names are merged by name, in order of first appearance.
pub fn combine(meshes: &[RawMesh]) -> RawMesh {
    let mut out = RawMesh::default();
    for m in meshes {
        let offset = out.vertices.len() as u32;
        out.vertices.extend_from_slice(&m.vertices);
        out.faces.extend(m.faces.iter().map(|f| f.map(|i| i + offset)));
        for &p in &m.face_parts {
            let name = &m.part_names[p as usize];
            let idx = match out.part_names.iter().position(|n| n == name) {
                Some(i) => i,
                None => {
                    out.part_names.push(name.clone());
                    out.part_names.len() - 1
                }
            };
            out.face_parts.push(idx as u32);
        }
    }
    out
}
