//! The total grasp energy of one hand pose against one object part, with its analytic gradient
//! (DexVLG paper §4.3 and appendix A):
//!
//! `E = w_fc·E_fc + w_bar·E_bar + w_bar_links·E_bar_links + w_dis·E_dis + w_reg·(w_limit·E_limit + w_pen·E_pen + w_spen·E_spen + w_dir·E_dir)`.
//!
//! **Contacts.** Each of the style's contact candidates `xᵢ` (hand crate) is paired with the
//! object's surface through the signed-distance field: its distance `d(xᵢ)` and the inward
//! normal `cᵢ = −∇d(xᵢ)/‖∇d(xᵢ)‖`, the direction a finger at the nearest surface point
//! pushes. `cᵢ` moves with `xᵢ` through the field's curvature; that dependence is part of the
//! gradient via [`ObjectField::normal_jacobian`] (exact for analytic fields, central differences
//! of the interpolated gradient over half a grid cell for the SDF grid). The digit
//! candidates are the "fingertips" of `E_dis` and `E_bar`; the palm candidates carry the palm
//! term of `E_dis`. With a [`TargetDistance`] ([`GraspProblem::with_tip_target`]) the
//! fingertips' `E_dis` measures to the target part's surface instead of the object's; normals,
//! `E_fc` and `E_pen` keep the whole object's field.
//!
//! **Gradient.** Every term's gradient with respect to world points (contacts, sphere centres)
//! and link-fixed directions (front normals) is pulled back to the parameters
//! `[t (3), ω (3), q (n)]` without forming Jacobians: per link, the point gradients `g` are
//! summed into a force `F = Σ g` and a moment `M = Σ p × g` (plus `N × g_N` for a direction
//! `N`), then `∂E/∂t = ΣF`, `∂E/∂ω = ΣM − t × ΣF` and `∂E/∂qⱼ = aⱼ · Σ_{links below j} (M − oⱼ × F)`,
//! with `aⱼ`, `oⱼ` joint `j`'s world axis and anchor — the transpose of the hand crate's
//! geometric point Jacobian (`∂p/∂ω = −[p − t]×`, `∂p/∂qⱼ = aⱼ × (p − oⱼ)`) applied to all
//! points at once.

use std::borrow::Cow;

use dexgrasp_hand::{CollisionSphere, ContactCandidate, Finger, HandModel, HandPose, Kinematics};
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::EnergyConfig;
use crate::energy::barrier::{BarrierField, NeighbourList};
use crate::energy::direction::direction_energy;
use crate::energy::distance::{distance_energy, DistanceSample};
use crate::energy::fc::{fc_energy, fc_forces_warm};
use crate::energy::fc_qp::{ForceSolution, WarmStart, MAX_CONTACTS};
use crate::energy::limit::limit_energy;
use crate::energy::penetration::penetration_energy;
use crate::energy::self_penetration::self_penetration_energy;
use crate::optim::{Objective, PoseState};
use crate::SynthError;

/// A signed-distance field of the object: metres, positive outside.
pub trait ObjectField: Sync {
    /// Signed distance at `p` (m) and its gradient.
    fn distance_with_gradient(&self, p: &Point3<f64>) -> (f64, Vector3<f64>);

    /// `∂n/∂p` of the unit outward normal `n = ∇d/‖∇d‖` at `p` (per metre). The default takes
    /// central differences of `n` with step [`ObjectField::normal_step`].
    fn normal_jacobian(&self, p: &Point3<f64>) -> Matrix3<f64> {
        let h = self.normal_step();
        let normal = |q: Point3<f64>| {
            self.distance_with_gradient(&q).1.try_normalize(1e-12).unwrap_or_else(Vector3::zeros)
        };
        let mut jacobian = Matrix3::zeros();
        for a in 0..3 {
            let mut offset = Vector3::zeros();
            offset[a] = h;
            let column = (normal(p + offset) - normal(p - offset)) / (2.0 * h);
            jacobian.set_column(a, &column);
        }
        jacobian
    }

    /// Step of the default [`ObjectField::normal_jacobian`], metres.
    fn normal_step(&self) -> f64 {
        1e-4
    }
}

impl ObjectField for dexgrasp_mesh::SdfGrid {
    fn distance_with_gradient(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        self.eval_with_gradient(p)
    }

    /// Half a grid cell: the trilinear gradient is piecewise, so this differences across cells
    /// and gives a smoothed curvature.
    fn normal_step(&self) -> f64 {
        0.5 * self.spacing
    }
}

/// The distance to the surface a style's fingertips are pulled onto in `E_dis` (the target
/// part's), metres, and its gradient.
pub trait TargetDistance: Sync {
    /// Distance at `p` (m; signed or not: `E_dis` takes its absolute value) and its gradient.
    fn distance_with_gradient(&self, p: &Point3<f64>) -> (f64, Vector3<f64>);
}

