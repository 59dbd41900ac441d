//! [`SynthConfig`]: every weight, threshold, step size and jitter range of the synthesis, in one
//! serialisable struct whose hash is recorded with every candidate.
//!
//! Units: metres for lengths, radians for angles; energies are dimensionless sums whose terms
//! carry the units stated on each weight.

use dexgrasp_hand::Style;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::SynthError;

/// Energy weights and thresholds (DexVLG paper §4.3 and appendix A, the total
/// `E = w_fc·E_fc + w_bar·E_bar + w_dis·E_dis + w_reg·(w_limit·E_limit + w_pen·E_pen + w_spen·E_spen + w_dir·E_dir)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnergyConfig {
    /// Weight of the force-closure residual (dimensionless; the residual mixes unit forces and
    /// torques in metres about the target part's box centre).
    pub w_fc: f64,
    /// Weight of the part barrier (its values are in m², see [`crate::energy::barrier`]).
    pub w_bar: f64,
    /// Weight of the distance term (per metre).
    pub w_dis: f64,
    /// Weight of the regularisation group (limits, penetration, self-penetration, direction).
    pub w_reg: f64,
    /// Weight of the joint-limit violation (per radian).
    pub w_limit: f64,
    /// Weight of the hand–object sphere penetration (per metre).
    pub w_pen: f64,
    /// How far a collision sphere may reach into the object before `E_pen` counts it, metres.
    /// The spheres cover the exact link shapes and bulge past them (mean 0.75–3.9 mm per link,
    /// 3.1–4.0 mm at the finger pads): without this allowance `E_pen` holds every pad that
    /// distance off the surface it is meant to touch. 2 mm leaves the pads about 1 mm off the
    /// surface (the validator's squeeze closes that gap) and keeps the exact shapes, which the
    /// validator checks against its 3 mm limit, shallower than 3 mm on the example objects.
    pub pen_allowance: f64,
    /// `pen_allowance` for pinch grasps, metres (1 mm). A pinch presses three pads into the
    /// surface and the optimiser takes them to the allowance: at 2 mm the valid bottle-body
    /// pinches kept 1.87 mm of exact penetration on average, above BODex's 1 mm. On 96 default
    /// candidates each (`cargo run -p dexgrasp-synth --example tune -- OBJECT PART pinch 96
    /// '{"energy":{"pen_allowance_pinch":0.002}}'`), 2 → 1.5 → 1 mm: bottle body 38 → 35 → 23
    /// valid, mean penetration 1.87 → 1.36 → 0.88 mm; hammer handle 11 → 8 → 6 valid, 0.93 →
    /// 0.35 → 0.08 mm. Wraps keep 2 mm: at 1 mm their valid grasps fell by two fifths (hammer
    /// handle 20 → 9, bottle body 42 → 30, mug body 8 → 2) while their mean penetration, 0.82 mm
    /// over the three, already meets that 1 mm.
    pub pen_allowance_pinch: f64,
    /// `pen_allowance` for wraps whose initial pose puts the fingertip pads on the grasp point
    /// (parts at least `init.pad_thickness` wide: [`crate::init::Anchor::Pads`]), metres
    /// (2 mm, the same as the palm-anchored wraps'). It was 2.5 mm while the initial poses
    /// were looser: then 2 → 2.5 mm took the valid bottle-body wraps from 42 to 53 of 96. With
    /// today's initial poses the extra depth buys no valid grasp and only adds penetration; on
    /// 288 default candidates each (`cargo run -p dexgrasp-synth --example tune -- OBJECT body
    /// wrap 288 '{"energy":{"pen_allowance_pads":0.0025}}'`), valid and mean exact penetration
    /// of the valid ones at 2.5 / 2.25 / 2 / 1.5 / 1 / 0.5 mm: bottle body 209 (1.04 mm) / 211
    /// (0.84) / 217 (0.60) / 211 (0.29) / 183 (0.05) / 149 (0.02), mug body 137 (1.03) / 138
    /// (0.88) / 135 (0.64) / 137 (0.35) / 122 (0.13) / 63 (0.03). 2 mm sits in the middle of
    /// the plateau, clear of the drop below 1.5 mm.
    pub pen_allowance_pads: f64,
    /// Weight of the self-penetration between non-adjacent links' spheres (per metre), for wrap
    /// grasps. 175 rather than 100: a wrap closes all five fingers around the part, and at 100
    /// the valid wraps kept 0.6 mm of exact self-penetration (hammer handle; 0.23 mm on the
    /// bottle body). On 96 candidates each (`cargo run -p dexgrasp-synth --example tune --
    /// hammer handle wrap 96 '{"energy":{"w_spen":100}}'`): hammer handle 16 → 17 valid, mean
    /// self-penetration 0.60 → 0.04 mm; bottle body 8 → 7 valid, 0.23 → 0.07 mm (penetration
    /// 1.25 → 0.55 mm). 150 kept 0.32 mm, 200–250 reach 0.00 mm with 14–15 valid.
    pub w_spen: f64,
    /// Weight of the self-penetration for pinch grasps (100). Their three fingers stay apart:
    /// the valid hammer-handle pinches have none at 100, and 175 took them from 9 to 6 of 96.
    pub w_spen_pinch: f64,
    /// How far two non-adjacent links' collision spheres may overlap in a wrap before `E_spen`
    /// counts them, metres (each sphere is shrunk by half of it). The spheres bulge 3–4 mm past
    /// the finger pads and sides, so two fingers side by side touch as spheres while their links
    /// are still apart: with no allowance, a wrap round a thin handle stops the little finger
    /// against the ring finger and the thumb against the index knuckle, short of the handle.
    /// 2 mm by default (it was 0). On 96 default candidates each (`cargo run -p dexgrasp-synth
    /// --example tune -- OBJECT PART wrap 96 '{"energy":{"spen_allowance":0}}'`), 0 → 2 mm with
    /// the tilted shaft start (`init.shaft_tilt`): the quick check (every fingertip within 5 mm)
    /// hammer handle 0 → 58, bottle body 87 → 91, mug body 48 → 60, pan handle 0 → 9; valid
    /// 31 → 54, 86 → 90, 57 → 63, 1 → 1. The valid grasps' exact self-penetration rises from
    /// 0.00 to 0.57 mm on the hammer handle (0.94 mm on the pan handle, 0.03 and 0.00 mm on the
    /// bodies), inside the validator's 3 mm; over the four rows' valid wraps the mean is 0.17
    /// mm, within the pipeline's 0.2 mm goal (`w_spen` 600 brings the hammer handle's to 0.20
    /// mm, but no candidate passes the quick check then). With a 0.2 rad tilt, 1.5 mm kept
    /// 0.51 mm on the hammer handle with the same quick check as 2 mm (62 against 61) but 3
    /// pan-handle wraps passed it against 13; 2.5 mm kept 0.82 mm and no more grasps. Without
    /// the tilt, 2 mm alone took the hammer handle's quick check from 1 to 22.
    pub spen_allowance: f64,
    /// `spen_allowance` for pinches, metres (0). A pinch's three fingers stay apart and the
    /// ring and little fingers are curled away: at 2 mm the hammer-handle pinches passed the
    /// quick check 62 times against 64 at 0 and the bottle-body pinches kept 63 valid of 96
    /// against 68.
    pub spen_allowance_pinch: f64,
    /// Weight of the contact-direction term (dimensionless).
    pub w_dir: f64,
    /// Weight of the palm term inside `E_dis` for wrap grasps. 10 rather than 1: see
    /// `palm_distance`.
    pub w_palm: f64,
    /// Weight of the palm term for pinch grasps (the paper's 1). A pinch holds the part between
    /// the thumb and two fingertips in front of the palm; pressing the palm onto the part as well
    /// keeps those fingertips off it. Measured on 96 default hammer-handle pinches, validated
    /// (`cargo run --release -p dexgrasp-synth --example tune -- hammer handle pinch 96
    /// '{"energy":{"w_palm_pinch":10}}'`): 10 → 1 took the valid grasps from 1 to 8; on the
    /// bottle body and the pan and mug handles neither keeps any.
    pub w_palm_pinch: f64,
    /// Target palm distance from the object `d₀` in `E_dis`, metres. The paper's 1 cm is not
    /// used: the force-closure QP counts the palm points as contacts however far they are, and
    /// in the validator's simulation a palm 1 cm off lets the squeeze push the object into it
    /// and the grasp fails. Measured on 32 default candidates each, validated
    /// (`cargo run --release -p dexgrasp-synth --example tune -- OBJECT PART STYLE 32`), d₀ =
    /// 1 cm with w_palm 1 → 2 mm with w_palm 10: hammer handle wrap 1 → 5 valid, bottle body wrap
    /// 0 → 3, mug body wrap 0 → 1, bottle body pinch 0 → 1, hammer handle pinch 2 → 1.
    pub palm_distance: f64,
    /// Barrier threshold `d_thr`: samples of other parts farther than this from a fingertip
    /// cost nothing, metres.
    pub barrier_threshold: f64,
    /// Weight of the part barrier on every collision sphere's centre (`E_bar_links`, m², the
    /// same `b(d, d_thr)` summed over the other parts' samples within `d_thr` of each centre).
    /// An extension of the paper, whose barrier acts on the fingertips only: on a small part
    /// next to a big one (a mug's handle) nothing then keeps the knuckles and the palm off the
    /// big part, and the candidates touch it. Off (0) by default: on the example mug's handle,
    /// 32 candidates, 10 000 halves the part-alignment rejections (wrap 31 → 22, pinch 31 → 15)
    /// but no candidate passes yet (the fingertips stay 5–8 cm from so small a part), while
    /// synthesis slows from 70 to 32 candidates/s; on the hammer's handle 1 000 changes nothing
    /// (5 of 32 valid either way) (`cargo run --release -p dexgrasp-synth --example tune --
    /// mug handle pinch 32 '{"energy":{"w_bar_links":10000}}'`).
    ///
    /// Over all 24 example rows (the `tune` example, 96 candidates each, validated), 0 / 50 /
    /// 200 / 1 000 pass the quick check 700 / 735 / 771 / 785 times and keep 425 / 427 / 425 /
    /// 426 valid: the quick check gains on the pot's lid pinches (2 → 24 at 200) and the mug
    /// handle's (6 → 26 at 1 000), while the hammer head's valid pinches fall (19 → 7 at 200).
    /// The sphere centres query the barrier through neighbour lists kept between evaluations,
    /// as the fingertips do; with them four mug-handle wraps at 200 cost 805 M instructions of
    /// evaluation (434 M with the term off, 1 493 M with grid queries; callgrind, as in
    /// `benches/energy.rs`, on the `tune` example's mug).
    pub w_bar_links: f64,
    /// `τ_FC`: the QP force residual is used only below this (same units as `E_fc`). The default
    /// (10, above any residual of at most 7 unit contacts with lever arms under a metre) with
    /// `τ_f = 0` always takes the QP branch: the plain DFC `‖Σ aᵢ‖` with unit forces on all of
    /// a wrap's 7 contacts (palm included) cannot vanish for a hand around a handle, and its
    /// gradient pulls the fingers apart. On the example handles the QP branch takes the quick
    /// quality from 6/64 to 32/64 (`cargo run --release -p dexgrasp-synth --example tune`).
    pub tau_fc: f64,
    /// `τ_f`: ... and only when every force magnitude is at least this (forces are scaled so the
    /// largest is 1).
    pub tau_f: f64,
    /// Measure the fingertips' `E_dis` to the target part's surface (a distance grid of that
    /// part, [`dexgrasp_mesh::PreparedObject::part_distance_grid`], built once per object) rather
    /// than to the whole object. An extension of the paper, whose `E_dis` measures to the
    /// object: there a fingertip is drawn to whichever part is nearest, and on the hammer the
    /// hands drifted along the handle onto the head (part alignment rejected 123 of 288 handle
    /// wraps). On 288 default candidates each (`cargo run -p dexgrasp-synth --example tune --
    /// OBJECT PART STYLE 288 '{"energy":{"tips_to_part":false}}'`), off → on: hammer handle wrap
    /// 33 → 58 valid (11.5 → 20.1 %; part-alignment rejections 123 → 73; mean pen 1.38 → 1.48
    /// mm), bottle body wrap 15 → 15 (mean pen 0.55 → 0.80 mm over the 15). The exact
    /// closest-point query per fingertip instead of the grid kept 53 and 17 valid but made an
    /// energy evaluation 28 % slower; a target clearance of 0.5 or 1 mm off the part changed
    /// neither yield nor penetration beyond noise.
    pub tips_to_part: bool,
    /// Re-solve the force QP every this many iterations and hold the forces fixed in between
    /// (BODex re-solves every 5); 1 re-solves every iteration, the default. On the seven rows of
    /// `docs/validation.md`'s table, 96 candidates each (`cargo run -p dexgrasp-synth --example
    /// tune -- OBJECT PART STYLE 96 '{"energy":{"fc_resolve_every":K}}'`), every 1 / 2 / 5
    /// iterations passed the quick check 387 / 355 / 353 times and kept 326 / 329 / 302 valid;
    /// the solves are a tenth of an evaluation's instructions (`benches/energy.rs`), so the
    /// sparser schedules save only 3–6 % of the synthesis time.
    pub fc_resolve_every: u32,
}

