//! The energy E_L held by the pairs of level L of a particle (L = 0 .. L_max - 1), which spins
//! them by Eq. 10-11, and how it follows the particle's wavelet energy e_0 under each model.
//! The cascade value of level L is c_L = e_0 (2^(-5/3))^L ([`cascade::cascade_energy`]).
//!
//! - **Paper** (§3.4, forward scattering only): E_L = max(E_L, c_L). Energy enters a level
//!   whenever the particle's cascade offers more than the level holds, and never leaves it.
//!   This is our reading of the paper's account of Fig. 4: its sub-particle vortices outlast
//!   those of the 184k-particle run "due to the residual energy", for want of backward
//!   scattering and dissipation. (Eq. 10 from the current e_0 alone would stop them as soon as
//!   the particle's energy fell, leaving nothing to linger.)
//! - **Dissipative** (beyond the paper, issue 4): the level exchanges energy with its particle
//!   in both directions and loses it to viscosity,
//!
//!   dE_L/dt = Omega_L (c_L - E_L) - gamma_L E_L,
//!
//!   with the exchange rate Omega_L = sqrt(2 max(E_L, c_L)) / r_{L+1}, the inverse eddy
//!   turnover time of the level (energy passes through a Kolmogorov scale in about one
//!   turnover), and the viscous rate gamma_L = 2 nu / r_{L+1}^2 ([`viscous_rate`]) with nu the
//!   viscosity of the SPH fluid ([`kinematic_viscosity`]). Below its cascade value a level
//!   gains energy (forward scattering); above it, when the particle's energy has fallen, it
//!   hands the excess back towards the particle's scale (backward scattering) at the turnover
//!   rate, so that with the particle at rest E_L decays like sqrt(2) E_L^(3/2) / r_{L+1} (free
//!   turbulence, E ~ 1/t^2) on top of the viscous exp(-gamma_L t). The returned energy leaves
//!   the sub-particle scales; it is not added back to the SPH velocities, whose own e_0 already
//!   holds the resolved motion. With the particle's energy steady, E_L settles at
//!   Omega_L c_L / (Omega_L + gamma_L): the cascade of Eq. 10 where the turnover is much faster
//!   than viscosity (nu = 0 gives it exactly), and almost nothing in the viscous range, where
//!   the turnover is slower.
//!
//! Each step integrates the equation exactly with Omega_L, gamma_L and c_L held at their values
//! at the step's start, so the update is stable at any dt.

use super::cascade;
use serde::{Deserialize, Serialize};

/// How the energy of a sub-particle level follows its particle's (this module's two models).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    /// The paper's: forward scattering only, a level keeps the most it was given.
    #[default]
    Paper = 0,
    /// Beyond the paper: viscous decay at the level's scale, and backward scattering towards
    /// the particle's current cascade.
    Dissipative = 1,
}

/// The paper's model: the level keeps the larger of what it holds and the cascade value.
pub fn forward_scatter(held: f32, cascade: f32) -> f32 {
    held.max(cascade)
}

/// The kinematic viscosity of the SPH fluid, nu = alpha h c_0 / 10 (m^2/s): Monaghan's (2005,
/// "Smoothed particle hydrodynamics", Rep. Prog. Phys. 68, §4.2) continuum limit of the
/// artificial viscosity Pi_ij = -nu_Pi (v_ij . x_ij) / (|x_ij|^2 + eps h^2) with
/// nu_Pi = alpha h c_0 / rho_bar, which is nu = alpha h c_0 / (2 (d + 2)) in d = 3 dimensions.
/// [`crate::sph::forces::artificial_viscosity`] writes nu_Pi with the kernel support h; it acts
/// on approaching pairs only, so this is the viscosity of compressive motion and an upper
/// bound, within a factor of about two, for the shear of a vortex.
pub fn kinematic_viscosity(alpha: f32, h: f32, c0: f32) -> f32 {
    alpha * h * c0 / 10.0
}

