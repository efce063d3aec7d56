//! Time integration and the step's reduction on the device (`shaders-wgsl/integrate.wgsl`):
//! the leapfrog kick and drift, kinematic bodies, and the extremes.

use super::device::{Bound, Gpu, Kernel};
use super::Buffers;
use crate::backend::Extremes;
use crate::particles::FluidField as F;

const SOURCE: &str = include_str!("../../../shaders-wgsl/integrate.wgsl");

/// "No particle" in the extremes' index slots, as the shader's `NONE`.
const NONE: u32 = u32::MAX;

/// The pipelines of `integrate.wgsl`.
pub(super) struct IntegrateShader {
    kick_drift: Kernel,
    move_bodies: Kernel,
    reduce: Kernel,
    fastest: Kernel,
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