impl EnergyConfig {
    /// The weights a grasp of `style` is optimised with: pinches take `w_palm_pinch` as their
    /// palm weight, `w_spen_pinch` as their self-penetration weight, `pen_allowance_pinch` as
    /// their penetration allowance and `spen_allowance_pinch` as their self-penetration
    /// allowance.
    pub fn for_style(&self, style: Style) -> EnergyConfig {
        let mut config = self.clone();
        if style == Style::Pinch {
            config.w_palm = self.w_palm_pinch;
            config.w_spen = self.w_spen_pinch;
            config.pen_allowance = self.pen_allowance_pinch;
            config.spen_allowance = self.spen_allowance_pinch;
        }
        config
    }

    /// The weights an initial pose of `style` placed by `anchor` is optimised with:
    /// [`Self::for_style`], and wraps anchored by their pads take `pen_allowance_pads`.
    pub fn for_start(&self, style: Style, anchor: crate::init::Anchor) -> EnergyConfig {
        let mut config = self.for_style(style);
        if style == Style::Wrap && anchor == crate::init::Anchor::Pads {
            config.pen_allowance = self.pen_allowance_pads;
        }
        config
    }
}

impl Default for EnergyConfig {
    fn default() -> Self {
        Self {
            w_fc: 10.0,
            w_bar: 500.0,
            w_dis: 100.0,
            w_reg: 1.0,
            w_limit: 10.0,
            w_pen: 300.0,
            pen_allowance: 0.002,
            pen_allowance_pinch: 0.001,
            pen_allowance_pads: 0.002,
            w_spen: 175.0,
            w_spen_pinch: 100.0,
            spen_allowance: 0.002,
            spen_allowance_pinch: 0.0,
            w_dir: 0.2,
            w_palm: 10.0,
            w_palm_pinch: 1.0,
            palm_distance: 0.002,
            barrier_threshold: 0.02,
            w_bar_links: 0.0,
            tau_fc: 10.0,
            tau_f: 0.0,
            fc_resolve_every: 1,
            tips_to_part: true,
        }
    }
}

