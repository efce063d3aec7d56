//! The turbulence force of Eq. 9 (Fujisawa et al. §3.3), f_i = A (p_i / dt) e_i y(x_i),
//! "added as the external force term in equation (2)".
//!
//! How p_i is read. The paper uses p for the pressure in Eq. 2, but a pressure makes no sense
//! here: it is zero at the free surface, where the turbulence shows, and p e y / dt is neither
//! a force nor an acceleration. In §3.4 the paper names SPH particle i p_i^0, "the energy of
//! each particle, p^0": p_i is particle i, standing for its mass m_i, what the force
//! accelerates. Then f_i dt = m_i A e_i y(x_i): one step's impulse adds the velocity
//! A e_i y(x_i), the additive synthesis u += e y of Kim et al. 2008 made a force, and the
//! acceleration of Eq. 2 is
//!
//! ```text
//! a_i = f_i / m_i = A e_i y(x_i) / dt.
//! ```
//!
//! The reading of p_i as the density rho_i (f_i a force per unit volume) gives the same
//! acceleration, so the two agree. With e_i in m^2/s^2 (see [`super::wavelet`]) and y
//! dimensionless, A e_i y is a velocity when the amplitude A is in s/m.
//!
//! Stability. Each step adds A e_i y(x_i) to the velocity, and the noise is fixed in space, so
//! a slow particle is pushed the same way step after step; the velocity differences this
//! makes at the particle scale raise e_i, quadratically, and with it the push. Viscosity
//! damps the differences only linearly, so above a threshold in A e_i the loop runs away. The
//! threshold is low: the start-up waves of a weakly compressible scene or an inflow reach it
//! at A of a few hundredths (the paper scenes on the CPU, seed 0: the moving ball blows up
//! at A = 0.15 s/m within 0.06 s, before the ball moves, the valley at A = 0.02 s/m), and below
//! it the force changes the mean vorticity and wavelet energy by a few percent at most.

use glam::Vec3;

/// The acceleration of Eq. 9, A e_i y(x_i) / dt (m/s^2): `amplitude` A (s/m), the step `dt`
/// (s), the particle's wavelet energy e_i (m^2/s^2) and the turbulence function y(x_i) of
/// Eq. 8.
#[inline]
pub fn acceleration(amplitude: f32, dt: f32, energy: f32, y: Vec3) -> Vec3 {
    y * (amplitude * energy / dt)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One step's velocity increment, a dt = A e y, is independent of the step, and A = 0
    /// adds nothing.
    #[test]
    fn one_step_adds_the_velocity_a_e_y_whatever_the_step() {
        let y = Vec3::new(1.5, -2.0, 0.25);
        let (a, e) = (0.8, 0.05);
        for dt in [1e-3, 5e-4, 1.25e-4] {
            let dv = acceleration(a, dt, e, y) * dt;
            assert!((dv - y * (a * e)).length() < 1e-6, "dt {dt}: {dv}");
        }
        assert_eq!(acceleration(0.0, 1e-3, e, y), Vec3::ZERO);
    }
}