/// The value of every energy term at one pose (each unweighted), and the weighted total.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EnergyTerms {
    /// The weighted total `E`.
    pub total: f64,
    /// `E_fc` (dimensionless).
    pub fc: f64,
    /// `E_bar` (m²).
    pub bar: f64,
    /// `E_bar_links`, the barrier on the collision spheres' centres (m²).
    pub bar_links: f64,
    /// `E_dis` (m).
    pub dis: f64,
    /// `E_pen` (m).
    pub pen: f64,
    /// `E_spen` (m).
    pub spen: f64,
    /// `E_limit` (rad).
    pub limit: f64,
    /// `E_dir` (dimensionless).
    pub dir: f64,
}

impl EnergyTerms {
    /// `(name, value)` pairs in record order: `total`, then the terms.
    pub fn named(&self) -> [(&'static str, f64); 9] {
        [
            ("total", self.total),
            ("fc", self.fc),
            ("bar", self.bar),
            ("bar_links", self.bar_links),
            ("dis", self.dis),
            ("pen", self.pen),
            ("spen", self.spen),
            ("limit", self.limit),
            ("dir", self.dir),
        ]
    }
}

/// The energy of one style's grasp on one part, with reusable scratch buffers (one per thread).
pub struct GraspProblem<'a, F: ObjectField> {
    hand: &'a HandModel,
    field: &'a F,
    tip_target: Option<&'a dyn TargetDistance>,
    barrier: &'a BarrierField,
    torque_origin: Point3<f64>,
    config: EnergyConfig,
    contacts: Vec<ContactCandidate>,
    is_tip: Vec<bool>,
    // Radii less the penetration allowance, for `E_pen`.
    pen_radii: Vec<f64>,
    // Radii less half the self-penetration allowance, for `E_spen`.
    spen_radii: Vec<f64>,
    kin: Kinematics,
    pose: HandPose,
    forces: ForceSolution,
    // Where the last force QP's box QPs ended: the start of the next (`solve_forces_warm`).
    // Each initial pose is optimised by a problem of its own, so the forces depend only on
    // that pose's own sequence of evaluations.
    fc_warm: WarmStart,
    // The barrier samples near each contact point, and near each collision sphere's centre for
    // `E_bar_links`, kept between evaluations.
    bar_near: Vec<NeighbourList>,
    bar_links_near: Vec<NeighbourList>,
    // Per-link pulled-back force and moment (world frame).
    link_force: Vec<Vector3<f64>>,
    link_moment: Vec<Vector3<f64>>,
    centers: Vec<Point3<f64>>,
    // World position of each link's bound centre (`LinkBound::center_in_link`).
    link_centers: Vec<Point3<f64>>,
    // The last field evaluation at each link's bound centre and at each sphere centre (see
    // `Seen`): consecutive optimiser steps move a sphere by millimetres, so one far from the
    // object needs no new evaluation to be known clear.
    link_seen: Vec<Seen>,
    sphere_seen: Vec<Seen>,
    center_samples: Vec<DistanceSample>,
    // Broad phase (exact, see `LinkBound`): per-link bounds of the spheres, and the
    // self-collision pairs grouped by link pair.
    link_bounds: Vec<Option<LinkBound>>,
    spen_groups: Cow<'a, SelfCollisionGroups>,
    d_centers: Vec<Vector3<f64>>,
    d_spen: Vec<Vector3<f64>>,
    d_bar_links: Vec<Vector3<f64>>,
    // `∂E_limit/∂q`, one entry per joint.
    d_joints: Vec<f64>,
}

impl<'a, F: ObjectField> GraspProblem<'a, F> {
    /// Sets up the energy of `contacts` (a style's contact candidates) against `field`, with
    /// the barrier of the other parts' samples and torques taken about `torque_origin`.
    pub fn new(
        hand: &'a HandModel,
        contacts: &[ContactCandidate],
        field: &'a F,
        barrier: &'a BarrierField,
        torque_origin: Point3<f64>,
        config: &EnergyConfig,
    ) -> Result<Self, SynthError> {
        let groups = Cow::Owned(SelfCollisionGroups::new(hand));
        Self::with_groups(hand, contacts, field, barrier, torque_origin, config, groups)
    }