/// The optimiser's budget and step sizes (Adam on the palm pose's tangent space and the joints,
/// see [`crate::optim`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OptimConfig {
    /// Fixed iteration budget per initial pose.
    pub iterations: u32,
    /// Initial Adam step of the palm translation, metres.
    pub lr_translation: f64,
    /// Initial Adam step of the palm rotation increment, radians.
    pub lr_rotation: f64,
    /// Initial Adam step of each joint, radians.
    pub lr_joints: f64,
    /// The step sizes decay exponentially to this fraction of their initial value at the last
    /// iteration. A slower decay trades valid grasps for the quick check, as more iterations do
    /// (`crate::optim`): over all 24 rows of `dexgrasp bench --all` (96 candidates each,
    /// `--config` with `{"optim":{"lr_final_fraction":F}}`), 0.1 / 0.3 / 1.0 pass the quick check
    /// 709 / 768 / 780 times and keep 423 / 393 / 341 valid (bottle body wraps 90 / 69 / 23; pot
    /// body pinches pass the quick check 34 / 62 / 80 times, with no valid one at any decay).
    pub lr_final_fraction: f64,
    /// Adam first-moment decay.
    pub beta1: f64,
    /// Adam second-moment decay.
    pub beta2: f64,
    /// Early stop: stop when the best energy improved by less than this (relative) over the last
    /// `early_stop_window` iterations. 0 disables early stopping.
    pub early_stop_tol: f64,
    /// Window of the early-stop test, iterations.
    pub early_stop_window: u32,
}

