//! `E_dir`, contact direction (DexVLG paper §4.3, appendix A): `E_dir = Σᵢ (1 − cᵢ·Nᵢ)` with
//! `cᵢ` the inward object normal at contact `i` (the direction the finger pushes) and `Nᵢ` the
//! outward front normal of the link that carries the contact. Dimensionless.

use nalgebra::Vector3;

/// `E_dir` and its gradient with respect to each link normal `Nᵢ` (written into `d_link_normals`;
/// the gradient with respect to `cᵢ` is `−Nᵢ`).
pub fn direction_energy(
    contact_normals: &[Vector3<f64>],
    link_normals: &[Vector3<f64>],
    d_link_normals: &mut [Vector3<f64>],
) -> f64 {
    let mut energy = 0.0;
    for ((c, n), d) in contact_normals.iter().zip(link_normals).zip(d_link_normals.iter_mut()) {
        energy += 1.0 - c.dot(n);
        *d = -c;
    }
    energy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aligned_costs_zero_opposed_costs_two() {
        let c = [Vector3::z(), Vector3::z(), Vector3::z()];
        let n = [Vector3::z(), -Vector3::z(), Vector3::x()];
        let mut d = [Vector3::zeros(); 3];
        let e = direction_energy(&c, &n, &mut d);
        assert!((e - 3.0).abs() < 1e-12);
        assert_eq!(d[0], -Vector3::z());
    }
}