    /// [`GraspProblem::new`] with the hand's self-collision groups built beforehand: they depend
    /// only on the hand, so a run's problems, one per initial pose, borrow one set. Fails when
    /// `spen_groups` were built for a hand of another sphere set.
    pub fn with_groups(
        hand: &'a HandModel,
        contacts: &[ContactCandidate],
        field: &'a F,
        barrier: &'a BarrierField,
        torque_origin: Point3<f64>,
        config: &EnergyConfig,
        spen_groups: Cow<'a, SelfCollisionGroups>,
    ) -> Result<Self, SynthError> {
        let (spheres, pairs) = (hand.collision_spheres().len(), hand.self_collision_pairs().len());
        if (spen_groups.spheres, spen_groups.pairs) != (spheres, pairs) {
            return Err(SynthError::UnsupportedHand(format!(
                "self-collision groups of {} spheres and {} pairs for a hand of {spheres} and {pairs}",
                spen_groups.spheres, spen_groups.pairs
            )));
        }
        if contacts.is_empty() || contacts.len() > MAX_CONTACTS {
            return Err(SynthError::UnsupportedHand(format!(
                "{} contact candidates; the force QP supports 1 to {MAX_CONTACTS}",
                contacts.len()
            )));
        }
        let spheres = hand.collision_spheres();
        let n_links = hand.links().len();
        Ok(Self {
            hand,
            field,
            tip_target: None,
            barrier,
            torque_origin,
            config: config.clone(),
            contacts: contacts.to_vec(),
            is_tip: contacts.iter().map(|c| c.finger != Finger::Palm).collect(),
            pen_radii: spheres.iter().map(|s| (s.radius - config.pen_allowance).max(0.0)).collect(),
            spen_radii: spheres
                .iter()
                .map(|s| (s.radius - 0.5 * config.spen_allowance).max(0.0))
                .collect(),
            kin: Kinematics::with_sizes(n_links, hand.num_joints()),
            pose: HandPose::new(Isometry3::identity(), vec![0.0; hand.num_joints()]),
            forces: ForceSolution::ones(contacts.len()),
            fc_warm: WarmStart::default(),
            bar_near: vec![NeighbourList::default(); contacts.len()],
            bar_links_near: vec![NeighbourList::default(); spheres.len()],
            link_force: vec![Vector3::zeros(); n_links],
            link_moment: vec![Vector3::zeros(); n_links],
            link_bounds: link_bounds(hand, config.pen_allowance),
            spen_groups,
            centers: vec![Point3::origin(); spheres.len()],
            link_centers: vec![Point3::origin(); n_links],
            link_seen: vec![Seen::NEVER; n_links],
            sphere_seen: vec![Seen::NEVER; spheres.len()],
            center_samples: vec![
                DistanceSample { distance: 0.0, gradient: Vector3::zeros() };
                spheres.len()
            ],
            d_centers: vec![Vector3::zeros(); spheres.len()],
            d_spen: vec![Vector3::zeros(); spheres.len()],
            d_joints: vec![0.0; hand.num_joints()],
            d_bar_links: vec![Vector3::zeros(); spheres.len()],
        })
    }

    /// Measures the fingertips' `E_dis` to `target` (the target part's surface) instead of to
    /// the whole object: a fingertip is then drawn to the part it should grasp, not to a bigger
    /// part beside it (the whole object's field still gives the contact normals and `E_pen`).
    pub fn with_tip_target(mut self, target: &'a dyn TargetDistance) -> Self {
        self.tip_target = Some(target);
        self
    }

    /// The forces `E_fc` currently uses (refreshed by [`GraspProblem::terms`] when asked).
    pub fn forces(&self) -> &ForceSolution {
        &self.forces
    }

