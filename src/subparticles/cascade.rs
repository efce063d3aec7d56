//! The Kolmogorov cascade of paper §3.4: the radius of each sub-particle level, the energy a
//! level receives from its SPH particle, and the rotation that energy drives (Eq. 10-11).
//!
//! Level 0 is the SPH particle, of radius r_0; each sub-particle of level L splits into a pair
//! of level L + 1. With r_L = 2^(-L/3) r_0 a child holds half its parent's volume, so the 2^L
//! sub-particles of any level hold the particle's volume (docs/validation.md "Vortex
//! sub-particles"). The energy at level L is e_0 (2^(-5/3))^L: each level is taken one octave
//! down Kolmogorov's k^(-5/3) spectrum (Eq. 7), as the paper cascades it (Eq. 10), although
//! the radius halves only every third level.
//!
//! Eq. 10 gives the speed of the pair that a level-L sub-particle spins, |u_hat(1/(2 r_{L+1}))|
//! = sqrt(2 e_0 (2^(-5/3))^L): the paper prints the exponent as L_i, the surface level of
//! Eq. 13; we read it as the level L of the pair, which is what makes the cascade of
//! docs/validation.md "Vortex sub-particles" hold. Eq. 11, omega = |u_hat| dt / r_{L+1}, is
//! printed with the time step: it is the angle (rad) the pair turns in one step of length dt,
//! its children moving at |u_hat| on their circle of radius r_{L+1}; [`rotation_angle`] is that
//! angle.

use std::f32::consts::PI;

/// 2^(-5/3): the energy of a level over that of the level above (each octave of Kolmogorov's
/// spectrum, docs/validation.md "Wavelet turbulence").
pub const LEVEL_ENERGY_RATIO: f32 = 0.314_980_26;

/// The radius r_0 of an SPH particle: the sphere of its rest volume m / rho_0 (m).
pub fn particle_radius(volume: f32) -> f32 {
    (3.0 * volume / (4.0 * PI)).cbrt()
}

/// r_L = 2^(-L/3) r_0, the radius of a sub-particle of level L (m).
pub fn radius(r0: f32, level: u32) -> f32 {
    r0 * (-(level as f32) / 3.0).exp2()
}

/// e_0 (2^(-5/3))^L: the share of the particle energy `e0` that reaches level L (Eq. 10).
pub fn cascade_energy(e0: f32, level: u32) -> f32 {
    e0 * LEVEL_ENERGY_RATIO.powi(level as i32)
}

/// Eq. 10: the speed |u_hat| = sqrt(2 e) of a pair driven by the energy `energy` (m/s).
pub fn pair_speed(energy: f32) -> f32 {
    (2.0 * energy.max(0.0)).sqrt()
}

/// Eq. 11: omega = |u_hat| dt / r_{L+1}, the angle (rad) a pair driven by `energy`, whose
/// children lie `child_radius` = r_{L+1} from its centre, turns in a step of length `dt`.
pub fn rotation_angle(energy: f32, child_radius: f32, dt: f32) -> f32 {
    pair_speed(energy) * dt / child_radius
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ratio is 2^(-5/3) to the digits docs/validation.md gives.
    #[test]
    fn level_energy_ratio_is_two_to_the_minus_five_thirds() {
        assert!((LEVEL_ENERGY_RATIO - 2f32.powf(-5.0 / 3.0)).abs() < 1e-7);
        assert!((LEVEL_ENERGY_RATIO - 0.31498).abs() < 1e-5);
    }

    /// r_L halves every three levels, and the sphere of r_0 holds the particle's volume.
    #[test]
    fn radii_halve_every_third_level() {
        let r0 = particle_radius(1e-6);
        assert!((4.0 / 3.0 * PI * r0.powi(3) - 1e-6).abs() < 1e-12);
        assert!((radius(r0, 3) - 0.5 * r0).abs() < 1e-7 * r0);
        assert!((radius(r0, 1) - 2f32.powf(-1.0 / 3.0) * r0).abs() < 1e-7 * r0);
    }

    /// The kinetic energy 1/2 |u|^2 of a pair is the energy that drives it, and Eq. 11 turns
    /// a child of radius r through |u| dt / r.
    #[test]
    fn a_pair_moves_with_the_speed_of_its_energy() {
        let e = 0.02;
        assert!((0.5 * pair_speed(e).powi(2) - e).abs() < 1e-8);
        assert_eq!(pair_speed(-1.0), 0.0);
        let (r, dt) = (0.01, 1e-3);
        assert!((rotation_angle(e, r, dt) * r / dt - pair_speed(e)).abs() < 1e-6);
    }
}
