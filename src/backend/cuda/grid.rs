//! The counting sort of [`crate::sph::grid`] on the device (`kernels-cuda/grid.cu`): cell keys
//! and counts, their prefix sum (`kernels-cuda/scan.cu`) into cell ranges, then the reorder of
//! every field into a spare set of buffers, which is swapped in; the fluid's sub-particle rows
//! move with their particles ([`CudaBackend::reorder_subparticles`]).

use super::args::{CellCountArgs, ReorderBoundaryArgs, ReorderFluidArgs};
use super::launch::{ptr, Kernel, STREAM_BLOCK};
use super::{CudaBackend, CudaState};
use crate::backend::Backend;
use crate::params::SimParams;
use crate::particles::FluidField as F;
use cust::memory::DeviceBuffer;
use cust::module::Module;
use glam::Vec3;

/// The kernels of `kernels-cuda/grid.cu`.
#[derive(Debug)]
pub(super) struct GridKernels {
    cell_count: Kernel<CellCountArgs>,
    reorder_fluid: Kernel<ReorderFluidArgs>,
    reorder_boundary: Kernel<ReorderBoundaryArgs>,
}

impl GridKernels {
    pub fn find(module: &Module) -> anyhow::Result<Self> {
        Ok(Self {
            cell_count: Kernel::find(module)?,
            reorder_fluid: Kernel::find(module)?,
            reorder_boundary: Kernel::find(module)?,
        })
    }
}

impl CudaBackend {
    /// Counts particles per cell and turns the counts into cell ranges `start`, then the start
    /// of the particles outside the domain (those a removing sort keys past the last cell) and
    /// the total; leaves each particle's key and rank in `keys` and `ranks`.
    fn count_cells(
        &self,
        s: &CudaState,
        p: &SimParams,
        n: usize,
        pos: &DeviceBuffer<[f32; 4]>,
        start: &DeviceBuffer<u32>,
    ) -> anyhow::Result<()> {
        let n32 = u32::try_from(n)?;
        // SAFETY: `pos` holds n, keys and ranks max(capacity, boundary) entries, counts
        // `cells + 1`.
        unsafe {
            self.launch(
                &self.grid.cell_count,
                n,
                STREAM_BLOCK,
                &CellCountArgs {
                    p: *p,
                    n: n32,
                    pos: ptr(pos),
                    counts: ptr(&s.counts),
                    key: ptr(&s.keys),
                    rank: ptr(&s.ranks),
                },
            )?;
        }
        self.exclusive_scan(&s.grid_scan, s.cells + 1, &s.counts, start, true)
    }

    /// Sorts the fluid by cell (the stage `sort_fluid`); where it removes, the count it kept is
    /// read back, but in a batch of device-resident steps, which leaves the removed particles
    /// in the count as ghosts ([`crate::backend::resident`]).
    pub(super) fn enqueue_sort_fluid(
        &self,
        s: &mut CudaState,
        params: &SimParams,
    ) -> anyhow::Result<()> {
        let n = s.n_fluid;
        self.count_cells(s, params, n, s.fluid.vec4(F::Position)?, &s.fluid_start)?;
        // In a batch the count stays on the device (the cell starts' entry past the last
        // cell, which the kernels read) and the host learns it at the batch's end.
        let kept = if params.remove_outside != 0 && s.batch.is_none() {
            let kept = self.download_range(&s.fluid_start, s.cells..s.cells + 1)?;
            self.sync()?;
            kept[0] as usize
        } else {
            n
        };
        let (from, to) = (&s.fluid, &s.fluid_spare);
        // SAFETY: both field sets hold `capacity`, keys and ranks n_fluid, the cell starts
        // `cells + 1`.
        unsafe {
            self.launch(
                &self.grid.reorder_fluid,
                n,
                STREAM_BLOCK,
                &ReorderFluidArgs {
                    n: n as u32,
                    key: ptr(&s.keys),
                    rank: ptr(&s.ranks),
                    start: ptr(&s.fluid_start),
                    pos: ptr(from.vec4(F::Position)?),
                    vel: ptr(from.vec4(F::Velocity)?),
                    acc: ptr(from.vec4(F::Acceleration)?),
                    density: ptr(from.scalar(F::Density)?),
                    pressure: ptr(from.scalar(F::Pressure)?),
                    energy: ptr(from.scalar(F::WaveletEnergy)?),
                    synthesis_velocity: ptr(from.vec4(F::SynthesisVelocity)?),
                    pos_out: ptr(to.vec4(F::Position)?),
                    vel_out: ptr(to.vec4(F::Velocity)?),
                    acc_out: ptr(to.vec4(F::Acceleration)?),
                    density_out: ptr(to.scalar(F::Density)?),
                    pressure_out: ptr(to.scalar(F::Pressure)?),
                    energy_out: ptr(to.scalar(F::WaveletEnergy)?),
                    synthesis_velocity_out: ptr(to.vec4(F::SynthesisVelocity)?),
                },
            )?;
        }
        std::mem::swap(&mut s.fluid, &mut s.fluid_spare);
        self.reorder_subparticles(s)?;
        s.n_fluid = kept;
        s.removed += (n - kept) as u32;
        s.left = (kept < n).then_some((kept, n));
        Ok(())
    }

    /// The particles the last fluid sort removed: (index before the sort, position).
    pub(super) fn removed_particles(&self, s: &CudaState) -> anyhow::Result<Vec<(u32, Vec3)>> {
        let Some((kept, before)) = s.left else {
            return Ok(Vec::new());
        };
        let keys = self.download(&s.keys, before)?;
        let ranks = self.download(&s.ranks, before)?;
        let tail = self.download_range(s.fluid.vec4(F::Position)?, kept..before)?;
        self.sync()?;
        Ok((0..before)
            .filter(|&i| keys[i] as usize == s.cells)
            .map(|i| {
                let x = tail[ranks[i] as usize];
                (i as u32, Vec3::new(x[0], x[1], x[2]))
            })
            .collect())
    }

    /// Sorts the boundary by cell (the stage `sort_boundary`).
    pub(super) fn enqueue_sort_boundary(
        &self,
        s: &mut CudaState,
        params: &SimParams,
    ) -> anyhow::Result<()> {
        let n = s.n_boundary;
        let keep = SimParams {
            remove_outside: 0,
            ..*params
        };
        self.count_cells(s, &keep, n, &s.boundary.pos, &s.boundary_start)?;
        let (from, to) = (&s.boundary, &s.boundary_spare);
        // SAFETY: both field sets hold n_boundary, so do keys and ranks, the cell starts
        // `cells + 1`.
        unsafe {
            self.launch(
                &self.grid.reorder_boundary,
                n,
                STREAM_BLOCK,
                &ReorderBoundaryArgs {
                    n: n as u32,
                    key: ptr(&s.keys),
                    rank: ptr(&s.ranks),
                    start: ptr(&s.boundary_start),
                    pos: ptr(&from.pos),
                    vel: ptr(&from.vel),
                    psi: ptr(&from.psi),
                    body: ptr(&from.body),
                    local: ptr(&from.local),
                    pos_out: ptr(&to.pos),
                    vel_out: ptr(&to.vel),
                    psi_out: ptr(&to.psi),
                    body_out: ptr(&to.body),
                    local_out: ptr(&to.local),
                },
            )?;
        }
        std::mem::swap(&mut s.boundary, &mut s.boundary_spare);
        Ok(())
    }
}
