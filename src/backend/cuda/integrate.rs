//! Time integration and the step's reduction on the device (`kernels-cuda/integrate.cu`,
//! `kernels-cuda/extremes.cu`): the leapfrog kick and drift, kinematic bodies, and the
//! extremes, reduced in one launch into a small result the host reads back, or, in a batch of
//! device-resident steps ([`crate::backend::resident`]), recorded on the device with the next
//! step's length, the records read back once at the batch's end.

use super::args::{
    BodyPoses, ExtremesAccumulator, ExtremesArgs, ExtremesResult, KickDriftArgs, MoveBodiesArgs,
    RecordStepArgs, BODY_POSES, EXTREMES_THREADS,
};
use super::launch::{grow, ptr, Kernel, STREAM_BLOCK};
use super::{CudaBackend, CudaState};
use crate::backend::resident::device_records;
use crate::backend::{Backend, Extremes, LeapfrogHalf, StepDt, StepRecord};
use crate::gpu::{DeviceStep, DtRule};
use crate::particles::FluidField as F;
use anyhow::{bail, ensure};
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
unsafe impl DeviceCopy for DeviceStep {}

/// A batch of device-resident steps under way ([`Backend::begin_batch`]): its rule of the next
/// dt, its steps recorded so far, of room for how many, and the fluid count before it.
#[derive(Debug)]
pub(super) struct CudaBatch {
    rule: DtRule,
    recorded: u64,
    steps: u64,
    count_before: u32,
}

/// The kernels of `kernels-cuda/integrate.cu` and `kernels-cuda/extremes.cu`.
#[derive(Debug)]
pub(super) struct IntegrateKernels {
    kick_drift: Kernel<KickDriftArgs>,
    move_bodies: Kernel<MoveBodiesArgs>,
    extremes: Kernel<ExtremesArgs>,
    record_step: Kernel<RecordStepArgs>,
}

impl IntegrateKernels {
    pub fn find(integrate: &Module, extremes: &Module) -> anyhow::Result<Self> {
        Ok(Self {
            kick_drift: Kernel::find(integrate)?,
            move_bodies: Kernel::find(integrate)?,
            extremes: Kernel::find(extremes)?,
            record_step: Kernel::find(extremes)?,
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

    /// The leapfrog update of every fluid particle (the stage `kick_drift`), `half` of a step
    /// of length `dt`; in a batch, not of the particles past the count the last sort kept.
    pub(super) fn enqueue_kick_drift(
        &self,
        s: &CudaState,
        dt: StepDt,
        half: LeapfrogHalf,
        keep: f32,
    ) -> anyhow::Result<()> {
        let (dt, dt_device) = s.step_dt(dt)?;
        let (kick, drift) = half.times(dt);
        let n = s.n_fluid;
        let f = &s.fluid;
        // SAFETY: the fluid buffers hold n_fluid; the device's dt and kept count are one
        // value each.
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
                    dt_device,
                    drifts: (half == LeapfrogHalf::KickDrift) as u32,
                    kept: s.device_kept(),
                },
            )
        }
    }

    /// The `extremes` kernel over the first `n` fluid particles, or with `kept` of the state's
    /// batch those the last sort kept: the result in `s.result`, the accumulator reset.
    fn enqueue_extremes(&self, s: &CudaState, n: usize) -> anyhow::Result<()> {
        let blocks =
            (n.div_ceil(EXTREMES_THREADS as usize) as u32).clamp(1, 2 * self.multiprocessors);
        let f = &s.fluid;
        // SAFETY: the fluid buffers hold n_fluid; the accumulator holds ACCUMULATOR_EMPTY.
        unsafe {
            self.launch_blocks(
                &self.integrate.extremes,
                blocks,
                EXTREMES_THREADS,
                &ExtremesArgs {
                    n: n as u32,
                    kept: s.device_kept(),
                    pos: ptr(f.vec4(F::Position)?),
                    vel: ptr(f.vec4(F::Velocity)?),
                    acc: ptr(f.vec4(F::Acceleration)?),
                    total: ptr(&s.accumulator),
                    result: ptr(&s.result),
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
        self.enqueue_extremes(s, n)?;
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

    /// Starts a batch of `steps` device-resident steps under `rule`, the first of length `dt`.
    pub(super) fn start_batch(
        &self,
        s: &mut CudaState,
        rule: &DtRule,
        dt: f32,
        steps: u64,
    ) -> anyhow::Result<()> {
        ensure!(s.batch.is_none(), "cuda: a batch begins inside another");
        grow(&mut s.records, usize::try_from(steps)?)?;
        self.upload(&s.step_dt, 0, &[dt])?;
        s.batch = Some(CudaBatch {
            rule: *rule,
            recorded: 0,
            steps,
            count_before: s.n_fluid as u32,
        });
        Ok(())
    }

    /// Ends a step of the batch on the device: the extremes over the particles the last sort
    /// kept, then the step's record and the next step's length (`record_step`).
    pub(super) fn record_step(&self, s: &mut CudaState) -> anyhow::Result<()> {
        let Some(batch) = &s.batch else {
            bail!("cuda: a device-resident step outside a batch");
        };
        ensure!(
            batch.recorded < batch.steps,
            "cuda: more than the {} steps the batch has room for",
            batch.steps
        );
        let (rule, step) = (batch.rule, batch.recorded as u32);
        self.enqueue_extremes(s, s.n_fluid)?;
        // SAFETY: the fluid buffers hold n_fluid, the records the batch's steps, the device's
        // dt and the result one value each.
        unsafe {
            self.launch_blocks(
                &self.integrate.record_step,
                1,
                1,
                &RecordStepArgs {
                    rule,
                    n: s.n_fluid as u32,
                    step,
                    kept: s.device_kept(),
                    pos: ptr(s.fluid.vec4(F::Position)?),
                    result: ptr(&s.result),
                    dt_device: ptr(&s.step_dt),
                    records: ptr(&s.records),
                },
            )?;
        }
        if let Some(b) = &mut s.batch {
            b.recorded += 1;
        }
        Ok(())
    }

    /// Ends the batch: reads back its records (the one wait of the batch) and commits the
    /// sorts' removals, the particles past the last step's kept count leaving the state.
    pub(super) fn finish_batch(&self, s: &mut CudaState) -> anyhow::Result<Vec<StepRecord>> {
        let Some(batch) = s.batch.take() else {
            bail!("cuda: the end of a batch that did not begin");
        };
        let steps: Vec<DeviceStep> = self.download(&s.records, batch.recorded as usize)?;
        self.sync()?;
        if let Some(last) = steps.last() {
            s.n_fluid = last.kept as usize;
        }
        s.left = None;
        Ok(device_records(&steps, batch.count_before))
    }
}
