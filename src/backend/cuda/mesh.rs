//! The liquid surface on the device (`kernels-cuda/mesh.cu`, stages in
//! [`crate::mesh::device`]), enqueued on the backend's stream with three waits, each after a
//! small read-back that sizes what follows: the fluid's bounds (24 bytes), the vertex and
//! triangle totals (8 bytes), and the finished mesh. The buffers stay with the state between
//! frames and grow when a frame needs more. The turbulence-aware surface of the vortex
//! sub-particles sums phi over their splats instead of the particles' (`splat_field`,
//! [`crate::subparticles::device`]).

use super::args::{
    ClassifyArgs, EmitTrianglesArgs, EmitVerticesArgs, FluidBoundsArgs, SplatFieldArgs,
    SurfaceFieldArgs,
};
use super::launch::{alloc, flat_ptr, grow, ptr, Kernel, NEIGHBOUR_BLOCK, STREAM_BLOCK};
use super::scan::{ScanScratch, SCAN_TOTAL_LIMIT};
use super::subparticles::SplatBuffers;
use super::{CudaBackend, CudaState};
use crate::backend::Backend;
use crate::mesh::device::{decode_bounds, SurfaceParams, EMPTY_BOUNDS};
use crate::mesh::{Mesh, SurfaceSpec};
use crate::params::SimParams;
use crate::particles::FluidField as F;
use crate::subparticles::device::SplatParams;
use anyhow::bail;
use cust::memory::DeviceBuffer;
use cust::module::Module;
use glam::Vec3;

/// The kernels of `kernels-cuda/mesh.cu`.
#[derive(Debug)]
pub(super) struct MeshKernels {
    bounds: Kernel<FluidBoundsArgs>,
    field: Kernel<SurfaceFieldArgs>,
    splat_field: Kernel<SplatFieldArgs>,
    classify: Kernel<ClassifyArgs>,
    vertices: Kernel<EmitVerticesArgs>,
    triangles: Kernel<EmitTrianglesArgs>,
}

impl MeshKernels {
    pub fn find(module: &Module) -> anyhow::Result<Self> {
        Ok(Self {
            bounds: Kernel::find(module)?,
            field: Kernel::find(module)?,
            splat_field: Kernel::find(module)?,
            classify: Kernel::find(module)?,
            vertices: Kernel::find(module)?,
            triangles: Kernel::find(module)?,
        })
    }
}

/// A state's buffers of the surface extraction.
#[derive(Debug)]
pub(super) struct MeshBuffers {
    bounds: DeviceBuffer<u32>,
    phi: DeviceBuffer<f32>,
    classes: DeviceBuffer<u32>,
    vertex_offsets: DeviceBuffer<u32>,
    triangle_offsets: DeviceBuffer<u32>,
    /// The look-back state of the offsets' prefix sums.
    scan: ScanScratch,
    vertices: DeviceBuffer<[f32; 3]>,
    normals: DeviceBuffer<[f32; 3]>,
    triangles: DeviceBuffer<[u32; 3]>,
}

impl MeshBuffers {
    /// The bounds' six words; every other buffer empty until the first surface.
    pub fn new(backend: &CudaBackend) -> anyhow::Result<Self> {
        Ok(Self {
            bounds: alloc(EMPTY_BOUNDS.len())?,
            phi: alloc(0)?,
            classes: alloc(0)?,
            vertex_offsets: alloc(0)?,
            triangle_offsets: alloc(0)?,
            scan: ScanScratch::new(backend)?,
            vertices: alloc(0)?,
            normals: alloc(0)?,
            triangles: alloc(0)?,
        })
    }
}

impl CudaBackend {
    /// The surface of a sorted state's fluid: phi over the particles' own splats.
    pub(super) fn surface(
        &self,
        s: &CudaState,
        p: &SimParams,
        spec: &SurfaceSpec,
    ) -> anyhow::Result<Mesh> {
        self.extract(s, spec, spec.support, |surface, phi, nodes| {
            // SAFETY: phi holds `nodes`, the fluid n_fluid, the cell starts `cells + 1`.
            unsafe {
                self.launch(
                    &self.mesh.field,
                    nodes,
                    NEIGHBOUR_BLOCK,
                    &SurfaceFieldArgs {
                        p: *p,
                        s: *surface,
                        pos: ptr(s.fluid.vec4(F::Position)?),
                        start: ptr(&s.fluid_start),
                        phi: ptr(phi),
                    },
                )
            }
        })
    }

    /// The turbulence-aware surface of a sorted state's fluid (paper §3.5): phi over the
    /// sub-particle splats that [`CudaBackend::subparticle_splats`] wrote into `splats` for `t`.
    pub(super) fn splat_surface(
        &self,
        s: &CudaState,
        p: &SimParams,
        spec: &SurfaceSpec,
        t: &SplatParams,
        splats: &SplatBuffers,
    ) -> anyhow::Result<Mesh> {
        self.extract(s, spec, t.reach, |surface, phi, nodes| {
            // SAFETY: phi holds `nodes`, the fluid n_fluid, the cell starts `cells + 1`, the
            // splat buffers n_fluid heads and `t.slots` splats per particle.
            unsafe {
                self.launch(
                    &self.mesh.splat_field,
                    nodes,
                    NEIGHBOUR_BLOCK,
                    &SplatFieldArgs {
                        p: *p,
                        s: *surface,
                        t: *t,
                        pos: ptr(s.fluid.vec4(F::Position)?),
                        start: ptr(&s.fluid_start),
                        heads: ptr(&splats.heads),
                        splats: ptr(&splats.splats),
                        phi: ptr(phi),
                    },
                )
            }
        })
    }

