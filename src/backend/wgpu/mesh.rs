//! The liquid surface on the device (`shaders-wgsl/mesh.wgsl`, stages in
//! [`crate::mesh::device`]): three submissions, each ending in a small read-back that sizes
//! the next: the fluid's bounds (24 bytes), then the field, classification and scans with the
//! vertex and triangle totals (8 bytes), then the emitted mesh. The turbulence-aware surface of
//! the vortex sub-particles sums phi over their splats instead of the particles' (`splat_field`,
//! [`crate::subparticles::device`]).

use super::device::{Bound, Gpu, Kernel};
use super::grid::GridShader;
use super::subparticles::Splats;
use super::Buffers;
use crate::mesh::device::{decode_bounds, marching_tables, SurfaceParams, EMPTY_BOUNDS};
use crate::mesh::{Mesh, SurfaceSpec};
use crate::particles::FluidField as F;
use glam::Vec3;
use wgpu::Buffer;

const SOURCE: &str = include_str!("../../../shaders-wgsl/mesh.wgsl");

/// The pipelines of `mesh.wgsl` and the marching-cubes tables they read.
pub(super) struct MeshShader {
    bounds: Kernel,
    field: Kernel,
    splat_field: Kernel,
    classify: Kernel,
    vertices: Kernel,
    triangles: Kernel,
    tables: Buffer,
}

impl MeshShader {
    pub fn new(gpu: &Gpu) -> anyhow::Result<Self> {
        let m = gpu.module("mesh.wgsl", SOURCE)?;
        let tables = marching_tables();
        let buffer = gpu.storage("marching tables", 4 * tables.len() as u64);
        gpu.write(&buffer, 0, bytemuck::cast_slice(&tables));
        Ok(Self {
            bounds: m.kernel(gpu, "fluid_bounds")?,
            field: m.kernel(gpu, "surface_field")?,
            splat_field: m.kernel(gpu, "splat_field")?,
            classify: m.kernel(gpu, "classify")?,
            vertices: m.kernel(gpu, "emit_vertices")?,
            triangles: m.kernel(gpu, "emit_triangles")?,
            tables: buffer,
        })
    }

    /// The surface of the first `n_fluid` particles of a sorted state, whose parameters'
    /// uniform is current: phi over the particles' own splats.
    pub fn fluid_surface(
        &self,
        gpu: &Gpu,
        scan: &GridShader,
        s: &Buffers,
        n_fluid: u32,
        spec: &SurfaceSpec,
    ) -> anyhow::Result<Mesh> {
        let Some(grid) = self.grid(gpu, s, n_fluid, spec, spec.support)? else {
            return Ok(Mesh::default());
        };
        self.surface(gpu, scan, &grid, |uniform, phi| {
            self.field.bind(
                gpu,
                &[
                    (0, &s.params),
                    (1, &s.fluid[F::Position]),
                    (2, s.fluid_sort.start()),
                    (3, uniform),
                    (5, phi),
                ],
            )
        })
    }

    /// The turbulence-aware surface (paper §3.5) of the first `n_fluid` particles of a sorted
    /// state, whose parameters' uniform is current: phi over their sub-particles' `splats`.
    pub fn splat_surface(
        &self,
        gpu: &Gpu,
        scan: &GridShader,
        s: &Buffers,
        n_fluid: u32,
        spec: &SurfaceSpec,
        splats: &Splats,
    ) -> anyhow::Result<Mesh> {
        let Some(grid) = self.grid(gpu, s, n_fluid, spec, splats.params.reach)? else {
            return Ok(Mesh::default());
        };
        self.surface(gpu, scan, &grid, |uniform, phi| {
            self.splat_field.bind(
                gpu,
                &[
                    (0, &s.params),
                    (1, &s.fluid[F::Position]),
                    (2, s.fluid_sort.start()),
                    (3, uniform),
                    (5, phi),
                    (17, &splats.uniform),
                    (18, &splats.heads),
                    (19, &splats.splats),
                ],
            )
        })
    }

    /// The node grid of `spec` covering the first `n_fluid` particles' bounds widened by
    /// `reach`, or `None` without a cell.
    fn grid(
        &self,
        gpu: &Gpu,
        s: &Buffers,
        n_fluid: u32,
        spec: &SurfaceSpec,
        reach: f32,
    ) -> anyhow::Result<Option<SurfaceParams>> {
        match self.bounds(gpu, s, n_fluid)? {
            Some((lowest, highest)) => SurfaceParams::reaching(spec, lowest, highest, reach),
            None => Ok(None),
        }
    }

