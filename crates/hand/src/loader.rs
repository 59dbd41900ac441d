//! Validation of a parsed description into a [`HandModel`].

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3};

use crate::description::{HandDescription, LinkDescription, ShapeDescription};
use crate::shapes::{slice_points, Primitive};
use crate::{
    CollisionSphere, ContactCandidate, Finger, HandError, HandModel, HandPose, Link, Style,
};

/// Parses TOML text and validates it.
pub(crate) fn from_toml_str(text: &str) -> Result<HandModel, HandError> {
    let description: HandDescription = toml::from_str(text)
        .map_err(|e| HandError::Toml { message: e.to_string().trim_end().to_string() })?;
    build(description)
}

fn finite3(what: impl Fn() -> String, v: [f64; 3]) -> Result<Vector3<f64>, HandError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(Vector3::from(v))
    } else {
        Err(HandError::NotFinite { what: what() })
    }
}

fn quaternion(what: impl Fn() -> String, q: [f64; 4]) -> Result<UnitQuaternion<f64>, HandError> {
    let quat = Quaternion::new(q[0], q[1], q[2], q[3]);
    let norm = quat.norm();
    if !q.iter().all(|x| x.is_finite()) || norm < 1e-9 {
        return Err(HandError::BadQuaternion { what: what(), quat: q });
    }
    Ok(UnitQuaternion::from_quaternion(quat))
}

fn pose(
    what: impl Fn() -> String + Copy,
    pos: [f64; 3],
    quat: [f64; 4],
) -> Result<Isometry3<f64>, HandError> {
    Ok(Isometry3::from_parts(Translation3::from(finite3(what, pos)?), quaternion(what, quat)?))
}

/// Orders links parents-first, keeping file order where it already is (repeatedly placing the
/// first unplaced link whose parent is placed). Returns file indices in the new order.
fn topological_order(links: &[LinkDescription]) -> Result<Vec<usize>, HandError> {
    let mut by_name = BTreeMap::new();
    for (i, l) in links.iter().enumerate() {
        if by_name.insert(l.name.as_str(), i).is_some() {
            return Err(HandError::DuplicateLink { name: l.name.clone() });
        }
    }
    let roots: Vec<String> =
        links.iter().filter(|l| l.parent.is_none()).map(|l| l.name.clone()).collect();
    if roots.len() != 1 {
        return Err(HandError::RootCount { found: roots });
    }
    for l in links {
        if let Some(p) = &l.parent {
            if !by_name.contains_key(p.as_str()) {
                return Err(HandError::UnknownParent { link: l.name.clone(), parent: p.clone() });
            }
        }
    }
    let mut placed = vec![false; links.len()];
    let mut order = Vec::with_capacity(links.len());
    while order.len() < links.len() {
        let next = links.iter().enumerate().position(|(i, l)| {
            !placed[i]
                && match &l.parent {
                    None => true,
                    Some(p) => by_name.get(p.as_str()).is_some_and(|&pi| placed[pi]),
                }
        });
        match next {
            Some(i) => {
                placed[i] = true;
                order.push(i);
            }
            None => {
                let links = links
                    .iter()
                    .zip(&placed)
                    .filter(|(_, &p)| !p)
                    .map(|(l, _)| l.name.clone())
                    .collect();
                return Err(HandError::Cycle { links });
            }
        }
    }
    Ok(order)
}

fn positive(link: &str, what: &str, v: f64) -> Result<f64, HandError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(HandError::BadShape {
            link: link.to_string(),
            reason: format!("{what} must be a positive finite length in metres, got {v}"),
        })
    }
}

/// Whether the points span a volume (are not all on one plane), to 1 µm.
fn spans_volume(points: &[Point3<f64>]) -> bool {
    let Some(a) = points.first() else { return false };
    let farthest = |score: &dyn Fn(&Point3<f64>) -> f64| {
        points.iter().map(|p| (score(p), *p)).fold((0.0, *a), |best, cur| {
            if cur.0 > best.0 {
                cur
            } else {
                best
            }
        })
    };
    let (d_ab, b) = farthest(&|p| (p - a).norm());
    if d_ab < 1e-6 {
        return false;
    }
    let ab = (b - a) / d_ab;
    let (d_c, c) = farthest(&|p| (p - a).cross(&ab).norm());
    if d_c < 1e-6 {
        return false;
    }
    let normal = (b - a).cross(&(c - a)).normalize();
    farthest(&|p| (p - a).dot(&normal).abs()).0 >= 1e-6
}

