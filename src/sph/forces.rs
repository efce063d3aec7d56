//! Pair terms of the momentum equation (paper Eq. 2) in weakly compressible SPH
//! (Becker & Teschner 2007): the symmetric pressure gradient and Monaghan's artificial
//! viscosity, between fluid particles and against boundary particles (Akinci et al. 2012).
//! Each function is one neighbour's contribution to the acceleration of particle i.

use super::kernel::grad_w;
use glam::Vec3A;

/// Monaghan's (1992) artificial viscosity Pi_ij as used by Becker & Teschner (2007, Eq. 11):
/// for approaching particles, Pi = -nu (v_ij . x_ij) / (|x_ij|^2 + 0.01 h^2) with
/// nu = 2 alpha h c_0 / (rho_i + rho_j); zero when they separate.
#[inline]
pub fn artificial_viscosity(
    v_ij: Vec3A,
    x_ij: Vec3A,
    rho_i: f32,
    rho_j: f32,
    h: f32,
    alpha: f32,
    c0: f32,
) -> f32 {
    let vx = v_ij.dot(x_ij);
    if vx >= 0.0 {
        return 0.0;
    }
    let nu = 2.0 * alpha * h * c0 / (rho_i + rho_j);
    -nu * vx / (x_ij.length_squared() + 0.01 * h * h)
}

/// Acceleration of i from fluid neighbour j: -m (p_i / rho_i^2 + p_j / rho_j^2 + Pi_ij) grad W.
#[inline]
pub fn fluid_pair(
    m: f32,
    pi_rho2: f32,
    pj_rho2: f32,
    visc: f32,
    x_ij: Vec3A,
    r: f32,
    h: f32,
) -> Vec3A {
    grad_w(x_ij, r, h) * (-m * (pi_rho2 + pj_rho2 + visc))
}

/// Acceleration of i from boundary particle b with Psi_b = rho_0 V_b (Akinci et al. 2012,
/// Eq. 10 and 11-13), with the wall's own pressure term p_b / rho_0^2 from
/// [`wall_pressure`]: -Psi_b (p_i / rho_i^2 + p_b / rho_0^2 + Pi_ib) grad W.
#[inline]
pub fn boundary_pair(
    psi_b: f32,
    pi_rho2: f32,
    pb_rho2: f32,
    visc: f32,
    x_ib: Vec3A,
    r: f32,
    h: f32,
) -> Vec3A {
    grad_w(x_ib, r, h) * (-psi_b * (pi_rho2 + pb_rho2 + visc))
}

/// The pressure of a wall particle extrapolated from the fluid around it (Adami, Hu & Adams
/// 2012, Eq. 27, wall acceleration neglected): p_b = (sum_f p_f W_bf + g . sum_f rho_f (x_b -
/// x_f) W_bf) / sum_f W_bf, or 0 with no fluid neighbour. The sums are the arguments, so that
/// every backend accumulates them in its own neighbour loop. With it, a fluid particle beside
/// a wall feels the vertical pressure gradient that the missing half of its kernel would give,
/// and a resting column holds rho g d.
#[inline]
pub fn wall_pressure(sum_pw: f32, sum_rho_rw: Vec3A, sum_w: f32, gravity: Vec3A) -> f32 {
    if sum_w > 0.0 {
        ((sum_pw + gravity.dot(sum_rho_rw)) / sum_w).max(0.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pressure pushes particles apart, symmetrically: the pair forces are equal and opposite.
    #[test]
    fn pressure_pair_is_repulsive_and_antisymmetric() {
        let x_ij = Vec3A::new(0.01, 0.005, 0.0);
        let a_i = fluid_pair(1.0, 1.0, 2.0, 0.0, x_ij, x_ij.length(), 0.04);
        let a_j = fluid_pair(1.0, 2.0, 1.0, 0.0, -x_ij, x_ij.length(), 0.04);
        assert!(a_i.dot(x_ij) > 0.0);
        assert!((a_i + a_j).length() < 1e-6 * a_i.length());
    }

    /// Viscosity acts only between approaching particles and brakes their approach.
    #[test]
    fn viscosity_damps_approach_only() {
        let x_ij = Vec3A::new(0.01, 0.0, 0.0);
        let approaching = Vec3A::new(-1.0, 0.0, 0.0);
        let pi = artificial_viscosity(approaching, x_ij, 1000.0, 1000.0, 0.04, 0.1, 20.0);
        assert!(pi > 0.0);
        assert!(fluid_pair(1.0, 0.0, 0.0, pi, x_ij, x_ij.length(), 0.04).dot(x_ij) > 0.0);
        assert_eq!(
            artificial_viscosity(-approaching, x_ij, 1000.0, 1000.0, 0.04, 0.1, 20.0),
            0.0
        );
    }
}
