//! Vortex sub-particles on the device (`kernels-cuda/subparticles.cu`): the rows of
//! [`SubParticles`] as buffers (vec3 as float4), the step of paper §3.4 (Eq. 10-11), the
//! scatter that moves every particle's rows with it when the fluid is sorted, and the splats of
//! the turbulence-aware surface (§3.5, Eq. 13-14, [`crate::subparticles::device`]).

use super::args::{
    AdvanceSubparticlesArgs, LevelTable, ReorderSubparticlesArgs, SubparticleSplatsArgs,
};
use super::launch::{alloc, from_float4, grow, ptr, to_float4, Kernel, STREAM_BLOCK};
use super::{CudaBackend, CudaState};
use crate::backend::StepDt;
use crate::particles::FluidField as F;
use crate::subparticles::advance::level_table;
use crate::subparticles::device::{SplatHead, SplatParams};
use crate::subparticles::hierarchy::pair_count;
use crate::subparticles::{SubParticleParams, SubParticles};
use anyhow::{bail, ensure};
use cust::memory::{DeviceBuffer, DeviceCopy};
use cust::module::Module;
use std::cell::{Ref, RefCell};

// SAFETY: plain old data of the layout the kernels declare (crate::gpu).
unsafe impl DeviceCopy for SplatHead {}

/// The kernels of `kernels-cuda/subparticles.cu`.
#[derive(Debug)]
pub(super) struct SubParticleKernels {
    advance: Kernel<AdvanceSubparticlesArgs>,
    reorder: Kernel<ReorderSubparticlesArgs>,
    splats: Kernel<SubparticleSplatsArgs>,
}

impl SubParticleKernels {
    pub fn find(module: &Module) -> anyhow::Result<Self> {
        Ok(Self {
            advance: Kernel::find(module)?,
            reorder: Kernel::find(module)?,
            splats: Kernel::find(module)?,
        })
    }
}

/// The splats of Eq. 14 in particle order: a [`SplatHead`] per particle (the two levels'
/// weights and counts) and `slots` splats (centre, support) per particle. Empty until the
/// first surface, grown as the fluid grows.
#[derive(Debug)]
pub(super) struct SplatBuffers {
    pub heads: DeviceBuffer<SplatHead>,
    pub splats: DeviceBuffer<[f32; 4]>,
}

/// One set of rows: pair directions and axes, turned angles per pair, energies per level.
#[derive(Debug)]
struct Rows {
    direction: DeviceBuffer<[f32; 4]>,
    axis: DeviceBuffer<[f32; 4]>,
    turned: DeviceBuffer<f32>,
    energy: DeviceBuffer<f32>,
}

impl Rows {
    fn new(capacity: usize, levels: u32) -> anyhow::Result<Self> {
        let pairs = capacity * pair_count(levels);
        Ok(Self {
            direction: alloc(pairs)?,
            axis: alloc(pairs)?,
            turned: alloc(pairs)?,
            energy: alloc(capacity * levels as usize)?,
        })
    }
}

/// The sub-particles of a state, `capacity` particles' rows, and the spare rows the sort
/// moves them into before the two are swapped.
#[derive(Debug)]
pub(super) struct SubParticleBuffers {
    levels: u32,
    rows: Rows,
    spare: Rows,
    splats: RefCell<SplatBuffers>,
}

impl SubParticleBuffers {
    /// Rows for `capacity` particles of `levels` levels, or `None` for a run without
    /// sub-particles (`levels` 0).
    pub fn new(capacity: usize, levels: u32) -> anyhow::Result<Option<Self>> {
        if levels == 0 {
            return Ok(None);
        }
        Ok(Some(Self {
            levels,
            rows: Rows::new(capacity, levels)?,
            spare: Rows::new(capacity, levels)?,
            splats: RefCell::new(SplatBuffers {
                heads: alloc(0)?,
                splats: alloc(0)?,
            }),
        }))
    }
}

impl SubParticleBuffers {
    /// The device address of the rows in use, which tells them from the spare rows.
    pub fn rows_address(&self) -> u64 {
        self.rows.direction.as_device_ptr().as_raw()
    }

    /// Swaps the rows in use and the spare rows, as a sort does.
    pub fn swap_rows(&mut self) {
        std::mem::swap(&mut self.rows, &mut self.spare);
    }
}

impl CudaBackend {
    /// Enqueues the upload of `sub`'s rows from particle `first` on.
    pub(super) fn upload_subparticles(
        &self,
        s: &CudaState,
        first: usize,
        sub: &SubParticles,
    ) -> anyhow::Result<()> {
        match &s.subparticles {
            Some(b) if sub.levels == b.levels || sub.is_empty() => {
                let (pair, level) = (first * pair_count(b.levels), first * b.levels as usize);
                self.upload(&b.rows.direction, pair, &to_float4(&sub.direction))?;
                self.upload(&b.rows.axis, pair, &to_float4(&sub.axis))?;
                self.upload(&b.rows.turned, pair, &sub.turned)?;
                self.upload(&b.rows.energy, level, &sub.energy)
            }
            None if sub.is_empty() => Ok(()),
            held => bail!(
                "cuda: sub-particles of {} levels for a state of {} levels",
                sub.levels,
                held.as_ref().map_or(0, |b| b.levels)
            ),
        }
    }

