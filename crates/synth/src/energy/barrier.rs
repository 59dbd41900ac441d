//! `E_bar`, the part barrier (DexVLG paper §4.3, appendix A): keeps the fingertips away from
//! every surface sample of the object that lies *outside* the target part.
//!
//! `b(d, d_thr) = −(d − d_thr)² ln(d / d_thr)` for `0 < d < d_thr`, else 0, with `d` the
//! distance in metres from a fingertip to a sample (so `b` is in m²), and
//! `E_bar = Σ_tips Σ_samples b(‖tip − sample‖, d_thr)`. Its derivative is
//! `b'(d) = −2(d − d_thr) ln(d / d_thr) − (d − d_thr)² / d`; `b` is C¹ at `d_thr` (both vanish).
//! Distances are clamped below at 1 µm so a tip sitting on a sample gives a large finite value.

use nalgebra::{Point3, Vector3};

/// Smallest distance the barrier is evaluated at, metres.
const MIN_DISTANCE: f64 = 1e-6;
/// Most cells per axis of the neighbour grid (cells grow beyond `d_thr` past this).
const MAX_CELLS_PER_AXIS: usize = 256;

/// `b(d, d_thr)`, m².
pub fn barrier(d: f64, threshold: f64) -> f64 {
    if d >= threshold {
        return 0.0;
    }
    let d = d.max(MIN_DISTANCE);
    -(d - threshold).powi(2) * (d / threshold).ln()
}

/// `∂b/∂d`, metres.
pub fn barrier_derivative(d: f64, threshold: f64) -> f64 {
    if d >= threshold || d < MIN_DISTANCE {
        return 0.0;
    }
    -2.0 * (d - threshold) * (d / threshold).ln() - (d - threshold).powi(2) / d
}

/// `b(d, d_thr)` and `∂b/∂d` together, with one logarithm: the same values as [`barrier`] and
/// [`barrier_derivative`].
#[inline]
fn barrier_with_derivative(d: f64, threshold: f64) -> (f64, f64) {
    if d >= threshold {
        return (0.0, 0.0);
    }
    let clamped = d.max(MIN_DISTANCE);
    let ln = (clamped / threshold).ln();
    let value = -(clamped - threshold).powi(2) * ln;
    let derivative = if d < MIN_DISTANCE {
        0.0
    } else {
        -2.0 * (d - threshold) * ln - (d - threshold).powi(2) / d
    };
    (value, derivative)
}

/// The samples outside the target part, bucketed in a uniform grid of cells at least `d_thr`
/// wide so a query visits only the 27 cells around the tip.
#[derive(Debug, Clone)]
pub struct BarrierField {
    threshold: f64,
    cell: f64,
    origin: Point3<f64>,
    dims: [usize; 3],
    /// `cell_start[c]..cell_start[c + 1]` indexes `points` for cell `c`.
    cell_start: Vec<u32>,
    points: Vec<Point3<f64>>,
}

impl BarrierField {
    /// Buckets `samples` (object frame, metres) for a barrier of threshold `threshold` (> 0).
    pub fn new(samples: &[Point3<f64>], threshold: f64) -> Self {
        let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut hi = Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in samples {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if samples.is_empty() {
            lo = Point3::origin();
            hi = Point3::origin();
        }
        let extent = (hi - lo).max();
        let cell = threshold.max(extent / (MAX_CELLS_PER_AXIS - 1) as f64);
        let dims = [0, 1, 2]
            .map(|a| (((hi[a] - lo[a]) / cell).floor() as usize + 1).min(MAX_CELLS_PER_AXIS));
        let mut field =
            Self { threshold, cell, origin: lo, dims, cell_start: Vec::new(), points: Vec::new() };
        let total = dims[0] * dims[1] * dims[2];
        let mut counts = vec![0u32; total + 1];
        let cells: Vec<usize> =
            samples.iter().map(|p| field.cell_index(field.cell_coords(p))).collect();
        for &c in &cells {
            counts[c + 1] += 1;
        }
        for c in 0..total {
            counts[c + 1] += counts[c];
        }
        let mut fill = counts.clone();
        let mut points = vec![Point3::origin(); samples.len()];
        for (p, &c) in samples.iter().zip(&cells) {
            points[fill[c] as usize] = *p;
            fill[c] += 1;
        }
        field.cell_start = counts;
        field.points = points;
        field
    }

    /// The barrier threshold `d_thr`, metres.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    fn cell_coords(&self, p: &Point3<f64>) -> [usize; 3] {
        [0, 1, 2].map(|a| {
            (((p[a] - self.origin[a]) / self.cell).floor().max(0.0) as usize).min(self.dims[a] - 1)
        })
    }

