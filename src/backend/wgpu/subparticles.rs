//! Vortex sub-particles on the device (`shaders-wgsl/subparticles.wgsl`): the state of
//! [`crate::subparticles::SubParticles`] as buffers of the same rows (vec3 fields as vec4), the
//! step of paper §3.4 (Eq. 10-11), the gather that moves every particle's rows with it when
//! the fluid is sorted, and the splats of the turbulence-aware surface (§3.5, Eq. 13-14,
//! [`crate::subparticles::device`]).

use super::device::{Bound, Gpu, Kernel};
use super::vec3s;
use crate::subparticles::advance::level_table;
use crate::subparticles::device::SplatParams;
use crate::subparticles::{SubParticleParams, SubParticles};
use anyhow::ensure;
use bytemuck::Zeroable;
use wgpu::Buffer;

const SOURCE: &str = include_str!("../../../shaders-wgsl/subparticles.wgsl");

/// The pipelines of `subparticles.wgsl`.
pub(super) struct SubParticleShader {
    advance: Kernel,
    reorder: Kernel,
    /// Whether `reorder` runs one thread per row.
    per_row: bool,
    splats: Kernel,
}

/// One field set of the sub-particle state: pair directions and axes (vec4), turned angles
/// per pair and energies per level.
struct Rows {
    direction: Buffer,
    axis: Buffer,
    turned: Buffer,
    energy: Buffer,
}

/// The sub-particles of a state: their rows for `capacity` particles, the scratch rows the
/// sort gathers into, the uniforms and the bound kernels.
pub(super) struct SubParticleStages {
    levels: u32,
    params: Buffer,
    table: Buffer,
    rows: Rows,
    scratch: Rows,
    advance: Bound,
    reorder: Bound,
    /// Whether `reorder` runs one thread per row.
    per_row: bool,
}

/// The splats of Eq. 14 of a state's fluid in particle order, for `params`: its uniform, a head
/// per particle ([`crate::gpu::SplatHead`]: the two levels' weights and counts) and
/// `params.slots` splats (centre, support) per particle.
pub(super) struct Splats {
    pub params: SplatParams,
    pub uniform: Buffer,
    pub heads: Buffer,
    pub splats: Buffer,
}

/// The device buffers the sub-particle kernels read from the rest of the state.
pub(super) struct Inputs<'a> {
    /// The `SimParams` uniform (n_fluid).
    pub params: &'a Buffer,
    /// The particle wavelet energy e_0.
    pub energy: &'a Buffer,
    /// The fluid sort's order.
    pub order: &'a Buffer,
}

impl Rows {
    fn new(gpu: &Gpu, label: &str, pairs: u64, levels: u64) -> Self {
        Self {
            direction: gpu.storage(label, 16 * pairs),
            axis: gpu.storage(label, 16 * pairs),
            turned: gpu.storage(label, 4 * pairs),
            energy: gpu.storage(label, 4 * levels),
        }
    }
}

impl SubParticleShader {
    /// The pipelines; the sort moves the rows one thread per row with `per_row`
    /// ([`crate::backend::switches::SUBPARTICLE_ROWS_VAR`]), else one per particle.
    pub fn new(gpu: &Gpu, per_row: bool) -> anyhow::Result<Self> {
        let m = gpu.module("subparticles.wgsl", SOURCE)?;
        Ok(Self {
            advance: m.kernel(gpu, "advance_subparticles")?,
            reorder: m.kernel_with(
                gpu,
                "reorder_subparticles",
                &[("PER_ROW", per_row as u32 as f64)],
            )?,
            per_row,
            splats: m.kernel(gpu, "subparticle_splats")?,
        })
    }

    /// Buffers for `capacity` particles of `sub`'s levels holding `sub`, or `None` when the
    /// run has no sub-particles (`sub.levels` 0).
    pub fn create(
        &self,
        gpu: &Gpu,
        inputs: Inputs,
        sub: &SubParticles,
        capacity: usize,
    ) -> anyhow::Result<Option<SubParticleStages>> {
        if sub.levels == 0 {
            return Ok(None);
        }
        let pairs = (capacity * sub.pairs()) as u64;
        let levels = (capacity * sub.levels as usize) as u64;
        let rows = Rows::new(gpu, "sub-particles", pairs, levels);
        let scratch = Rows::new(gpu, "sub-particle scratch", pairs, levels);
        let params = gpu.uniform(
            "sub-particle params",
            std::mem::size_of::<SubParticleParams>() as u64,
        );
        // The sort reads only the levels until the first step writes the run's parameters.
        let layout = SubParticleParams {
            levels: sub.levels,
            ..SubParticleParams::zeroed()
        };
        gpu.write(&params, 0, bytemuck::bytes_of(&layout));
        let table = gpu.uniform(
            "sub-particle levels",
            std::mem::size_of_val(&level_table(&layout, 0.0)) as u64,
        );
        let advance = self.advance.bind(
            gpu,
            &[
                (0, inputs.params),
                (1, &params),
                (2, &table),
                (3, inputs.energy),
                (4, &rows.direction),
                (5, &rows.axis),
                (6, &rows.turned),
                (7, &rows.energy),
            ],
        )?;
        let reorder = self.reorder.bind(
            gpu,
            &[
                (0, inputs.params),
                (1, &params),
                (8, inputs.order),
                (9, &rows.direction),
                (10, &rows.axis),
                (11, &rows.turned),
                (12, &rows.energy),
                (13, &scratch.direction),
                (14, &scratch.axis),
                (15, &scratch.turned),
                (16, &scratch.energy),
            ],
        )?;
        let stages = SubParticleStages {
            levels: sub.levels,
            params,
            table,
            rows,
            scratch,
            advance,
            reorder,
            per_row: self.per_row,
        };
        stages.write(gpu, 0, sub)?;
        Ok(Some(stages))
    }
}

