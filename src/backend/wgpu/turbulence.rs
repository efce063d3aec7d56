//! Particle wavelet turbulence on the device (`shaders-wgsl/turbulence.wgsl`): the wavelet
//! energy of Eq. 4-6 and the turbulence force of Eq. 8-9, in the backend's lanes per particle
//! ([`crate::backend::lanes`]).

use super::device::{Bound, Gpu, Kernel};
use super::Buffers;
use crate::backend::lanes::Lanes;
use crate::particles::FluidField as F;
use anyhow::ensure;

const SOURCE: &str = include_str!("../../../shaders-wgsl/turbulence.wgsl");

/// The pipelines of `turbulence.wgsl`.
pub(super) struct TurbulenceShader {
    wavelet_energy: Kernel,
    force: Kernel,
}

/// The turbulence force bound to a noise tile of `size`^3 coefficients.
struct NoiseForce {
    size: u32,
    force: Bound,
}

/// The turbulence kernels bound to one state's buffers; the force once a tile is uploaded.
pub(super) struct TurbulenceStages {
    pub wavelet_energy: Bound,
    noise: Option<NoiseForce>,
}

impl TurbulenceShader {
    pub fn new(gpu: &Gpu, lanes: Lanes) -> anyhow::Result<Self> {
        let m = gpu.module("turbulence.wgsl", SOURCE)?;
        Ok(Self {
            wavelet_energy: m.kernel_in_lanes(gpu, "wavelet_energy", lanes)?,
            force: m.kernel_in_lanes(gpu, "turbulence_force", lanes)?,
        })
    }

    pub fn bind(&self, gpu: &Gpu, s: &Buffers) -> anyhow::Result<TurbulenceStages> {
        let f = &s.fluid;
        Ok(TurbulenceStages {
            wavelet_energy: self.wavelet_energy.bind(
                gpu,
                &[
                    (0, &s.params),
                    (1, &s.turbulence_params),
                    (3, &f[F::Position]),
                    (4, &f[F::Velocity]),
                    (5, s.fluid_sort.start()),
                    (6, &f[F::WaveletEnergy]),
                ],
            )?,
            noise: None,
        })
    }

    /// Uploads a noise tile of `n`^3 coefficients (x fastest) and binds the force to it.
    pub fn set_noise(
        &self,
        gpu: &Gpu,
        s: &Buffers,
        stages: &mut TurbulenceStages,
        tile: &[f32],
        n: u32,
    ) -> anyhow::Result<()> {
        let size = n as usize;
        ensure!(
            tile.len() == size * size * size,
            "a noise tile of size {n} has {} coefficients, not {}",
            tile.len(),
            size * size * size
        );
        let buffer = gpu.storage("noise tile", 4 * tile.len() as u64);
        gpu.write(&buffer, 0, bytemuck::cast_slice(tile));
        let f = &s.fluid;
        let force = self.force.bind(
            gpu,
            &[
                (0, &s.params),
                (1, &s.turbulence_params),
                (2, &s.turbulence_step),
                (3, &f[F::Position]),
                (7, &f[F::WaveletEnergy]),
                (8, &buffer),
                (9, &f[F::Acceleration]),
                (10, &f[F::SynthesisVelocity]),
                (11, &s.boundary.pos),
                (12, s.boundary_sort.start()),
            ],
        )?;
        stages.noise = Some(NoiseForce { size: n, force });
        Ok(())
    }
}

impl TurbulenceStages {
    /// The force, bound to a tile of `tile_size`, the size the run's parameters name.
    pub fn force(&self, tile_size: u32) -> anyhow::Result<&Bound> {
        match &self.noise {
            Some(n) if n.size == tile_size => Ok(&n.force),
            held => anyhow::bail!(
                "the turbulence force needs a noise tile of size {tile_size} (set_noise), the state holds {}",
                held.as_ref().map_or(0, |n| n.size)
            ),
        }
    }
}
