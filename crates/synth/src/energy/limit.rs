//! `E_limit`, joint-limit violation (DexVLG paper §4.3; DexGraspNet eq. 6):
//! `E_limit = Σⱼ max(0, qⱼ − q̄ⱼ) + max(0, q̲ⱼ − qⱼ)`. Units: radians.

/// `E_limit` and its gradient with respect to each joint (added into `d_joints`).
pub fn limit_energy(joints: &[f64], limits: &[(f64, f64)], d_joints: &mut [f64]) -> f64 {
    let mut energy = 0.0;
    for ((&q, &(lo, hi)), d) in joints.iter().zip(limits).zip(d_joints.iter_mut()) {
        if q > hi {
            energy += q - hi;
            *d += 1.0;
        } else if q < lo {
            energy += lo - q;
            *d -= 1.0;
        }
    }
    energy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn violations_add_up_and_inside_costs_nothing() {
        let mut d = [0.0; 3];
        let e = limit_energy(&[0.5, 1.7, -0.3], &[(0.0, 1.0), (0.0, 1.5), (-0.2, 0.2)], &mut d);
        assert!((e - 0.3).abs() < 1e-12);
        assert_eq!(d, [0.0, 1.0, -1.0]);
    }
}
