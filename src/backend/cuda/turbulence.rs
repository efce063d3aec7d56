//! Particle wavelet turbulence on the device (`kernels-cuda/turbulence.cu`, paper §3.2-3.3):
//! the wavelet energy of Eq. 4-6, and the force of Eq. 8-9 from the state's noise tile, in the
//! backend's lanes per particle ([`crate::backend::lanes`]).

use super::args::{TurbulenceForceArgs, WaveletEnergyArgs};
use super::launch::{alloc, ptr, Kernel};
use super::{CudaBackend, CudaState};
use crate::backend::StepDt;
use crate::params::{SimParams, TurbulenceParams};
use crate::particles::FluidField as F;
use anyhow::bail;
use cust::module::Module;

/// The kernels of `kernels-cuda/turbulence.cu`.
#[derive(Debug)]
pub(super) struct TurbulenceKernels {
    wavelet_energy: Kernel<WaveletEnergyArgs>,
    turbulence_force: Kernel<TurbulenceForceArgs>,
}

impl TurbulenceKernels {
    pub fn find(module: &Module) -> anyhow::Result<Self> {
        Ok(Self {
            wavelet_energy: Kernel::find(module)?,
            turbulence_force: Kernel::find(module)?,
        })
    }
}

impl CudaBackend {
    /// Uploads the noise tile of Eq. 8 (the stage `set_noise`).
    pub(super) fn upload_noise(
        &self,
        s: &mut CudaState,
        tile: &[f32],
        n: u32,
    ) -> anyhow::Result<()> {
        let size = n as usize;
        if tile.len() != size * size * size {
            bail!(
                "a noise tile of size {n} has {} coefficients, not {}",
                tile.len(),
                size * size * size
            );
        }
        let buffer = alloc(tile.len())?;
        self.upload(&buffer, 0, tile)?;
        s.noise = Some((n, buffer));
        Ok(())
    }

    /// The wavelet energy e_i of Eq. 4-6 of every fluid particle (the stage
    /// `wavelet_energy`).
    pub(super) fn enqueue_wavelet_energy(
        &self,
        s: &CudaState,
        p: &SimParams,
        t: &TurbulenceParams,
    ) -> anyhow::Result<()> {
        let n = s.n_fluid;
        let f = &s.fluid;
        // SAFETY: the fluid buffers hold n_fluid, the cell starts `cells + 1`.
        unsafe {
            self.launch_lanes(
                &self.turbulence.wavelet_energy,
                n,
                &WaveletEnergyArgs {
                    p: *p,
                    t: *t,
                    n: n as u32,
                    lanes: self.lanes_for(n).get(),
                    pos: ptr(f.vec4(F::Position)?),
                    vel: ptr(f.vec4(F::Velocity)?),
                    fluid_start: ptr(&s.fluid_start),
                    energy: ptr(f.scalar(F::WaveletEnergy)?),
                },
            )
        }
    }

    /// The turbulence force of Eq. 8-9, or the synthesised velocity, of every fluid particle
    /// (the stage `turbulence_force`).
    pub(super) fn enqueue_turbulence_force(
        &self,
        s: &CudaState,
        p: &SimParams,
        t: &TurbulenceParams,
        dt: StepDt,
    ) -> anyhow::Result<()> {
        let (dt, dt_device) = s.step_dt(dt)?;
        let tile = match &s.noise {
            Some((size, tile)) if *size == t.tile_size => tile,
            held => bail!(
                "the turbulence force needs a noise tile of size {} (set_noise), the state holds {}",
                t.tile_size,
                held.as_ref().map_or(0, |(size, _)| *size)
            ),
        };
        let n = s.n_fluid;
        let (f, b) = (&s.fluid, &s.boundary);
        // SAFETY: the fluid buffers hold n_fluid, the boundary's n_boundary, the cell starts
        // `cells + 1`; the tile holds tile_size^3 coefficients.
        unsafe {
            self.launch_lanes(
                &self.turbulence.turbulence_force,
                n,
                &TurbulenceForceArgs {
                    p: *p,
                    t: *t,
                    n: n as u32,
                    lanes: self.lanes_for(n).get(),
                    dt,
                    dt_device,
                    tile: ptr(tile),
                    pos: ptr(f.vec4(F::Position)?),
                    energy: ptr(f.scalar(F::WaveletEnergy)?),
                    b_pos: ptr(&b.pos),
                    boundary_start: ptr(&s.boundary_start),
                    acc: ptr(f.vec4(F::Acceleration)?),
                    synthesised: ptr(f.vec4(F::SynthesisVelocity)?),
                },
            )
        }
    }
}
