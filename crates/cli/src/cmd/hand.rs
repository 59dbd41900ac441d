//! `dexgrasp hand`: describe a hand model or run its forward kinematics.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::PathBuf;

use anyhow::{bail, Context};
use dexgrasp_hand::nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use dexgrasp_hand::{Finger, HandModel, HandPose, Style};
use serde::{Deserialize, Serialize};
use serde_json::json;

/// Arguments of `dexgrasp hand`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: HandCommand,
}

#[derive(Debug, clap::Subcommand)]
enum HandCommand {
    /// Print the hand's joints (name, limits), bodies and contact candidates as JSON.
    Describe {
        /// Built-in hand name.
        #[arg(long, default_value = "shadow_right")]
        hand: String,
    },
    /// Forward kinematics of one pose: world pose of every body and the fingertips, as JSON.
    ///
    /// The pose is `{"joints": {"rh_FFJ3": 0.5, …}, "wrist": {"translation": [x, y, z],
    /// "quat_wxyz": [w, x, y, z]}}` (metres, radians; the wrist is the palm pose). Unnamed
    /// joints are 0, unknown names are rejected, out-of-range values are reported.
    Fk {
        /// Built-in hand name.
        #[arg(long, default_value = "shadow_right")]
        hand: String,
        /// JSON pose file; standard input when absent.
        #[arg(long)]
        pose: Option<PathBuf>,
    },
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let value = match args.command {
        HandCommand::Describe { hand } => describe(&load(&hand)?),
        HandCommand::Fk { hand, pose } => {
            let hand = load(&hand)?;
            let text = match &pose {
                Some(path) => std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read pose file {}", path.display()))?,
                None => {
                    let mut text = String::new();
                    std::io::stdin()
                        .read_to_string(&mut text)
                        .context("cannot read the pose from standard input")?;
                    text
                }
            };
            fk(&hand, &text)?
        }
    };
    println!("{}", serde_json::to_string_pretty(&value)?);
    Ok(())
}

fn load(name: &str) -> anyhow::Result<HandModel> {
    HandModel::builtin(name).with_context(|| format!("cannot load hand `{name}`"))
}

fn describe(hand: &HandModel) -> serde_json::Value {
    let joints: Vec<_> = hand
        .joint_names()
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let (lower, upper) = hand.joint_limits()[j];
            let axis = hand.joint_axis_in_link(j);
            json!({
                "name": name,
                "lower": lower,
                "upper": upper,
                "body": hand.links()[hand.joint_link(j)].name,
                "axis_in_body": [axis.x, axis.y, axis.z],
                "opening": hand.opening_direction()[j],
            })
        })
        .collect();
    let bodies: Vec<_> = hand
        .links()
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let in_parent = hand.link_in_parent(i);
            json!({
                "name": l.name,
                "parent": l.parent.map(|p| hand.links()[p].name.clone()),
                "joint": l.joint.map(|j| hand.joint_names()[j].clone()),
                "finger": l.finger,
                "pos_in_parent": in_parent.translation.vector.as_slice(),
                "quat_wxyz_in_parent": quat_wxyz(&in_parent.rotation),
                "collision_shapes": hand.link_shapes(i).len(),
                "collision_spheres": hand.collision_spheres().iter().filter(|s| s.link == i).count(),
            })
        })
        .collect();
    let mut contacts = serde_json::Map::new();
    let mut canonical = serde_json::Map::new();
    for style in Style::ALL {
        let list: Vec<_> = hand
            .contact_candidates(style)
            .iter()
            .map(|c| {
                json!({
                    "name": c.name,
                    "body": hand.links()[c.link].name,
                    "finger": c.finger,
                    "point_in_body": c.point_in_link.coords.as_slice(),
                    "normal_in_body": c.normal_in_link.as_slice(),
                })
            })
            .collect();
        contacts.insert(style.to_string(), list.into());
        let q: BTreeMap<_, _> = hand
            .joint_names()
            .iter()
            .zip(hand.canonical_joints(style))
            .map(|(n, v)| (n.clone(), *v))
            .collect();
        canonical.insert(style.to_string(), json!(q));
    }
    let fingertips: serde_json::Map<_, _> = Finger::DIGITS
        .iter()
        .map(|&f| {
            let (link, point) = hand.fingertip(f);
            (
                f.to_string(),
                json!({ "body": hand.links()[link].name, "point_in_body": point.coords.as_slice() }),
            )
        })
        .collect();
    json!({
        "name": hand.name(),
        "description": hand.description(),
        "root": hand.links()[0].name,
        "num_joints": hand.num_joints(),
        "joints": joints,
        "ignored_joints": hand.ignored_joints(),
        "bodies": bodies,
        "contact_candidates": contacts,
        "fingertips": fingertips,
        "canonical_joints": canonical,
        "num_collision_spheres": hand.collision_spheres().len(),
        "num_self_collision_pairs": hand.self_collision_pairs().len(),
    })
}

