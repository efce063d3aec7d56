//! Time integration and the step's reduction on the device (`kernels-cuda/integrate.cu`,
//! `kernels-cuda/extremes.cu`): the leapfrog kick and drift, kinematic bodies, and the
//! extremes, reduced in one launch into a small result the host reads back.

use super::args::{
    BodyPoses, ExtremesAccumulator, ExtremesArgs, ExtremesResult, KickDriftArgs, MoveBodiesArgs,
    BODY_POSES, EXTREMES_THREADS,
};
use super::launch::{ptr, Kernel, STREAM_BLOCK};
use super::{CudaBackend, CudaState};
use crate::backend::{Backend, Extremes};
use crate::particles::FluidField as F;
use bytemuck::Zeroable;
use cust::memory::DeviceCopy;
use cust::module::Module;
use glam::Vec3;

/// The identity of the `extremes` kernel's reduction: `fastest` packs speed 0 over index 0
/// (the complement of 0 in the low word), no acceleration, every particle finite, no block
/// done. The kernel restores it after each reduction.
pub(super) const ACCUMULATOR_EMPTY: ExtremesAccumulator = ExtremesAccumulator {
    fastest: u32::MAX as u64,
    max_acceleration: 0,
    first_non_finite: u32::MAX,
    blocks_done: 0,
    pad: [0; 3],
};

// SAFETY: plain old data of the layouts the kernels declare (src/backend/cuda/args.rs).
unsafe impl DeviceCopy for ExtremesAccumulator {}
unsafe impl DeviceCopy for ExtremesResult {}

/// The kernels of `kernels-cuda/integrate.cu` and `kernels-cuda/extremes.cu`.
#[derive(Debug)]
pub(super) struct IntegrateKernels {
    kick_drift: Kernel<KickDriftArgs>,
    move_bodies: Kernel<MoveBodiesArgs>,
    extremes: Kernel<ExtremesArgs>,
}

impl IntegrateKernels {
    pub fn find(integrate: &Module, extremes: &Module) -> anyhow::Result<Self> {
        Ok(Self {
            kick_drift: Kernel::find(integrate)?,
            move_bodies: Kernel::find(integrate)?,
            extremes: Kernel::find(extremes)?,
        })
    }
}

impl CudaBackend {
    /// Places the moving bodies' particles at `poses` (the stage `move_bodies`).
    pub(super) fn enqueue_move_bodies(
        &self,
        s: &CudaState,
        poses: &[(Vec3, Vec3)],
    ) -> anyhow::Result<()> {
        let b = &s.boundary;
        let nb = s.n_boundary as u32;
        for (chunk, group) in poses.chunks(BODY_POSES as usize).enumerate() {
            let mut packed = BodyPoses::zeroed();
            for (k, (c, v)) in group.iter().enumerate() {
                packed.centre[k] = [c.x, c.y, c.z, 0.0];
                packed.velocity[k] = [v.x, v.y, v.z, 0.0];
            }
            let (first, count) = (chunk as u32 * BODY_POSES, group.len() as u32);
            // SAFETY: the boundary buffers hold n_boundary particles.
            unsafe {
                self.launch(
                    &self.integrate.move_bodies,
                    s.n_boundary,
                    STREAM_BLOCK,
                    &MoveBodiesArgs {
                        n_boundary: nb,
                        b_pos: ptr(&b.pos),
                        b_vel: ptr(&b.vel),
                        b_body: ptr(&b.body),
                        b_local: ptr(&b.local),
                        first,
                        count,
                        poses: packed,
                    },
                )?;
            }
        }
        Ok(())
    }

    /// The leapfrog update of every fluid particle (the stage `kick_drift`).
    pub(super) fn enqueue_kick_drift(
        &self,
        s: &CudaState,
        kick: f32,
        drift: f32,
        keep: f32,
    ) -> anyhow::Result<()> {
        let n = s.n_fluid;
        let f = &s.fluid;
        // SAFETY: the fluid buffers hold n_fluid.
        unsafe {
            self.launch(
                &self.integrate.kick_drift,
                n,
                STREAM_BLOCK,
                &KickDriftArgs {
                    n: n as u32,
                    pos: ptr(f.vec4(F::Position)?),
                    vel: ptr(f.vec4(F::Velocity)?),
                    acc: ptr(f.vec4(F::Acceleration)?),
                    synthesised: ptr(f.vec4(F::SynthesisVelocity)?),
                    kick,
                    drift,
                    keep,
                },
            )
        }
    }

    /// The fluid's extremes, reduced on the device and read back (the stage `extremes`).
    pub(super) fn reduce_extremes(&self, s: &mut CudaState) -> anyhow::Result<Extremes> {
        let n = s.n_fluid;
        let removed = std::mem::take(&mut s.removed);
        if n == 0 {
            return Ok(Extremes {
                max_speed: 0.0,
                max_acceleration: 0.0,
                first_non_finite: None,
                fastest: 0,
                removed,
            });
        }
        let blocks = (n.div_ceil(EXTREMES_THREADS as usize) as u32).min(2 * self.multiprocessors);
        let f = &s.fluid;
        // SAFETY: the fluid buffers hold n_fluid; the accumulator holds ACCUMULATOR_EMPTY.
        unsafe {
            self.launch_blocks(
                &self.integrate.extremes,
                blocks,
                EXTREMES_THREADS,
                &ExtremesArgs {
                    n: n as u32,
                    pos: ptr(f.vec4(F::Position)?),
                    vel: ptr(f.vec4(F::Velocity)?),
                    acc: ptr(f.vec4(F::Acceleration)?),
                    total: ptr(&s.accumulator),
                    result: ptr(&s.result),
                },
            )?;
        }
        let r = self.download(&s.result, 1)?;
        self.sync()?;
        let r = r[0];
        Ok(Extremes {
            max_speed: r.max_speed,
            max_acceleration: r.max_acceleration,
            first_non_finite: (r.first_non_finite != u32::MAX).then_some(r.first_non_finite),
            fastest: r.fastest,
            removed,
        })
    }
}
