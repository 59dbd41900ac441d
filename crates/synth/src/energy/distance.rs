//! `E_dis`, the distance term (DexVLG paper §4.3, appendix A; DexGraspNet eq. 4):
//! `E_dis = Σ_tips |d(tip)| + w_palm · Σ_palm |d(palm) − d₀|`, with `d` the object's signed
//! distance (metres, positive outside) and `d₀` the target palm clearance (2 mm by default; see
//! `EnergyConfig::palm_distance` for why not the paper's 1 cm). By default the fingertips'
//! `d` is instead the distance to the target part's surface (`EnergyConfig::tips_to_part`; the
//! caller passes those samples in). Units: metres.

use nalgebra::Vector3;

/// One contact point's signed distance (metres) and its gradient (unit-ish, dimensionless).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistanceSample {
    /// Signed distance to the object, metres, positive outside.
    pub distance: f64,
    /// Gradient of the signed distance at the point.
    pub gradient: Vector3<f64>,
}

/// `E_dis` and its gradient with respect to each tip and palm point (written into `d_tips` /
/// `d_palm`, overwritten).
pub fn distance_energy(
    tips: &[DistanceSample],
    palm: &[DistanceSample],
    w_palm: f64,
    palm_distance: f64,
    d_tips: &mut [Vector3<f64>],
    d_palm: &mut [Vector3<f64>],
) -> f64 {
    let mut energy = 0.0;
    for (s, d) in tips.iter().zip(d_tips.iter_mut()) {
        energy += s.distance.abs();
        *d = s.distance.signum() * s.gradient;
    }
    for (s, d) in palm.iter().zip(d_palm.iter_mut()) {
        let gap = s.distance - palm_distance;
        energy += w_palm * gap.abs();
        *d = w_palm * gap.signum() * s.gradient;
    }
    energy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_energy_on_a_sphere_is_the_gap_to_the_surface() {
        // Sphere of radius 5 cm at the origin: d(p) = |p| − r, ∇d = p / |p|.
        let r = 0.05;
        let sample =
            |p: Vector3<f64>| DistanceSample { distance: p.norm() - r, gradient: p.normalize() };
        let tips = [sample(Vector3::new(0.0, 0.0, 0.06)), sample(Vector3::new(0.045, 0.0, 0.0))];
        let palm = [sample(Vector3::new(0.0, -0.08, 0.0))];
        let mut dt = [Vector3::zeros(); 2];
        let mut dp = [Vector3::zeros(); 1];
        let e = distance_energy(&tips, &palm, 2.0, 0.01, &mut dt, &mut dp);
        assert!((e - (0.01 + 0.005 + 2.0 * 0.02)).abs() < 1e-12);
        assert!((dt[0] - Vector3::z()).norm() < 1e-12);
        assert!((dt[1] + Vector3::x()).norm() < 1e-12);
        assert!((dp[0] + 2.0 * Vector3::<f64>::y()).norm() < 1e-12);
    }
}
