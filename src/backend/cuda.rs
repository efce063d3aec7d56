//! The CUDA backend: every stage a kernel of `kernels-cuda/*.cu`, compiled to PTX by
//! `build.rs` and loaded through cust. All state stays on the device as structure-of-arrays
//! buffers (vec3 as float4); stages only enqueue work on one stream, and data reaches the host
//! only in the downloads and the one small read-back of [`Backend::extremes`].
//!
//! A step without moving bodies is 9 launches: kick-drift, the counting sort (cell keys and
//! counts, prefix sum, reorder), density with pressure, wall pressure, forces, kick and the
//! extremes. Moving bodies add their placement and the boundary's sort, wavelet turbulence
//! the wavelet energy and the turbulence force (`kernels-cuda/turbulence.cu`), vortex
//! sub-particles their step and a second reorder in the sort (`kernels-cuda/subparticles.cu`).
//!
//! The liquid surface of [`Backend::fluid_surface`] is extracted on the device too
//! (`kernels-cuda/mesh.cu`, [`crate::mesh::device`]), with three read-backs: bounds, totals, mesh;
//! so is the turbulence-aware surface of [`Backend::subparticle_surface`], from splats the
//! sub-particle kernels write ([`crate::subparticles::device`]).
//!
//! The counting sort ranks particles within a cell with atomics, so their order inside a cell
//! (and with it the summation order) differs between runs; the cell ranges do not.

mod mesh;
mod scan;
mod subparticles;

use super::{Backend, Extremes};
use crate::mesh::device::marching_tables;
use crate::mesh::{Mesh, SurfaceSpec};
use crate::params::{SimParams, TurbulenceParams};
use crate::particles::{BoundaryParticles, FluidParticles};
use crate::subparticles::device::SplatParams;
use crate::subparticles::SubParticleParams;
use anyhow::{anyhow, bail, Context as _};
use cust::context::Context;
use cust::device::{Device, DeviceAttribute};
use cust::error::CudaError;
use cust::event::{Event, EventFlags};
use cust::memory::{AsyncCopyDestination, DeviceBuffer, DeviceCopy};
use cust::module::Module;
use cust::stream::{Stream, StreamFlags};
use cust::sys;
use glam::Vec3;
use mesh::{MeshBuffers, MeshKernels};
use scan::{ScanKernel, ScanScratch, SCAN_TOTAL_LIMIT};
use std::cell::RefCell;
use std::ffi::c_void;
use std::ops::Range;
use std::rc::Rc;
use subparticles::{SubParticleBuffers, SubParticleKernels};

mod ptx {
    include!(concat!(env!("OUT_DIR"), "/kernels.rs"));
}

/// CUDA could not be started: no driver or no device (`cust::quick_init` failed).
#[derive(Debug, thiserror::Error)]
#[error("no CUDA device: {0}")]
pub struct NoCudaDevice(pub CudaError);

// SAFETY: plain old data of the layouts `kernels-cuda/common.cuh` declares.
unsafe impl DeviceCopy for SimParams {}
unsafe impl DeviceCopy for TurbulenceParams {}

/// The identity of `ExtremesAccumulator` in `kernels-cuda/extremes.cu`, as words: `fastest`
/// (u64, low word first) packs speed 0 over index 0, no acceleration, every particle finite,
/// no block done. The kernel restores it after each reduction.
const ACCUMULATOR_EMPTY: [u32; 8] = [u32::MAX, 0, 0, u32::MAX, 0, 0, 0, 0];

/// `ExtremesResult` of `kernels-cuda/extremes.cu`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
struct ExtremesResult {
    max_speed: f32,
    max_acceleration: f32,
    first_non_finite: u32,
    fastest: u32,
}

/// `BODY_POSES` of `kernels-cuda/integrate.cu`: bodies placed per launch.
const BODY_POSES: usize = 32;

/// `BodyPoses` of `kernels-cuda/integrate.cu`, passed by value with the launch.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
struct BodyPoses {
    centre: [[f32; 4]; BODY_POSES],
    velocity: [[f32; 4]; BODY_POSES],
}

const _: () = assert!(std::mem::size_of::<ExtremesResult>() == 16);
const _: () = assert!(std::mem::size_of::<BodyPoses>() == 1024);

// SAFETY: plain old data of the layouts the kernels declare.
unsafe impl DeviceCopy for ExtremesResult {}
unsafe impl DeviceCopy for BodyPoses {}

/// Threads per block of the neighbour loops (register-heavy) and of the streaming kernels.
const NEIGHBOUR_BLOCK: u32 = 128;
const STREAM_BLOCK: u32 = 256;
/// `EXTREMES_THREADS` of `kernels-cuda/extremes.cu`.
const EXTREMES_THREADS: u32 = 256;

/// A kernel of a loaded module. The handle is valid while its module is loaded.
#[derive(Debug, Clone, Copy)]
struct Kernel {
    function: sys::CUfunction,
    name: &'static str,
}