impl SubParticleStages {
    /// Writes the rows of `sub` from particle `first` on.
    pub fn write(&self, gpu: &Gpu, first: usize, sub: &SubParticles) -> anyhow::Result<()> {
        ensure!(
            sub.levels == self.levels || sub.is_empty(),
            "wgpu: sub-particles of {} levels for a state of {} levels",
            sub.levels,
            self.levels
        );
        if sub.is_empty() {
            return Ok(());
        }
        let pair = (first * sub.pairs()) as u64;
        let level = (first * self.levels as usize) as u64;
        let r = &self.rows;
        let v = super::vec4s;
        gpu.write(
            &r.direction,
            16 * pair,
            bytemuck::cast_slice(&v(&sub.direction)),
        );
        gpu.write(&r.axis, 16 * pair, bytemuck::cast_slice(&v(&sub.axis)));
        gpu.write(&r.turned, 4 * pair, bytemuck::cast_slice(&sub.turned));
        gpu.write(&r.energy, 4 * level, bytemuck::cast_slice(&sub.energy));
        Ok(())
    }

    /// The rows of the first `n` particles.
    pub fn download(&self, gpu: &Gpu, n: usize) -> anyhow::Result<SubParticles> {
        let pairs = (n * crate::subparticles::hierarchy::pair_count(self.levels)) as u64;
        let levels = (n * self.levels as usize) as u64;
        let r = &self.rows;
        let bytes = gpu.download(
            "download sub-particles",
            &[
                (&r.direction, 16 * pairs),
                (&r.axis, 16 * pairs),
                (&r.turned, 4 * pairs),
                (&r.energy, 4 * levels),
            ],
        )?;
        Ok(SubParticles {
            levels: self.levels,
            direction: vec3s(&bytes[0]),
            axis: vec3s(&bytes[1]),
            turned: bytemuck::pod_collect_to_vec(&bytes[2]),
            energy: bytemuck::pod_collect_to_vec(&bytes[3]),
        })
    }

    /// One step of length `dt` of the first `n` particles' sub-particles, in one submission;
    /// with `device_dt` (a buffer and the byte offset of an f32 in it), of the length the
    /// device chose there instead, copied into the level table's dt column.
    pub fn advance(
        &self,
        gpu: &Gpu,
        params: &SubParticleParams,
        dt: f32,
        device_dt: Option<(&Buffer, u64)>,
        n: u32,
    ) -> anyhow::Result<()> {
        ensure!(
            params.levels == self.levels,
            "wgpu: the state holds sub-particles of {} levels, the run asks for {}",
            self.levels,
            params.levels
        );
        gpu.write(&self.params, 0, bytemuck::bytes_of(params));
        let table = level_table(params, dt);
        gpu.write(&self.table, 0, bytemuck::cast_slice(&table));
        if let Some((from, at)) = device_dt {
            let mut enc = gpu.encoder("sub-particle device dt");
            for level in 0..params.levels as u64 {
                enc.copy_buffer_to_buffer(from, at, &self.table, 16 * level + 8, 4);
            }
            gpu.submit(enc)?;
        }
        gpu.dispatch(&self.advance, n)
    }

    /// Moves the first `n` particles' rows as the fluid sort just moved the particles (its
    /// order), in one submission: gathered into the scratch rows and copied back.
    pub fn reorder(&self, gpu: &Gpu, n: u32) -> anyhow::Result<()> {
        let pairs = n as u64 * crate::subparticles::hierarchy::pair_count(self.levels) as u64;
        let levels = n as u64 * self.levels as u64;
        let mut enc = gpu.encoder("sort sub-particles");
        let threads = if self.per_row { pairs as u32 } else { n };
        self.reorder
            .threads(&mut enc.begin_compute_pass(&Default::default()), threads);
        let (s, r) = (&self.scratch, &self.rows);
        enc.copy_buffer_to_buffer(&s.direction, 0, &r.direction, 0, 16 * pairs);
        enc.copy_buffer_to_buffer(&s.axis, 0, &r.axis, 0, 16 * pairs);
        enc.copy_buffer_to_buffer(&s.turned, 0, &r.turned, 0, 4 * pairs);
        enc.copy_buffer_to_buffer(&s.energy, 0, &r.energy, 0, 4 * levels);
        gpu.submit(enc)?;
        Ok(())
    }

    /// The splats of Eq. 13-14 of the first `n` particles at positions `pos` for `params`
    /// (the state's levels), in one submission of `shader`'s `subparticle_splats`; `sim` is the
    /// `SimParams` uniform.
    pub fn splats(
        &self,
        gpu: &Gpu,
        shader: &SubParticleShader,
        sim: &Buffer,
        pos: &Buffer,
        params: SplatParams,
        n: u32,
    ) -> anyhow::Result<Splats> {
        ensure!(
            params.levels == self.levels,
            "wgpu: the state holds sub-particles of {} levels, the surface asks for {}",
            self.levels,
            params.levels
        );
        let uniform = gpu.uniform("splat params", std::mem::size_of::<SplatParams>() as u64);
        gpu.write(&uniform, 0, bytemuck::bytes_of(&params));
        let heads = gpu.storage("splat heads", 16 * n as u64);
        let splats = gpu.storage("splats", 16 * n as u64 * params.slots as u64);
        let kernel = shader.splats.bind(
            gpu,
            &[
                (0, sim),
                (4, &self.rows.direction),
                (7, &self.rows.energy),
                (17, pos),
                (18, &uniform),
                (19, &heads),
                (20, &splats),
            ],
        )?;
        gpu.dispatch(&kernel, n)?;
        Ok(Splats {
            params,
            uniform,
            heads,
            splats,
        })
    }
}