    /// The mesh of phi, which `field` enqueues into the nodes' buffer (grid, buffer, node
    /// count), on the grid covering the fluid's bounds widened by `reach`: the bounds, the
    /// field, then classification, scans and emission.
    fn extract(
        &self,
        s: &CudaState,
        spec: &SurfaceSpec,
        reach: f32,
        field: impl FnOnce(&SurfaceParams, &DeviceBuffer<f32>, usize) -> anyhow::Result<()>,
    ) -> anyhow::Result<Mesh> {
        let k = &self.mesh;
        let b = &mut *s.mesh.borrow_mut();
        let n = s.n_fluid;
        self.upload(&b.bounds, 0, &EMPTY_BOUNDS)?;
        // SAFETY: the fluid holds n_fluid, bounds 6 words.
        unsafe {
            self.launch(
                &k.bounds,
                n,
                STREAM_BLOCK,
                &FluidBoundsArgs {
                    n: n as u32,
                    pos: ptr(s.fluid.vec4(F::Position)?),
                    bounds: ptr(&b.bounds),
                },
            )?;
        }
        let bounds = self.download(&b.bounds, EMPTY_BOUNDS.len())?;
        self.sync()?;
        let Some((lowest, highest)) = decode_bounds(bounds.try_into().expect("six words")) else {
            return Ok(Mesh::default());
        };
        let Some(surface) = SurfaceParams::reaching(spec, lowest, highest, reach)? else {
            return Ok(Mesh::default());
        };
        let nodes = surface.nodes() as usize;
        // At most 3 vertices and 5 triangles per node.
        if 5 * nodes as u64 >= SCAN_TOTAL_LIMIT {
            bail!("a surface grid of {nodes} nodes exceeds the device scan's limit");
        }
        grow(&mut b.phi, nodes)?;
        grow(&mut b.classes, nodes)?;
        grow(&mut b.vertex_offsets, nodes + 1)?;
        grow(&mut b.triangle_offsets, nodes + 1)?;
        field(&surface, &b.phi, nodes)?;
        // SAFETY: phi and classes hold `nodes`, the offsets `nodes + 1`, the tables
        // marching_tables().
        unsafe {
            self.launch(
                &k.classify,
                nodes,
                STREAM_BLOCK,
                &ClassifyArgs {
                    s: surface,
                    phi: ptr(&b.phi),
                    tables: ptr(&self.tables),
                    classes: ptr(&b.classes),
                    vertex_counts: ptr(&b.vertex_offsets),
                    triangle_counts: ptr(&b.triangle_offsets),
                },
            )?;
        }
        self.exclusive_scan(&b.scan, nodes, &b.vertex_offsets, &b.vertex_offsets, false)?;
        self.exclusive_scan(
            &b.scan,
            nodes,
            &b.triangle_offsets,
            &b.triangle_offsets,
            false,
        )?;
        let vertex_count = self.download_range(&b.vertex_offsets, nodes..nodes + 1)?[0] as usize;
        let triangle_count =
            self.download_range(&b.triangle_offsets, nodes..nodes + 1)?[0] as usize;
        self.sync()?;
        grow(&mut b.vertices, vertex_count)?;
        grow(&mut b.normals, vertex_count)?;
        grow(&mut b.triangles, triangle_count)?;
        // SAFETY: phi and classes hold `nodes`, the offsets `nodes + 1`, the outputs the
        // scanned totals of vertices and triangles.
        unsafe {
            self.launch(
                &k.vertices,
                nodes,
                STREAM_BLOCK,
                &EmitVerticesArgs {
                    s: surface,
                    phi: ptr(&b.phi),
                    classes: ptr(&b.classes),
                    vertex_offsets: ptr(&b.vertex_offsets),
                    vertices: flat_ptr(&b.vertices),
                    normals: flat_ptr(&b.normals),
                },
            )?;
            self.launch(
                &k.triangles,
                nodes,
                STREAM_BLOCK,
                &EmitTrianglesArgs {
                    s: surface,
                    tables: ptr(&self.tables),
                    classes: ptr(&b.classes),
                    vertex_offsets: ptr(&b.vertex_offsets),
                    triangle_offsets: ptr(&b.triangle_offsets),
                    triangles: flat_ptr(&b.triangles),
                },
            )?;
        }
        let vertices = self.download(&b.vertices, vertex_count)?;
        let normals = self.download(&b.normals, vertex_count)?;
        let triangles = self.download(&b.triangles, triangle_count)?;
        self.sync()?;
        let vec3s =
            |v: Vec<[f32; 3]>| -> Vec<Vec3> { v.into_iter().map(Vec3::from_array).collect() };
        Ok(Mesh {
            vertices: vec3s(vertices),
            normals: vec3s(normals),
            triangles,
        })
    }
}
