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
        if self.points.is_empty() {
            return 0.0;
        }
        let mut lo = [0usize; 3];
        let mut hi = [0usize; 3];
        for a in 0..3 {
            let rel = (p[a] - self.origin[a]) / self.cell;
            let first = (rel - 1.0).floor();
            let last = (rel + 1.0).floor();
            if last < 0.0 || first > (self.dims[a] - 1) as f64 {
                return 0.0;
            }
            lo[a] = first.max(0.0) as usize;
            hi[a] = (last as usize).min(self.dims[a] - 1);
        }
        let threshold_sq = self.threshold * self.threshold;
        let mut value = 0.0;
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                let row = self.cell_index([0, y, z]);
                let start = self.cell_start[row + lo[0]] as usize;
                let end = self.cell_start[row + hi[0] + 1] as usize;
                for s in &self.points[start..end] {
                    let delta = p - s;
                    let d_sq = delta.norm_squared();
                    if d_sq >= threshold_sq {
                        continue;
                    }
                    let d = d_sq.sqrt();
                    let (b, derivative) = barrier_with_derivative(d, self.threshold);
                    value += b;
                    if d >= MIN_DISTANCE {
                        *grad += derivative / d * delta;
                    }
                }
            }
        }
        value
    }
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
