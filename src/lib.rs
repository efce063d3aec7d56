//! # wavesph
//!
//! Weakly compressible SPH with the particle wavelet turbulence of Fujisawa et al., "A Fast
//! Simulation Method Using SPH and Wavelet for Sub-Particle-Scale Turbulent Flow", on
//! backends that run side by side behind one [`backend::Backend`] trait.
//!
//! ```text
//! scene.toml --Scene::load--> setup::build --Backend::create--> Simulation::step ...
//!   step: kick+drift | bodies | emit | sort (grid) | density | forces
//!         | wavelet energy | turbulence force | sub-particles | kick | reduce
//! frames --Simulation::surface (Backend::fluid_surface, or Backend::subparticle_surface
//!          over subparticles::surface splats when the scene has them)--> Mesh
//! frames, meshes --render (wgpu, offscreen)--> PNG
//! ```
//!
//! | feature | backend | needs |
//! |---|---|---|
//! | (always) | `cpu` (rayon) | nothing |
//! | `cuda` | `cuda` (cust) | nvcc to build, an NVIDIA driver to run |
//! | `wgpu` (default) | `wgpu` | a Vulkan, Metal or DX12 driver to run (Mesa lavapipe will do) |

pub mod backend;
pub mod gpu;
pub mod io;
pub mod memory;
pub mod mesh;
pub mod params;
pub mod particles;
pub mod render;
pub mod scene;
pub mod setup;
pub mod sim;
pub mod sph;
pub mod subparticles;
pub mod timestep;
pub mod turbulence;