impl Kernel {
    fn find(module: &Module, name: &'static str) -> anyhow::Result<Self> {
        let function = module
            .get_function(name)
            .with_context(|| format!("kernel `{name}` is missing from the PTX"))?;
        Ok(Self {
            function: function.to_raw(),
            name,
        })
    }
}

/// Every kernel, looked up once.
#[derive(Debug)]
struct Kernels {
    cell_count: Kernel,
    reorder_fluid: Kernel,
    reorder_boundary: Kernel,
    density_pressure: Kernel,
    continuity_density: Kernel,
    boundary_pressure: Kernel,
    forces: Kernel,
    kick_drift: Kernel,
    move_bodies: Kernel,
    extremes: Kernel,
    wavelet_energy: Kernel,
    turbulence_force: Kernel,
}

/// A pointer to one kernel argument, for `cuLaunchKernel`; it must outlive the launch call
/// (use it within the call's statement).
fn arg<T: DeviceCopy>(value: &T) -> *mut c_void {
    value as *const T as *mut c_void
}

/// The CUDA backend on the first device.
#[derive(Debug)]
pub struct CudaBackend {
    kernels: Kernels,
    mesh: MeshKernels,
    scan: ScanKernel,
    subparticles: SubParticleKernels,
    /// `marching_tables()` of [`crate::mesh::device`], for the mesh kernels.
    tables: DeviceBuffer<u32>,
    stream: Stream,
    _modules: Vec<Module>,
    device: String,
    multiprocessors: u32,
    /// The events of [`Backend::mark_time`], created as marks are first asked for.
    clock: RefCell<Vec<Event>>,
    context: Rc<Context>,
}

/// Fluid fields, one buffer each, `capacity` long.
#[derive(Debug)]
struct FluidBuffers {
    pos: DeviceBuffer<[f32; 4]>,
    vel: DeviceBuffer<[f32; 4]>,
    acc: DeviceBuffer<[f32; 4]>,
    density: DeviceBuffer<f32>,
    pressure: DeviceBuffer<f32>,
    /// The wavelet energy e_i (Eq. 4).
    energy: DeviceBuffer<f32>,
    /// The synthesised velocity d_i of the synthesis model.
    turbulence: DeviceBuffer<[f32; 4]>,
}

/// Boundary fields, one buffer each.
#[derive(Debug)]
struct BoundaryBuffers {
    pos: DeviceBuffer<[f32; 4]>,
    vel: DeviceBuffer<[f32; 4]>,
    psi: DeviceBuffer<f32>,
    body: DeviceBuffer<u32>,
    /// Offsets from the body's centre, w the wall condition (`super::local_and_wall`).
    local: DeviceBuffer<[f32; 4]>,
}

/// A run's state in device memory. The sort reorders from one set of buffers into the spare
/// one and swaps them.
#[derive(Debug)]
pub struct CudaState {
    n_fluid: usize,
    n_boundary: usize,
    capacity: usize,
    cells: usize,
    fluid: FluidBuffers,
    fluid_spare: FluidBuffers,
    fluid_start: DeviceBuffer<u32>,
    boundary: BoundaryBuffers,
    boundary_spare: BoundaryBuffers,
    boundary_start: DeviceBuffer<u32>,
    b_pressure: DeviceBuffer<f32>,
    /// Each wall particle's velocity in the laminar term, w its wall condition.
    b_wall_velocity: DeviceBuffer<[f32; 4]>,
    counts: DeviceBuffer<u32>,
    /// The look-back state of the counts' prefix sum.
    grid_scan: ScanScratch,
    keys: DeviceBuffer<u32>,
    ranks: DeviceBuffer<u32>,
    accumulator: DeviceBuffer<u32>,
    result: DeviceBuffer<ExtremesResult>,
    /// The surface extraction's buffers, grown by [`Backend::fluid_surface`].
    mesh: RefCell<MeshBuffers>,
    /// The noise tile of Eq. 8 and its size, once uploaded.
    noise: Option<(u32, DeviceBuffer<f32>)>,
    /// The vortex sub-particles, where the fluid has them.
    subparticles: Option<SubParticleBuffers>,
    /// Declared last, so the buffers are freed before the context can be released.
    _context: Rc<Context>,
}

fn alloc<T: DeviceCopy>(len: usize) -> anyhow::Result<DeviceBuffer<T>> {
    // SAFETY: every buffer is written (upload, memset or kernel) before it is read.
    Ok(unsafe { DeviceBuffer::uninitialized(len) }.context("allocating device memory")?)
}

impl FluidBuffers {
    fn new(capacity: usize) -> anyhow::Result<Self> {
        Ok(Self {
            pos: alloc(capacity)?,
            vel: alloc(capacity)?,
            acc: alloc(capacity)?,
            density: alloc(capacity)?,
            pressure: alloc(capacity)?,
            energy: alloc(capacity)?,
            turbulence: alloc(capacity)?,
        })
    }
}

