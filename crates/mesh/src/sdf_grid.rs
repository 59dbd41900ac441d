//! The cached signed-distance grid: exact distances at the nodes of a regular grid over the
//! normalised bounding box plus a margin, trilinear interpolation in between.
//!
//! Sign convention as everywhere in dexgrasp: positive outside, negative inside, metres.
//!
//! Outside the grid the value is `eval(q) + |p − q|` with `q` the point of the grid box closest
//! to `p`: continuous across the box boundary and, since a distance is 1-Lipschitz, never below
//! the true distance minus the interpolation error at `q` (an upper-bound style extension).

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// A signed-distance grid. Node `(i, j, k)` sits at `origin + spacing · (i, j, k)`; values are
/// stored x-fastest (`index = i + nx·(j + ny·k)`) as `f32` metres (resolution far below the
/// interpolation error, half the memory of `f64`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SdfGrid {
    /// Position of node (0, 0, 0), m.
    pub origin: Point3<f64>,
    /// Distance between neighbouring nodes, m.
    pub spacing: f64,
    /// Number of nodes along x, y, z (each at least 2).
    pub dims: [usize; 3],
    /// Signed distances at the nodes, m.
    pub values: Vec<f32>,
}

impl SdfGrid {
    /// Builds a grid covering `[lo, hi]` with node spacing `spacing`, filling node values with
    /// `fill(node_position)`. The box is grown so that it is an exact number of cells.
    pub fn build(
        lo: Point3<f64>,
        hi: Point3<f64>,
        spacing: f64,
        fill: impl Fn(&[Point3<f64>]) -> Vec<f64>,
    ) -> SdfGrid {
        let size = hi - lo;
        let dims = [0, 1, 2].map(|a| ((size[a] / spacing).ceil() as usize + 1).max(2));
        let nodes: Vec<Point3<f64>> = (0..dims[2])
            .flat_map(|k| {
                (0..dims[1]).flat_map(move |j| {
                    (0..dims[0])
                        .map(move |i| lo + Vector3::new(i as f64, j as f64, k as f64) * spacing)
                })
            })
            .collect();
        let values = fill(&nodes).into_iter().map(|v| v as f32).collect();
        SdfGrid { origin: lo, spacing, dims, values }
    }

    /// Whether the value buffer matches the dimensions (checked after decoding).
    pub fn is_consistent(&self) -> bool {
        self.dims.iter().all(|&d| d >= 2)
            && self.spacing > 0.0
            && self.dims[0] * self.dims[1] * self.dims[2] == self.values.len()
    }

    /// Far corner of the grid box, m.
    pub fn max_corner(&self) -> Point3<f64> {
        self.origin
            + Vector3::new(
                (self.dims[0] - 1) as f64,
                (self.dims[1] - 1) as f64,
                (self.dims[2] - 1) as f64,
            ) * self.spacing
    }

    /// Signed distance at `p`, m (trilinear inside the grid, see the module doc outside).
    pub fn eval(&self, p: &Point3<f64>) -> f64 {
        self.eval_with_gradient(p).0
    }

    /// Signed distance at `p` and the exact gradient of the interpolant (unit-free).
    ///
    /// The hot path of synthesis (a few hundred calls per energy evaluation), written per axis
    /// with the same floating-point operations as the plain formula (clamp to the box, cell by
    /// `floor`, trilinear weights), so its results are the same to the bit (test
    /// `fast_evaluation_matches_the_plain_formula_bit_for_bit`): the cell comes from an `i64`
    /// truncation instead of `f64::floor` (a library call on baseline x86-64; the same for the
    /// non-negative offsets of a clamped point, a NaN lands in cell 0 either way), integers
    /// convert through `i64`, and the eight corners are read from one slice.
    pub fn eval_with_gradient(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        if self.values.is_empty() {
            return (f64::INFINITY, Vector3::zeros());
        }
        let mut q = [0.0f64; 3];
        let mut d = Vector3::zeros();
        let mut base = [0usize; 3];
        let mut t = [0.0f64; 3];
        for a in 0..3 {
            let cells = self.dims[a] as i64 - 1;
            let max = self.origin[a] + (cells as f64) * self.spacing;
            q[a] = p[a].max(self.origin[a]).min(max);
            d[a] = p[a] - q[a];
            let rel = (q[a] - self.origin[a]) / self.spacing;
            // `as` saturates and maps NaN to 0; the clamp puts a point on the far face in the
            // last cell, as clamping the floor does.
            let c = (rel as i64).clamp(0, cells - 1);
            base[a] = c as usize;
            t[a] = (rel - c as f64).clamp(0.0, 1.0);
        }
        let (v, g) = trilinear(self.corners(base), t, self.spacing);
        beyond_the_box(v, g, &d)
    }

    /// The eight corner values of cell `base`, read from one slice, in the order
    /// [`trilinear`] takes them.
    #[inline(always)]
    fn corners(&self, base: [usize; 3]) -> [f64; 8] {
        let [i, j, k] = base;
        // Strides of one node along y and z.
        let sy = self.dims[0];
        let sz = self.dims[0] * self.dims[1];
        let first = i + sy * (j + self.dims[1] * k);
        let v = &self.values[first..=first + sz + sy + 1];
        let at = |offset: usize| f64::from(v[offset]);
        [at(0), at(1), at(sy), at(sy + 1), at(sz), at(sz + 1), at(sz + sy), at(sz + sy + 1)]
    }
}

