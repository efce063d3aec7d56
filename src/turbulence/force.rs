//! The turbulence force of Eq. 9 (Fujisawa et al. §3.3), f_i = A (p_i / dt) e_i y(x_i),
//! "added as the external force term in equation (2)", in two models: the paper's, taken
//! literally, and a synthesis model that keeps its structure but does not accumulate.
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
//! a_i = f_i / m_i = A e_i y(x_i) / dt.                                   (paper)
//! ```
//!
//! The reading of p_i as the density rho_i (f_i a force per unit volume) gives the same
//! acceleration, so the two agree. With e_i in m^2/s^2 (see [`super::wavelet`]) and y
//! dimensionless, A e_i y is a velocity when the amplitude A is in s/m.
//!
//! Why the literal force runs away. Kim et al. add the synthesised velocity to the coarse one
//! once, for display; Eq. 9 adds it as a force, every step. The noise is fixed in space, so a
//! slow particle is pushed the same way step after step: write s for the velocity a particle
//! carries along the noise pattern and f for the fraction viscosity removes per step; then
//! s <- (1 - f) s + A e y settles at s = A e y / f, a thousand times the synthesised velocity
//! at f ~ 1e-3. The velocity differences this makes at the particle scale raise e_i, and with
//! it the push, quadratically, and viscosity damps only linearly: above a threshold in A e_i
//! the loop runs away. The threshold is low: the start-up waves of a weakly compressible scene
//! or an inflow reach it at A of a few hundredths (the paper scenes on the CPU, seed 0: the
//! moving ball blows up at A = 0.15 s/m within 0.06 s, before the ball moves, the valley at
//! A = 0.02 s/m), and below it the force changes the mean vorticity and wavelet energy by a
//! few percent at most.
//!
//! The synthesis model. Kim et al. never feed the synthesised velocity back: they analyse the
//! coarse flow and add the detail on top. Here each particle is given the velocity
//!
//! ```text
//! d_i = A |u_hat_i| y(x_i)                                               (synthesis)
//! ```
//!
//! each step, beside its SPH velocity u_i rather than into it: the particle drifts with
//! u_i + d_i, the SPH forces act on u_i and the wavelet analysis transforms u_i. The push is
//! therefore never summed over steps (d_i is replaced, not added to), nothing the SPH
//! viscosity does to u_i can make it grow, and the particle-scale detail of y, which particles
//! two spacings apart cannot carry as SPH velocity (an SPH velocity field at that scale is
//! what artificial viscosity removes first), survives as motion. The synthesised motion
//! reaches the SPH flow only through the pressure its displacements cause. The magnitude is the
//! wavelet coefficient's, |u_hat_i| = sqrt(2 e_i), rather than the energy: y's octaves already
//! carry Kolmogorov's 2^(-5/6) per octave of velocity (Eq. 8), so A |u_hat| y continues the
//! spectrum the particle resolves down the noise bands, and A is a pure number, the ratio of
//! the synthesised to the resolved small-scale velocity.
//!
//! Two readings were tried first and rejected (the moving ball on the CPU): d_i added to u_i
//! and replaced each step (the force m (d_i' - d_i) / dt) does not accumulate, but viscosity
//! takes d_i out of u_i within a few steps, so with d_i steady the force stops and the flow
//! loses what viscosity took: no more vorticity than plain SPH at A <= 0.2; analysing
//! u_i - d_i instead, so that the synthesis does not read itself back, turned that loss into
//! spurious energy, and the tank boiled at A = 1 (mean energy 2000 times the plain run's).

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// How the turbulence force acts (`[turbulence] model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TurbulenceModel {
    /// Eq. 9 literally: every step adds the velocity A e_i y(x_i) (A in s/m).
    Paper = 0,
    /// Every step gives the particle the velocity A |u_hat_i| y(x_i) beside its SPH velocity,
    /// which it drifts with (A a pure number).
    #[default]
    Synthesis = 1,
}

/// The acceleration of Eq. 9, A e_i y(x_i) / dt (m/s^2): `amplitude` A (s/m), the step `dt`
/// (s), the particle's wavelet energy e_i (m^2/s^2) and the turbulence function y(x_i) of
/// Eq. 8.
#[inline]
pub fn acceleration(amplitude: f32, dt: f32, energy: f32, y: Vec3) -> Vec3 {
    y * (amplitude * energy / dt)
}

/// The velocity the synthesis model gives a particle, A |u_hat_i| y(x_i) (m/s), with
/// |u_hat_i| = sqrt(2 e_i) (Eq. 4).
#[inline]
pub fn synthesised_velocity(amplitude: f32, energy: f32, y: Vec3) -> Vec3 {
    y * (amplitude * (2.0 * energy.max(0.0)).sqrt())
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

    /// The synthesised velocity scales with |u_hat| = sqrt(2 e): four times the energy, twice
    /// the velocity; no energy, none.
    #[test]
    fn synthesised_velocity_scales_with_the_wavelet_coefficient() {
        let y = Vec3::new(0.0, 2.0, 0.0);
        let d1 = synthesised_velocity(0.3, 0.01, y);
        let d4 = synthesised_velocity(0.3, 0.04, y);
        assert!((d4 - 2.0 * d1).length() < 1e-7);
        assert_eq!(synthesised_velocity(0.3, 0.0, y), Vec3::ZERO);
    }
}