impl BoundaryBuffers {
    fn new(len: usize) -> anyhow::Result<Self> {
        Ok(Self {
            pos: alloc(len)?,
            vel: alloc(len)?,
            psi: alloc(len)?,
            body: alloc(len)?,
            local: alloc(len)?,
        })
    }
}

fn to_float4(v: &[Vec3]) -> Vec<[f32; 4]> {
    v.iter().map(|x| [x.x, x.y, x.z, 0.0]).collect()
}

fn from_float4(v: &[[f32; 4]]) -> Vec<Vec3> {
    v.iter().map(|x| Vec3::new(x[0], x[1], x[2])).collect()
}

impl CudaBackend {
    /// Starts CUDA on the first device and loads the kernels; [`NoCudaDevice`] when there is
    /// no driver or no device.
    pub fn new() -> anyhow::Result<Self> {
        let context = cust::quick_init().map_err(NoCudaDevice)?;
        let dev = Device::get_device(0)?;
        let attr = |a| dev.get_attribute(a);
        let device = format!(
            "{}, compute capability {}.{}, {:.1} GiB, {} multiprocessors",
            dev.name()?,
            attr(DeviceAttribute::ComputeCapabilityMajor)?,
            attr(DeviceAttribute::ComputeCapabilityMinor)?,
            dev.total_memory()? as f64 / (1u64 << 30) as f64,
            attr(DeviceAttribute::MultiprocessorCount)?,
        );
        let multiprocessors = attr(DeviceAttribute::MultiprocessorCount)? as u32;
        let load = |file: &str, text: &str| {
            Module::from_ptx(text, &[]).with_context(|| {
                format!(
                    "loading the PTX of kernels-cuda/{file}.cu (a driver older than the nvcc \
                     that built it refuses its PTX version)"
                )
            })
        };
        let grid = load("grid", ptx::GRID_PTX)?;
        let sph = load("sph", ptx::SPH_PTX)?;
        let integrate = load("integrate", ptx::INTEGRATE_PTX)?;
        let extremes = load("extremes", ptx::EXTREMES_PTX)?;
        let mesh = load("mesh", ptx::MESH_PTX)?;
        let turbulence = load("turbulence", ptx::TURBULENCE_PTX)?;
        let subparticles = load("subparticles", ptx::SUBPARTICLES_PTX)?;
        let scan = load("scan", ptx::SCAN_PTX)?;
        let kernels = Kernels {
            cell_count: Kernel::find(&grid, "cell_count")?,
            reorder_fluid: Kernel::find(&grid, "reorder_fluid")?,
            reorder_boundary: Kernel::find(&grid, "reorder_boundary")?,
            density_pressure: Kernel::find(&sph, "density_pressure")?,
            continuity_density: Kernel::find(&sph, "continuity_density")?,
            boundary_pressure: Kernel::find(&sph, "boundary_pressure")?,
            forces: Kernel::find(&sph, "forces")?,
            kick_drift: Kernel::find(&integrate, "kick_drift")?,
            move_bodies: Kernel::find(&integrate, "move_bodies")?,
            extremes: Kernel::find(&extremes, "extremes")?,
            wavelet_energy: Kernel::find(&turbulence, "wavelet_energy")?,
            turbulence_force: Kernel::find(&turbulence, "turbulence_force")?,
        };
        Ok(Self {
            kernels,
            mesh: MeshKernels::find(&mesh)?,
            scan: ScanKernel::find(&scan)?,
            subparticles: SubParticleKernels::find(&subparticles)?,
            tables: DeviceBuffer::from_slice(&marching_tables())?,
            stream: Stream::new(StreamFlags::NON_BLOCKING, None)?,
            _modules: vec![
                grid,
                sph,
                integrate,
                extremes,
                mesh,
                turbulence,
                subparticles,
                scan,
            ],
            device,
            multiprocessors,
            clock: RefCell::new(Vec::new()),
            context: Rc::new(context),
        })
    }

    /// Enqueues `kernel` on the stream with `blocks` blocks of `block` threads.
    ///
    /// # Safety
    /// `args` must point to values of the types, and in the order, of the kernel's parameters,
    /// and every device pointer among them must be valid for what the kernel touches.
    unsafe fn launch_blocks(
        &self,
        kernel: Kernel,
        blocks: u32,
        block: u32,
        args: &[*mut c_void],
    ) -> anyhow::Result<()> {
        let r = sys::cuLaunchKernel(
            kernel.function,
            blocks,
            1,
            1,
            block,
            1,
            1,
            0,
            self.stream.as_inner(),
            args.as_ptr() as *mut *mut c_void,
            std::ptr::null_mut(),
        );
        if r != sys::cudaError_enum::CUDA_SUCCESS {
            return Err(anyhow!("launching kernel `{}`: {r:?}", kernel.name));
        }
        Ok(())
    }