impl Default for OptimConfig {
    fn default() -> Self {
        Self {
            iterations: 700,
            lr_translation: 0.002,
            lr_rotation: 0.02,
            lr_joints: 0.04,
            lr_final_fraction: 0.1,
            beta1: 0.9,
            beta2: 0.99,
            early_stop_tol: 0.0,
            early_stop_window: 20,
        }
    }
}

/// Part-aware initial poses (DexVLG appendix, "Aligning initial palm poses with part geometry").
/// The paper leaves these distances and ranges open; these are our choices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitConfig {
    /// Minimum |cos| between a sample's normal and the principal direction for a lid-like grasp point.
    pub align_cos: f64,
    /// Maximum |cos| between a sample's normal and the principal direction for the other categories.
    pub perpendicular_cos: f64,
    /// Distance of the palm contact point from the grasp point along its normal, metres: drawn
    /// uniformly from `[retreat_min, retreat_max]`.
    pub retreat_min: f64,
    /// Upper end of the retreat range, metres.
    pub retreat_max: f64,
    /// Sideways jitter of the palm in the tangent plane, uniform in `±sideways_jitter`, metres.
    pub sideways_jitter: f64,
    /// Rotation jitter about each palm axis, uniform in `±rotation_jitter`, radians.
    pub rotation_jitter: f64,
    /// Joint jitter around the style's canonical configuration, uniform in `±joint_jitter`, radians.
    pub joint_jitter: f64,
    /// Number of uniform rotations about the principal direction for lid-like parts (the paper's 24).
    pub lid_rotations: u32,
    /// Furthest the palm backs out along the grasp point's normal, metres, so that the initial
    /// pose starts clear of the object: in steps of `backoff_step` until no collision sphere
    /// reaches deeper than `energy.pen_allowance` (the depth `E_pen` starts to count). An
    /// addition to the paper's construction: next to a big host part (a mug's handle) the
    /// canonical hand at a 1.5–3 cm retreat starts 12–17 mm inside the body, where `E_pen`'s
    /// gradient can push it through a thin wall instead of out. 10 cm by default; measured on 96
    /// default candidates each, validated (`cargo run --release -p dexgrasp-synth --example tune
    /// -- OBJECT PART STYLE 96 '{"init":{"backoff_max":0}}'`), off → on: hammer handle wrap 11 →
    /// 18 valid (quick quality 8 → 16), bottle body wrap 5 → 8 (20 → 33), hammer handle pinch
    /// 2 → 1 (7 → 12), bottle body pinch 1 → 0 (17 → 11), pan handle wrap 0 → 0 (9 → 11).
    /// 0 turns it off.
    pub backoff_max: f64,
    /// Step of the back-off, metres.
    pub backoff_step: f64,
    /// Joint values (radians, by joint name) that replace the style's canonical configuration
    /// for this run; joints not named keep the hand's canonical value. Unknown names and values
    /// outside a joint's limits are refused.
    pub joints: std::collections::BTreeMap<String, f64>,
    /// Parts at least this wide (metres) along the grasp point's normal (the width of the part's
    /// box) start with the canonical fingertip pads' centroid on the grasp point; thinner parts
    /// with the palm retreated in front of it ([`crate::init::Anchor`]). An addition to the
    /// paper, whose palm placement starts the canonical thumb behind or against a thick part. On
    /// 96 default candidates each (`cargo run -p dexgrasp-synth --example tune -- OBJECT PART
    /// STYLE 96 '{"init":{"pad_thickness":10.0}}'` for the palm), palm → pads: bottle body wrap
    /// 6 → 42 valid, pinch 0 → 23, mug body wrap 0 → 8; quick quality 34 → 63, 9 → 96, 3 → 18.
    /// On thin handles the pads start the fingertips at the part with the palm far off it
    /// (with a 2 mm pinch allowance: hammer handle wrap 20 → 9 valid, pinch 11 → 0; pan handle
    /// wrap and mug handle pinch 0 either way). 4 cm lies between the widths measured on the
    /// examples: the hammer handle 22–30 mm, the pan handle 12–25, the bottle body ≥ 78, the mug
    /// body ≥ 104 (the mug handle's box, 34–91 mm, takes the pads; it keeps no pinch either
    /// way). 0 puts the pads on every grasp point, a width larger than any part (10 m) the palm.
    pub pad_thickness: f64,
    /// Grasp points must face away from the object's other parts: a grasp point's outward normal
    /// may make a cosine of at most this with the direction from the part's box centre to each
    /// other part's centroid (of its surface samples), both taken perpendicular to the part's
    /// principal direction; parts less than 1 cm off the part's axis (a bottle's neck and cap,
    /// a hammer's head at the end of its handle) do not count. An addition to the paper: on a
    /// mug's body a palm on the handle's side, or fingers wrapping round onto it, touch the
    /// handle. 0 keeps the half of the body facing away; 1 or more turns the rule off. When no
    /// grasp point passes, all are kept. On 288 default candidates
    /// (`cargo run -p dexgrasp-synth --example tune -- mug body wrap 288
    /// '{"init":{"away_from_other_parts_cos":1.0}}'` for off), off → 0: valid 16 → 35 (5.6 → 12.2
    /// %), mean penetration of the valid 0.94 → 0.60 mm, quick quality 47 → 112, grasps touching
    /// the handle 157 → 20; −0.25 kept 34. The other rows of `docs/validation.md`'s table do
    /// not change beyond the pan handle's and mug handle's (still no valid grasp either way).
    pub away_from_other_parts_cos: f64,
    /// Grasp points must lie at least this far (metres) from every other part's surface
    /// (exact distance to each part's triangles), so that the hand placed on one does not start
    /// over another part: the palm is 8–9 cm wide, and on the hammer the wraps whose palm ended
    /// at the head's end of the handle (103–170 mm along it; the valid ones −108 to 79 mm)
    /// touched the head (31 of 96) and were rejected for part alignment. 3 cm; 0 turns the rule
    /// off; when no grasp point passes (a part lying against another everywhere), the rule is
    /// dropped. An addition to the paper. On 288 default candidates (`cargo run -p
    /// dexgrasp-synth --example tune -- OBJECT PART wrap 288
    /// '{"init":{"other_part_clearance":0}}'` for off), off → 3 cm: hammer handle wrap 94 → 112
    /// valid (part-alignment rejections 73 → 17), mug body wrap 134 → 137 (mean penetration
    /// 0.81 → 1.03 mm). On 96: off kept 32 hammer wraps, 2 cm 44, 3 cm 47, 4 cm 30, 5 cm 42;
    /// hammer handle pinches 9 off, 15, 13 and 14 at 2, 3 and 4 cm; the bottle's rows do not
    /// change (`docs/validation.md`, "Current results").
    pub other_part_clearance: f64,
    /// How far a wrap's palm turns about its front normal from the paper's shaft-like
    /// placement, radians: the shaft then runs across the palm from the heel of its little-finger
    /// side towards the index knuckle, as in a human power grip, instead of along the palm's
    /// thumb–little axis. Shaft-like parts only (every category's other placements are
    /// unchanged). 0.3 rad (17°) by default, an addition to the paper, whose "purlicue along the
    /// principal direction" leaves the angle open (the thumb–index web itself runs obliquely
    /// across a hand). Along the thumb–little axis a wrap round a thin handle leaves the thumb
    /// beyond the handle's far side: on 96 hammer-handle wraps 28 thumb tips ended within 5 mm
    /// of the handle, 69 with the tilt. On 96 default candidates each (`cargo run -p
    /// dexgrasp-synth --example tune -- OBJECT PART wrap 96 '{"init":{"shaft_tilt":0}}'`),
    /// 0 → 0.3 rad with the 2 mm self-penetration allowance (`energy.spen_allowance`): the
    /// quick check hammer handle 22 → 58, bottle body 72 → 91, mug body 43 → 60, pan handle
    /// 8 → 9; valid 47 → 54, 73 → 90, 54 → 63, 2 → 1. 0.1 / 0.2 / 0.25 / 0.4 rad gave 187 /
    /// 216 / 206 / 212 quick and 200 / 210 / 197 / 202 valid over those four rows, against 218
    /// and 208 at 0.3; turned the other way (−0.3 rad) the little fingertip is left off
    /// instead of the thumb (hammer handle: 5 of 48 thumb tips within 5 mm, 37 little tips).
    pub shaft_tilt: f64,
    /// `shaft_tilt` for pinches, radians (0). A pinch holds the shaft between the thumb and two
    /// fingertips in front of the palm; tilted by 0.2 rad, 42 hammer-handle pinches of 96 passed
    /// the quick check against 64, with 51 valid against 45, and the bottle-body pinches kept
    /// 61 valid against 68. Turned the other way (−0.2 rad) more pass the quick check (hammer
    /// handle 83, pan handle 76 against 62) but fewer hold (hammer handle 37 valid, bottle body
    /// 52; −0.4 rad: 26 and 35).
    pub shaft_tilt_pinch: f64,
}