/// Trilinear interpolation of a cell's corners `c` (`c000, c100, c010, c110, c001, c101, c011,
/// c111`) at the weights `t` (each in `[0, 1]`), and its gradient in metres for nodes
/// `spacing` apart.
#[inline(always)]
fn trilinear(c: [f64; 8], t: [f64; 3], spacing: f64) -> (f64, Vector3<f64>) {
    let [c000, c100, c010, c110, c001, c101, c011, c111] = c;
    let [tx, ty, tz] = t;
    let c00 = c000 + (c100 - c000) * tx;
    let c10 = c010 + (c110 - c010) * tx;
    let c01 = c001 + (c101 - c001) * tx;
    let c11 = c011 + (c111 - c011) * tx;
    let c0 = c00 + (c10 - c00) * ty;
    let c1 = c01 + (c11 - c01) * ty;
    let v = c0 + (c1 - c0) * tz;
    // Partial derivatives of the trilinear polynomial, divided by the spacing for metres.
    let dx = ((c100 - c000) * (1.0 - ty) + (c110 - c010) * ty) * (1.0 - tz)
        + ((c101 - c001) * (1.0 - ty) + (c111 - c011) * ty) * tz;
    let dy = (c10 - c00) * (1.0 - tz) + (c11 - c01) * tz;
    let dz = c1 - c0;
    (v, Vector3::new(dx, dy, dz) / spacing)
}

/// The grid's value `v` and gradient `g` at the clamped point, extended to a point `d` beyond
/// the box: f(p) = v(clamp(p)) + |p − clamp(p)|; along clamped axes the interpolant is constant
/// and the gradient is that of the distance to the box.
#[inline(always)]
fn beyond_the_box(v: f64, mut g: Vector3<f64>, d: &Vector3<f64>) -> (f64, Vector3<f64>) {
    let dn = d.norm();
    if dn > 0.0 {
        for a in 0..3 {
            if d[a] != 0.0 {
                g[a] = d[a] / dn;
            }
        }
        (v + dn, g)
    } else {
        (v, g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The cell lookup written plainly (clamp with nalgebra, `floor`, corners by index), with
    /// the same interpolant: what [`SdfGrid::eval_with_gradient`] must reproduce exactly.
    fn plain(grid: &SdfGrid, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        let q = p.coords.sup(&grid.origin.coords).inf(&grid.max_corner().coords);
        let d = p.coords - q;
        let rel = (q - grid.origin.coords) / grid.spacing;
        let mut base = [0usize; 3];
        let mut t = [0.0f64; 3];
        for a in 0..3 {
            let cells = grid.dims[a] - 1;
            let c = rel[a].floor().clamp(0.0, (cells - 1) as f64);
            base[a] = c as usize;
            t[a] = (rel[a] - c).clamp(0.0, 1.0);
        }
        let at = |i: usize, j: usize, k: usize| {
            f64::from(grid.values[i + grid.dims[0] * (j + grid.dims[1] * k)])
        };
        let [i, j, k] = base;
        let corners = [
            at(i, j, k),
            at(i + 1, j, k),
            at(i, j + 1, k),
            at(i + 1, j + 1, k),
            at(i, j, k + 1),
            at(i + 1, j, k + 1),
            at(i, j + 1, k + 1),
            at(i + 1, j + 1, k + 1),
        ];
        let (v, g) = trilinear(corners, t, grid.spacing);
        beyond_the_box(v, g, &d)
    }

    /// Equal to the bit, any NaN counting as equal to any other.
    fn same_bits(a: (f64, Vector3<f64>), b: (f64, Vector3<f64>)) -> bool {
        let eq = |x: f64, y: f64| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
        eq(a.0, b.0) && (0..3).all(|k| eq(a.1[k], b.1[k]))
    }

    #[test]
    fn fast_evaluation_matches_the_plain_formula_bit_for_bit() {
        // A ball's distance on an uneven grid (7 × 5 × 9 nodes, 3 mm apart).
        let lo = Point3::new(-0.01, -0.004, -0.012);
        let grid = SdfGrid::build(lo, lo + Vector3::new(0.018, 0.012, 0.024), 0.003, |nodes| {
            nodes.iter().map(|n| n.coords.norm() - 0.006).collect()
        });
        assert_eq!(grid.dims, [7, 5, 9]);
        let max = grid.max_corner();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut points: Vec<Point3<f64>> = (0..20_000)
            .map(|_| {
                // Inside, on and well outside the box.
                Point3::from(Vector3::from_fn(|a, _| {
                    let span = max[a] - lo[a];
                    lo[a] + span * rng.gen_range(-0.6..1.6)
                }))
            })
            .collect();
        // Nodes, faces, corners and non-finite coordinates.
        points.extend([
            lo,
            max,
            Point3::new(lo.x, max.y, 0.0),
            Point3::new(0.0, 0.0, max.z),
            Point3::new(lo.x + 0.003, lo.y + 0.006, lo.z + 0.009),
            Point3::new(f64::NAN, 0.0, 0.0),
            Point3::new(0.0, f64::INFINITY, 0.0),
            Point3::new(0.0, 0.0, f64::NEG_INFINITY),
        ]);
        for p in &points {
            let (fast, reference) = (grid.eval_with_gradient(p), plain(&grid, p));
            assert!(same_bits(fast, reference), "at {p:?}: {fast:?} vs {reference:?}");
        }
    }
}