    /// Every term at `state`; re-solves the force QP first when `refresh_forces`, and adds the
    /// gradient of the total into `grad` (length `6 + num_joints`) when given.
    pub fn terms(
        &mut self,
        state: &PoseState,
        refresh_forces: bool,
        grad: Option<&mut [f64]>,
    ) -> EnergyTerms {
        let c = self.config.clone();
        self.pose.palm_in_object =
            Isometry3::from_parts(Translation3::from(state.translation), state.rotation);
        self.pose.joints.clone_from(&state.joints);
        self.hand.forward_kinematics_into(&self.pose, &mut self.kin);
        let want_grad = grad.is_some();
        if want_grad {
            self.link_force.iter_mut().for_each(|v| *v = Vector3::zeros());
            self.link_moment.iter_mut().for_each(|v| *v = Vector3::zeros());
        }

        // Contacts: world points, link front normals, distances and inward object normals.
        let n = self.contacts.len();
        let mut points = [Point3::origin(); MAX_CONTACTS];
        let mut link_normals = [Vector3::zeros(); MAX_CONTACTS];
        let mut contact_normals = [Vector3::zeros(); MAX_CONTACTS];
        let mut samples =
            [DistanceSample { distance: 0.0, gradient: Vector3::zeros() }; MAX_CONTACTS];
        for (i, contact) in self.contacts.iter().enumerate() {
            let link_in_world = &self.kin.link_in_world[contact.link];
            points[i] = link_in_world * contact.point_in_link;
            link_normals[i] = link_in_world.rotation * contact.normal_in_link.into_inner();
            let (distance, gradient) = self.field.distance_with_gradient(&points[i]);
            samples[i] = DistanceSample { distance, gradient };
            let norm = gradient.norm();
            contact_normals[i] = if norm > 1e-12 { -gradient / norm } else { link_normals[i] };
        }

        // E_fc.
        if refresh_forces {
            self.forces = fc_forces_warm(
                &points[..n],
                &contact_normals[..n],
                &self.torque_origin,
                c.tau_fc,
                c.tau_f,
                &mut self.fc_warm,
            );
        }
        let mut d_points = [Vector3::zeros(); MAX_CONTACTS];
        let mut d_contact_normals = [Vector3::zeros(); MAX_CONTACTS];
        let e_fc = fc_energy(
            &points[..n],
            &contact_normals[..n],
            &self.torque_origin,
            self.forces.forces(),
            &mut d_points[..n],
            &mut d_contact_normals[..n],
        );
        let mut g_points = [Vector3::zeros(); MAX_CONTACTS];
        for i in 0..n {
            g_points[i] = c.w_fc * d_points[i];
        }

        // E_dis and E_bar on the fingertips, the palm term on the palm points.
        let mut e_dis = 0.0;
        let mut e_bar = 0.0;
        for i in 0..n {
            let mut d = [Vector3::zeros()];
            if self.is_tip[i] {
                let sample = match self.tip_target {
                    Some(target) => {
                        let (distance, gradient) = target.distance_with_gradient(&points[i]);
                        DistanceSample { distance, gradient }
                    }
                    None => samples[i],
                };
                e_dis += distance_energy(&[sample], &[], 0.0, 0.0, &mut d, &mut []);
                let mut g_bar = Vector3::zeros();
                e_bar += self.barrier.eval_near(&points[i], &mut self.bar_near[i], &mut g_bar);
                g_points[i] += c.w_bar * g_bar;
            } else {
                e_dis += distance_energy(
                    &[],
                    &samples[i..=i],
                    c.w_palm,
                    c.palm_distance,
                    &mut [],
                    &mut d,
                );
            }
            g_points[i] += c.w_dis * d[0];
        }

        // E_dir, gradient with respect to the link normals.
        let mut d_link_normals = [Vector3::zeros(); MAX_CONTACTS];
        let e_dir =
            direction_energy(&contact_normals[..n], &link_normals[..n], &mut d_link_normals[..n]);
        if want_grad {
            // cᵢ = −n(xᵢ): ∂E/∂xᵢ += −(∂n/∂x)ᵀ ∂E/∂cᵢ, with ∂E_dir/∂cᵢ = −Nᵢ.
            for i in 0..n {
                let d_c = c.w_fc * d_contact_normals[i] - c.w_reg * c.w_dir * link_normals[i];
                let jacobian = self.field.normal_jacobian(&points[i]);
                g_points[i] -= jacobian.transpose() * d_c;
            }
        }

        // E_pen and E_spen on the collision spheres.
        for (k, sphere) in self.hand.collision_spheres().iter().enumerate() {
            self.centers[k] = self.kin.link_in_world[sphere.link] * sphere.center_in_link;
        }
        let mut e_bar_links = 0.0;
        let link_barrier = c.w_bar_links > 0.0;
        if link_barrier {
            self.d_bar_links.iter_mut().for_each(|d| *d = Vector3::zeros());
        }
        for (link, bound) in self.link_bounds.iter().enumerate() {
            let Some(bound) = bound else { continue };
            let center = self.kin.link_in_world[link] * bound.center_in_link;
            self.link_centers[link] = center;
            // The link's distance, or (without the link barrier, which needs the value) a lower
            // bound from its last evaluation that already clears every sphere.
            let remembered = self.link_seen[link].lower_bound(&center);
            let link_distance = if !link_barrier && remembered >= bound.clear_distance {
                remembered
            } else {
                let distance = self.field.distance_with_gradient(&center).0;
                self.link_seen[link] = Seen { at: center, distance };
                distance
            };
            let clear = link_distance >= bound.clear_distance;
            for (&k, &spread) in bound.spheres.iter().zip(&bound.sphere_spreads) {
                // Per sphere, as for the whole link: `d(c_k) ≥ d(C) − L·|c_k − C|`, and
                // `d(c_k) ≥ d(c') − L·|c_k − c'|` from its last evaluation at `c'`, so a sphere
                // either bound clears (allowance-reduced radius) has no `E_pen` term.
                let sphere_clear = clear
                    || link_distance - spread - PEN_CULL_MARGIN >= self.pen_radii[k]
                    || self.sphere_seen[k].lower_bound(&self.centers[k]) >= self.pen_radii[k];
                self.center_samples[k] = if sphere_clear {
                    DistanceSample { distance: f64::INFINITY, gradient: Vector3::zeros() }
                } else {
                    let (distance, gradient) = self.field.distance_with_gradient(&self.centers[k]);
                    self.sphere_seen[k] = Seen { at: self.centers[k], distance };
                    DistanceSample { distance, gradient }
                };
            }
            // The other parts' samples lie on the object's surface, so a centre at least d_thr
            // from the object is at least d_thr from every sample: the link's barrier is 0 (up
            // to the field's interpolation error, as for E_pen's cull).
            if link_barrier && link_distance - bound.spread < self.barrier.threshold() {
                for &k in &bound.spheres {
                    e_bar_links += self.barrier.eval_near(
                        &self.centers[k],
                        &mut self.bar_links_near[k],
                        &mut self.d_bar_links[k],
                    );
                }
            }
        }
        let e_pen = penetration_energy(&self.center_samples, &self.pen_radii, &mut self.d_centers);
        let w_pen = c.w_reg * c.w_pen;
        let w_spen = c.w_reg * c.w_spen;
        self.d_spen.iter_mut().for_each(|d| *d = Vector3::zeros());
        let mut e_spen = 0.0;
        for group in &self.spen_groups.groups {
            let (Some(a), Some(b)) =
                (&self.link_bounds[group.links.0], &self.link_bounds[group.links.1])
            else {
                continue;
            };
            // The bound centres of this evaluation, from the `E_pen` loop above.
            let (ca, cb) = (self.link_centers[group.links.0], self.link_centers[group.links.1]);
            let apart = a.reach + b.reach + SPEN_CULL_MARGIN;
            if (ca - cb).norm_squared() >= apart * apart {
                continue;
            }
            // Narrower, still exact: a run of rows whose spheres all lie within `chunk.reach`
            // of its anchor sphere's centre is skipped when the anchor clears the second link's
            // whole bound by that reach (the palm's 104 spheres make this worth it: a wrap
            // tested ~1 200 rows per evaluation to keep ~60); then a sphere of the first link
            // clear of that bound overlaps none of its spheres, so its row of pairs is skipped.
            // The pairs skipped are exactly ones `self_penetration_energy` would pass over, and
            // the rows kept are summed in the same order.
            for chunk in &group.chunks {
                let clear = chunk.reach + b.reach + SPEN_CULL_MARGIN;
                if (self.centers[chunk.anchor] - cb).norm_squared() >= clear * clear {
                    continue;
                }
                for row in &group.rows[chunk.rows.clone()] {
                    let center = &self.centers[row.first];
                    let clear = self.spen_radii[row.first] + b.reach + SPEN_CULL_MARGIN;
                    if (center - cb).norm_squared() >= clear * clear {
                        continue;
                    }
                    e_spen += self_penetration_energy(
                        &self.centers,
                        &self.spen_radii,
                        &group.pairs[row.pairs.clone()],
                        &mut self.d_spen,
                    );
                }
            }
        }

        // E_limit.
        self.d_joints.iter_mut().for_each(|d| *d = 0.0);
        let e_limit = limit_energy(&state.joints, self.hand.joint_limits(), &mut self.d_joints);

        let total = c.w_fc * e_fc
            + c.w_bar * e_bar
            + c.w_bar_links * e_bar_links
            + c.w_dis * e_dis
            + c.w_reg
                * (c.w_limit * e_limit + c.w_pen * e_pen + c.w_spen * e_spen + c.w_dir * e_dir);
        let terms = EnergyTerms {
            total,
            fc: e_fc,
            bar: e_bar,
            bar_links: e_bar_links,
            dis: e_dis,
            pen: e_pen,
            spen: e_spen,
            limit: e_limit,
            dir: e_dir,
        };

        if let Some(grad) = grad {
            for i in 0..n {
                let link = self.contacts[i].link;
                self.add_point_gradient(link, &points[i], &g_points[i]);
                // A link-fixed direction N moves as ω × N: a pure moment N × g_N.
                let g_n = c.w_reg * c.w_dir * d_link_normals[i];
                self.link_moment[link] += link_normals[i].cross(&g_n);
            }
            for (k, sphere) in self.hand.collision_spheres().iter().enumerate() {
                let mut g = w_pen * self.d_centers[k] + w_spen * self.d_spen[k];
                if link_barrier {
                    g += c.w_bar_links * self.d_bar_links[k];
                }
                if g != Vector3::zeros() {
                    let center = self.centers[k];
                    self.add_point_gradient(sphere.link, &center, &g);
                }
            }
            self.pull_back(&state.translation, grad);
            for (j, d) in self.d_joints.iter().enumerate() {
                grad[6 + j] += c.w_reg * c.w_limit * d;
            }
        }
        terms
    }