    /// Enqueues `kernel` over `threads` threads (one per particle) in blocks of `block`;
    /// nothing for zero threads.
    ///
    /// # Safety
    /// As [`Self::launch_blocks`].
    unsafe fn launch(
        &self,
        kernel: Kernel,
        threads: usize,
        block: u32,
        args: &[*mut c_void],
    ) -> anyhow::Result<()> {
        if threads == 0 {
            return Ok(());
        }
        let blocks = u32::try_from(threads.div_ceil(block as usize))?;
        self.launch_blocks(kernel, blocks, block, args)
    }

    /// Enqueues a copy of `host` into `buf[at..]`.
    fn upload<T: DeviceCopy>(
        &self,
        buf: &DeviceBuffer<T>,
        at: usize,
        host: &[T],
    ) -> anyhow::Result<()> {
        if host.is_empty() {
            return Ok(());
        }
        let mut dst = buf.index(at..at + host.len());
        // SAFETY: from pageable memory the driver stages `host` before returning, so it may
        // be dropped as soon as this returns.
        unsafe { dst.async_copy_from(host, &self.stream) }.context("uploading to the device")?;
        Ok(())
    }

    /// Enqueues a copy of `buf[..len]` to the host; valid after the stream synchronizes.
    fn download<T: DeviceCopy + Default>(
        &self,
        buf: &DeviceBuffer<T>,
        len: usize,
    ) -> anyhow::Result<Vec<T>> {
        self.download_range(buf, 0..len)
    }

    /// Enqueues a copy of `buf[range]` to the host; valid after the stream synchronizes.
    fn download_range<T: DeviceCopy + Default>(
        &self,
        buf: &DeviceBuffer<T>,
        range: Range<usize>,
    ) -> anyhow::Result<Vec<T>> {
        let mut host = vec![T::default(); range.len()];
        if !range.is_empty() {
            // SAFETY: into pageable memory the copy completes before this returns.
            unsafe { buf.index(range).async_copy_to(&mut host[..], &self.stream) }
                .context("downloading from the device")?;
        }
        Ok(host)
    }

    /// Counts particles per cell and turns the counts into cell ranges `start`; leaves each
    /// particle's key and rank in `keys` and `ranks`.
    fn count_cells(
        &self,
        s: &CudaState,
        p: &SimParams,
        n: usize,
        pos: &DeviceBuffer<[f32; 4]>,
        start: &DeviceBuffer<u32>,
    ) -> anyhow::Result<()> {
        let n32 = u32::try_from(n)?;
        // SAFETY: matches `cell_count` of kernels-cuda/grid.cu; keys and ranks hold
        // max(capacity, boundary) entries, counts `cells`.
        unsafe {
            self.launch(
                self.kernels.cell_count,
                n,
                STREAM_BLOCK,
                &[
                    arg(p),
                    arg(&n32),
                    arg(&pos.as_device_ptr()),
                    arg(&s.counts.as_device_ptr()),
                    arg(&s.keys.as_device_ptr()),
                    arg(&s.ranks.as_device_ptr()),
                ],
            )?;
        }
        self.exclusive_scan(&s.grid_scan, s.cells, &s.counts, start, true)
    }
}

impl Backend for CudaBackend {
    type State = CudaState;

