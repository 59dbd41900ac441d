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

    #[inline]
    fn at(&self, i: usize, j: usize, k: usize) -> f64 {
        f64::from(self.values[i + self.dims[0] * (j + self.dims[1] * k)])
    }

    /// Signed distance at `p`, m (trilinear inside the grid, see the module doc outside).
    pub fn eval(&self, p: &Point3<f64>) -> f64 {
        self.eval_with_gradient(p).0
    }

    /// Signed distance at `p` and the exact gradient of the interpolant (unit-free).
    pub fn eval_with_gradient(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        if self.values.is_empty() {
            return (f64::INFINITY, Vector3::zeros());
        }
        let q = p.coords.sup(&self.origin.coords).inf(&self.max_corner().coords);
        let d = p.coords - q;
        let (v, mut g) = self.trilinear(&Point3::from(q));
        let dn = d.norm();
        if dn > 0.0 {
            // f(p) = v(clamp(p)) + |p − clamp(p)|: along clamped axes the interpolant is
            // constant and the gradient is that of the distance to the box.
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

    /// Trilinear interpolation and its gradient at a point inside the grid box.
    fn trilinear(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        let rel = (p - self.origin) / self.spacing;
        let mut base = [0usize; 3];
        let mut t = [0.0f64; 3];
        for a in 0..3 {
            let cells = self.dims[a] - 1;
            let c = rel[a].floor().clamp(0.0, (cells - 1) as f64);
            base[a] = c as usize;
            t[a] = (rel[a] - c).clamp(0.0, 1.0);
        }
        let [i, j, k] = base;
        let c000 = self.at(i, j, k);
        let c100 = self.at(i + 1, j, k);
        let c010 = self.at(i, j + 1, k);
        let c110 = self.at(i + 1, j + 1, k);
        let c001 = self.at(i, j, k + 1);
        let c101 = self.at(i + 1, j, k + 1);
        let c011 = self.at(i, j + 1, k + 1);
        let c111 = self.at(i + 1, j + 1, k + 1);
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
        (v, Vector3::new(dx, dy, dz) / self.spacing)
    }
}
