//! `E_spen`, self-penetration between the collision spheres of non-adjacent links (DexVLG
//! paper §4.3; DexGraspNet's self-penetration term on sphere sets):
//! `E_spen = Σ_pairs max(0, r_a + r_b − ‖c_a − c_b‖)`. Units: metres.

use nalgebra::{Point3, Vector3};

/// `E_spen` over the sphere `pairs` (indices into `centers` / `radii`), adding its gradient
/// with respect to each centre into `d_centers`.
pub fn self_penetration_energy(
    centers: &[Point3<f64>],
    radii: &[f64],
    pairs: &[(usize, usize)],
    d_centers: &mut [Vector3<f64>],
) -> f64 {
    let mut energy = 0.0;
    for &(a, b) in pairs {
        let delta = centers[a] - centers[b];
        let reach = radii[a] + radii[b];
        let dist_sq = delta.norm_squared();
        if dist_sq >= reach * reach {
            continue;
        }
        let dist = dist_sq.sqrt();
        energy += reach - dist;
        if dist > 1e-12 {
            let unit = delta / dist;
            d_centers[a] -= unit;
            d_centers[b] += unit;
        }
    }
    energy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlapping_pair_costs_its_overlap_and_separated_pair_nothing() {
        let centers =
            [Point3::new(0.0, 0.0, 0.0), Point3::new(0.015, 0.0, 0.0), Point3::new(0.1, 0.0, 0.0)];
        let radii = [0.01, 0.01, 0.01];
        let mut d = [Vector3::zeros(); 3];
        let e = self_penetration_energy(&centers, &radii, &[(0, 1), (0, 2)], &mut d);
        assert!((e - 0.005).abs() < 1e-12);
        assert!((d[0] - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((d[1] - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
        assert_eq!(d[2], Vector3::zeros());
    }
}