fn primitive(
    link: &str,
    shape: &ShapeDescription,
    profiles: &BTreeMap<String, Vec<[f64; 4]>>,
) -> Result<Primitive, HandError> {
    let what = || format!("a collision shape of link `{link}`");
    Ok(match shape {
        ShapeDescription::Sphere { radius, pos } => Primitive::Sphere {
            center: Point3::from(finite3(what, *pos)?),
            radius: positive(link, "sphere radius", *radius)?,
        },
        ShapeDescription::Capsule { radius, half_length, pos, quat_wxyz } => Primitive::Capsule {
            pose: pose(what, *pos, *quat_wxyz)?,
            radius: positive(link, "capsule radius", *radius)?,
            half_length: positive(link, "capsule half_length", *half_length)?,
        },
        ShapeDescription::Cylinder { radius, half_length, pos, quat_wxyz } => Primitive::Cylinder {
            pose: pose(what, *pos, *quat_wxyz)?,
            radius: positive(link, "cylinder radius", *radius)?,
            half_length: positive(link, "cylinder half_length", *half_length)?,
        },
        ShapeDescription::Box { half_extents, pos, quat_wxyz } => {
            for h in half_extents {
                positive(link, "box half_extents", *h)?;
            }
            Primitive::Cuboid {
                pose: pose(what, *pos, *quat_wxyz)?,
                half_extents: Vector3::from(*half_extents),
            }
        }
        ShapeDescription::ConvexHull { points } => {
            let points = points
                .iter()
                .map(|p| finite3(what, *p).map(Point3::from))
                .collect::<Result<Vec<_>, _>>()?;
            if !spans_volume(&points) {
                return Err(HandError::BadShape {
                    link: link.to_string(),
                    reason:
                        "convex hull is degenerate (hint: give at least 4 points not in one plane)"
                            .into(),
                });
            }
            Primitive::Hull { points }
        }
        ShapeDescription::Slices { profile } => {
            let rows = profiles.get(profile).ok_or_else(|| HandError::UnknownProfile {
                link: link.to_string(),
                profile: profile.clone(),
            })?;
            for row in rows {
                if !row.iter().all(|x| x.is_finite()) || row[1] <= 0.0 || row[3] < row[2] {
                    return Err(HandError::BadShape {
                        link: link.to_string(),
                        reason: format!(
                            "profile `{profile}` row {row:?} must be finite [z, half_width_x > 0, y_min, y_max >= y_min]"
                        ),
                    });
                }
            }
            Primitive::Hull { points: slice_points(rows) }
        }
    })
}