/// The `fk` input, in the form of the reference's golden cases' `input`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseInput {
    #[serde(default)]
    joints: BTreeMap<String, f64>,
    wrist: Option<WristInput>,
    /// Only `palm` is supported: the wrist pose is the palm frame's pose.
    root: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WristInput {
    translation: [f64; 3],
    quat_wxyz: [f64; 4],
}

#[derive(Debug, Serialize)]
struct BodyOutput {
    name: String,
    pos: [f64; 3],
    quat_wxyz: [f64; 4],
}

fn quat_wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

fn fk(hand: &HandModel, text: &str) -> anyhow::Result<serde_json::Value> {
    let input: PoseInput = serde_json::from_str(text).context(
        "pose is not valid JSON of the form {\"joints\": {name: radians}, \"wrist\": {\"translation\": [x, y, z], \"quat_wxyz\": [w, x, y, z]}}",
    )?;
    if let Some(root) = input.root.as_deref() {
        if root != "palm" {
            bail!("unsupported root `{root}` (hint: the model's root is the palm; give the palm pose as `wrist` and drop `root`)");
        }
    }
    let palm_in_object = match &input.wrist {
        None => Isometry3::identity(),
        Some(w) => {
            let q = w.quat_wxyz;
            let quat = Quaternion::new(q[0], q[1], q[2], q[3]);
            if !w.translation.iter().chain(&q).all(|x| x.is_finite()) || quat.norm() < 1e-9 {
                bail!(
                    "wrist pose must be finite with a non-zero quaternion (got {:?}, {:?})",
                    w.translation,
                    q
                );
            }
            Isometry3::from_parts(
                Translation3::from(Vector3::from(w.translation)),
                UnitQuaternion::from_quaternion(quat),
            )
        }
    };
    let named = hand.joints_from_named(&input.joints)?;
    for name in &named.ignored {
        tracing::warn!(joint = %name, "joint is not part of the model (the palm pose replaces it); ignored");
    }
    let out_of_range = hand.check_joints(&named.joints)?;
    for name in &out_of_range {
        let j = hand.joint_index(name).unwrap_or_default();
        let (lo, hi) = hand.joint_limits()[j];
        tracing::warn!(joint = %name, value = named.joints[j], lower = lo, upper = hi, "joint value outside its limits");
    }
    let kin = hand.forward_kinematics(&HandPose::new(palm_in_object, named.joints));
    let bodies: Vec<BodyOutput> = hand
        .links()
        .iter()
        .zip(&kin.link_in_world)
        .map(|(l, iso)| BodyOutput {
            name: l.name.clone(),
            pos: iso.translation.vector.into(),
            quat_wxyz: quat_wxyz(&iso.rotation),
        })
        .collect();
    let fingertips: serde_json::Map<_, _> = Finger::DIGITS
        .iter()
        .map(|&f| {
            let (link, point) = hand.fingertip(f);
            let p = kin.point_in_world(link, &point);
            (f.to_string(), json!([p.x, p.y, p.z]))
        })
        .collect();
    Ok(json!({
        "bodies": bodies,
        "fingertips": fingertips,
        "out_of_range": out_of_range,
        "ignored_joints": named.ignored,
    }))
}
