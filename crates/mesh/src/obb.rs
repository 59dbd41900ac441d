//! Minimum-volume oriented bounding boxes by the DexGraspNet 3.0 method: candidate x-axes on a
//! Fibonacci lattice; for each, the tightest box over in-plane rotations of the two remaining
//! axes, found with rotating calipers on the convex hull of the points projected onto the plane
//! normal to x; keep the minimum volume.
//!
//! Two documented departures from the paper, both making the box tighter, never looser:
//! - x and −x give the same box, so the lattice's 256 directions are spread over a hemisphere
//!   (twice the angular density of a full-sphere lattice).
//! - The three coordinate axes are added to the candidates, and among equally tight boxes
//!   (symmetric parts such as cylinders) the one closest to the coordinate axes is kept.
//! - The best lattice direction is refined by a local pattern search (step halving from half the
//!   lattice spacing down to 1e-5 rad), so a box part is recovered to within rounding rather than
//!   the ~9° lattice spacing.

use nalgebra::{Point3, Vector2, Vector3};

use crate::Obb;

/// Number of candidate x-axis directions (DexGraspNet 3.0 uses 256).
pub const OBB_DIRECTIONS: usize = 256;

/// Direction `i` of an `n`-point Fibonacci lattice on the upper unit hemisphere.
pub fn fibonacci_direction(i: usize, n: usize) -> Vector3<f64> {
    let golden_angle = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let z = 1.0 - (i as f64 + 0.5) / n as f64;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = golden_angle * i as f64;
    Vector3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Two unit vectors completing `x` to an orthonormal basis (deterministic choice).
fn complete_basis(x: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if x.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u = x.cross(&helper).normalize();
    let v = x.cross(&u);
    (u, v)
}

/// Convex hull of 2-D points (Andrew's monotone chain), counter-clockwise, no collinear points.
fn hull2(points: &mut [Vector2<f64>]) -> Vec<Vector2<f64>> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut hull: Vec<Vector2<f64>> = Vec::with_capacity(points.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Vector2<f64>>> =
            if pass == 0 { Box::new(points.iter()) } else { Box::new(points.iter().rev()) };
        for p in iter {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop();
    }
    hull
}

/// A candidate box: x-axis, in-plane axes and their extents and centre.
#[derive(Clone, Copy)]
struct Candidate {
    volume: f64,
    axes: [Vector3<f64>; 3],
    lo: Vector3<f64>,
    hi: Vector3<f64>,
}

/// The tightest box with x-axis `x`: rotating calipers over the projected hull's edges (the
/// minimum-area enclosing rectangle has a side flush with a hull edge, Freeman & Shapira 1975).
fn box_for_axis(points: &[Point3<f64>], x: &Vector3<f64>) -> Candidate {
    let (u, v) = complete_basis(x);
    let (mut xlo, mut xhi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut projected: Vec<Vector2<f64>> = points
        .iter()
        .map(|p| {
            let t = x.dot(&p.coords);
            xlo = xlo.min(t);
            xhi = xhi.max(t);
            Vector2::new(u.dot(&p.coords), v.dot(&p.coords))
        })
        .collect();
    let hull = hull2(&mut projected);
    let mut best: Option<(f64, Vector2<f64>, [f64; 4])> = None;
    let n = hull.len();
    let edge_dirs: Vec<Vector2<f64>> = if n >= 3 {
        (0..n).filter_map(|i| (hull[(i + 1) % n] - hull[i]).try_normalize(0.0)).collect()
    } else {
        vec![Vector2::x()]
    };
    for e in edge_dirs {
        let f = Vector2::new(-e.y, e.x);
        let (mut alo, mut ahi, mut blo, mut bhi) =
            (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for q in &hull {
            let a = e.dot(q);
            let b = f.dot(q);
            alo = alo.min(a);
            ahi = ahi.max(a);
            blo = blo.min(b);
            bhi = bhi.max(b);
        }
        let area = (ahi - alo) * (bhi - blo);
        let better = match &best {
            None => true,
            Some((a, be, _)) => {
                area < *a * (1.0 - TIE)
                    || (area <= *a * (1.0 + TIE)
                        && alignment(&(u * e.x + v * e.y))
                            > alignment(&(u * be.x + v * be.y)) + 1e-12)
            }
        };
        if better {
            best = Some((area, e, [alo, ahi, blo, bhi]));
        }
    }
    let (area, e, [alo, ahi, blo, bhi]) = best.unwrap_or((0.0, Vector2::x(), [0.0; 4]));
    let a3 = u * e.x + v * e.y;
    let b3 = u * -e.y + v * e.x;
    Candidate {
        volume: (xhi - xlo) * area,
        axes: [*x, a3, b3],
        lo: Vector3::new(xlo, alo, blo),
        hi: Vector3::new(xhi, ahi, bhi),
    }
}

/// Relative difference below which two boxes count as equally tight (1e-5: well above the
/// rounding of coordinates stored with 7 decimals, well below any real difference in fit).
const TIE: f64 = 1e-5;

/// How close a unit vector is to a coordinate axis (1 when it is one).
fn alignment(v: &Vector3<f64>) -> f64 {
    v.amax()
}

/// Among equally tight boxes, the one closest to the coordinate axes wins, so symmetric parts
/// (cylinders, whose boxes may turn freely) get reproducible, axis-aligned boxes when possible.
fn better(c: &Candidate, best: &Candidate) -> bool {
    let score = |c: &Candidate| c.axes.iter().map(alignment).sum::<f64>();
    c.volume < best.volume * (1.0 - TIE)
        || (c.volume <= best.volume * (1.0 + TIE) && score(c) > score(best) + 1e-12)
}

/// Unit vector obtained by tilting `x` by angles `(a, b)` rad about its two basis vectors.
fn tilt(x: &Vector3<f64>, a: f64, b: f64) -> Vector3<f64> {
    let (u, v) = complete_basis(x);
    (x + u * a.tan() + v * b.tan()).normalize()
}

/// Up to this many points the box is searched on their exact convex hull. Beyond, the search
/// runs on [`extreme_points`] instead: the exact hull of a finely tessellated part can have
/// hundreds of thousands of vertices, and its cost grows with points × hull vertices (a 250 000
/// vertex sphere took 18 s). The box found is then measured over every point, so it always
/// encloses the part; only its orientation can be off the optimum, by what the reduced set
/// misses of the hull (see [`EXTREME_DIRECTIONS`]).
pub const OBB_EXACT_POINTS: usize = 4096;

/// Directions (on a hemisphere, each taken both ways) whose extreme points stand for a large
/// point set. Their largest angular gap is about 0.11 rad, so the reduced hull lies within about
/// 0.6 % of the part's diameter of the exact one (1 − cos 0.11).
pub const EXTREME_DIRECTIONS: usize = 1024;

/// The points of `points` extreme along each of [`EXTREME_DIRECTIONS`] directions and their
/// opposites, in input order without repeats: a subset of the convex hull's vertices.
pub fn extreme_points(points: &[Point3<f64>]) -> Vec<Point3<f64>> {
    use rayon::prelude::*;
    let directions: Vec<Vector3<f64>> =
        (0..EXTREME_DIRECTIONS).map(|i| fibonacci_direction(i, EXTREME_DIRECTIONS)).collect();
    // Per direction: (max, its point, min, its point); ties keep the first point, so the result
    // does not depend on how rayon splits the work.
    type Extremes = Vec<(f64, usize, f64, usize)>;
    let fresh = || vec![(f64::NEG_INFINITY, 0, f64::INFINITY, 0); EXTREME_DIRECTIONS];
    let merge = |mut a: Extremes, b: Extremes| {
        for (x, y) in a.iter_mut().zip(b) {
            if y.0 > x.0 || (y.0 == x.0 && y.1 < x.1) {
                (x.0, x.1) = (y.0, y.1);
            }
            if y.2 < x.2 || (y.2 == x.2 && y.3 < x.3) {
                (x.2, x.3) = (y.2, y.3);
            }
        }
        a
    };
    let extremes = points
        .par_iter()
        .enumerate()
        .with_min_len(4096)
        .fold(fresh, |mut acc, (k, p)| {
            for (d, e) in directions.iter().zip(acc.iter_mut()) {
                let t = d.dot(&p.coords);
                if t > e.0 {
                    (e.0, e.1) = (t, k);
                }
                if t < e.2 {
                    (e.2, e.3) = (t, k);
                }
            }
            acc
        })
        .reduce(fresh, merge);
    let mut chosen: Vec<usize> = extremes.iter().flat_map(|e| [e.1, e.3]).collect();
    chosen.sort_unstable();
    chosen.dedup();
    chosen.into_iter().map(|k| points[k]).collect()
}

/// `c`'s axes with the extents of `points` along them.
fn measured(c: &Candidate, points: &[Point3<f64>]) -> Candidate {
    let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
    for p in points {
        let t = Vector3::new(
            c.axes[0].dot(&p.coords),
            c.axes[1].dot(&p.coords),
            c.axes[2].dot(&p.coords),
        );
        lo = lo.inf(&t);
        hi = hi.sup(&t);
    }
    let e = hi - lo;
    Candidate { volume: e.x * e.y * e.z, axes: c.axes, lo, hi }
}

/// Fits the minimum-volume oriented bounding box of `points` (see the module doc; above
/// [`OBB_EXACT_POINTS`] points the orientation is searched on their [`extreme_points`]).
/// Returns `None` for an empty slice.
pub fn fit_obb(points: &[Point3<f64>]) -> Option<Obb> {
    if points.is_empty() {
        return None;
    }
    let reduced = points.len() > OBB_EXACT_POINTS;
    let searched = if reduced { extreme_points(points) } else { points.to_vec() };
    // Only hull vertices matter; fall back to all points when the hull is degenerate (flat).
    let hull_points = match parry3d_f64::transformation::try_convex_hull(&searched) {
        Ok((v, _)) if v.len() >= 4 => v,
        _ => searched,
    };
    // The lattice plus the three coordinate axes (so axis-aligned parts get exact boxes).
    let candidates = (0..OBB_DIRECTIONS).map(|i| fibonacci_direction(i, OBB_DIRECTIONS)).chain([
        Vector3::x(),
        Vector3::y(),
        Vector3::z(),
    ]);
    let mut best: Option<Candidate> = None;
    for x in candidates {
        let c = box_for_axis(&hull_points, &x);
        if best.as_ref().is_none_or(|b| better(&c, b)) {
            best = Some(c);
        }
    }
    let mut best = best?;
    // Local refinement around the best lattice direction (pattern search, step halving).
    let mut step = 0.08;
    while step > 1e-5 {
        let x = best.axes[0];
        let mut improved = false;
        for (a, b) in [(step, 0.0), (-step, 0.0), (0.0, step), (0.0, -step)] {
            let c = box_for_axis(&hull_points, &tilt(&x, a, b));
            if c.volume < best.volume * (1.0 - TIE) {
                best = c;
                improved = true;
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    if reduced {
        best = measured(&best, points);
    }
    Some(canonical(&best))
}

/// Sorts the axes by decreasing extent and fixes signs: each of the first two axes has its
/// largest-magnitude component positive; the third is their cross product (right-handed).
fn canonical(c: &Candidate) -> Obb {
    let ext = c.hi - c.lo;
    let mid = (c.hi + c.lo) * 0.5;
    let center = Point3::from(c.axes[0] * mid[0] + c.axes[1] * mid[1] + c.axes[2] * mid[2]);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| ext[b].total_cmp(&ext[a]));
    let fix_sign = |v: Vector3<f64>| {
        let k = v.iamax();
        if v[k] < 0.0 {
            -v
        } else {
            v
        }
    };
    let a0 = fix_sign(c.axes[order[0]]);
    let a1 = fix_sign(c.axes[order[1]]);
    let a2 = a0.cross(&a1);
    Obb {
        center,
        axes: [a0, a1, a2],
        extents: Vector3::new(ext[order[0]], ext[order[1]], ext[order[2]]),
    }
}
