//! Vortex sub-particles (paper §3.4, Eq. 10-11) and the turbulence-aware surface built from
//! them (§3.5, Eq. 12-14).
//!
//! Each SPH particle p^0 splits into a pair of sub-particles, recursively, to L_max levels;
//! the pairs turn about random axes, driven by the particle's wavelet energy e_0 cascaded down
//! Kolmogorov's spectrum, and carry the particle's volume into the surface field at a scale
//! finer than the particles, where the energy is high.
//!
//! ```text
//! wavelet energy e_0 --level_energy--> E_L --cascade (Eq. 10-11)--> angle per step --rotation--> c^{L,j}
//!                                       \--surface (Eq. 13)--> L_i --hierarchy--> splats (Eq. 14)
//! ```
//!
//! - [`cascade`]: r_L = 2^(-L/3) r_0, the cascade e_0 (2^(-5/3))^L, Eq. 10-11.
//! - [`hierarchy`]: the binary tree, where children sit, the centres of a level.
//! - [`rotation`]: turning a pair about its axis; random directions and axes.
//! - [`level_energy`]: the energy each level holds, under the paper's model (forward scattering
//!   only) or the dissipative one (viscous decay and backward scattering).
//! - [`state`]: [`SubParticles`], the per-particle state that travels with the particles.
//! - [`advance`]: one step of all of it, the CPU reference of the backend stage.
//! - [`surface`]: the level L_i of Eq. 13 and the splats of Eq. 14.
//! - [`device`]: the splats' parameters as the GPU backends' kernels read them.

pub mod advance;
pub mod cascade;
pub mod device;
pub mod hierarchy;
pub mod level_energy;
pub mod rotation;
pub mod state;
pub mod surface;

pub use level_energy::Model;
pub use state::SubParticles;

pub use crate::gpu::SubParticleParams;

impl SubParticleParams {
    /// The sub-particles of a validated scene's `[subparticles]` table, if it has one, for a run
    /// of parameters `params`: r_0 the sphere of the particle's rest volume, the splats' support
    /// the SPH kernel's, and the viscosity nu = alpha h c_0 / 10 of the fluid's artificial
    /// viscosity ([`level_energy::kinematic_viscosity`]).
    pub fn from_scene(
        scene: &crate::scene::Scene,
        params: &crate::params::SimParams,
    ) -> Option<Self> {
        let t = scene.subparticles.as_ref()?;
        let volume = params.mass / params.rest_density;
        Some(Self {
            levels: t.levels,
            model: t.model as u32,
            seed: t.seed,
            e_cri: t.e_cri,
            r0: cascade::particle_radius(volume),
            support: params.h,
            volume,
            viscosity: level_energy::kinematic_viscosity(
                params.viscosity,
                params.h,
                params.sound_speed,
            ),
        })
    }

    /// The model.
    pub fn model(&self) -> Model {
        match self.model {
            0 => Model::Paper,
            _ => Model::Dissipative,
        }
    }

    /// The hierarchy of radii below a particle.
    pub fn hierarchy(&self) -> hierarchy::Hierarchy {
        hierarchy::Hierarchy::new(self.r0, self.levels)
    }
}
