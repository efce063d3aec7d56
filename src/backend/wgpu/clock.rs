//! The device clock of [`crate::backend::Backend::mark_time`] on wgpu: timestamp queries, one
//! written at the end of an empty compute pass per mark, so that it lands when the work
//! submitted before it has finished; on adapters without `TIMESTAMP_QUERY` there is none.

use super::device::Gpu;
use anyhow::{bail, Context};

/// Marks a step's profile may hold: one before the stages and one after each.
pub(super) const MARKS: u32 = 32;

/// A query set of [`MARKS`] timestamps with the buffers that read it back.
pub(super) struct Clock {
    queries: wgpu::QuerySet,
    resolved: wgpu::Buffer,
    readback: wgpu::Buffer,
    /// Nanoseconds per timestamp tick.
    period_ns: f32,
}

impl Clock {
    /// The clock of `gpu`, where its device was opened with `TIMESTAMP_QUERY`.
    pub fn new(gpu: &Gpu) -> Option<Self> {
        let device = gpu.device();
        if !device.features().contains(wgpu::Features::TIMESTAMP_QUERY) {
            return None;
        }
        let bytes = u64::from(MARKS) * wgpu::QUERY_SIZE as u64;
        Some(Self {
            queries: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("stage marks"),
                ty: wgpu::QueryType::Timestamp,
                count: MARKS,
            }),
            resolved: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("stage marks resolved"),
                size: bytes,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            readback: gpu.staging("stage marks readback", bytes),
            period_ns: gpu.timestamp_period(),
        })
    }

    /// Submits mark `index`: an empty compute pass that writes the timestamp at its end.
    pub fn mark(&self, gpu: &Gpu, index: usize) -> anyhow::Result<()> {
        let index = u32::try_from(index)
            .ok()
            .filter(|&i| i < MARKS)
            .with_context(|| format!("timing mark {index} of at most {MARKS}"))?;
        let mut enc = gpu.encoder("stage mark");
        enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("stage mark"),
            timestamp_writes: Some(wgpu::ComputePassTimestampWrites {
                query_set: &self.queries,
                beginning_of_pass_write_index: None,
                end_of_pass_write_index: Some(index),
            }),
        });
        gpu.submit(enc)?;
        Ok(())
    }

    /// Waits for marks `0..=count` and returns the milliseconds between consecutive marks.
    pub fn intervals_ms(&self, gpu: &Gpu, count: usize) -> anyhow::Result<Vec<f64>> {
        if count + 1 > MARKS as usize {
            bail!("{} timing marks of at most {MARKS}", count + 1);
        }
        let marks = count as u32 + 1;
        let mut enc = gpu.encoder("stage marks");
        enc.resolve_query_set(&self.queries, 0..marks, &self.resolved, 0);
        let bytes = u64::from(marks) * wgpu::QUERY_SIZE as u64;
        let raw = gpu.read(enc, &[(&self.resolved, &self.readback, bytes)])?;
        let ticks: Vec<u64> = bytemuck::pod_collect_to_vec(&raw[0]);
        let ns = f64::from(self.period_ns);
        Ok(ticks
            .windows(2)
            .map(|w| w[1].saturating_sub(w[0]) as f64 * ns * 1e-6)
            .collect())
    }
}