    fn cell_index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// `Σ_samples b(‖p − s‖, d_thr)` at the point `p` (m²), adding its gradient to `grad` (metres).
    pub fn eval(&self, p: &Point3<f64>, grad: &mut Vector3<f64>) -> f64 {
        let Some((lo, hi)) = self.cell_range(p, self.threshold) else {
            return 0.0;
        };
        let threshold_sq = self.threshold * self.threshold;
        let mut value = 0.0;
        for s in self.rows(lo, hi).flatten() {
            value += self.sample_term(p, s, threshold_sq, grad);
        }
        value
    }

    /// [`BarrierField::eval`] through `near`, the samples within `d_thr + skin` of where it was
    /// last built: while `p` stays within the skin of that point every sample within `d_thr` of
    /// `p` is in the list, so only the list is visited, and it is rebuilt when `p` leaves. The
    /// list holds its samples in the order the grid visits them, so the sum has the same terms
    /// in the same order: the value and gradient are bit-for-bit [`BarrierField::eval`]'s. An
    /// optimiser moves a fingertip by fractions of a millimetre per step, and the list's ball
    /// (radius 1.15 `d_thr`) holds about a quarter of the samples of the 27 cells a grid query
    /// visits.
    pub fn eval_near(
        &self,
        p: &Point3<f64>,
        near: &mut NeighbourList,
        grad: &mut Vector3<f64>,
    ) -> f64 {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            near.anchor = None;
            return self.eval(p, grad);
        }
        let skin = NeighbourList::SKIN * self.threshold;
        let fresh = near.anchor.is_some_and(|a| (p - a).norm_squared() <= skin * skin);
        if !fresh {
            self.rebuild(p, skin, near);
        }
        let threshold_sq = self.threshold * self.threshold;
        let mut value = 0.0;
        for s in &near.points {
            value += self.sample_term(p, s, threshold_sq, grad);
        }
        value
    }

    /// Fills `near` with the samples within `d_thr + skin` of `anchor`, in grid order.
    fn rebuild(&self, anchor: &Point3<f64>, skin: f64, near: &mut NeighbourList) {
        near.anchor = Some(*anchor);
        near.points.clear();
        // Kept a little beyond `d_thr + skin`, so that rounding in the distances never drops a
        // sample the triangle inequality puts inside.
        let reach = (self.threshold + skin) * (1.0 + 1e-9);
        let Some((lo, hi)) = self.cell_range(anchor, reach) else {
            return;
        };
        let inside = |s: &&Point3<f64>| (anchor - *s).norm_squared() < reach * reach;
        near.points.extend(self.rows(lo, hi).flatten().filter(inside));
    }

    /// The cells a query at `p` of radius `reach` (at most one cell wide for the grid queries'
    /// `d_thr`) visits per axis, `None` when `p` lies beyond the grid by more than that.
    fn cell_range(&self, p: &Point3<f64>, reach: f64) -> Option<([usize; 3], [usize; 3])> {
        if self.points.is_empty() {
            return None;
        }
        let steps = (reach / self.cell).max(1.0);
        let mut lo = [0usize; 3];
        let mut hi = [0usize; 3];
        for a in 0..3 {
            let rel = (p[a] - self.origin[a]) / self.cell;
            let first = (rel - steps).floor();
            let last = (rel + steps).floor();
            if last < 0.0 || first > (self.dims[a] - 1) as f64 {
                return None;
            }
            lo[a] = first.max(0.0) as usize;
            hi[a] = (last as usize).min(self.dims[a] - 1);
        }
        Some((lo, hi))
    }

    /// The samples of the cells from `lo` to `hi` (inclusive), one slice per row of cells along
    /// x, in grid order.
    fn rows(&self, lo: [usize; 3], hi: [usize; 3]) -> impl Iterator<Item = &[Point3<f64>]> + '_ {
        (lo[2]..=hi[2]).flat_map(move |z| {
            (lo[1]..=hi[1]).map(move |y| {
                let row = self.cell_index([0, y, z]);
                let start = self.cell_start[row + lo[0]] as usize;
                let end = self.cell_start[row + hi[0] + 1] as usize;
                &self.points[start..end]
            })
        })
    }

    /// One sample's `b(‖p − s‖, d_thr)`, its gradient added to `grad`.
    #[inline]
    fn sample_term(
        &self,
        p: &Point3<f64>,
        s: &Point3<f64>,
        threshold_sq: f64,
        grad: &mut Vector3<f64>,
    ) -> f64 {
        let delta = p - s;
        let d_sq = delta.norm_squared();
        if d_sq >= threshold_sq {
            return 0.0;
        }
        let d = d_sq.sqrt();
        let (b, derivative) = barrier_with_derivative(d, self.threshold);
        if d >= MIN_DISTANCE {
            *grad += derivative / d * delta;
        }
        b
    }
}

