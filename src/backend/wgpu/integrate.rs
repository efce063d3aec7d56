//! Time integration and the step's reduction on the device (`shaders-wgsl/integrate.wgsl`):
//! the leapfrog kick and drift, kinematic bodies, the extremes, and the record of a
//! device-resident step ([`crate::backend::resident`]).

use super::device::{Bound, Gpu, Kernel};
use super::Buffers;
use crate::backend::resident::{device_records, NO_PARTICLE};
use crate::backend::{Extremes, StepRecord};
use crate::gpu::DeviceStep;
use crate::particles::FluidField as F;

const SOURCE: &str = include_str!("../../../shaders-wgsl/integrate.wgsl");

/// "No particle" in the extremes' index slots, as the shader's `NONE`.
pub(super) const NONE: u32 = NO_PARTICLE;

/// The pipelines of `integrate.wgsl`.
pub(super) struct IntegrateShader {
    kick_drift: Kernel,
    move_bodies: Kernel,
    reduce: Kernel,
    fastest: Kernel,
    record: Kernel,
}

/// The integration kernels bound to one state's buffers.
pub(super) struct IntegrateStages {
    pub kick_drift: Bound,
    pub move_bodies: Bound,
    reduce: Bound,
    fastest: Bound,
}

impl IntegrateShader {
    pub fn new(gpu: &Gpu) -> anyhow::Result<Self> {
        let m = gpu.module("integrate.wgsl", SOURCE)?;
        Ok(Self {
            kick_drift: m.kernel(gpu, "kick_drift")?,
            move_bodies: m.kernel(gpu, "move_bodies")?,
            reduce: m.kernel(gpu, "reduce_extremes")?,
            fastest: m.kernel(gpu, "find_fastest")?,
            record: m.kernel(gpu, "record_step")?,
        })
    }

    pub fn bind(&self, gpu: &Gpu, s: &Buffers) -> anyhow::Result<IntegrateStages> {
        let (f, b) = (&s.fluid, &s.boundary);
        Ok(IntegrateStages {
            kick_drift: self.kick_drift.bind(
                gpu,
                &[
                    (0, &s.params),
                    (1, &s.leapfrog),
                    (2, &f[F::Position]),
                    (3, &f[F::Velocity]),
                    (4, &f[F::Acceleration]),
                    (11, &f[F::SynthesisVelocity]),
                    (12, s.fluid_sort.start()),
                ],
            )?,
            move_bodies: self.move_bodies.bind(
                gpu,
                &[
                    (0, &s.params),
                    (5, &b.pos),
                    (6, &b.vel),
                    (7, &b.body),
                    (8, &b.local),
                    (9, &s.poses),
                ],
            )?,
            reduce: self.reduce.bind(
                gpu,
                &[
                    (0, &s.params),
                    (2, &f[F::Position]),
                    (3, &f[F::Velocity]),
                    (4, &f[F::Acceleration]),
                    (10, &s.extremes),
                    (12, s.fluid_sort.start()),
                ],
            )?,
            fastest: self.fastest.bind(
                gpu,
                &[(0, &s.params), (3, &f[F::Velocity]), (10, &s.extremes)],
            )?,
        })
    }
}

/// The records of a batch of device-resident steps: room for `capacity` steps, the buffer
/// they are read back through, and the kernel that appends one.
pub(super) struct StepRecords {
    pub capacity: u64,
    records: wgpu::Buffer,
    readback: wgpu::Buffer,
    record: Bound,
}

impl IntegrateShader {
    /// Records for `capacity` steps of the state of `s`.
    pub fn step_records(
        &self,
        gpu: &Gpu,
        s: &Buffers,
        capacity: u64,
    ) -> anyhow::Result<StepRecords> {
        let bytes = capacity * std::mem::size_of::<DeviceStep>() as u64;
        let records = gpu.storage("step records", bytes);
        let record = self.record.bind(
            gpu,
            &[
                (0, &s.params),
                (2, &s.fluid[F::Position]),
                (10, &s.extremes),
                (13, &s.dt_rule),
                (14, &records),
                (15, &s.device_dt),
            ],
        )?;
        Ok(StepRecords {
            capacity,
            readback: gpu.staging("step records readback", bytes),
            records,
            record,
        })
    }
}

impl StepRecords {
    /// The reduction of a device-resident step (as [`IntegrateStages::extremes`]'s, over the
    /// particles the last sort kept where it removes), then its record: enqueued only.
    pub fn reduce_and_record(
        &self,
        gpu: &Gpu,
        stages: &IntegrateStages,
        n: u32,
    ) -> anyhow::Result<()> {
        let mut enc = gpu.encoder("device-resident reduction");
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            stages.reduce.threads(&mut pass, n);
            stages.fastest.threads(&mut pass, n);
            self.record.groups(&mut pass, 1);
        }
        gpu.submit(enc)
    }

    /// Reads back the first `steps` records; `kept` is the fluid count before the first step,
    /// from which each record's removals follow.
    pub fn read(&self, gpu: &Gpu, steps: u64, kept: u32) -> anyhow::Result<Vec<StepRecord>> {
        let bytes = steps * std::mem::size_of::<DeviceStep>() as u64;
        let enc = gpu.encoder("step records");
        let read = gpu.read(enc, &[(&self.records, &self.readback, bytes)])?;
        let steps: Vec<DeviceStep> = bytemuck::pod_collect_to_vec(&read[0]);
        Ok(device_records(&steps, kept))
    }
}

impl IntegrateStages {
    /// Reduces the first `n` fluid particles in two passes (maxima, then the lowest index at
    /// the maximum speed) and reads back the 32 bytes of the result; with `sorted`, only
    /// those the last fluid sort kept, whose count it returns beside the extremes (else `n`).
    pub fn extremes(
        &self,
        gpu: &Gpu,
        s: &Buffers,
        n: u32,
        sorted: bool,
    ) -> anyhow::Result<(Extremes, u32)> {
        let kept = if sorted { NONE } else { n };
        gpu.write(
            &s.extremes,
            0,
            bytemuck::bytes_of(&[0, 0, NONE, NONE, kept, 0, 0, 0]),
        );
        let mut enc = gpu.encoder("extremes");
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.reduce.threads(&mut pass, n);
            self.fastest.threads(&mut pass, n);
        }
        let bytes = gpu.read(enc, &[(&s.extremes, &s.extremes_readback, 32)])?;
        let e: [u32; 8] = bytemuck::pod_read_unaligned(&bytes[0]);
        let extremes = Extremes {
            max_speed: f32::from_bits(e[0]),
            max_acceleration: f32::from_bits(e[1]),
            first_non_finite: (e[2] != NONE).then_some(e[2]),
            fastest: if e[3] == NONE { 0 } else { e[3] },
            removed: 0,
        };
        Ok((extremes, if e[4] == NONE { n } else { e[4].min(n) }))
    }
}
