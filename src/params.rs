//! Parameters shared by every backend. [`SimParams`] is `#[repr(C)]` and `Pod`: the CUDA
//! kernels (`kernels-cuda/common.cuh`) and WGSL shaders (`shaders-wgsl/common.wgsl`) declare
//! the same struct, and their sizes are asserted on both sides.

use crate::sph::grid::GridSpec;
use bytemuck::{Pod, Zeroable};
use glam::Vec3;

/// Everything a stage needs to know besides the particle arrays.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct SimParams {
    /// Lower corner of the neighbour grid (w unused).
    pub grid_origin: [f32; 4],
    /// Cells per axis and their product.
    pub grid_dims: [u32; 4],
    /// Gravity (w unused).
    pub gravity: [f32; 4],
    /// Lower corner of the domain (w unused).
    pub domain_min: [f32; 4],
    /// Upper corner of the domain (w unused).
    pub domain_max: [f32; 4],
    /// Kernel support radius h, also the grid's cell width (m).
    pub h: f32,
    /// Mass of a fluid particle (kg).
    pub mass: f32,
    /// Rest density rho_0 (kg/m^3).
    pub rest_density: f32,
    /// Tait stiffness B = rho_0 c_0^2 / gamma (Pa).
    pub stiffness: f32,
    /// Tait exponent gamma.
    pub gamma: f32,
    /// Numerical speed of sound c_0 (m/s).
    pub sound_speed: f32,
    /// Artificial viscosity alpha between fluid particles.
    pub viscosity: f32,
    /// Artificial viscosity alpha against boundary particles.
    pub boundary_viscosity: f32,
    /// Number of fluid particles in use.
    pub n_fluid: u32,
    /// Number of boundary particles.
    pub n_boundary: u32,
    /// Padding to a 16-byte multiple.
    pub pad: [u32; 2],
}

/// Size of [`SimParams`] in bytes; the kernels assert the same number.
pub const SIM_PARAMS_SIZE: usize = 128;
const _: () = assert!(std::mem::size_of::<SimParams>() == SIM_PARAMS_SIZE);

impl SimParams {
    /// The neighbour grid these parameters describe.
    pub fn grid(&self) -> GridSpec {
        GridSpec {
            origin: Vec3::from_slice(&self.grid_origin[..3]),
            cell: self.h,
            dims: [self.grid_dims[0], self.grid_dims[1], self.grid_dims[2]],
        }
    }

    /// Gravity as a vector.
    pub fn gravity(&self) -> Vec3 {
        Vec3::from_slice(&self.gravity[..3])
    }
}
