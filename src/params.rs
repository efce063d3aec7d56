//! Parameters shared by every backend. [`SimParams`] and [`TurbulenceParams`] are
//! `#[repr(C)]` and `Pod`: the CUDA kernels (`kernels-cuda/common.cuh`) and WGSL shaders
//! (`shaders-wgsl/common.wgsl`) declare the same structs, and their sizes are asserted on both
//! sides.

use crate::scene::Scene;
use crate::sph::grid::GridSpec;
use crate::turbulence::band::Bands;
pub use crate::turbulence::force::TurbulenceModel;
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
    /// Padding of the first 128 bytes.
    pub pad: [u32; 2],
    /// The fluid's kinematic viscosity nu of the laminar term (m^2/s).
    pub kinematic_viscosity: f32,
    /// delta h_s c_0 of the density diffusion (m^2/s), h_s = h / 2 the smoothing length of
    /// the cubic spline; 0 without it.
    pub density_diffusion: f32,
    /// 1 when the density follows the continuity equation, 0 when it is summed.
    pub continuity: u32,
    /// Padding to a 16-byte multiple.
    pub pad2: u32,
}

/// Size of [`SimParams`] in bytes; the kernels assert the same number.
pub const SIM_PARAMS_SIZE: usize = 144;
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

    /// Whether the density follows the continuity equation.
    pub fn continuity(&self) -> bool {
        self.continuity != 0
    }
}

/// The wavelet turbulence of a run (paper §3.2-3.3), apart from [`SimParams`] so that plain SPH
/// kernels need not carry it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct TurbulenceParams {
    /// A of Eq. 9: s/m for [`TurbulenceModel::Paper`], a pure number for
    /// [`TurbulenceModel::Synthesis`]; 0 computes the wavelet energy only.
    pub amplitude: f32,
    /// The wavelet scale s of Eq. 6 (m).
    pub scale: f32,
    /// 1 / sqrt(s / h), the 1 / sqrt(s) of Eq. 6 with s in units of h.
    pub norm: f32,
    /// World width of a noise cell at octave 0 of Eq. 8 (m): the particle spacing.
    pub base_cell: f32,
    /// The coarsest octave of Eq. 8.
    pub i_min: i32,
    /// The finest octave of Eq. 8.
    pub i_max: i32,
    /// Cells per axis of the periodic noise tile.
    pub tile_size: u32,
    /// Seed of the noise tile.
    pub seed: u32,
    /// How the force of Eq. 9 acts: a [`TurbulenceModel`] as its number.
    pub model: u32,
    /// Pads the struct to 48 bytes, a multiple of 16 as uniform buffers want.
    pub pad: [u32; 3],
}

/// Size of [`TurbulenceParams`] in bytes; the kernels assert the same number.
pub const TURBULENCE_PARAMS_SIZE: usize = 48;
const _: () = assert!(std::mem::size_of::<TurbulenceParams>() == TURBULENCE_PARAMS_SIZE);

impl TurbulenceParams {
    /// The parameters of a validated scene's `[turbulence]` table, if it has one. The octaves
    /// follow [`Bands::from_scales`] with the particle spacing as the particle diameter (the
    /// finest cell) and as the cell of octave 0, and s as the coarsest cell. At any admissible
    /// s (at most h / 3, so under two spacings at any support) that is the single octave whose
    /// cell is one particle diameter; at the default s = h / 3 and support 2 its wavelengths,
    /// 1.7 to 3.4 spacings, hold the wavelet's peak wavelength 4.44 s = 3 spacings.
    pub fn from_scene(scene: &Scene) -> Option<Self> {
        let t = scene.turbulence.as_ref()?;
        let dp = scene.particles.spacing;
        let s = t.scale * scene.support_radius();
        let bands = Bands::from_scales(dp, s, dp);
        Some(Self {
            amplitude: t.amplitude,
            scale: s,
            norm: 1.0 / t.scale.sqrt(),
            base_cell: dp,
            i_min: bands.i_min,
            i_max: bands.i_max,
            tile_size: t.tile_size,
            seed: t.seed,
            model: t.model as u32,
            pad: [0; 3],
        })
    }

    /// The model of the force, [`TurbulenceModel::Synthesis`] for any number but 0.
    pub fn model(&self) -> TurbulenceModel {
        match self.model {
            0 => TurbulenceModel::Paper,
            _ => TurbulenceModel::Synthesis,
        }
    }

    /// The octaves of Eq. 8.
    pub fn bands(&self) -> Bands {
        Bands {
            i_min: self.i_min,
            i_max: self.i_max,
        }
    }
}
