//! The SPH sums on the device (`shaders-wgsl/sph.wgsl`): density (summed or by the
//! continuity equation) and pressure, wall pressures and velocities, forces, in the backend's
//! lanes per particle ([`crate::backend::lanes`]); the forces with the wavelet energy of Eq.
//! 4-6 in the same walk (`forces_energy`, built with
//! [`FUSED_ENERGY_VAR`](crate::backend::switches::FUSED_ENERGY_VAR)).

use super::device::{Bound, Gpu, Kernel};
use super::Buffers;
use crate::backend::lanes::Lanes;
use crate::backend::switches::FUSED_ENERGY_VAR;
use crate::particles::FluidField as F;
use anyhow::ensure;

const SOURCE: &str = include_str!("../../../shaders-wgsl/sph.wgsl");

/// The storage buffers `forces_energy` binds: those of `forces` and the energies.
const FORCES_ENERGY_STORAGE_BUFFERS: u32 = 13;

/// The pipelines of `sph.wgsl`.
pub(super) struct SphShader {
    density: Kernel,
    continuity: Kernel,
    boundary_pressure: Kernel,
    forces: Kernel,
    forces_energy: Option<Kernel>,
}

/// The SPH kernels bound to one state's buffers.
pub(super) struct SphStages {
    pub density: Bound,
    pub continuity: Bound,
    pub boundary_pressure: Bound,
    pub forces: Bound,
    /// The forces with the wavelet energy, where the shader has them.
    pub forces_energy: Option<Bound>,
}

impl SphShader {
    /// The pipelines in `lanes`, with `forces_energy` where `fused_energy`.
    pub fn new(gpu: &Gpu, lanes: Lanes, fused_energy: bool) -> anyhow::Result<Self> {
        let m = gpu.module("sph.wgsl", SOURCE)?;
        let forces_energy = if fused_energy {
            let bound = gpu.device().limits().max_storage_buffers_per_shader_stage;
            ensure!(
                bound >= FORCES_ENERGY_STORAGE_BUFFERS,
                "{FUSED_ENERGY_VAR}=1: the wgpu adapter binds {bound} storage buffers per shader \
                 stage, the forces with the wavelet energy {FORCES_ENERGY_STORAGE_BUFFERS}"
            );
            Some(m.kernel_in_lanes(gpu, "forces_energy", lanes)?)
        } else {
            None
        };
        Ok(Self {
            density: m.kernel_in_lanes(gpu, "density_pressure", lanes)?,
            continuity: m.kernel_in_lanes(gpu, "continuity_density", lanes)?,
            boundary_pressure: m.kernel_in_lanes(gpu, "boundary_pressure", lanes)?,
            forces: m.kernel_in_lanes(gpu, "forces", lanes)?,
            forces_energy,
        })
    }

    pub fn bind(&self, gpu: &Gpu, s: &Buffers) -> anyhow::Result<SphStages> {
        let (f, b) = (&s.fluid, &s.boundary);
        let (f_start, b_start) = (s.fluid_sort.start(), s.boundary_sort.start());
        let forces = [
            (0, &s.params),
            (1, &f[F::Position]),
            (2, &f[F::Velocity]),
            (3, f_start),
            (4, &b.pos),
            (5, &b.vel),
            (6, &b.psi),
            (7, b_start),
            (10, &f[F::Density]),
            (11, &f[F::Pressure]),
            (13, &b.pressure),
            (14, &f[F::Acceleration]),
            (17, &b.wall_velocity),
        ];
        let energy = [(20, &s.turbulence_params), (21, &f[F::WaveletEnergy])];
        Ok(SphStages {
            density: self.density.bind(
                gpu,
                &[
                    (0, &s.params),
                    (1, &f[F::Position]),
                    (3, f_start),
                    (4, &b.pos),
                    (6, &b.psi),
                    (7, b_start),
                    (8, &f[F::Density]),
                    (9, &f[F::Pressure]),
                ],
            )?,
            continuity: self.continuity.bind(
                gpu,
                &[
                    (0, &s.params),
                    (1, &f[F::Position]),
                    (2, &f[F::Velocity]),
                    (3, f_start),
                    (4, &b.pos),
                    (5, &b.vel),
                    (6, &b.psi),
                    (7, b_start),
                    (9, &f[F::Pressure]),
                    (10, &f[F::Density]),
                    (18, &f.density_next),
                    (19, &s.density_step),
                ],
            )?,
            boundary_pressure: self.boundary_pressure.bind(
                gpu,
                &[
                    (0, &s.params),
                    (1, &f[F::Position]),
                    (2, &f[F::Velocity]),
                    (3, f_start),
                    (4, &b.pos),
                    (5, &b.vel),
                    (10, &f[F::Density]),
                    (11, &f[F::Pressure]),
                    (12, &b.pressure),
                    (15, &b.local),
                    (16, &b.wall_velocity),
                ],
            )?,
            forces: self.forces.bind(gpu, &forces)?,
            forces_energy: self
                .forces_energy
                .as_ref()
                .map(|k| k.bind(gpu, &[&forces[..], &energy[..]].concat()))
                .transpose()?,
        })
    }
}