fn build(d: HandDescription) -> Result<HandModel, HandError> {
    if d.links.is_empty() {
        return Err(HandError::NoLinks);
    }
    if !(d.sphere_excess.is_finite() && d.sphere_excess > 0.0) {
        return Err(HandError::NotFinite {
            what: format!("sphere_excess {} (must be a positive length)", d.sphere_excess),
        });
    }
    let order = topological_order(&d.links)?;
    let new_index: BTreeMap<&str, usize> =
        order.iter().enumerate().map(|(new, &old)| (d.links[old].name.as_str(), new)).collect();

    // Joints, in file order.
    let mut joint_names = Vec::new();
    let mut joint_limits = Vec::new();
    let mut joint_axis_in_link = Vec::new();
    let mut joint_link = Vec::new();
    let mut opening = Vec::new();
    let mut joint_of_file_link = vec![None; d.links.len()];
    let mut seen_joints = BTreeSet::new();
    for (file_index, l) in d.links.iter().enumerate() {
        let Some(j) = &l.joint else { continue };
        if !seen_joints.insert(j.name.clone()) {
            return Err(HandError::DuplicateJoint { name: j.name.clone() });
        }
        let axis = Vector3::from(j.axis);
        let norm = axis.norm();
        if !j.axis.iter().all(|x| x.is_finite()) || norm < 1e-9 {
            return Err(HandError::BadAxis { joint: j.name.clone(), axis: j.axis });
        }
        let [lower, upper] = j.range;
        if !(lower.is_finite() && upper.is_finite() && lower <= upper) {
            return Err(HandError::LimitsOutOfOrder { joint: j.name.clone(), lower, upper });
        }
        if !j.opening.is_finite() {
            return Err(HandError::NotFinite { what: format!("opening of joint `{}`", j.name) });
        }
        joint_of_file_link[file_index] = Some(joint_names.len());
        joint_names.push(j.name.clone());
        joint_limits.push((lower, upper));
        joint_axis_in_link.push(Unit::new_normalize(axis));
        joint_link.push(new_index[l.name.as_str()]);
        opening.push(j.opening);
    }
    for name in &d.ignored_joints {
        if seen_joints.contains(name) {
            return Err(HandError::DuplicateJoint { name: name.clone() });
        }
    }

    // Links, offsets, shapes and spheres in topological order.
    let mut links = Vec::with_capacity(order.len());
    let mut link_in_parent = Vec::with_capacity(order.len());
    let mut shapes = Vec::with_capacity(order.len());
    let mut spheres = Vec::new();
    for (new, &old) in order.iter().enumerate() {
        let l = &d.links[old];
        let what = || format!("link `{}`", l.name);
        link_in_parent.push(pose(what, l.pos, l.quat_wxyz)?);
        links.push(Link {
            name: l.name.clone(),
            parent: l.parent.as_ref().map(|p| new_index[p.as_str()]),
            joint: joint_of_file_link[old],
            finger: l.finger,
        });
        let primitives = l
            .collision
            .iter()
            .map(|s| primitive(&l.name, s, &d.profiles))
            .collect::<Result<Vec<_>, _>>()?;
        let mut link_shapes = Vec::with_capacity(primitives.len());
        for p in &primitives {
            link_shapes.push(p.to_link_shape().ok_or_else(|| {
                HandError::BadShape {
                    link: l.name.clone(),
                    reason:
                        "convex hull is degenerate (hint: give at least 4 points not in one plane)"
                            .into(),
                }
            })?);
        }
        shapes.push(link_shapes);
        match &l.spheres {
            Some(explicit) => {
                for s in explicit {
                    let center = Point3::from(finite3(what, s.center)?);
                    let radius = positive(&l.name, "sphere radius", s.radius)?;
                    spheres.push(CollisionSphere { link: new, center_in_link: center, radius });
                }
            }
            None => {
                let excess = l.sphere_excess.unwrap_or(d.sphere_excess);
                positive(&l.name, "sphere_excess", excess)?;
                for p in &primitives {
                    for (center, radius) in p.sphere_cover(excess) {
                        spheres.push(CollisionSphere { link: new, center_in_link: center, radius });
                    }
                }
            }
        }
    }

    // Kinematic chains: the joints moving each link, root first.
    let mut chain_start = vec![0];
    let mut chain = Vec::new();
    for i in 0..links.len() {
        let mut joints = Vec::new();
        let mut cur = Some(i);
        while let Some(c) = cur {
            if let Some(j) = links[c].joint {
                joints.push(j);
            }
            cur = links[c].parent;
        }
        joints.reverse();
        if joints.len() > crate::MAX_CHAIN {
            return Err(HandError::ChainTooLong {
                link: links[i].name.clone(),
                joints: joints.len(),
                max: crate::MAX_CHAIN,
            });
        }
        chain.extend(joints);
        chain_start.push(chain.len());
    }

    let lookup = |what: &str, name: &str| {
        new_index.get(name).copied().ok_or_else(|| HandError::UnknownLink {
            what: what.to_string(),
            link: name.to_string(),
        })
    };

    // Adjacency: self, parent/child, explicit exclusions.
    let n = links.len();
    let mut adjacency = vec![false; n * n];
    for (i, l) in links.iter().enumerate() {
        adjacency[i * n + i] = true;
        if let Some(p) = l.parent {
            adjacency[i * n + p] = true;
            adjacency[p * n + i] = true;
        }
    }
    for [a, b] in &d.exclude {
        let ia = lookup("an `exclude` pair", a)?;
        let ib = lookup("an `exclude` pair", b)?;
        adjacency[ia * n + ib] = true;
        adjacency[ib * n + ia] = true;
    }

    // Fingertips.
    let mut fingertips = [None; 5];
    for (finger, tip) in &d.fingertips {
        let Some(slot) = Finger::DIGITS.iter().position(|f| f == finger) else {
            return Err(HandError::UnknownFinger(format!("{finger} (the palm has no fingertip)")));
        };
        let link = lookup(&format!("fingertip `{finger}`"), &tip.link)?;
        let point = Point3::from(finite3(|| format!("fingertip `{finger}`"), tip.point)?);
        fingertips[slot] = Some((link, point));
    }
    let mut tips = [(0, Point3::origin()); 5];
    for (slot, tip) in fingertips.iter().enumerate() {
        tips[slot] = tip.ok_or_else(|| HandError::MissingFingertip {
            finger: Finger::DIGITS[slot].to_string(),
        })?;
    }

    // Contact candidates.
    let mut contacts: [Vec<ContactCandidate>; 2] = [Vec::new(), Vec::new()];
    let mut contact_names = BTreeSet::new();
    for c in &d.contacts {
        if !contact_names.insert(c.name.clone()) {
            return Err(HandError::DuplicateContact { name: c.name.clone() });
        }
        let link = lookup(&format!("contact candidate `{}`", c.name), &c.link)?;
        let point = Point3::from(finite3(|| format!("contact candidate `{}`", c.name), c.point)?);
        let normal = Vector3::from(c.normal);
        if !c.normal.iter().all(|x| x.is_finite()) || normal.norm() < 1e-9 {
            return Err(HandError::BadNormal { name: c.name.clone(), normal: c.normal });
        }
        let candidate = ContactCandidate {
            name: c.name.clone(),
            link,
            finger: c.finger.unwrap_or(links[link].finger),
            point_in_link: point,
            normal_in_link: Unit::new_normalize(normal),
        };
        for style in Style::ALL {
            if c.styles.contains(&style) {
                contacts[style as usize].push(candidate.clone());
            }
        }
    }
    for style in Style::ALL {
        if contacts[style as usize].is_empty() {
            return Err(HandError::NoContacts { style: style.to_string() });
        }
    }

    // Canonical configurations, and their variants for thin parts.
    let known = || joint_names.join(", ");
    let read = |label: String, table: &BTreeMap<String, f64>, mut q: Vec<f64>| {
        for (name, &value) in table {
            let j = joint_names
                .iter()
                .position(|n| n == name)
                .ok_or_else(|| HandError::UnknownJoint { joint: name.clone(), known: known() })?;
            q[j] = value;
        }
        for (j, &value) in q.iter().enumerate() {
            let (lower, upper) = joint_limits[j];
            if !(value >= lower && value <= upper) {
                return Err(HandError::CanonicalOutOfLimits {
                    style: label,
                    joint: joint_names[j].clone(),
                    value,
                    lower,
                    upper,
                });
            }
        }
        Ok(q)
    };
    let mut canonical: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    let mut canonical_thin: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for style in Style::ALL {
        let table = d
            .canonical
            .get(&style)
            .ok_or_else(|| HandError::MissingCanonical { style: style.to_string() })?;
        let q = read(style.to_string(), table, vec![0.0; joint_names.len()])?;
        canonical_thin[style as usize] = match d.canonical_thin.get(&style) {
            Some(thin) => read(format!("thin {style}"), thin, q.clone())?,
            None => q.clone(),
        };
        canonical[style as usize] = q;
    }

    let mut model = HandModel {
        name: d.name,
        description: d.description,
        links,
        link_in_parent,
        joint_names,
        joint_limits,
        joint_axis_in_link,
        joint_link,
        opening,
        ignored_joints: d.ignored_joints,
        chain_start,
        chain,
        shapes,
        spheres,
        self_pairs: Vec::new(),
        adjacency,
        touching_at_rest: Vec::new(),
        contacts,
        fingertips: tips,
        canonical,
        canonical_thin,
    };
    compute_self_pairs(&mut model);
    Ok(model)
}

