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
//! The synthesis model. Each particle carries the velocity d_i it was given by the turbulence,
//! and each step replaces it by the newly synthesised one instead of adding to it:
//!
//! ```text
//! d_i' = A |u_hat_i| y(x_i),   a_i = (d_i' - d_i) / dt,   d_i <- d_i'.   (synthesis)
//! ```
//!
//! Along a particle's path the impulses telescope: the velocity the force has added up to any
//! time is the current d_i less whatever the fluid's own dynamics took from it, never more than
//! A |u_hat_i| |y|, however many steps are taken; s <- (1 - f) s + (d' - d) settles at d, not
//! at d / f. A particle at rest in still water gets no push once its d is in place, one moving
//! through the noise pattern is driven at the rate it crosses it, which is where the paper's
//! sub-particle-scale eddies belong (behind the ball, down the valley). The magnitude is the
//! wavelet coefficient's, |u_hat_i| = sqrt(2 e_i), rather than the energy: y's octaves already
//! carry Kolmogorov's 2^(-5/6) per octave of velocity (Eq. 8), so A |u_hat| y continues the
//! spectrum the particle resolves down the noise bands, and A is a pure number: the ratio of
//! the synthesised to the resolved small-scale velocity. As in Kim et al., whose synthesis
//! analyses the coarse flow and adds detail the analysis never sees, the wavelet energy is
//! taken of the resolved velocity u_i - d_i ([`crate::backend::Backend::wavelet_energy`]): the
//! finest octave of y varies from particle to particle, so a transform of u_i itself would
//! read d_i back as small-scale energy, |u_hat|' = |u_hat| + G A |u_hat| with G ~ |y| ~ 4, and
//! grow geometrically, step after step, once A > 1 / G (the moving ball blew up at A = 0.3).
//! The synthesised motion reaches the resolved flow only through the SPH forces it causes.

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// How the turbulence force acts (`[turbulence] model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TurbulenceModel {
    /// Eq. 9 literally: every step adds the velocity A e_i y(x_i) (A in s/m).
    Paper = 0,
    /// Every step replaces the velocity the turbulence gave the particle by
    /// A |u_hat_i| y(x_i) (A a pure number).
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

/// One step of the synthesis model for a particle of wavelet energy `energy` (m^2/s^2) at
/// turbulence function `y` carrying the synthesised velocity `carried` (m/s): the
/// acceleration (m/s^2) that moves it towards A |u_hat| y at the eddies' turnover rate
/// |u_hat| / `eddy` (`eddy` the size of the finest synthesised eddy, m), or within the step
/// where that is faster, and the synthesised velocity the particle then carries.
#[inline]
pub fn synthesis_step(
    amplitude: f32,
    energy: f32,
    y: Vec3,
    carried: Vec3,
    dt: f32,
    eddy: f32,
) -> (Vec3, Vec3) {
    let target = synthesised_velocity(amplitude, energy, y);
    let rate = ((2.0 * energy.max(0.0)).sqrt() / eddy).min(1.0 / dt);
    let a = (target - carried) * rate;
    (a, carried + a * dt)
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

    /// The synthesis model's impulses telescope: over any number of steps at a fixed energy
    /// and noise the velocity added approaches A |u_hat| y and never passes it, where the
    /// paper's grows with the step count; it gets there at the eddies' turnover rate.
    #[test]
    fn synthesis_adds_the_synthesised_velocity_once_however_many_steps() {
        let y = Vec3::new(0.5, 1.0, -0.75);
        let (a, e, dt, eddy): (f32, f32, f32, f32) = (0.5, 0.02, 1e-3, 0.02);
        let target = y * (a * (2.0 * e).sqrt());
        let turnover_steps = (eddy / (2.0 * e).sqrt() / dt).round() as i32;
        let (mut v_synthesis, mut v_paper, mut carried) = (Vec3::ZERO, Vec3::ZERO, Vec3::ZERO);
        for step in 1..=1000 {
            let (acc, next) = synthesis_step(a, e, y, carried, dt, eddy);
            v_synthesis += acc * dt;
            carried = next;
            assert!(v_synthesis.length() <= target.length() * (1.0 + 1e-5));
            if step == turnover_steps {
                let expected = 1.0 - (1.0 - 1.0 / turnover_steps as f32).powi(step);
                assert!((v_synthesis.length() / target.length() - expected).abs() < 1e-4);
            }
            v_paper += acceleration(a, dt, e, y) * dt;
        }
        assert!(
            (v_synthesis - target).length() < 1e-5,
            "{v_synthesis} vs {target}"
        );
        assert_eq!(carried, v_synthesis);
        assert!((v_paper - y * (a * e * 1000.0)).length() < 1e-3 * v_paper.length());
    }

    /// A step longer than the turnover time jumps to the synthesised velocity at once, and
    /// a particle without wavelet energy keeps what it carries.
    #[test]
    fn synthesis_reaches_its_velocity_within_one_long_step_and_holds_without_energy() {
        let y = Vec3::new(0.0, 2.0, 1.0);
        let (acc, carried) = synthesis_step(1.0, 0.5, y, Vec3::ZERO, 1.0, 0.01);
        assert_eq!(carried, synthesised_velocity(1.0, 0.5, y));
        assert_eq!(acc, carried);
        let held = Vec3::new(0.1, 0.0, 0.0);
        assert_eq!(
            synthesis_step(1.0, 0.0, y, held, 1e-3, 0.01),
            (Vec3::ZERO, held)
        );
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
