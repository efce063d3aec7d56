//! Host copies of the particle state: what backends upload from and download to, what
//! checkpoints hold and what output writers read. Structure of arrays.

use crate::subparticles::SubParticles;
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// Fluid particles (SPH particles, level 0 of the paper).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FluidParticles {
    /// Positions (m).
    pub position: Vec<Vec3>,
    /// Velocities (m/s).
    pub velocity: Vec<Vec3>,
    /// Accelerations of the last force evaluation (m/s^2), needed by the leapfrog's first kick.
    pub acceleration: Vec<Vec3>,
    /// SPH densities (kg/m^3).
    pub density: Vec<f32>,
    /// Pressures (Pa).
    pub pressure: Vec<f32>,
    /// Wavelet energies e_i = 1/2 |u_hat_i|^2 at the scene's wavelet scale (Eq. 4, 6)
    /// (m^2/s^2); zero when the scene has no `[turbulence]` table.
    pub energy: Vec<f32>,
    /// The velocity d_i the synthesis model of the turbulence gives each particle beside its
    /// SPH velocity, which it drifts with (m/s; [`crate::turbulence::force`]); zero otherwise.
    pub turbulence: Vec<Vec3>,
    /// The vortex sub-particles of each particle (paper §3.4): empty when the scene has no
    /// `[subparticles]` table.
    pub subparticles: SubParticles,
}

impl FluidParticles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Particles at `position` with `velocity`, at rest density, no force, no wavelet energy and
    /// no sub-particles yet.
    pub fn at_rest(position: Vec<Vec3>, velocity: Vec<Vec3>, rest_density: f32) -> Self {
        let n = position.len();
        Self {
            position,
            velocity,
            acceleration: vec![Vec3::ZERO; n],
            density: vec![rest_density; n],
            pressure: vec![0.0; n],
            energy: vec![0.0; n],
            turbulence: vec![Vec3::ZERO; n],
            subparticles: SubParticles::default(),
        }
    }

    /// Appends all of `other`.
    pub fn extend(&mut self, other: &FluidParticles) {
        self.position.extend_from_slice(&other.position);
        self.velocity.extend_from_slice(&other.velocity);
        self.acceleration.extend_from_slice(&other.acceleration);
        self.density.extend_from_slice(&other.density);
        self.pressure.extend_from_slice(&other.pressure);
        self.energy.extend_from_slice(&other.energy);
        self.turbulence.extend_from_slice(&other.turbulence);
        self.subparticles.extend(&other.subparticles);
    }

    /// The same particles with the velocity they move with, u + d: the SPH velocity and the
    /// synthesised velocity of the turbulence beside it ([`crate::turbulence::force`]).
    pub fn moving(&self) -> FluidParticles {
        FluidParticles {
            velocity: self
                .velocity
                .iter()
                .zip(&self.turbulence)
                .map(|(&u, &d)| u + d)
                .collect(),
            ..self.clone()
        }
    }

    /// Total kinetic energy for particles of mass `m` (J).
    pub fn kinetic_energy(&self, m: f32) -> f64 {
        self.velocity
            .iter()
            .map(|v| 0.5 * m as f64 * v.length_squared() as f64)
            .sum()
    }

    /// Largest speed (m/s).
    pub fn max_speed(&self) -> f32 {
        self.velocity.iter().map(|v| v.length()).fold(0.0, f32::max)
    }
}

/// Boundary particles (Akinci et al. 2012): one layer sampling every solid surface.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BoundaryParticles {
    /// Positions (m).
    pub position: Vec<Vec3>,
    /// Velocities of the surface they sample (m/s).
    pub velocity: Vec<Vec3>,
    /// Psi_b = rho_0 V_b, with V_b = 1 / sum_k W(x_b - x_k) over the same body's particles
    /// (Akinci et al. 2012, Eq. 4-5) (kg).
    pub psi: Vec<f32>,
    /// The body each belongs to: 0 for static geometry, k >= 1 for moving body k - 1.
    pub body: Vec<u32>,
    /// Offset from the body's centre (m), for moving bodies.
    pub local: Vec<Vec3>,
    /// Whether the wall it samples is no-slip ([`crate::scene::Wall`]); free-slip otherwise.
    pub no_slip: Vec<bool>,
}

impl BoundaryParticles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }
}