/// The barrier samples near one point, kept between the queries of one optimisation
/// ([`BarrierField::eval_near`]); empty until its first query.
#[derive(Debug, Clone, Default)]
pub struct NeighbourList {
    anchor: Option<Point3<f64>>,
    points: Vec<Point3<f64>>,
}

impl NeighbourList {
    /// How far a query may move from where the list was built before it is rebuilt, as a
    /// fraction of `d_thr` (3 mm at the default 2 cm). Chosen by counting the instructions of
    /// four mug-handle wraps' evaluations (the method in `benches/energy.rs`): 477.3 M with the
    /// grid queries, and with lists of skin 0.05 / 0.1 / 0.15 / 0.25 / 0.5 `d_thr`: 440.3 /
    /// 436.0 / 435.9 / 437.9 / 447.6 M. A thinner skin rebuilds more often, a thicker one sums
    /// more samples beyond `d_thr`.
    pub const SKIN: f64 = 0.15;
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn barrier_matches_its_formula_and_vanishes_past_the_threshold() {
        let t = 0.02;
        assert_eq!(barrier(0.02, t), 0.0);
        assert_eq!(barrier(0.05, t), 0.0);
        let d: f64 = 0.005;
        assert!((barrier(d, t) - (-(0.015f64).powi(2) * 0.25f64.ln())).abs() < 1e-15);
        assert!(barrier(0.001, t) > barrier(0.01, t));
        for d in [0.0, 5e-7, 1e-6, 0.0005, 0.003, 0.011, 0.0199, 0.02, 0.05] {
            let fused = barrier_with_derivative(d, t);
            assert_eq!(fused, (barrier(d, t), barrier_derivative(d, t)), "{d}: the same values");
        }
        for d in [0.0005, 0.003, 0.011, 0.0199] {
            let h = 1e-8;
            let fd = (barrier(d + h, t) - barrier(d - h, t)) / (2.0 * h);
            assert!((fd - barrier_derivative(d, t)).abs() < 1e-6 * (1.0 + fd.abs()), "{d}: {fd}");
        }
    }

    /// Bit-for-bit equality of a value and gradient pair.
    fn bits(value: f64, grad: &Vector3<f64>) -> [u64; 4] {
        [value.to_bits(), grad.x.to_bits(), grad.y.to_bits(), grad.z.to_bits()]
    }

