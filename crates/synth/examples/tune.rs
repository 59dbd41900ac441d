//! Synthesis + validation on one example part, with the diagnostics used to tune the defaults:
//! quick-quality fractions, per-term energy medians, validation yield and rejection reasons.
//!
//! `cargo run --release -p dexgrasp-synth --example tune -- OBJECT PART STYLE [INITS] [CONFIG_JSON]`
//! e.g. `… --example tune -- mug handle wrap 64 '{"optim":{"iterations":300}}'`
//!
//! Diagnostics by environment variable: `TUNE_CONTACTS=N` (contact distances and joints, then
//! validation metrics, of the first N), `TUNE_THUMB=N` (what holds each of the first N thumbs
//! back; `TUNE_FINGER=little` or `index` asks it of that finger instead), `TUNE_OTHER=1` (palm
//! positions along the part of candidates touching another part, of the rest and of the valid
//! ones; which links touch), `TUNE_CANONICAL=1` (the canonical contacts in the palm frame, the
//! part's box), `TUNE_PEN=1` (deepest spheres, exact vs grid), `TUNE_SPHERES=1`,
//! `TUNE_HULLS=1`, and `TUNE_VALIDATE=JSON` (a validation configuration).

use std::collections::BTreeMap;
use std::time::Instant;

use dexgrasp_hand::{HandModel, Style};
use dexgrasp_mesh::{examples, prepare, LoadedObject, PrepareConfig};
use dexgrasp_synth::quality::{assess, QualityCounts};
use dexgrasp_synth::{candidate_record, synthesize, SynthConfig};
use dexgrasp_validate::{validate_records, ValidateConfig};

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map(String::as_str).unwrap_or("mug");
    let part_name = args.get(1).map(String::as_str).unwrap_or("handle");
    let style: Style = args.get(2).map(String::as_str).unwrap_or("wrap").parse().expect("style");
    let inits: u64 = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(32);
    let config: SynthConfig = match args.get(4) {
        Some(json) => serde_json::from_str(json).expect("config JSON"),
        None => SynthConfig::default(),
    };
    let hand = HandModel::builtin("shadow_right").expect("built-in hand");
    let mesh = examples::all()
        .into_iter()
        .find(|(n, _)| *n == name)
        .map(|(_, m)| m)
        .expect("an example object");
    let loaded = LoadedObject::in_memory(name, mesh);
    let object = prepare(loaded, &PrepareConfig::default()).expect("example prepares");
    let part = object.part_index(part_name).expect("part");

    if std::env::var_os("TUNE_HULLS").is_some() {
        // How far the convex pieces the simulation uses reach outside the mesh.
        let mut worst: f64 = 0.0;
        for piece in &object.convex_pieces {
            for v in &piece.vertices {
                worst = worst.max(object.signed_distance(v));
            }
        }
        let vertices: Vec<String> =
            object.convex_pieces.iter().map(|p| p.vertices.len().to_string()).collect();
        println!(
            "  convex pieces: {} (vertices {}), farthest hull vertex {:.2} mm outside the mesh",
            object.convex_pieces.len(),
            vertices.join(" "),
            worst * 1e3
        );
    }
    if std::env::var_os("TUNE_SPHERES").is_some() {
        // How far each contact point lies inside its own link's sphere proxy: the penetration the
        // proxy reports when that contact exactly touches the surface.
        for c in hand.contact_candidates(style) {
            let inside = hand
                .collision_spheres()
                .iter()
                .filter(|s| s.link == c.link)
                .map(|s| s.radius - (c.point_in_link - s.center_in_link).norm())
                .fold(f64::NEG_INFINITY, f64::max);
            println!("  contact {}: {:.2} mm inside its link's spheres", c.name, inside * 1e3);
        }
    }
    if std::env::var_os("TUNE_CANONICAL").is_some() {
        // Where the style's contacts sit in the palm frame at the canonical joints.
        let pose = dexgrasp_hand::HandPose::new(
            nalgebra::Isometry3::identity(),
            hand.canonical_joints(style).to_vec(),
        );
        let kin = hand.forward_kinematics(&pose);
        for c in hand.contact_candidates(style) {
            let p = kin.point_in_world(c.link, &c.point_in_link);
            let n = kin.link_in_world[c.link].rotation * c.normal_in_link.into_inner();
            println!(
                "  canonical {}: [{:.1} {:.1} {:.1}] mm, normal [{:.2} {:.2} {:.2}]",
                c.name,
                p.x * 1e3,
                p.y * 1e3,
                p.z * 1e3,
                n.x,
                n.y,
                n.z
            );
        }
        let part = &object.parts[part];
        println!(
            "  part {} {:?}: box extents {:.1?} mm, long axis {:.2?}",
            part.name,
            part.category,
            (part.obb.extents * 1e3).as_slice(),
            part.obb.axes[0].as_slice()
        );
    }
    let began = Instant::now();
    let setup =
        dexgrasp_synth::SynthSetup::new(&object, &hand, part, style, &config).expect("setup");
    drop(setup);
    println!(
        "  set-up (grasp points, barrier, part distance grid {:?}): {:.0} ms",
        object.sdf_grid().dims,
        began.elapsed().as_secs_f64() * 1e3
    );
    let began = Instant::now();
    let candidates =
        synthesize(&object, &hand, part, style, 0..inits, 0, &config).expect("synthesis");
    let synth_s = began.elapsed().as_secs_f64();
    let checks: Vec<_> =
        candidates.iter().map(|c| assess(&object, &hand, part, style, &c.pose)).collect();
    let counts = QualityCounts::of(&checks);
    println!(
        "{name}/{part_name} {style}: {inits} in {synth_s:.2} s ({:.1}/s); {counts}",
        inits as f64 / synth_s
    );
    println!(
        "  median max tip distance {:.1} mm, max pen {:.1} mm",
        median(checks.iter().map(|q| q.max_tip_distance * 1e3).collect()),
        median(checks.iter().map(|q| q.max_penetration * 1e3).collect())
    );
    {
        // How many candidates have each fingertip within the quick check's 5 mm of the part.
        let mut line = String::from("  tips within 5 mm of the part:");
        for k in hand
            .contact_candidates(style)
            .iter()
            .filter(|k| k.finger != dexgrasp_hand::Finger::Palm)
        {
            let near = candidates
                .iter()
                .filter(|c| {
                    let kin = hand.forward_kinematics(&c.pose);
                    let p = kin.point_in_world(k.link, &k.point_in_link);
                    object.closest_point_on_part(&p, part).signed_distance.abs()
                        <= dexgrasp_synth::quality::TIP_DISTANCE
                })
                .count();
            line.push_str(&format!(" {} {near}", k.name));
        }
        println!("{line}");
    }
    if std::env::var_os("TUNE_CONTACTS").is_some() {
        for c in candidates.iter().take(6) {
            let kin = hand.forward_kinematics(&c.pose);
            let mut line = format!("  #{}:", c.index);
            for k in hand.contact_candidates(style) {
                let p = kin.point_in_world(k.link, &k.point_in_link);
                line.push_str(&format!(" {} {:.1}", k.name, object.signed_distance(&p) * 1e3));
            }
            let joints: Vec<String> = c.pose.joints.iter().map(|q| format!("{q:.2}")).collect();
            println!("{line} mm; joints {}", joints.join(" "));
        }
    }
    if std::env::var_os("TUNE_OTHER").is_some() {
        // Where along the part's long axis the palm sits, for candidates that touch another
        // part and for those that do not, and which links touch it.
        let box_ = &object.parts[part].obb;
        let mut touching: BTreeMap<String, usize> = BTreeMap::new();
        let (mut on, mut off) = (Vec::new(), Vec::new());
        for (c, q) in candidates.iter().zip(&checks) {
            let kin = hand.forward_kinematics(&c.pose);
            let along = (kin.link_in_world[0].translation.vector - box_.center.coords)
                .dot(&box_.axes[0])
                * 1e3;
            if q.touches_other_part {
                on.push(along);
                for s in hand.collision_spheres() {
                    let centre = kin.point_in_world(s.link, &s.center_in_link);
                    let gap = object.signed_distance(&centre) - s.radius;
                    if gap < 0.002 && object.nearest_part(&centre).0 != part {
                        *touching.entry(hand.links()[s.link].name.clone()).or_default() += 1;
                    }
                }
            } else {
                off.push(along);
            }
        }
        on.sort_by(f64::total_cmp);
        off.sort_by(f64::total_cmp);
        let show = |v: &[f64]| v.iter().map(|x| format!("{x:.0}")).collect::<Vec<_>>().join(" ");
        println!("  palm along the part axis (mm), touching another part: {}", show(&on));
        println!("  … not touching: {}", show(&off));
        println!("  spheres touching another part, by link: {touching:?}");
    }
    if let Some(n) = std::env::var("TUNE_THUMB").ok().and_then(|v| v.parse::<usize>().ok()) {
        // What holds each thumb (or `TUNE_FINGER`) back: its tip's offset to the target part in
        // the palm frame, and the tightest sphere clearances of its links to the object and to
        // other links.
        let finger = match std::env::var("TUNE_FINGER").as_deref() {
            Ok("little") => dexgrasp_hand::Finger::Little,
            Ok("index") => dexgrasp_hand::Finger::Index,
            _ => dexgrasp_hand::Finger::Thumb,
        };
        let finger_links: Vec<usize> =
            (0..hand.links().len()).filter(|&l| hand.links()[l].finger == finger).collect();
        let tip = hand
            .contact_candidates(style)
            .iter()
            .find(|c| c.finger == finger)
            .expect("a contact of the finger")
            .clone();
        let spheres = hand.collision_spheres();
        for c in candidates.iter().take(n) {
            let kin = hand.forward_kinematics(&c.pose);
            let p = kin.point_in_world(tip.link, &tip.point_in_link);
            let q = object.closest_point_on_part(&p, part);
            let palm = kin.link_in_world[0];
            let off = palm.rotation.inverse() * (q.point - p);
            let mut object_gap = f64::INFINITY;
            let mut self_gap = (f64::INFINITY, String::new());
            for &(a, b) in hand.self_collision_pairs() {
                let (sa, sb) = (&spheres[a], &spheres[b]);
                let (ta, tb) = (finger_links.contains(&sa.link), finger_links.contains(&sb.link));
                if ta == tb {
                    continue;
                }
                let gap = (kin.point_in_world(sa.link, &sa.center_in_link)
                    - kin.point_in_world(sb.link, &sb.center_in_link))
                .norm()
                    - sa.radius
                    - sb.radius;
                if gap < self_gap.0 {
                    let other = if ta { sb.link } else { sa.link };
                    self_gap = (gap, hand.links()[other].name.clone());
                }
            }
            for s in spheres.iter().filter(|s| finger_links.contains(&s.link)) {
                let centre = kin.point_in_world(s.link, &s.center_in_link);
                object_gap = object_gap.min(object.signed_distance(&centre) - s.radius);
            }
            let joints: Vec<String> = finger_links
                .iter()
                .filter_map(|&l| hand.links()[l].joint)
                .map(|j| format!("{}={:.2}", &hand.joint_names()[j][3..], c.pose.joints[j]))
                .collect();
            println!(
                "  #{} {finger:?} tip {:.1} mm off, to part in palm frame [{:.1} {:.1} {:.1}] mm; joints {}; \
                 gap to object {:.1} mm, to {} {:.1} mm",
                c.index,
                q.signed_distance.abs() * 1e3,
                off.x * 1e3,
                off.y * 1e3,
                off.z * 1e3,
                joints.join(" "),
                object_gap * 1e3,
                self_gap.1,
                self_gap.0 * 1e3
            );
        }
    }
    if std::env::var_os("TUNE_PEN").is_some() {
        // The deepest collision spheres of the first candidates: exact signed distance of the
        // centre against the optimiser's grid, and the link.
        for c in candidates.iter().take(3) {
            let kin = hand.forward_kinematics(&c.pose);
            let mut depths: Vec<(f64, f64, usize)> = hand
                .collision_spheres()
                .iter()
                .map(|s| {
                    let p = kin.point_in_world(s.link, &s.center_in_link);
                    let exact = s.radius - object.signed_distance(&p);
                    let grid = s.radius - object.sdf_grid().eval_with_gradient(&p).0;
                    (exact, grid, s.link)
                })
                .collect();
            depths.sort_by(|a, b| b.0.total_cmp(&a.0));
            let line: Vec<String> = depths
                .iter()
                .take(4)
                .map(|(e, g, l)| {
                    format!("{} exact {:.1} grid {:.1}", hand.links()[*l].name, e * 1e3, g * 1e3)
                })
                .collect();
            println!("  #{} deepest spheres (mm): {}", c.index, line.join("; "));
        }
    }
    let mut line = String::from("  median terms:");
    for (i, (term, _)) in candidates[0].energy.named().iter().enumerate() {
        let m = median(candidates.iter().map(|c| c.energy.named()[i].1).collect());
        line.push_str(&format!(" {term} {m:.4}"));
    }
    println!("{line}");

    let mut records: Vec<_> = candidates
        .iter()
        .map(|c| candidate_record(&object, &hand, part, style, 0, &config, c))
        .collect();
    let began = Instant::now();
    let validate_config: ValidateConfig = match std::env::var("TUNE_VALIDATE") {
        Ok(json) => serde_json::from_str(&json).expect("validate config JSON"),
        Err(_) => ValidateConfig::default(),
    };
    let report =
        validate_records(&object, &hand, &mut records, &validate_config).expect("validate");
    let val_s = began.elapsed().as_secs_f64();
    if std::env::var_os("TUNE_CONTACTS").is_some() {
        for r in records
            .iter()
            .take(std::env::var("TUNE_CONTACTS").ok().and_then(|v| v.parse().ok()).unwrap_or(6))
        {
            let v = r.validation.as_ref().expect("validated");
            let g: Vec<String> = v
                .gravity
                .iter()
                .map(|(d, g)| format!("{d} {:.0}mm/{:.0}°", g.translation_mm, g.rotation_deg))
                .collect();
            println!(
                "  #{}: valid {} pen {:.1} spen {:.1} q1 {:.3} fingers {:?} {:?} {}",
                r.index,
                v.valid,
                v.pen_mm,
                v.spen_mm,
                v.q1,
                v.contact_fingers,
                v.reasons,
                g.join(" ")
            );
        }
    }
    if std::env::var_os("TUNE_OTHER").is_some() {
        // Where along the part's long axis the valid grasps' palms sit.
        let box_ = &object.parts[part].obb;
        let mut along: Vec<f64> = candidates
            .iter()
            .zip(&records)
            .filter(|(_, r)| r.validation.as_ref().is_some_and(|v| v.valid))
            .map(|(c, _)| {
                let palm = hand.forward_kinematics(&c.pose).link_in_world[0].translation.vector;
                (palm - box_.center.coords).dot(&box_.axes[0]) * 1e3
            })
            .collect();
        along.sort_by(f64::total_cmp);
        let shown: Vec<String> = along.iter().map(|x| format!("{x:.0}")).collect();
        println!("  valid palms along the part axis (mm): {}", shown.join(" "));
    }
    let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
    let mut valid = 0;
    let mut pens = Vec::new();
    let mut q1 = Vec::new();
    let mut spens = Vec::new();
    for r in &records {
        let v = r.validation.as_ref().expect("validated");
        if v.valid {
            valid += 1;
            pens.push(v.pen_mm);
            spens.push(v.spen_mm);
            q1.push(v.q1);
        }
        for reason in &v.reasons {
            *reasons.entry(reason.clone()).or_default() += 1;
        }
    }
    println!(
        "  valid {valid}/{inits} ({:.1} %) in {val_s:.2} s ({:.1}/s); mean pen {:.2} mm, spen {:.2} mm, mean q1 {:.3}; reasons {reasons:?}",
        100.0 * valid as f64 / inits as f64,
        inits as f64 / val_s,
        pens.iter().sum::<f64>() / pens.len().max(1) as f64,
        spens.iter().sum::<f64>() / spens.len().max(1) as f64,
        q1.iter().sum::<f64>() / q1.len().max(1) as f64,
    );
    let _ = report;
}