/// Fills `touching_at_rest` and `self_pairs` from the sphere cover at the rest pose (every
/// joint at 0, clamped into its limits).
fn compute_self_pairs(model: &mut HandModel) {
    let mut rest = vec![0.0; model.num_joints()];
    model.clamp_to_limits(&mut rest);
    let kin = model.forward_kinematics(&HandPose::new(Isometry3::identity(), rest));
    let centers: Vec<Point3<f64>> =
        model.spheres.iter().map(|s| kin.point_in_world(s.link, &s.center_in_link)).collect();
    // Only the sphere pairs that overlap at rest are left out, not every pair of their links:
    // excluding whole link pairs (neighbouring knuckles and proximal phalanges) hid overlaps of
    // their other spheres from `E_spen` that the validator's exact shapes then reported (mean
    // self-penetration of validated wraps 1.1 mm on the hammer handle, 0.7 mm on the bottle
    // body; 0.6 and 0.2 mm with this exclusion, at about the same yield: 18 → 16 and 8 → 8 of
    // 96 valid).
    let mut touching = BTreeSet::new();
    let mut pairs = Vec::new();
    for i in 0..model.spheres.len() {
        for j in i + 1..model.spheres.len() {
            let (a, b) = (model.spheres[i].link, model.spheres[j].link);
            if model.adjacent(a, b) {
                continue;
            }
            let reach = model.spheres[i].radius + model.spheres[j].radius;
            if (centers[i] - centers[j]).norm() < reach {
                touching.insert((a.min(b), a.max(b)));
            } else {
                pairs.push((i, j));
            }
        }
    }
    model.touching_at_rest = touching.into_iter().collect();
    model.self_pairs = pairs;
}