impl InitConfig {
    /// The initial-pose settings for grasps of `style`: pinches take `shaft_tilt_pinch` as
    /// their shaft tilt.
    pub fn for_style(&self, style: Style) -> InitConfig {
        let mut config = self.clone();
        if style == Style::Pinch {
            config.shaft_tilt = self.shaft_tilt_pinch;
        }
        config
    }

    /// The joint overrides of [`InitConfig::joints`] as `(joint index, radians)` of `hand`:
    /// refused when a name is not one of the hand's joints or a value lies outside its limits.
    pub fn joint_overrides(
        &self,
        hand: &dexgrasp_hand::HandModel,
    ) -> Result<Vec<(usize, f64)>, SynthError> {
        let mut overrides = Vec::with_capacity(self.joints.len());
        for (name, &value) in &self.joints {
            let joint = hand.joint_index(name).ok_or_else(|| {
                SynthError::InvalidConfig(format!(
                    "init.joints names {name:?}, not a joint of {} (joints: {})",
                    hand.name(),
                    hand.joint_names().join(", ")
                ))
            })?;
            let (lo, hi) = hand.joint_limits()[joint];
            if !(value >= lo && value <= hi) {
                return Err(SynthError::InvalidConfig(format!(
                    "init.joints.{name} = {value:?} lies outside the joint's limits [{lo}, {hi}]"
                )));
            }
            overrides.push((joint, value));
        }
        Ok(overrides)
    }
}