    fn add_point_gradient(&mut self, link: usize, point: &Point3<f64>, g: &Vector3<f64>) {
        self.link_force[link] += g;
        self.link_moment[link] += point.coords.cross(g);
    }

    /// Pulls the per-link forces and moments back to `[t, ω, q]` (module docs).
    fn pull_back(&self, palm_origin: &Vector3<f64>, grad: &mut [f64]) {
        let mut force = Vector3::zeros();
        let mut moment = Vector3::zeros();
        for (link, (f, m)) in self.link_force.iter().zip(&self.link_moment).enumerate() {
            force += f;
            moment += m;
            if *f == Vector3::zeros() && *m == Vector3::zeros() {
                continue;
            }
            for &j in self.hand.chain_joints(link) {
                let anchor = self.kin.link_in_world[self.hand.joint_link(j)].translation.vector;
                grad[6 + j] += self.kin.joint_axis_in_world[j].dot(&(m - anchor.cross(f)));
            }
        }
        let rotation = moment - palm_origin.cross(&force);
        for a in 0..3 {
            grad[a] += force[a];
            grad[3 + a] += rotation[a];
        }
    }
}

/// Largest slope of the object field used to cull spheres: the trilinear interpolant of a
/// 1-Lipschitz distance has each partial derivative bounded by 1, so its gradient norm is at
/// most √3 (the exact query is 1-Lipschitz).
const FIELD_LIPSCHITZ: f64 = 1.732_050_807_568_877_2;

