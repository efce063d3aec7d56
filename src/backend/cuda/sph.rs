//! The SPH sums on the device (`kernels-cuda/sph.cu`): density (summed or by the continuity
//! equation) and pressure, wall pressure and no-slip wall velocity, forces, over the sorted
//! neighbour grid in the backend's lanes per particle ([`crate::backend::lanes`]); the forces
//! with the wavelet energy of Eq. 4-6 in the same walk (`forces_energy`).

use super::args::{
    BoundaryPressureArgs, ContinuityDensityArgs, DensityPressureArgs, ForcesArgs, ForcesEnergyArgs,
};
use super::launch::{ptr, Kernel};
use super::{CudaBackend, CudaState};
use crate::backend::StepDt;
use crate::params::{SimParams, TurbulenceParams};
use crate::particles::FluidField as F;
use cust::module::Module;

/// The kernels of `kernels-cuda/sph.cu`.
#[derive(Debug)]
pub(super) struct SphKernels {
    density_pressure: Kernel<DensityPressureArgs>,
    continuity_density: Kernel<ContinuityDensityArgs>,
    boundary_pressure: Kernel<BoundaryPressureArgs>,
    forces: Kernel<ForcesArgs>,
    forces_energy: Kernel<ForcesEnergyArgs>,
}

impl SphKernels {
    pub fn find(module: &Module) -> anyhow::Result<Self> {
        Ok(Self {
            density_pressure: Kernel::find(module)?,
            continuity_density: Kernel::find(module)?,
            boundary_pressure: Kernel::find(module)?,
            forces: Kernel::find(module)?,
            forces_energy: Kernel::find(module)?,
        })
    }
}

impl CudaBackend {
    /// Density and Tait pressure of every fluid particle (the stage `density`): summed, or
    /// advanced over `dt` (the host's or the device's) by the continuity equation into the spare set's density buffer (free
    /// between sorts), which then takes the place of the density.
    pub(super) fn enqueue_density(
        &self,
        s: &mut CudaState,
        p: &SimParams,
        dt: StepDt,
    ) -> anyhow::Result<()> {
        let n = s.n_fluid;
        let (f, b) = (&s.fluid, &s.boundary);
        if p.continuity() {
            let (dt, dt_device) = s.step_dt(dt)?;
            // SAFETY: the fluid buffers (the spare's too) hold n_fluid, the boundary's
            // n_boundary, the cell starts of both `cells + 1`.
            unsafe {
                self.launch_lanes(
                    &self.sph.continuity_density,
                    n,
                    &ContinuityDensityArgs {
                        p: *p,
                        n: n as u32,
                        lanes: self.lanes_for(n).get(),
                        dt,
                        dt_device,
                        pos: ptr(f.vec4(F::Position)?),
                        vel: ptr(f.vec4(F::Velocity)?),
                        fluid_start: ptr(&s.fluid_start),
                        b_pos: ptr(&b.pos),
                        b_vel: ptr(&b.vel),
                        boundary_start: ptr(&s.boundary_start),
                        b_psi: ptr(&b.psi),
                        density: ptr(f.scalar(F::Density)?),
                        density_next: ptr(s.fluid_spare.scalar(F::Density)?),
                        pressure: ptr(f.scalar(F::Pressure)?),
                    },
                )?;
            }
            std::mem::swap(&mut s.fluid[F::Density], &mut s.fluid_spare[F::Density]);
            return Ok(());
        }
        // SAFETY: the fluid buffers hold n_fluid, the boundary's n_boundary, the cell starts
        // of both `cells + 1`.
        unsafe {
            self.launch_lanes(
                &self.sph.density_pressure,
                n,
                &DensityPressureArgs {
                    p: *p,
                    n: n as u32,
                    lanes: self.lanes_for(n).get(),
                    pos: ptr(f.vec4(F::Position)?),
                    fluid_start: ptr(&s.fluid_start),
                    b_pos: ptr(&b.pos),
                    boundary_start: ptr(&s.boundary_start),
                    b_psi: ptr(&b.psi),
                    density: ptr(f.scalar(F::Density)?),
                    pressure: ptr(f.scalar(F::Pressure)?),
                },
            )
        }
    }

    /// The wall pressure and no-slip wall velocity of every boundary particle (the stage
    /// `boundary_pressure`).
    pub(super) fn enqueue_boundary_pressure(
        &self,
        s: &CudaState,
        p: &SimParams,
    ) -> anyhow::Result<()> {
        let nb = s.n_boundary;
        let f = &s.fluid;
        // SAFETY: the boundary buffers hold n_boundary, the fluid's n_fluid, the cell starts
        // `cells + 1`.
        unsafe {
            self.launch_lanes(
                &self.sph.boundary_pressure,
                nb,
                &BoundaryPressureArgs {
                    p: *p,
                    n_boundary: nb as u32,
                    lanes: self.lanes_for(nb).get(),
                    b_pos: ptr(&s.boundary.pos),
                    b_vel: ptr(&s.boundary.vel),
                    b_local: ptr(&s.boundary.local),
                    pos: ptr(f.vec4(F::Position)?),
                    vel: ptr(f.vec4(F::Velocity)?),
                    fluid_start: ptr(&s.fluid_start),
                    density: ptr(f.scalar(F::Density)?),
                    pressure: ptr(f.scalar(F::Pressure)?),
                    b_pressure: ptr(&s.b_pressure),
                    b_wall_velocity: ptr(&s.b_wall_velocity),
                },
            )
        }
    }

    /// The acceleration of every fluid particle (the stage `forces`), and with `energy` the
    /// wavelet energy of every fluid particle from the same walk (`forces_energy`).
    pub(super) fn enqueue_forces(
        &self,
        s: &CudaState,
        p: &SimParams,
        energy: Option<&TurbulenceParams>,
    ) -> anyhow::Result<()> {
        let n = s.n_fluid;
        let (f, b) = (&s.fluid, &s.boundary);
        let forces = ForcesArgs {
            p: *p,
            n: n as u32,
            lanes: self.lanes_for(n).get(),
            pos: ptr(f.vec4(F::Position)?),
            vel: ptr(f.vec4(F::Velocity)?),
            density: ptr(f.scalar(F::Density)?),
            pressure: ptr(f.scalar(F::Pressure)?),
            fluid_start: ptr(&s.fluid_start),
            b_pos: ptr(&b.pos),
            b_vel: ptr(&b.vel),
            b_psi: ptr(&b.psi),
            b_pressure: ptr(&s.b_pressure),
            b_wall_velocity: ptr(&s.b_wall_velocity),
            boundary_start: ptr(&s.boundary_start),
            acc: ptr(f.vec4(F::Acceleration)?),
        };
        // SAFETY: the fluid buffers hold n_fluid, the boundary's n_boundary, the cell starts
        // of both `cells + 1`.
        unsafe {
            match energy {
                None => self.launch_lanes(&self.sph.forces, n, &forces),
                Some(t) => self.launch_lanes(
                    &self.sph.forces_energy,
                    n,
                    &ForcesEnergyArgs {
                        forces,
                        t: *t,
                        energy: ptr(f.scalar(F::WaveletEnergy)?),
                    },
                ),
            }
        }
    }
}