impl Default for InitConfig {
    fn default() -> Self {
        Self {
            align_cos: 0.9,
            perpendicular_cos: 0.3,
            retreat_min: 0.015,
            retreat_max: 0.03,
            sideways_jitter: 0.01,
            rotation_jitter: 0.1,
            joint_jitter: 0.1,
            lid_rotations: 24,
            backoff_max: 0.1,
            backoff_step: 0.002,
            joints: std::collections::BTreeMap::new(),
            pad_thickness: 0.04,
            away_from_other_parts_cos: 0.0,
            other_part_clearance: 0.03,
            shaft_tilt: 0.3,
            shaft_tilt_pinch: 0.0,
        }
    }
}

/// Everything that shapes a synthesis run besides the object, part, style, indices and seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct SynthConfig {
    /// Energy weights and thresholds.
    pub energy: EnergyConfig,
    /// Optimiser budget and steps.
    pub optim: OptimConfig,
    /// Initial-pose distances and jitter.
    pub init: InitConfig,
}

/// Default number of initial poses per part per style (the paper's 5000).
pub const DEFAULT_INITS: u64 = 5000;

/// Most back-off steps of one initial pose (`init.backoff_max / init.backoff_step`).
pub const MAX_BACKOFF_STEPS: f64 = 1000.0;

/// Most optimiser iterations per candidate a configuration may ask for (`optim.iterations`).
pub const MAX_ITERATIONS: u32 = 100_000;

/// Largest distance, metres, by which a configuration may place or draw the hand
/// (`init.retreat_max`, `init.sideways_jitter`, `init.backoff_max`, `energy.palm_distance`).
pub const MAX_PLACEMENT: f64 = 1.0;

impl SynthConfig {
    /// A stable hash of the configuration: SHA-256 of its canonical JSON (fields in declaration
    /// order, shortest round-trip floats), first 16 hex digits.
    pub fn config_hash(&self) -> String {
        // Serialising a plain struct of numbers cannot fail.
        let json = serde_json::to_vec(self).unwrap_or_default();
        let digest = Sha256::digest(&json);
        hex::encode(&digest[..8])
    }