    /// The mesh of phi on the grid `surface`, phi computed by the kernel `field` binds (to the
    /// surface uniform and the nodes' buffer): the field, classification and scans, then the
    /// emission.
    fn surface(
        &self,
        gpu: &Gpu,
        scan: &GridShader,
        surface: &SurfaceParams,
        field: impl FnOnce(&Buffer, &Buffer) -> anyhow::Result<Bound>,
    ) -> anyhow::Result<Mesh> {
        let nodes = surface.nodes();
        let uniform = gpu.uniform("surface", std::mem::size_of::<SurfaceParams>() as u64);
        gpu.write(&uniform, 0, bytemuck::bytes_of(surface));
        let phi = gpu.storage("phi", 4 * nodes as u64);
        let classes = gpu.storage("node classes", 4 * nodes as u64);
        let vertex_offsets = gpu.storage_u32s("vertex offsets", nodes + 1);
        let triangle_offsets = gpu.storage_u32s("triangle offsets", nodes + 1);
        let (field, classify) = (
            field(&uniform, &phi)?,
            self.classify.bind(
                gpu,
                &[
                    (3, &uniform),
                    (6, &phi),
                    (7, &self.tables),
                    (8, &classes),
                    (9, &vertex_offsets),
                    (10, &triangle_offsets),
                ],
            )?,
        );
        let vertex_scan = scan.block_scan(gpu, &vertex_offsets, nodes + 1)?;
        let triangle_scan = scan.block_scan(gpu, &triangle_offsets, nodes + 1)?;
        let mut enc = gpu.encoder("surface field and scans");
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            field.threads(&mut pass, nodes);
            classify.threads(&mut pass, nodes);
            vertex_scan.encode(&mut pass);
            triangle_scan.encode(&mut pass);
        }
        let totals = gpu.storage("mesh totals", 8);
        let last = 4 * nodes as u64;
        enc.copy_buffer_to_buffer(&vertex_offsets, last, &totals, 0, 4);
        enc.copy_buffer_to_buffer(&triangle_offsets, last, &totals, 4, 4);
        let staging = gpu.staging("mesh totals", 8);
        let bytes = gpu.read(enc, &[(&totals, &staging, 8)])?;
        let [vertex_count, triangle_count]: [u32; 2] = bytemuck::pod_read_unaligned(&bytes[0]);
        let (v, t) = (12 * vertex_count as u64, 12 * triangle_count as u64);
        let vertices = gpu.storage("mesh vertices", v);
        let normals = gpu.storage("mesh normals", v);
        let triangles = gpu.storage("mesh triangles", t);
        let emit_vertices = self.vertices.bind(
            gpu,
            &[
                (3, &uniform),
                (6, &phi),
                (11, &classes),
                (12, &vertex_offsets),
                (14, &vertices),
                (15, &normals),
            ],
        )?;
        let emit_triangles = self.triangles.bind(
            gpu,
            &[
                (3, &uniform),
                (7, &self.tables),
                (11, &classes),
                (12, &vertex_offsets),
                (13, &triangle_offsets),
                (16, &triangles),
            ],
        )?;
        let mut enc = gpu.encoder("mesh emission");
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            emit_vertices.threads(&mut pass, nodes);
            emit_triangles.threads(&mut pass, nodes);
        }
        gpu.submit(enc)?;
        let bytes = gpu.download("mesh", &[(&vertices, v), (&normals, v), (&triangles, t)])?;
        let vec3s = |b: &[u8]| -> Vec<Vec3> {
            bytemuck::pod_collect_to_vec::<u8, [f32; 3]>(b)
                .into_iter()
                .map(Vec3::from_array)
                .collect()
        };
        Ok(Mesh {
            vertices: vec3s(&bytes[0]),
            normals: vec3s(&bytes[1]),
            triangles: bytemuck::pod_collect_to_vec(&bytes[2]),
        })
    }

    /// The lowest and highest finite fluid position, or `None` without one.
    fn bounds(&self, gpu: &Gpu, s: &Buffers, n_fluid: u32) -> anyhow::Result<Option<(Vec3, Vec3)>> {
        let bounds = gpu.storage("fluid bounds", 24);
        gpu.write(&bounds, 0, bytemuck::cast_slice(&EMPTY_BOUNDS));
        let kernel = self.bounds.bind(
            gpu,
            &[(0, &s.params), (1, &s.fluid[F::Position]), (4, &bounds)],
        )?;
        gpu.dispatch(&kernel, n_fluid)?;
        let bytes = gpu.download("fluid bounds", &[(&bounds, 24)])?;
        Ok(decode_bounds(bytemuck::pod_read_unaligned(&bytes[0])))
    }
}