/// A bound of one link's collision spheres, for an exact broad phase. With `C` the centroid of
/// the sphere centres, `reach = max_k (|c_k − C| + r_k)` encloses every sphere (two links whose
/// reaches do not overlap have no overlapping sphere pair), and since the field `d` changes by at
/// most `L·|c_k − C|` between `C` and a centre, `d(C) ≥ clear_distance =
/// max_k (L·|c_k − C| + r_k) − allowance` means no sphere of the link counts in `E_pen`: its
/// terms are skipped without changing the energy or its gradient.
#[derive(Debug, Clone)]
struct LinkBound {
    center_in_link: Point3<f64>,
    reach: f64,
    clear_distance: f64,
    /// `max_k L·|c_k − C|`: no centre of the link is closer to the object than `d(C) − spread`.
    spread: f64,
    spheres: Vec<usize>,
    /// `L·|c_k − C|` of each of `spheres`.
    sphere_spreads: Vec<f64>,
}

/// Where the object field was last evaluated and its value there: by the field's Lipschitz
/// bound, `d(p) ≥ distance − L·|p − at|` anywhere. The culls built on it skip only spheres whose
/// `E_pen` term is exactly 0, so the energy and its gradient do not depend on what was
/// evaluated before (outputs stay a function of the inputs alone).
#[derive(Debug, Clone, Copy)]
struct Seen {
    at: Point3<f64>,
    distance: f64,
}

impl Seen {
    /// Nothing evaluated yet: a bound that never clears anything.
    const NEVER: Seen = Seen { at: Point3::new(0.0, 0.0, 0.0), distance: f64::NEG_INFINITY };

    /// A lower bound of the field at `p`, less [`PEN_CULL_MARGIN`] and with the Lipschitz
    /// constant raised by 0.01 % for the grid's `f32` node values over long moves (NaN when
    /// either point is not finite, which clears nothing).
    fn lower_bound(&self, p: &Point3<f64>) -> f64 {
        self.distance - FIELD_LIPSCHITZ * (1.0 + 1e-4) * (p - self.at).norm() - PEN_CULL_MARGIN
    }
}

/// Slack of the per-sphere `E_pen` cull (m): covers the grid's `f32` node values, whose
/// rounding can let the interpolant's slope exceed [`FIELD_LIPSCHITZ`] by ~1e-5 over a
/// link's few centimetres, so a culled sphere is one whose exact term is 0 too.
const PEN_CULL_MARGIN: f64 = 1e-6;

fn link_bounds(hand: &HandModel, allowance: f64) -> Vec<Option<LinkBound>> {
    let spheres = hand.collision_spheres();
    (0..hand.links().len())
        .map(|link| {
            let own: Vec<usize> = (0..spheres.len()).filter(|&k| spheres[k].link == link).collect();
            if own.is_empty() {
                return None;
            }
            let centroid =
                own.iter().fold(Vector3::zeros(), |acc, &k| acc + spheres[k].center_in_link.coords)
                    / own.len() as f64;
            let center_in_link = Point3::from(centroid);
            let mut reach: f64 = 0.0;
            let mut clear: f64 = f64::NEG_INFINITY;
            let mut spread: f64 = 0.0;
            let mut sphere_spreads = Vec::with_capacity(own.len());
            for &k in &own {
                let offset = (spheres[k].center_in_link - center_in_link).norm();
                reach = reach.max(offset + spheres[k].radius);
                clear = clear.max(FIELD_LIPSCHITZ * offset + spheres[k].radius);
                spread = spread.max(FIELD_LIPSCHITZ * offset);
                sphere_spreads.push(FIELD_LIPSCHITZ * offset);
            }
            Some(LinkBound {
                center_in_link,
                reach,
                clear_distance: clear - allowance,
                spread,
                spheres: own,
                sphere_spreads,
            })
        })
        .collect()
}