    fn name(&self) -> &'static str {
        "cuda"
    }

    fn device(&self) -> String {
        self.device.clone()
    }

    fn create(
        &self,
        params: &SimParams,
        fluid: &FluidParticles,
        boundary: &BoundaryParticles,
        capacity: usize,
    ) -> anyhow::Result<CudaState> {
        let (n, nb) = (fluid.len(), boundary.len());
        if capacity < n {
            bail!("capacity {capacity} is below the {n} fluid particles");
        }
        if capacity.max(nb) as u64 >= SCAN_TOTAL_LIMIT {
            bail!(
                "{} particles exceed the grid scan's limit of {SCAN_TOTAL_LIMIT}",
                capacity.max(nb)
            );
        }
        if fluid.subparticles.levels != 0 && fluid.subparticles.len() != n {
            bail!(
                "sub-particles for {} of {n} fluid particles",
                fluid.subparticles.len()
            );
        }
        let cells = params.grid().cell_count();
        let mut s = CudaState {
            n_fluid: n,
            n_boundary: nb,
            capacity,
            cells,
            fluid: FluidBuffers::new(capacity)?,
            fluid_spare: FluidBuffers::new(capacity)?,
            fluid_start: alloc(cells + 1)?,
            boundary: BoundaryBuffers::new(nb)?,
            boundary_spare: BoundaryBuffers::new(nb)?,
            boundary_start: alloc(cells + 1)?,
            b_pressure: alloc(nb)?,
            b_wall_velocity: alloc(nb)?,
            counts: alloc(cells)?,
            grid_scan: ScanScratch::new(self)?,
            keys: alloc(capacity.max(nb))?,
            ranks: alloc(capacity.max(nb))?,
            accumulator: alloc(ACCUMULATOR_EMPTY.len())?,
            result: alloc(1)?,
            mesh: RefCell::new(MeshBuffers::new(self)?),
            noise: None,
            subparticles: SubParticleBuffers::new(capacity, fluid.subparticles.levels)?,
            _context: Rc::clone(&self.context),
        };
        self.upload(&s.fluid.pos, 0, &to_float4(&fluid.position))?;
        self.upload(&s.fluid.vel, 0, &to_float4(&fluid.velocity))?;
        self.upload(&s.fluid.acc, 0, &to_float4(&fluid.acceleration))?;
        self.upload(&s.fluid.density, 0, &fluid.density)?;
        self.upload(&s.fluid.pressure, 0, &fluid.pressure)?;
        self.upload(&s.fluid.energy, 0, &fluid.energy)?;
        self.upload(&s.fluid.turbulence, 0, &to_float4(&fluid.turbulence))?;
        self.upload_subparticles(&s, 0, &fluid.subparticles)?;
        self.upload(&s.boundary.pos, 0, &to_float4(&boundary.position))?;
        self.upload(&s.boundary.vel, 0, &to_float4(&boundary.velocity))?;
        self.upload(&s.boundary.psi, 0, &boundary.psi)?;
        self.upload(&s.boundary.body, 0, &boundary.body)?;
        self.upload(&s.boundary.local, 0, &super::local_and_wall(boundary))?;
        self.upload(&s.b_pressure, 0, &vec![0.0; nb])?;
        self.upload(&s.counts, 0, &vec![0; cells])?;
        self.upload(&s.accumulator, 0, &ACCUMULATOR_EMPTY)?;
        self.sort_boundary(&mut s, params)?;
        self.sort_fluid(&mut s, params)?;
        Ok(s)
    }

    fn download_fluid(&self, s: &CudaState) -> anyhow::Result<FluidParticles> {
        let n = s.n_fluid;
        let f = &s.fluid;
        let (pos, vel, acc) = (
            self.download(&f.pos, n)?,
            self.download(&f.vel, n)?,
            self.download(&f.acc, n)?,
        );
        let (density, pressure) = (
            self.download(&f.density, n)?,
            self.download(&f.pressure, n)?,
        );
        let (energy, turbulence) = (
            self.download(&f.energy, n)?,
            self.download(&f.turbulence, n)?,
        );
        let subparticles = self.download_subparticles(s)?;
        self.sync()?;
        Ok(FluidParticles {
            position: from_float4(&pos),
            velocity: from_float4(&vel),
            acceleration: from_float4(&acc),
            energy,
            turbulence: from_float4(&turbulence),
            density,
            pressure,
            subparticles: subparticles.unwrap_or_default(),
        })
    }

    fn download_boundary(&self, s: &CudaState) -> anyhow::Result<BoundaryParticles> {
        let n = s.n_boundary;
        let b = &s.boundary;
        let (pos, vel, local) = (
            self.download(&b.pos, n)?,
            self.download(&b.vel, n)?,
            self.download(&b.local, n)?,
        );
        let (psi, body) = (self.download(&b.psi, n)?, self.download(&b.body, n)?);
        self.sync()?;
        let (local, no_slip) = super::split_local_and_wall(&local);
        Ok(BoundaryParticles {
            position: from_float4(&pos),
            velocity: from_float4(&vel),
            psi,
            body,
            local,
            no_slip,
        })
    }

    fn append_fluid(
        &self,
        s: &mut CudaState,
        _params: &SimParams,
        new: &FluidParticles,
    ) -> anyhow::Result<()> {
        let (at, k) = (s.n_fluid, new.len());
        if at + k > s.capacity {
            bail!(
                "{k} new particles do not fit: {at} of {} are in use",
                s.capacity
            );
        }
        let carried = if s.subparticles.is_some() { k } else { 0 };
        if new.subparticles.len() != carried {
            bail!(
                "{k} new particles bring sub-particles for {}, the state holds them for {carried}",
                new.subparticles.len()
            );
        }
        self.upload_subparticles(s, at, &new.subparticles)?;
        self.upload(&s.fluid.pos, at, &to_float4(&new.position))?;
        self.upload(&s.fluid.vel, at, &to_float4(&new.velocity))?;
        self.upload(&s.fluid.acc, at, &to_float4(&new.acceleration))?;
        self.upload(&s.fluid.density, at, &new.density)?;
        self.upload(&s.fluid.pressure, at, &new.pressure)?;
        self.upload(&s.fluid.energy, at, &new.energy)?;
        self.upload(&s.fluid.turbulence, at, &to_float4(&new.turbulence))?;
        s.n_fluid += k;
        Ok(())
    }

    fn move_bodies(
        &self,
        s: &mut CudaState,
        _params: &SimParams,
        poses: &[(Vec3, Vec3)],
    ) -> anyhow::Result<()> {
        let b = &s.boundary;
        let nb = s.n_boundary as u32;
        for (chunk, group) in poses.chunks(BODY_POSES).enumerate() {
            let mut packed = BodyPoses {
                centre: [[0.0; 4]; BODY_POSES],
                velocity: [[0.0; 4]; BODY_POSES],
            };
            for (k, (c, v)) in group.iter().enumerate() {
                packed.centre[k] = [c.x, c.y, c.z, 0.0];
                packed.velocity[k] = [v.x, v.y, v.z, 0.0];
            }
            let (first, count) = ((chunk * BODY_POSES) as u32, group.len() as u32);
            // SAFETY: matches `move_bodies` of kernels-cuda/integrate.cu over n_boundary.
            unsafe {
                self.launch(
                    self.kernels.move_bodies,
                    s.n_boundary,
                    STREAM_BLOCK,
                    &[
                        arg(&nb),
                        arg(&b.pos.as_device_ptr()),
                        arg(&b.vel.as_device_ptr()),
                        arg(&b.body.as_device_ptr()),
                        arg(&b.local.as_device_ptr()),
                        arg(&first),
                        arg(&count),
                        arg(&packed),
                    ],
                )?;
            }
        }
        Ok(())
    }

    fn sort_fluid(&self, s: &mut CudaState, params: &SimParams) -> anyhow::Result<()> {
        let n = s.n_fluid;
        self.count_cells(s, params, n, &s.fluid.pos, &s.fluid_start)?;
        let (from, to) = (&s.fluid, &s.fluid_spare);
        // SAFETY: matches `reorder_fluid` of kernels-cuda/grid.cu over n_fluid.
        unsafe {
            self.launch(
                self.kernels.reorder_fluid,
                n,
                STREAM_BLOCK,
                &[
                    arg(&(n as u32)),
                    arg(&s.keys.as_device_ptr()),
                    arg(&s.ranks.as_device_ptr()),
                    arg(&s.fluid_start.as_device_ptr()),
                    arg(&from.pos.as_device_ptr()),
                    arg(&from.vel.as_device_ptr()),
                    arg(&from.acc.as_device_ptr()),
                    arg(&from.density.as_device_ptr()),
                    arg(&from.pressure.as_device_ptr()),
                    arg(&from.energy.as_device_ptr()),
                    arg(&from.turbulence.as_device_ptr()),
                    arg(&to.pos.as_device_ptr()),
                    arg(&to.vel.as_device_ptr()),
                    arg(&to.acc.as_device_ptr()),
                    arg(&to.density.as_device_ptr()),
                    arg(&to.pressure.as_device_ptr()),
                    arg(&to.energy.as_device_ptr()),
                    arg(&to.turbulence.as_device_ptr()),
                ],
            )?;
        }
        std::mem::swap(&mut s.fluid, &mut s.fluid_spare);
        self.reorder_subparticles(s)
    }

    fn sort_boundary(&self, s: &mut CudaState, params: &SimParams) -> anyhow::Result<()> {
        let n = s.n_boundary;
        self.count_cells(s, params, n, &s.boundary.pos, &s.boundary_start)?;
        let (from, to) = (&s.boundary, &s.boundary_spare);
        // SAFETY: matches `reorder_boundary` of kernels-cuda/grid.cu over n_boundary.
        unsafe {
            self.launch(
                self.kernels.reorder_boundary,
                n,
                STREAM_BLOCK,
                &[
                    arg(&(n as u32)),
                    arg(&s.keys.as_device_ptr()),
                    arg(&s.ranks.as_device_ptr()),
                    arg(&s.boundary_start.as_device_ptr()),
                    arg(&from.pos.as_device_ptr()),
                    arg(&from.vel.as_device_ptr()),
                    arg(&from.psi.as_device_ptr()),
                    arg(&from.body.as_device_ptr()),
                    arg(&from.local.as_device_ptr()),
                    arg(&to.pos.as_device_ptr()),
                    arg(&to.vel.as_device_ptr()),
                    arg(&to.psi.as_device_ptr()),
                    arg(&to.body.as_device_ptr()),
                    arg(&to.local.as_device_ptr()),
                ],
            )?;
        }
        std::mem::swap(&mut s.boundary, &mut s.boundary_spare);
        Ok(())
    }

    /// The continuity equation writes into the spare set's density buffer, free between
    /// sorts, and the two are swapped.
    fn density(&self, s: &mut CudaState, p: &SimParams, dt: f32) -> anyhow::Result<()> {
        let n = s.n_fluid;
        let (f, b) = (&s.fluid, &s.boundary);
        if p.continuity() {
            // SAFETY: matches `continuity_density` of kernels-cuda/sph.cu over n_fluid.
            unsafe {
                self.launch(
                    self.kernels.continuity_density,
                    n,
                    NEIGHBOUR_BLOCK,
                    &[
                        arg(p),
                        arg(&(n as u32)),
                        arg(&dt),
                        arg(&f.pos.as_device_ptr()),
                        arg(&f.vel.as_device_ptr()),
                        arg(&s.fluid_start.as_device_ptr()),
                        arg(&b.pos.as_device_ptr()),
                        arg(&b.vel.as_device_ptr()),
                        arg(&s.boundary_start.as_device_ptr()),
                        arg(&b.psi.as_device_ptr()),
                        arg(&f.density.as_device_ptr()),
                        arg(&s.fluid_spare.density.as_device_ptr()),
                        arg(&f.pressure.as_device_ptr()),
                    ],
                )?;
            }
            std::mem::swap(&mut s.fluid.density, &mut s.fluid_spare.density);
            return Ok(());
        }
        // SAFETY: matches `density_pressure` of kernels-cuda/sph.cu over n_fluid.
        unsafe {
            self.launch(
                self.kernels.density_pressure,
                n,
                NEIGHBOUR_BLOCK,
                &[
                    arg(p),
                    arg(&(n as u32)),
                    arg(&f.pos.as_device_ptr()),
                    arg(&s.fluid_start.as_device_ptr()),
                    arg(&b.pos.as_device_ptr()),
                    arg(&s.boundary_start.as_device_ptr()),
                    arg(&b.psi.as_device_ptr()),
                    arg(&f.density.as_device_ptr()),
                    arg(&f.pressure.as_device_ptr()),
                ],
            )
        }
    }

    fn boundary_pressure(&self, s: &mut CudaState, p: &SimParams) -> anyhow::Result<()> {
        let nb = s.n_boundary;
        let f = &s.fluid;
        // SAFETY: matches `boundary_pressure` of kernels-cuda/sph.cu over n_boundary.
        unsafe {
            self.launch(
                self.kernels.boundary_pressure,
                nb,
                NEIGHBOUR_BLOCK,
                &[
                    arg(p),
                    arg(&(nb as u32)),
                    arg(&s.boundary.pos.as_device_ptr()),
                    arg(&s.boundary.vel.as_device_ptr()),
                    arg(&s.boundary.local.as_device_ptr()),
                    arg(&f.pos.as_device_ptr()),
                    arg(&f.vel.as_device_ptr()),
                    arg(&s.fluid_start.as_device_ptr()),
                    arg(&f.density.as_device_ptr()),
                    arg(&f.pressure.as_device_ptr()),
                    arg(&s.b_pressure.as_device_ptr()),
                    arg(&s.b_wall_velocity.as_device_ptr()),
                ],
            )
        }
    }

    fn forces(&self, s: &mut CudaState, p: &SimParams) -> anyhow::Result<()> {
        let n = s.n_fluid;
        let (f, b) = (&s.fluid, &s.boundary);
        // SAFETY: matches `forces` of kernels-cuda/sph.cu over n_fluid.
        unsafe {
            self.launch(
                self.kernels.forces,
                n,
                NEIGHBOUR_BLOCK,
                &[
                    arg(p),
                    arg(&(n as u32)),
                    arg(&f.pos.as_device_ptr()),
                    arg(&f.vel.as_device_ptr()),
                    arg(&f.density.as_device_ptr()),
                    arg(&f.pressure.as_device_ptr()),
                    arg(&s.fluid_start.as_device_ptr()),
                    arg(&b.pos.as_device_ptr()),
                    arg(&b.vel.as_device_ptr()),
                    arg(&b.psi.as_device_ptr()),
                    arg(&s.b_pressure.as_device_ptr()),
                    arg(&s.b_wall_velocity.as_device_ptr()),
                    arg(&s.boundary_start.as_device_ptr()),
                    arg(&f.acc.as_device_ptr()),
                ],
            )
        }
    }

    fn set_noise(&self, s: &mut CudaState, tile: &[f32], n: u32) -> anyhow::Result<()> {
        let size = n as usize;
        if tile.len() != size * size * size {
            bail!(
                "a noise tile of size {n} has {} coefficients, not {}",
                tile.len(),
                size * size * size
            );
        }
        let buffer = alloc(tile.len())?;
        self.upload(&buffer, 0, tile)?;
        s.noise = Some((n, buffer));
        Ok(())
    }

    fn wavelet_energy(
        &self,
        s: &mut CudaState,
        p: &SimParams,
        t: &TurbulenceParams,
    ) -> anyhow::Result<()> {
        let n = s.n_fluid;
        let f = &s.fluid;
        // SAFETY: matches `wavelet_energy` of kernels-cuda/turbulence.cu over n_fluid.
        unsafe {
            self.launch(
                self.kernels.wavelet_energy,
                n,
                NEIGHBOUR_BLOCK,
                &[
                    arg(p),
                    arg(t),
                    arg(&(n as u32)),
                    arg(&f.pos.as_device_ptr()),
                    arg(&f.vel.as_device_ptr()),
                    arg(&s.fluid_start.as_device_ptr()),
                    arg(&f.energy.as_device_ptr()),
                ],
            )
        }
    }

    fn turbulence_force(
        &self,
        s: &mut CudaState,
        p: &SimParams,
        t: &TurbulenceParams,
        dt: f32,
    ) -> anyhow::Result<()> {
        let tile = match &s.noise {
            Some((size, tile)) if *size == t.tile_size => tile,
            held => bail!(
                "the turbulence force needs a noise tile of size {} (set_noise), the state holds {}",
                t.tile_size,
                held.as_ref().map_or(0, |(size, _)| *size)
            ),
        };
        let n = s.n_fluid;
        let (f, b) = (&s.fluid, &s.boundary);
        // SAFETY: matches `turbulence_force` of kernels-cuda/turbulence.cu over n_fluid; the
        // tile holds tile_size^3 coefficients.
        unsafe {
            self.launch(
                self.kernels.turbulence_force,
                n,
                NEIGHBOUR_BLOCK,
                &[
                    arg(p),
                    arg(t),
                    arg(&(n as u32)),
                    arg(&dt),
                    arg(&tile.as_device_ptr()),
                    arg(&f.pos.as_device_ptr()),
                    arg(&f.energy.as_device_ptr()),
                    arg(&b.pos.as_device_ptr()),
                    arg(&s.boundary_start.as_device_ptr()),
                    arg(&f.acc.as_device_ptr()),
                    arg(&f.turbulence.as_device_ptr()),
                ],
            )
        }
    }

    fn subparticles(
        &self,
        s: &mut CudaState,
        _params: &SimParams,
        subparticles: &SubParticleParams,
        dt: f32,
    ) -> anyhow::Result<()> {
        self.advance_subparticles(s, subparticles, dt)
    }

    fn kick_drift(
        &self,
        s: &mut CudaState,
        _p: &SimParams,
        kick: f32,
        drift: f32,
        keep: f32,
    ) -> anyhow::Result<()> {
        let n = s.n_fluid;
        let f = &s.fluid;
        // SAFETY: matches `kick_drift` of kernels-cuda/integrate.cu over n_fluid.
        unsafe {
            self.launch(
                self.kernels.kick_drift,
                n,
                STREAM_BLOCK,
                &[
                    arg(&(n as u32)),
                    arg(&f.pos.as_device_ptr()),
                    arg(&f.vel.as_device_ptr()),
                    arg(&f.acc.as_device_ptr()),
                    arg(&f.turbulence.as_device_ptr()),
                    arg(&kick),
                    arg(&drift),
                    arg(&keep),
                ],
            )
        }
    }

    fn extremes(&self, s: &CudaState, _p: &SimParams) -> anyhow::Result<Extremes> {
        let n = s.n_fluid;
        if n == 0 {
            return Ok(Extremes {
                max_speed: 0.0,
                max_acceleration: 0.0,
                first_non_finite: None,
                fastest: 0,
            });
        }
        let blocks = (n.div_ceil(EXTREMES_THREADS as usize) as u32).min(2 * self.multiprocessors);
        let f = &s.fluid;
        // SAFETY: matches `extremes` of kernels-cuda/extremes.cu.
        unsafe {
            self.launch_blocks(
                self.kernels.extremes,
                blocks,
                EXTREMES_THREADS,
                &[
                    arg(&(n as u32)),
                    arg(&f.pos.as_device_ptr()),
                    arg(&f.vel.as_device_ptr()),
                    arg(&f.acc.as_device_ptr()),
                    arg(&s.accumulator.as_device_ptr()),
                    arg(&s.result.as_device_ptr()),
                ],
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
        })
    }

    fn fluid_surface(
        &self,
        s: &CudaState,
        params: &SimParams,
        spec: &SurfaceSpec,
    ) -> anyhow::Result<Mesh> {
        if spec.support > params.h {
            bail!(
                "cuda: the surface's kernel support {} exceeds the neighbour grid's cell {}",
                spec.support,
                params.h
            );
        }
        self.surface(s, params, spec)
    }

    fn subparticle_surface(
        &self,
        s: &CudaState,
        params: &SimParams,
        spec: &SurfaceSpec,
        sub: &SubParticleParams,
    ) -> anyhow::Result<Mesh> {
        let t = SplatParams::new(sub);
        let splats = self.subparticle_splats(s, &t)?;
        self.splat_surface(s, params, spec, &t, &splats)
    }

    fn sync(&self) -> anyhow::Result<()> {
        self.stream
            .synchronize()
            .context("waiting for the CUDA stream (a kernel failed)")
    }

    fn mark_time(&self, index: usize) -> anyhow::Result<bool> {
        let mut clock = self.clock.borrow_mut();
        while clock.len() <= index {
            clock.push(Event::new(EventFlags::DEFAULT).context("creating a CUDA event")?);
        }
        clock[index]
            .record(&self.stream)
            .context("recording a CUDA event")?;
        Ok(true)
    }

    fn marked_intervals_ms(&self, count: usize) -> anyhow::Result<Vec<f64>> {
        let clock = self.clock.borrow();
        if clock.len() <= count {
            bail!(
                "{} of {} timing marks were recorded",
                clock.len(),
                count + 1
            );
        }
        clock[count]
            .synchronize()
            .context("waiting for the CUDA stream (a kernel failed)")?;
        clock
            .windows(2)
            .take(count)
            .map(|w| Ok(w[1].elapsed_time_f32(&w[0])? as f64))
            .collect()
    }
}