    /// Enqueues the download of the fluid particles' rows; valid after the stream
    /// synchronizes.
    pub(super) fn download_subparticles(
        &self,
        s: &CudaState,
    ) -> anyhow::Result<Option<SubParticles>> {
        let Some(b) = &s.subparticles else {
            return Ok(None);
        };
        let pairs = s.n_fluid * pair_count(b.levels);
        Ok(Some(SubParticles {
            levels: b.levels,
            direction: from_float4(&self.download(&b.rows.direction, pairs)?),
            axis: from_float4(&self.download(&b.rows.axis, pairs)?),
            turned: self.download(&b.rows.turned, pairs)?,
            energy: self.download(&b.rows.energy, s.n_fluid * b.levels as usize)?,
        }))
    }

    /// Enqueues the move of every particle's rows to the place the sort's keys, ranks and
    /// cell starts give it, as `reorder_fluid` moves the particle, and swaps the rows: one
    /// thread per particle, or per row where the switch says so.
    pub(super) fn reorder_subparticles(&self, s: &mut CudaState) -> anyhow::Result<()> {
        let n = s.n_fluid;
        let Some(b) = &mut s.subparticles else {
            return Ok(());
        };
        let (from, to) = (&b.rows, &b.spare);
        let threads = match self.subparticle_rows {
            true => n * crate::subparticles::hierarchy::pair_count(b.levels),
            false => n,
        };
        // SAFETY: both row sets hold `capacity` particles, keys and ranks n_fluid, the cell
        // starts `cells + 1`.
        unsafe {
            self.launch(
                &self.subparticles.reorder,
                threads,
                STREAM_BLOCK,
                &ReorderSubparticlesArgs {
                    n: n as u32,
                    levels: b.levels,
                    per_row: self.subparticle_rows as u32,
                    key: ptr(&s.keys),
                    rank: ptr(&s.ranks),
                    start: ptr(&s.fluid_start),
                    direction: ptr(&from.direction),
                    axis: ptr(&from.axis),
                    turned: ptr(&from.turned),
                    level_energy: ptr(&from.energy),
                    direction_out: ptr(&to.direction),
                    axis_out: ptr(&to.axis),
                    turned_out: ptr(&to.turned),
                    level_energy_out: ptr(&to.energy),
                },
            )?;
        }
        b.swap_rows();
        Ok(())
    }

    /// Enqueues one step of length `dt` (the host's or the device's) of every particle's
    /// sub-particles.
    pub(super) fn advance_subparticles(
        &self,
        s: &mut CudaState,
        sub: &SubParticleParams,
        dt: StepDt,
    ) -> anyhow::Result<()> {
        let (dt, dt_device) = s.step_dt(dt)?;
        let n = s.n_fluid;
        let Some(b) = &s.subparticles else {
            bail!(
                "cuda: the state holds no sub-particles, the run asks for {} levels",
                sub.levels
            );
        };
        ensure!(
            sub.levels == b.levels,
            "cuda: the state holds sub-particles of {} levels, the run asks for {}",
            b.levels,
            sub.levels
        );
        // SAFETY: the fluid and the rows hold n_fluid particles.
        unsafe {
            self.launch(
                &self.subparticles.advance,
                n,
                STREAM_BLOCK,
                &AdvanceSubparticlesArgs {
                    sp: *sub,
                    table: LevelTable {
                        level: level_table(sub, dt),
                    },
                    n: n as u32,
                    dt_device,
                    energy: ptr(s.fluid.scalar(F::WaveletEnergy)?),
                    direction: ptr(&b.rows.direction),
                    axis: ptr(&b.rows.axis),
                    turned: ptr(&b.rows.turned),
                    level_energy: ptr(&b.rows.energy),
                },
            )
        }
    }

    /// Enqueues the splats of Eq. 13-14 of every fluid particle for `t` (the run's levels) and
    /// returns their buffers.
    pub(super) fn subparticle_splats<'s>(
        &self,
        s: &'s CudaState,
        t: &SplatParams,
    ) -> anyhow::Result<Ref<'s, SplatBuffers>> {
        let n = s.n_fluid;
        let Some(b) = &s.subparticles else {
            bail!("cuda: the sub-particle surface of a state without sub-particles");
        };
        ensure!(
            t.levels == b.levels,
            "cuda: the state holds sub-particles of {} levels, the surface asks for {}",
            b.levels,
            t.levels
        );
        {
            let splats = &mut *b.splats.borrow_mut();
            grow(&mut splats.heads, n)?;
            grow(&mut splats.splats, n * t.slots as usize)?;
            // SAFETY: the fluid and the rows hold n_fluid particles, the heads n_fluid and the
            // splats `t.slots` each.
            unsafe {
                self.launch(
                    &self.subparticles.splats,
                    n,
                    STREAM_BLOCK,
                    &SubparticleSplatsArgs {
                        t: *t,
                        n: n as u32,
                        pos: ptr(s.fluid.vec4(F::Position)?),
                        direction: ptr(&b.rows.direction),
                        level_energy: ptr(&b.rows.energy),
                        heads: ptr(&splats.heads),
                        splats: ptr(&splats.splats),
                    },
                )?;
            }
        }
        Ok(b.splats.borrow())
    }
}