/// Slack of the self-collision culls (m): a link pair or a row is skipped only when the bounds
/// clear each other by this much more, far beyond rounding, so a skipped pair is one whose
/// overlap test would have failed in floating point too.
const SPEN_CULL_MARGIN: f64 = 1e-9;

/// Largest reach of a [`SpenChunk`] (m): consecutive rows join a chunk while their spheres stay
/// within it of one of them (the spheres of one collision primitive's cover come in order, so
/// runs of them lie close together). Chosen by the instructions four mug-handle wraps' energy
/// evaluations execute (`benches/energy.rs`, callgrind): 522 M without chunks; 537, 531, 503,
/// 481, 479 and 483 M at 1, 1.5, 2, 3, 4 and 5 cm (fixed runs of 2, 3, 4, 8 and 16 rows: 505,
/// 493, 504, 510 and 514 M).
const SPEN_CHUNK_REACH: f64 = 0.04;

/// Splits `rows` into runs of consecutive rows whose spheres lie within [`SPEN_CHUNK_REACH`] of
/// one of them, each with its tightest anchor.
fn chunk_rows(spheres: &[CollisionSphere], rows: &[SpenRow]) -> Vec<SpenChunk> {
    // The member whose farthest sphere (radius included) is nearest, and that distance.
    let anchor_of = |members: &[SpenRow]| {
        let mut best = (members[0].first, f64::INFINITY);
        for a in members {
            let reach = members
                .iter()
                .map(|r| {
                    let (k, anchor) = (&spheres[r.first], &spheres[a.first]);
                    (k.center_in_link - anchor.center_in_link).norm() + k.radius
                })
                .fold(0.0, f64::max);
            if reach < best.1 {
                best = (a.first, reach);
            }
        }
        best
    };
    let mut chunks: Vec<SpenChunk> = Vec::new();
    let mut start = 0;
    while start < rows.len() {
        let mut end = start + 1;
        while end < rows.len() && anchor_of(&rows[start..=end]).1 <= SPEN_CHUNK_REACH {
            end += 1;
        }
        let (anchor, reach) = anchor_of(&rows[start..end]);
        chunks.push(SpenChunk { anchor, reach, rows: start..end });
        start = end;
    }
    chunks
}

/// The hand's self-collision sphere pairs of one link pair, ordered so that each sphere of the
/// first link (`links.0`) has its pairs in one run, `rows`, and the rows split into `chunks`.
#[derive(Debug, Clone)]
struct SpenGroup {
    links: (usize, usize),
    pairs: Vec<(usize, usize)>,
    rows: Vec<SpenRow>,
    chunks: Vec<SpenChunk>,
}

/// Consecutive rows `rows[range]` of a [`SpenGroup`] and a bound of their spheres: every one
/// lies within `reach` of the centre of sphere `anchor` (one of them), radius included, at full
/// radius (the self-penetration allowance only shrinks them). Distances on one link do not
/// change with the pose.
#[derive(Debug, Clone)]
struct SpenChunk {
    anchor: usize,
    reach: f64,
    rows: std::ops::Range<usize>,
}

/// The pairs `pairs[range]` of a [`SpenGroup`] that share their sphere `first` on the group's
/// first link.
#[derive(Debug, Clone)]
struct SpenRow {
    first: usize,
    pairs: std::ops::Range<usize>,
}

/// The hand's self-collision sphere pairs grouped by link pair, with the bounds `E_spen`'s exact
/// broad phase skips them by. They depend only on the hand: build them once per run
/// ([`GraspProblem::with_groups`]).
#[derive(Debug, Clone)]
pub struct SelfCollisionGroups {
    groups: Vec<SpenGroup>,
    spheres: usize,
    pairs: usize,
}

impl SelfCollisionGroups {
    /// Groups `hand`'s self-collision pairs.
    pub fn new(hand: &HandModel) -> Self {
        Self {
            groups: spen_groups(hand),
            spheres: hand.collision_spheres().len(),
            pairs: hand.self_collision_pairs().len(),
        }
    }
}

fn spen_groups(hand: &HandModel) -> Vec<SpenGroup> {
    let spheres = hand.collision_spheres();
    let mut groups: std::collections::BTreeMap<(usize, usize), Vec<(usize, usize)>> =
        std::collections::BTreeMap::new();
    for &(a, b) in hand.self_collision_pairs() {
        let (la, lb) = (spheres[a].link, spheres[b].link);
        groups.entry((la.min(lb), la.max(lb))).or_default().push((a, b));
    }
    groups
        .into_iter()
        .map(|(links, mut pairs)| {
            // The sphere on the first link of each pair, written first; a stable sort keeps the
            // pairs' order within a row (and the hand's pairs come sorted by their first sphere
            // already, so the summation order of `E_spen` is unchanged).
            for pair in &mut pairs {
                if spheres[pair.0].link != links.0 {
                    *pair = (pair.1, pair.0);
                }
            }
            pairs.sort_by_key(|pair| pair.0);
            let mut rows: Vec<SpenRow> = Vec::new();
            for (k, pair) in pairs.iter().enumerate() {
                match rows.last_mut() {
                    Some(row) if row.first == pair.0 => row.pairs.end = k + 1,
                    _ => rows.push(SpenRow { first: pair.0, pairs: k..k + 1 }),
                }
            }
            let chunks = chunk_rows(spheres, &rows);
            SpenGroup { links, pairs, rows, chunks }
        })
        .collect()
}

