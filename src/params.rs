//! Parameters shared by every backend: [`SimParams`] and [`TurbulenceParams`], defined with
//! the other structs the GPU kernels read in [`crate::gpu`], and what derives them.

pub use crate::gpu::{SimParams, TurbulenceParams};
use crate::scene::Scene;
use crate::sph::grid::GridSpec;
use crate::turbulence::band::Bands;
pub use crate::turbulence::force::TurbulenceModel;
use glam::Vec3;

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