    #[test]
    fn neighbour_list_queries_equal_grid_queries_to_the_bit_along_walks_and_jumps() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        // Samples on two slabs and a cluster, as a part's neighbours lie on surfaces.
        let mut samples: Vec<Point3<f64>> = (0..4000)
            .map(|i| {
                let (u, v) = (rng.gen_range(-0.08..0.08), rng.gen_range(0.0..0.15));
                match i % 3 {
                    0 => Point3::new(u, 0.01, v),
                    1 => Point3::new(u, -0.01 + rng.gen_range(-1e-3..1e-3), v),
                    _ => Point3::new(0.5 * u, rng.gen_range(-0.02..0.02), 0.5 * v),
                }
            })
            .collect();
        samples.push(Point3::new(0.0, 0.0, 0.05));
        let t = 0.02;
        let field = BarrierField::new(&samples, t);
        let mut near = NeighbourList::default();
        let mut p = Point3::new(0.0, 0.0, 0.05);
        let (mut rebuilt, mut nonzero) = (0, 0);
        for step in 0..6000 {
            // Mostly optimiser-sized steps (0.01–1 mm), now and then one across the skin, a jump
            // to anywhere (also beyond the grid), onto a sample, or to a non-finite point.
            let size = match step % 97 {
                0 => 0.0,
                1 => 0.2,
                2 => NeighbourList::SKIN * t,
                _ => 10f64.powf(rng.gen_range(-5.0..-3.0)),
            };
            let direction = Vector3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            );
            p += direction * size;
            if step % 97 == 0 {
                p = samples[rng.gen_range(0..samples.len())];
            }
            // Back among the samples after a jump or a walk out of them.
            let among = p.x.abs() < 0.09 && p.y.abs() < 0.03 && p.z > -0.01 && p.z < 0.16;
            if step % 97 != 1 && !among {
                p = samples[rng.gen_range(0..samples.len())];
            }
            let before = near.anchor;
            let (mut g_grid, mut g_near) = (Vector3::zeros(), Vector3::zeros());
            let grid = field.eval(&p, &mut g_grid);
            let listed = field.eval_near(&p, &mut near, &mut g_near);
            assert_eq!(bits(grid, &g_grid), bits(listed, &g_near), "step {step} at {p:?}");
            rebuilt += usize::from(near.anchor != before);
            nonzero += usize::from(grid > 0.0);
        }
        let (mut g_grid, mut g_near) = (Vector3::zeros(), Vector3::zeros());
        let nan = Point3::new(f64::NAN, 0.0, 0.05);
        assert_eq!(
            bits(field.eval(&nan, &mut g_grid), &g_grid).map(|b| f64::from_bits(b).is_nan()),
            bits(field.eval_near(&nan, &mut near, &mut g_near), &g_near)
                .map(|b| f64::from_bits(b).is_nan()),
        );
        assert!(near.anchor.is_none(), "a non-finite query leaves no list behind");
        // The walk exercised both paths: most queries reuse a list, and many see samples.
        assert!(rebuilt > 100 && rebuilt < 3000, "{rebuilt} rebuilds of 6000 queries");
        assert!(nonzero > 3000, "{nonzero} of 6000 queries near samples");
    }

    #[test]
    fn grid_query_equals_brute_force_sum_and_its_gradient_matches_differences() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let samples: Vec<Point3<f64>> = (0..3000)
            .map(|_| {
                Point3::new(
                    rng.gen_range(-0.1..0.1),
                    rng.gen_range(-0.05..0.05),
                    rng.gen_range(0.0..0.2),
                )
            })
            .collect();
        let t = 0.02;
        let field = BarrierField::new(&samples, t);
        for _ in 0..50 {
            let p = Point3::new(
                rng.gen_range(-0.13..0.13),
                rng.gen_range(-0.08..0.08),
                rng.gen_range(-0.03..0.23),
            );
            let brute: f64 = samples.iter().map(|s| barrier((p - s).norm(), t)).sum();
            let mut g = Vector3::zeros();
            let v = field.eval(&p, &mut g);
            assert!((v - brute).abs() < 1e-12 * (1.0 + brute), "{v} vs {brute}");
            let h = 1e-7;
            for a in 0..3 {
                let mut plus = p;
                let mut minus = p;
                plus[a] += h;
                minus[a] -= h;
                let mut scratch = Vector3::zeros();
                let fd = (field.eval(&plus, &mut scratch) - field.eval(&minus, &mut scratch))
                    / (2.0 * h);
                assert!(
                    (fd - g[a]).abs() < 1e-5 * (1.0 + fd.abs()),
                    "axis {a}: fd {fd} vs {}",
                    g[a]
                );
            }
        }
    }
}
