//! The SPH sums on the device (`shaders-wgsl/sph.wgsl`): density (summed or by the
//! continuity equation) and pressure, wall pressures and velocities, forces, in the backend's
//! lanes per particle ([`crate::backend::lanes`]).

use super::device::{Bound, Gpu, Kernel};
use super::Buffers;
use crate::backend::lanes::Lanes;
use crate::particles::FluidField as F;

const SOURCE: &str = include_str!("../../../shaders-wgsl/sph.wgsl");

/// The pipelines of `sph.wgsl`.
pub(super) struct SphShader {
    density: Kernel,
    continuity: Kernel,
    boundary_pressure: Kernel,
    forces: Kernel,
}

/// The SPH kernels bound to one state's buffers.
pub(super) struct SphStages {
    pub density: Bound,
    pub continuity: Bound,
    pub boundary_pressure: Bound,
    pub forces: Bound,
}

impl SphShader {
    pub fn new(gpu: &Gpu, lanes: Lanes) -> anyhow::Result<Self> {
        let m = gpu.module("sph.wgsl", SOURCE)?;
        Ok(Self {
            density: m.kernel_in_lanes(gpu, "density_pressure", lanes)?,
            continuity: m.kernel_in_lanes(gpu, "continuity_density", lanes)?,
            boundary_pressure: m.kernel_in_lanes(gpu, "boundary_pressure", lanes)?,
            forces: m.kernel_in_lanes(gpu, "forces", lanes)?,
        })
    }

    pub fn bind(&self, gpu: &Gpu, s: &Buffers) -> anyhow::Result<SphStages> {
        let (f, b) = (&s.fluid, &s.boundary);
        let (f_start, b_start) = (s.fluid_sort.start(), s.boundary_sort.start());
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
            forces: self.forces.bind(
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
                    (10, &f[F::Density]),
                    (11, &f[F::Pressure]),
                    (13, &b.pressure),
                    (14, &f[F::Acceleration]),
                    (17, &b.wall_velocity),
                ],
            )?,
        })
    }
}