impl<F: ObjectField> Objective for GraspProblem<'_, F> {
    fn evaluate(&mut self, state: &PoseState, iteration: u32, grad: &mut [f64]) -> f64 {
        let refresh = iteration % self.config.fc_resolve_every.max(1) == 0;
        self.terms(state, refresh, Some(grad)).total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::EnergyConfig;
    use nalgebra::UnitQuaternion;

    /// The half-space `z ≤ 0`: signed distance `z`.
    struct Floor;

    impl ObjectField for Floor {
        fn distance_with_gradient(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
            (p.z, Vector3::z())
        }
    }

    fn shadow() -> HandModel {
        HandModel::builtin("shadow_right").expect("built-in hand")
    }

    /// Every chunk's rows follow on from the last chunk's, in order, and its reach bounds each
    /// of their spheres from the anchor (one of them), radius included: what makes skipping a
    /// chunk exact.
    #[test]
    fn chunks_cover_their_groups_rows_in_order_and_bound_their_spheres() {
        let hand = shadow();
        let spheres = hand.collision_spheres();
        let groups = SelfCollisionGroups::new(&hand);
        let mut multi = 0;
        for group in &groups.groups {
            let mut next = 0;
            for chunk in &group.chunks {
                assert_eq!(chunk.rows.start, next, "chunks are contiguous");
                assert!(chunk.rows.end > chunk.rows.start, "no empty chunk");
                next = chunk.rows.end;
                let members = &group.rows[chunk.rows.clone()];
                assert!(members.iter().any(|r| r.first == chunk.anchor), "anchor is a member");
                for row in members {
                    let (k, a) = (&spheres[row.first], &spheres[chunk.anchor]);
                    let reach = (k.center_in_link - a.center_in_link).norm() + k.radius;
                    assert!(reach <= chunk.reach, "sphere {} beyond its chunk", row.first);
                    assert_eq!(k.link, group.links.0, "rows are spheres of the first link");
                }
            }
            assert_eq!(next, group.rows.len(), "chunks cover every row");
            multi += usize::from(group.chunks.len() > 1);
        }
        assert!(multi > 10, "the palm's groups are split: {multi}");
    }

    /// A problem on shared groups evaluates exactly as one that built its own; groups built for
    /// another sphere set are refused.
    #[test]
    fn shared_groups_evaluate_as_a_problems_own_and_other_hands_groups_are_refused() {
        let hand = shadow();
        let contacts = hand.contact_candidates(dexgrasp_hand::Style::Wrap);
        let barrier = BarrierField::new(&[], 0.02);
        let config = EnergyConfig::default();
        let origin = Point3::new(0.0, 0.0, 0.0);
        let groups = SelfCollisionGroups::new(&hand);
        let mut own = GraspProblem::new(&hand, contacts, &Floor, &barrier, origin, &config)
            .expect("own groups");
        let mut shared = GraspProblem::with_groups(
            &hand,
            contacts,
            &Floor,
            &barrier,
            origin,
            &config,
            Cow::Borrowed(&groups),
        )
        .expect("shared groups");
        for s in [0.0, 0.4, 0.8, 1.0] {
            // From open to fist, so that fingers reach the palm's spheres.
            let joints: Vec<f64> =
                hand.joint_limits().iter().map(|(lo, hi)| lo + s * (hi - lo)).collect();
            let state = PoseState {
                translation: Vector3::new(0.0, 0.0, 0.03),
                rotation: UnitQuaternion::identity(),
                joints,
            };
            let (mut g_own, mut g_shared) = (vec![0.0; state.dim()], vec![0.0; state.dim()]);
            let a = own.terms(&state, true, Some(&mut g_own));
            let b = shared.terms(&state, true, Some(&mut g_shared));
            assert_eq!(a, b, "fist {s}");
            assert_eq!(g_own, g_shared, "fist {s}");
        }
        let mut other = groups.clone();
        other.spheres += 1;
        let refused = GraspProblem::with_groups(
            &hand,
            contacts,
            &Floor,
            &barrier,
            origin,
            &config,
            Cow::Borrowed(&other),
        );
        assert!(matches!(refused, Err(SynthError::UnsupportedHand(_))));
    }
}
