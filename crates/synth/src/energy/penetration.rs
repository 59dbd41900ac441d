//! `E_pen`, hand–object penetration (DexVLG paper §4.3; the sphere approximation of cuRobo and
//! BODex): `E_pen = Σ_spheres max(0, rⱼ − d(cⱼ))`, with `cⱼ` a collision sphere's centre,
//! `rⱼ` its radius and `d` the object's signed distance (positive outside). Units: metres.

use nalgebra::Vector3;

use super::distance::DistanceSample;

/// `E_pen` and its gradient with respect to each sphere centre (written into `d_centers`).
pub fn penetration_energy(
    centers: &[DistanceSample],
    radii: &[f64],
    d_centers: &mut [Vector3<f64>],
) -> f64 {
    let mut energy = 0.0;
    for ((s, &r), d) in centers.iter().zip(radii).zip(d_centers.iter_mut()) {
        let depth = r - s.distance;
        if depth > 0.0 {
            energy += depth;
            *d = -s.gradient;
        } else {
            *d = Vector3::zeros();
        }
    }
    energy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn penetration_of_spheres_into_a_ball_is_their_overlap_depth() {
        // Ball of radius 5 cm; a 1 cm sphere centred 5.5 cm out overlaps by 5 mm, one at 7 cm not at all.
        let sample =
            |p: Vector3<f64>| DistanceSample { distance: p.norm() - 0.05, gradient: p.normalize() };
        let centers = [sample(Vector3::new(0.055, 0.0, 0.0)), sample(Vector3::new(0.0, 0.07, 0.0))];
        let mut d = [Vector3::zeros(); 2];
        let e = penetration_energy(&centers, &[0.01, 0.01], &mut d);
        assert!((e - 0.005).abs() < 1e-12);
        assert!((d[0] + Vector3::x()).norm() < 1e-12);
        assert_eq!(d[1], Vector3::zeros());
    }
}