    /// Checks every value is in its valid range (lengths in metres: the distances that place
    /// the hand at most [`MAX_PLACEMENT`]).
    pub fn validate(&self) -> Result<(), SynthError> {
        let e = &self.energy;
        let o = &self.optim;
        let i = &self.init;
        let nonneg = [
            ("energy.w_fc", e.w_fc),
            ("energy.w_bar", e.w_bar),
            ("energy.w_bar_links", e.w_bar_links),
            ("energy.w_dis", e.w_dis),
            ("energy.w_reg", e.w_reg),
            ("energy.w_limit", e.w_limit),
            ("energy.w_pen", e.w_pen),
            ("energy.pen_allowance", e.pen_allowance),
            ("energy.pen_allowance_pinch", e.pen_allowance_pinch),
            ("energy.pen_allowance_pads", e.pen_allowance_pads),
            ("energy.w_spen", e.w_spen),
            ("energy.w_spen_pinch", e.w_spen_pinch),
            ("energy.spen_allowance", e.spen_allowance),
            ("energy.spen_allowance_pinch", e.spen_allowance_pinch),
            ("energy.w_dir", e.w_dir),
            ("energy.w_palm", e.w_palm),
            ("energy.w_palm_pinch", e.w_palm_pinch),
            ("energy.palm_distance", e.palm_distance),
            ("energy.tau_fc", e.tau_fc),
            ("energy.tau_f", e.tau_f),
            ("optim.lr_translation", o.lr_translation),
            ("optim.lr_rotation", o.lr_rotation),
            ("optim.lr_joints", o.lr_joints),
            ("optim.early_stop_tol", o.early_stop_tol),
            ("init.retreat_min", i.retreat_min),
            ("init.sideways_jitter", i.sideways_jitter),
            ("init.rotation_jitter", i.rotation_jitter),
            ("init.joint_jitter", i.joint_jitter),
            ("init.backoff_max", i.backoff_max),
            ("init.pad_thickness", i.pad_thickness),
        ];
        for (name, value) in nonneg {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SynthError::InvalidConfig(format!(
                    "{name} = {value:?} must be finite and ≥ 0"
                )));
            }
        }
        let unit = [
            ("optim.beta1", o.beta1),
            ("optim.beta2", o.beta2),
            ("init.align_cos", i.align_cos),
            ("init.perpendicular_cos", i.perpendicular_cos),
        ];
        for (name, value) in unit {
            if !(0.0..1.0).contains(&value) {
                return Err(SynthError::InvalidConfig(format!(
                    "{name} = {value:?} must lie in [0, 1)"
                )));
            }
        }
        if i.away_from_other_parts_cos.is_nan() || i.away_from_other_parts_cos < -1.0 {
            return Err(SynthError::InvalidConfig(format!(
                "init.away_from_other_parts_cos = {:?} must be ≥ −1 (1 or more turns the rule off)",
                i.away_from_other_parts_cos
            )));
        }
        for (name, value) in
            [("init.shaft_tilt", i.shaft_tilt), ("init.shaft_tilt_pinch", i.shaft_tilt_pinch)]
        {
            if !(value.is_finite() && value.abs() <= std::f64::consts::FRAC_PI_2) {
                return Err(SynthError::InvalidConfig(format!(
                    "{name} = {value:?} rad must lie in [−π/2, π/2] (a quarter turn either way)"
                )));
            }
        }
        if !(i.other_part_clearance.is_finite() && i.other_part_clearance >= 0.0) {
            return Err(SynthError::InvalidConfig(format!(
                "init.other_part_clearance = {:?} must be a finite distance ≥ 0 (0 turns it off)",
                i.other_part_clearance
            )));
        }
        if !(e.barrier_threshold.is_finite() && e.barrier_threshold > 0.0) {
            return Err(SynthError::InvalidConfig(format!(
                "energy.barrier_threshold = {:?} must be > 0",
                e.barrier_threshold
            )));
        }
        if !(o.lr_final_fraction > 0.0 && o.lr_final_fraction <= 1.0) {
            return Err(SynthError::InvalidConfig(format!(
                "optim.lr_final_fraction = {:?} must lie in (0, 1]",
                o.lr_final_fraction
            )));
        }
        if e.fc_resolve_every == 0 || o.early_stop_window == 0 || i.lid_rotations == 0 {
            return Err(SynthError::InvalidConfig(
                "energy.fc_resolve_every, optim.early_stop_window and init.lid_rotations must be ≥ 1".into(),
            ));
        }
        if !(i.backoff_step.is_finite() && i.backoff_step > 0.0)
            || i.backoff_max / i.backoff_step > MAX_BACKOFF_STEPS
        {
            return Err(SynthError::InvalidConfig(format!(
                "init.backoff_step = {:?} must be > 0 and at most {MAX_BACKOFF_STEPS} steps of it \
                 fit in init.backoff_max = {:?}",
                i.backoff_step, i.backoff_max
            )));
        }
        if !(i.retreat_max.is_finite() && i.retreat_max >= i.retreat_min) {
            return Err(SynthError::InvalidConfig(format!(
                "init.retreat_max = {:?} must be ≥ init.retreat_min = {:?}",
                i.retreat_max, i.retreat_min
            )));
        }
        if o.iterations > MAX_ITERATIONS {
            return Err(SynthError::InvalidConfig(format!(
                "optim.iterations = {:?} must be at most {MAX_ITERATIONS} (the default is 700; one \
                 candidate at the bound takes a few seconds)",
                o.iterations
            )));
        }
        // Distances the hand is placed or drawn by: at the hand's scale. Far beyond it the
        // candidates start (or aim to end) nowhere near the object.
        let placements = [
            ("init.retreat_max", i.retreat_max),
            ("init.sideways_jitter", i.sideways_jitter),
            ("init.backoff_max", i.backoff_max),
            ("energy.palm_distance", e.palm_distance),
        ];
        for (name, value) in placements {
            if value > MAX_PLACEMENT {
                return Err(SynthError::InvalidConfig(format!(
                    "{name} = {value:?} m must be at most {MAX_PLACEMENT} m (a distance at the \
                     hand's scale; the normalised object fits within 0.5 m)"
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_is_stable_across_serde_round_trips_and_changes_with_values() {
        let config = SynthConfig::default();
        let json = serde_json::to_string(&config).unwrap();
        let back: SynthConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(config.config_hash(), back.config_hash());
        assert_eq!(config.config_hash().len(), 16);
        let mut other = config.clone();
        other.energy.w_fc = 2.0;
        assert_ne!(config.config_hash(), other.config_hash());
    }

    #[test]
    fn partial_config_fills_defaults_and_unknown_fields_are_rejected() {
        let partial: SynthConfig = serde_json::from_str(r#"{"optim":{"iterations":7}}"#).unwrap();
        assert_eq!(partial.optim.iterations, 7);
        assert_eq!(partial.energy, EnergyConfig::default());
        assert!(serde_json::from_str::<SynthConfig>(r#"{"optim":{"iters":7}}"#).is_err());
    }

    #[test]
    fn pinches_take_their_own_palm_and_spen_weights_and_allowance_and_nothing_else_changes() {
        let config = EnergyConfig {
            w_palm: 7.0,
            w_palm_pinch: 0.5,
            w_spen: 170.0,
            w_spen_pinch: 90.0,
            pen_allowance: 0.003,
            pen_allowance_pinch: 0.0005,
            spen_allowance: 0.0025,
            spen_allowance_pinch: 0.0001,
            ..EnergyConfig::default()
        };
        assert_eq!(config.for_style(Style::Wrap), config);
        let pinch = config.for_style(Style::Pinch);
        assert_eq!(
            (pinch.w_palm, pinch.w_spen, pinch.pen_allowance, pinch.spen_allowance),
            (0.5, 90.0, 0.0005, 0.0001)
        );
        assert_eq!(
            EnergyConfig {
                w_palm: 7.0,
                w_spen: 170.0,
                pen_allowance: 0.003,
                spen_allowance: 0.0025,
                ..pinch
            },
            config
        );
    }

    #[test]
    fn pinches_take_their_own_shaft_tilt_and_nothing_else_changes() {
        let config =
            InitConfig { shaft_tilt: 0.25, shaft_tilt_pinch: -0.1, ..InitConfig::default() };
        assert_eq!(config.for_style(Style::Wrap), config);
        let pinch = config.for_style(Style::Pinch);
        assert_eq!(pinch.shaft_tilt, -0.1);
        assert_eq!(InitConfig { shaft_tilt: 0.25, ..pinch }, config);
    }

    #[test]
    fn wraps_anchored_by_their_pads_take_the_pads_allowance_and_nothing_else_changes() {
        use crate::init::Anchor;
        let config = EnergyConfig { pen_allowance_pads: 0.004, ..EnergyConfig::default() };
        assert_eq!(config.for_start(Style::Wrap, Anchor::Palm), config.for_style(Style::Wrap));
        assert_eq!(config.for_start(Style::Pinch, Anchor::Pads), config.for_style(Style::Pinch));
        assert_eq!(config.for_start(Style::Pinch, Anchor::Palm), config.for_style(Style::Pinch));
        let pads = config.for_start(Style::Wrap, Anchor::Pads);
        assert_eq!(pads.pen_allowance, 0.004);
        assert_eq!(EnergyConfig { pen_allowance: config.pen_allowance, ..pads }, config);
    }

    #[test]
    fn defaults_validate_and_bad_values_are_rejected() {
        assert!(SynthConfig::default().validate().is_ok());
        let mut bad = SynthConfig::default();
        bad.energy.w_pen = -1.0;
        assert!(matches!(bad.validate(), Err(SynthError::InvalidConfig(_))));
        let mut bad = SynthConfig::default();
        bad.init.retreat_max = 0.0;
        assert!(bad.validate().is_err());
        let mut bad = SynthConfig::default();
        bad.energy.fc_resolve_every = 0;
        assert!(bad.validate().is_err());
        for tilt in [f64::NAN, 1.6, -1.6, f64::INFINITY] {
            let mut bad = SynthConfig::default();
            bad.init.shaft_tilt = tilt;
            assert!(bad.validate().is_err(), "shaft_tilt {tilt}");
            let mut bad = SynthConfig::default();
            bad.init.shaft_tilt_pinch = tilt;
            assert!(bad.validate().is_err(), "shaft_tilt_pinch {tilt}");
        }
        for cos in [f64::NAN, -1.5] {
            let mut bad = SynthConfig::default();
            bad.init.away_from_other_parts_cos = cos;
            assert!(bad.validate().is_err(), "away_from_other_parts_cos {cos}");
        }
        let mut off = SynthConfig::default();
        off.init.away_from_other_parts_cos = 1.0;
        assert!(off.validate().is_ok());
        for clearance in [f64::NAN, -0.01, f64::INFINITY] {
            let mut bad = SynthConfig::default();
            bad.init.other_part_clearance = clearance;
            assert!(bad.validate().is_err(), "other_part_clearance {clearance}");
        }
        off.init.other_part_clearance = 0.0;
        assert!(off.validate().is_ok());
        // A back-off of zero-length steps, or of more steps than the cap, would never end.
        for (max, step) in [(0.1, 0.0), (0.1, f64::NAN), (1e9, 1e-9), (f64::INFINITY, 0.002)] {
            let mut bad = SynthConfig::default();
            bad.init.backoff_max = max;
            bad.init.backoff_step = step;
            assert!(bad.validate().is_err(), "backoff {max} in steps of {step}");
        }
        let mut off = SynthConfig::default();
        off.init.backoff_max = 0.0;
        assert!(off.validate().is_ok());
        let mut long = SynthConfig::default();
        long.optim.iterations = MAX_ITERATIONS;
        assert!(long.validate().is_ok());
        long.optim.iterations = u32::MAX;
        assert!(long.validate().expect_err("4e9 iterations").to_string().contains("at most"));
        // Distances that would place the hand kilometres (or 10^300 m) from the object.
        type Field = fn(&mut SynthConfig) -> &mut f64;
        let fields: [(&str, Field); 4] = [
            ("retreat_max", |c| &mut c.init.retreat_max),
            ("sideways_jitter", |c| &mut c.init.sideways_jitter),
            ("backoff_max", |c| &mut c.init.backoff_max),
            ("palm_distance", |c| &mut c.energy.palm_distance),
        ];
        for (name, field) in fields {
            let mut at_most = SynthConfig::default();
            *field(&mut at_most) = MAX_PLACEMENT;
            assert!(at_most.validate().is_ok(), "{name} at the bound");
            for value in [1.5, 1e300] {
                let mut bad = SynthConfig::default();
                *field(&mut bad) = value;
                let err = bad.validate().expect_err(name).to_string();
                assert!(err.contains(name) && err.contains("at most"), "{err}");
            }
        }
    }
}
