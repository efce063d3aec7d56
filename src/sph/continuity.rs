//! The continuity equation of weakly compressible SPH (Monaghan 1992), the alternative to
//! summing the density: d rho_i / dt = sum_j m v_ij . grad W_ij + sum_b Psi_b v_ib . grad W_ib,
//! with the density diffusion of Molteni & Colagrossi (2009) between fluid particles against
//! the acoustic noise of the integrated density, less its hydrostatic part (Fourtakas et al.
//! 2019, "dynamic density"), which the diffusion would otherwise carry up a resting column.
//! Each function is one neighbour's contribution to d rho_i / dt.

use super::kernel::grad_w;
use glam::Vec3A;

/// What the fluid pairs of one particle share.
#[derive(Debug, Clone, Copy)]
pub struct Diffusion {
    /// delta h_s c_0 (m^2/s), h_s = h / 2 the cubic spline's smoothing length; 0 turns the
    /// diffusion off.
    pub coefficient: f32,
    /// rho_0 g / c_0^2 (kg/m^4 along g): the hydrostatic density gradient, so that
    /// rho^H_j - rho^H_i = rho_0 g . (x_j - x_i) / c_0^2, Fourtakas et al.'s hydrostatic density
    /// difference to first order in rho_0 |g| h / B.
    pub hydrostatic: Vec3A,
}

/// d rho_i / dt from fluid neighbour j: m v_ij . grad W_ij plus the diffusion
/// delta h_s c_0 2 (rho_j - rho_i - (rho^H_j - rho^H_i)) (x_ji . grad W_ij) / (|x_ij|^2 +
/// 0.01 h^2) m / rho_j, which moves density from the denser particle to the other.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn fluid_rate(
    m: f32,
    rho_i: f32,
    rho_j: f32,
    v_ij: Vec3A,
    x_ij: Vec3A,
    r: f32,
    h: f32,
    diffusion: Diffusion,
) -> f32 {
    let g = grad_w(x_ij, r, h);
    let dynamic = rho_j - rho_i + diffusion.hydrostatic.dot(x_ij);
    let psi = 2.0 * dynamic * -x_ij.dot(g) / (x_ij.length_squared() + 0.01 * h * h);
    m * v_ij.dot(g) + diffusion.coefficient * psi * m / rho_j
}

/// d rho_i / dt from boundary particle b (the time derivative of its Psi_b W_ib term in the
/// summed density): Psi_b (v_i - v_b) . grad W_ib. No diffusion crosses a wall.
#[inline]
pub fn wall_rate(psi_b: f32, v_ib: Vec3A, x_ib: Vec3A, r: f32, h: f32) -> f32 {
    psi_b * v_ib.dot(grad_w(x_ib, r, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    const OFF: Diffusion = Diffusion {
        coefficient: 0.0,
        hydrostatic: Vec3A::ZERO,
    };

    /// Approaching particles compress each other, separating ones expand.
    #[test]
    fn approach_raises_the_density() {
        let x_ij = Vec3A::new(0.01, 0.0, 0.0);
        let closing = -Vec3A::X;
        assert!(fluid_rate(1e-3, 1000.0, 1000.0, closing, x_ij, 0.01, 0.02, OFF) > 0.0);
        assert!(fluid_rate(1e-3, 1000.0, 1000.0, -closing, x_ij, 0.01, 0.02, OFF) < 0.0);
        assert!(wall_rate(1e-3, closing, x_ij, 0.01, 0.02) > 0.0);
    }

    /// The diffusion moves density from the denser particle to the other and conserves it
    /// between a pair of equal volumes, and it leaves a hydrostatic density difference alone.
    #[test]
    fn diffusion_evens_out_the_dynamic_density_only() {
        let (m, h) = (1e-3, 0.02);
        let x_ij = Vec3A::new(0.003, 0.008, 0.0);
        let r = x_ij.length();
        let on = Diffusion {
            coefficient: 0.1 * 0.01 * 30.0,
            hydrostatic: Vec3A::ZERO,
        };
        let into_i = fluid_rate(m, 1000.0, 1010.0, Vec3A::ZERO, x_ij, r, h, on);
        let into_j = fluid_rate(m, 1010.0, 1000.0, Vec3A::ZERO, -x_ij, r, h, on);
        assert!(into_i > 0.0 && into_j < 0.0);
        assert!((into_i * 1010.0 + into_j * 1000.0).abs() < 1e-4 * into_i.abs());
        // j lies 8 mm below i in a resting column with c_0 = 20 m/s: it is denser by
        // rho_0 g 0.008 / c_0^2, which the diffusion must not even out.
        let g = Vec3A::new(0.0, -9.81, 0.0);
        let hydrostatic = g * (1000.0 / (20.0 * 20.0));
        let resting = Diffusion { hydrostatic, ..on };
        let rho_j = 1000.0 + hydrostatic.dot(-x_ij);
        let rate = fluid_rate(m, 1000.0, rho_j, Vec3A::ZERO, x_ij, r, h, resting);
        let plain = fluid_rate(m, 1000.0, rho_j, Vec3A::ZERO, x_ij, r, h, on);
        assert!(rate.abs() < 1e-3 * plain.abs(), "{rate} vs {plain}");
    }
}