/// gamma = 2 nu / r^2 (1/s): the rate at which the viscous term nu lap u of Eq. 2 takes the
/// kinetic energy of a velocity field of wavenumber 1/r, such as the motion of a pair whose
/// children circle at radius r.
pub fn viscous_rate(nu: f32, r: f32) -> f32 {
    2.0 * nu / (r * r)
}

/// Omega = sqrt(2 max(E, c)) / r (1/s): the inverse turnover time of the eddies of a level at
/// radius `r` that holds `held` with cascade value `cascade`.
pub fn exchange_rate(held: f32, cascade: f32, r: f32) -> f32 {
    cascade::pair_speed(held.max(cascade)) / r
}

/// The dissipative model over one step of length `dt`: E(t + dt) of
/// dE/dt = Omega (c - E) - gamma E, from E(t) = `held`, with the cascade value `cascade`, the
/// pair's child radius `r` and the viscosity `nu`.
pub fn dissipative(held: f32, cascade: f32, r: f32, nu: f32, dt: f32) -> f32 {
    let omega = exchange_rate(held, cascade, r);
    let rate = omega + viscous_rate(nu, r);
    if rate <= 0.0 {
        return held;
    }
    let settled = omega * cascade / rate;
    settled + (held - settled) * (-rate * dt).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's level takes what the cascade offers and keeps it when the particle's energy
    /// falls.
    #[test]
    fn the_paper_model_only_gains_energy() {
        assert_eq!(forward_scatter(0.0, 0.3), 0.3);
        assert_eq!(forward_scatter(0.3, 0.1), 0.3);
        assert_eq!(forward_scatter(0.3, 0.0), 0.3);
    }

    /// Without viscosity the dissipative level settles on the cascade value from below and from
    /// above; with viscosity it settles below it, at Omega c / (Omega + gamma).
    #[test]
    fn the_dissipative_model_settles_on_the_viscous_cascade() {
        let (r, dt) = (0.01, 1e-3);
        for start in [0.0, 0.2, 5.0] {
            let mut e = start;
            for _ in 0..20_000 {
                e = dissipative(e, 0.2, r, 0.0, dt);
            }
            assert!((e - 0.2).abs() < 1e-4, "from {start}: {e}");
        }
        let nu = 1e-4;
        let mut e = 0.0;
        for _ in 0..20_000 {
            e = dissipative(e, 0.2, r, nu, dt);
        }
        let omega = exchange_rate(e, 0.2, r);
        let want = omega * 0.2 / (omega + viscous_rate(nu, r));
        assert!(
            e < 0.2 && (e - want).abs() < 1e-5 * want.max(1.0),
            "{e} vs {want}"
        );
    }

    /// With the particle at rest the level's energy falls, faster with viscosity, and the
    /// inviscid fall is the free decay dE/dt = -sqrt(2) E^(3/2) / r.
    #[test]
    fn a_level_above_its_cascade_value_hands_energy_back() {
        let (r, dt) = (0.01, 1e-4);
        let (mut inviscid, mut viscous) = (0.5f32, 0.5f32);
        for _ in 0..1000 {
            let (a, b) = (inviscid, viscous);
            inviscid = dissipative(inviscid, 0.0, r, 0.0, dt);
            viscous = dissipative(viscous, 0.0, r, 1e-5, dt);
            assert!(inviscid < a && viscous < b && viscous < inviscid);
        }
        // dE/dt = -sqrt(2) E^(3/2) / r integrates to E = (E0^(-1/2) + t / (sqrt(2) r))^(-2).
        let t = 1000.0 * dt;
        let exact = (0.5f32.powf(-0.5) + t / (2f32.sqrt() * r)).powi(-2);
        assert!(
            (inviscid / exact - 1.0).abs() < 0.02,
            "{inviscid} vs {exact}"
        );
    }

    /// nu = alpha h c_0 / 10, and gamma doubles nu / r^2.
    #[test]
    fn viscosity_and_its_rate() {
        assert!((kinematic_viscosity(0.05, 0.05, 20.0) - 5e-3).abs() < 1e-9);
        assert!((viscous_rate(5e-3, 0.01) - 100.0).abs() < 1e-3);
    }
}
