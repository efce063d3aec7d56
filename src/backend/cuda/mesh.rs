//! The liquid surface on the device (`kernels-cuda/mesh.cu`, stages in
//! [`crate::mesh::device`]), enqueued on the backend's stream with three waits, each after a
//! small read-back that sizes what follows: the fluid's bounds (24 bytes), the vertex and
//! triangle totals (8 bytes), and the finished mesh. The buffers stay with the state between
//! frames and grow when a frame needs more. The turbulence-aware surface of the vortex
//! sub-particles sums phi over their splats instead of the particles' (`splat_field`,
//! [`crate::subparticles::device`]).

use super::subparticles::SplatBuffers;
use super::{
    alloc, arg, CudaBackend, CudaState, Kernel, ScanScratch, NEIGHBOUR_BLOCK, SCAN_TOTAL_LIMIT,
    STREAM_BLOCK,
};
use crate::backend::Backend;
use crate::mesh::device::{decode_bounds, SurfaceParams, EMPTY_BOUNDS};
use crate::mesh::{Mesh, SurfaceSpec};
use crate::params::SimParams;
use crate::subparticles::device::SplatParams;
use anyhow::bail;
use cust::memory::{DeviceBuffer, DeviceCopy};
use cust::module::Module;
use glam::Vec3;

// SAFETY: plain old data of the layout `kernels-cuda/mesh.cu` declares.
unsafe impl DeviceCopy for SurfaceParams {}

/// The kernels of `kernels-cuda/mesh.cu`.
#[derive(Debug)]
pub(super) struct MeshKernels {
    bounds: Kernel,
    field: Kernel,
    splat_field: Kernel,
    classify: Kernel,
    vertices: Kernel,
    triangles: Kernel,
}

impl MeshKernels {
    pub fn find(module: &Module) -> anyhow::Result<Self> {
        Ok(Self {
            bounds: Kernel::find(module, "fluid_bounds")?,
            field: Kernel::find(module, "surface_field")?,
            splat_field: Kernel::find(module, "splat_field")?,
            classify: Kernel::find(module, "classify")?,
            vertices: Kernel::find(module, "emit_vertices")?,
            triangles: Kernel::find(module, "emit_triangles")?,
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

/// Makes `buf` hold at least `len` elements, with a quarter more room when it must grow.
pub(super) fn grow<T: DeviceCopy>(buf: &mut DeviceBuffer<T>, len: usize) -> anyhow::Result<()> {
    if buf.len() < len {
        *buf = alloc(len + len / 4)?;
    }
    Ok(())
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
            // SAFETY: matches `surface_field` of kernels-cuda/mesh.cu over the nodes; phi
            // holds `nodes`.
            unsafe {
                self.launch(
                    self.mesh.field,
                    nodes,
                    NEIGHBOUR_BLOCK,
                    &[
                        arg(p),
                        arg(surface),
                        arg(&s.fluid.pos.as_device_ptr()),
                        arg(&s.fluid_start.as_device_ptr()),
                        arg(&phi.as_device_ptr()),
                    ],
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
            // SAFETY: matches `splat_field` of kernels-cuda/mesh.cu over the nodes; phi holds
            // `nodes`, the splat buffers n_fluid heads and `t.slots` splats per particle.
            unsafe {
                self.launch(
                    self.mesh.splat_field,
                    nodes,
                    NEIGHBOUR_BLOCK,
                    &[
                        arg(p),
                        arg(surface),
                        arg(t),
                        arg(&s.fluid.pos.as_device_ptr()),
                        arg(&s.fluid_start.as_device_ptr()),
                        arg(&splats.heads.as_device_ptr()),
                        arg(&splats.splats.as_device_ptr()),
                        arg(&phi.as_device_ptr()),
                    ],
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
        // SAFETY: matches `fluid_bounds` of kernels-cuda/mesh.cu over n_fluid; bounds holds 6.
        unsafe {
            self.launch(
                k.bounds,
                n,
                STREAM_BLOCK,
                &[
                    arg(&(n as u32)),
                    arg(&s.fluid.pos.as_device_ptr()),
                    arg(&b.bounds.as_device_ptr()),
                ],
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
        // SAFETY: matches `classify` of kernels-cuda/mesh.cu over the nodes; phi and classes
        // hold `nodes`, the offsets `nodes + 1`, the tables marching_tables().
        unsafe {
            self.launch(
                k.classify,
                nodes,
                STREAM_BLOCK,
                &[
                    arg(&surface),
                    arg(&b.phi.as_device_ptr()),
                    arg(&self.tables.as_device_ptr()),
                    arg(&b.classes.as_device_ptr()),
                    arg(&b.vertex_offsets.as_device_ptr()),
                    arg(&b.triangle_offsets.as_device_ptr()),
                ],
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
        // SAFETY: match `emit_vertices` and `emit_triangles` of kernels-cuda/mesh.cu over the
        // nodes; the outputs hold the scanned totals of vertices and triangles.
        unsafe {
            self.launch(
                k.vertices,
                nodes,
                STREAM_BLOCK,
                &[
                    arg(&surface),
                    arg(&b.phi.as_device_ptr()),
                    arg(&b.classes.as_device_ptr()),
                    arg(&b.vertex_offsets.as_device_ptr()),
                    arg(&b.vertices.as_device_ptr()),
                    arg(&b.normals.as_device_ptr()),
                ],
            )?;
            self.launch(
                k.triangles,
                nodes,
                STREAM_BLOCK,
                &[
                    arg(&surface),
                    arg(&self.tables.as_device_ptr()),
                    arg(&b.classes.as_device_ptr()),
                    arg(&b.vertex_offsets.as_device_ptr()),
                    arg(&b.triangle_offsets.as_device_ptr()),
                    arg(&b.triangles.as_device_ptr()),
                ],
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
