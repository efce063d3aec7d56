//! The CUDA backend: every stage a kernel of `kernels-cuda/*.cu`, compiled to PTX by
//! `build.rs` and loaded through cust. All state stays on the device as structure-of-arrays
//! buffers (vec3 as float4); stages only enqueue work on one stream, and data reaches the host
//! only in the downloads and the one small read-back of [`Backend::extremes`], or, in a batch
//! of device-resident steps ([`crate::backend::resident`]), of [`Backend::end_batch`]: the
//! device chooses each step's dt (`record_step` of `kernels-cuda/extremes.cu`), which the
//! stages read through a pointer in their arguments.
//!
//! A step without moving bodies is 9 launches: kick-drift, the counting sort (cell keys and
//! counts, prefix sum, reorder), density with pressure, wall pressure, forces, kick and the
//! extremes. Moving bodies add their placement and the boundary's sort, wavelet turbulence
//! the wavelet energy and the turbulence force (`kernels-cuda/turbulence.cu`), vortex
//! sub-particles their step and a second reorder in the sort (`kernels-cuda/subparticles.cu`).
//!
//! The liquid surface of [`Backend::fluid_surface`] is extracted on the device too
//! (`kernels-cuda/mesh.cu`, [`crate::mesh::device`]), with three read-backs: bounds, totals, mesh
//! (on the sparse path a fourth, the marked bricks' count); so is the turbulence-aware surface of [`Backend::subparticle_surface`], from splats the
//! sub-particle kernels write ([`crate::subparticles::device`]).
//!
//! The counting sort ranks particles within a cell with atomics, so their order inside a cell
//! (and with it the summation order) differs between runs; the cell ranges do not.
//!
//! Each kernel file has its module: `grid.rs` (`grid.cu`, with `scan.rs` for `scan.cu`),
//! `sph.rs`, `integrate.rs` (`integrate.cu` and `extremes.cu`), `turbulence.rs`,
//! `subparticles.rs` and `mesh.rs`; `launch.rs` launches a kernel with its argument struct of
//! `args.rs` (whose CUDA declarations build.rs generates, [`crate::gpu`]) and moves data;
//! `graph.rs` captures a batch as a CUDA graph where the switch says so.

mod args;
mod graph;
mod grid;
mod integrate;
mod launch;
mod mesh;
mod scan;
mod sph;
mod subparticles;
mod turbulence;

use super::lanes::LaneChoice;
use super::surface_path::SurfacePath;
use super::switches::GpuSwitches;
use super::{Backend, Extremes, LeapfrogHalf, StepDt, StepRecord};
use crate::gpu::declare::DevicePointer;
use crate::gpu::{DeviceStep, DtRule};
use crate::mesh::device::marching_tables;
use crate::mesh::{Mesh, SurfaceSpec};
use crate::params::{SimParams, TurbulenceParams};
use crate::particles::{
    BoundaryParticles, FieldKind, FieldMut, FieldRef, FluidField, FluidParticles,
};
use crate::subparticles::device::SplatParams;
use crate::subparticles::SubParticleParams;
use anyhow::{bail, Context as _};
use args::{ExtremesAccumulator, ExtremesResult};
use cust::context::Context;
use cust::device::{Device, DeviceAttribute};
use cust::error::CudaError;
use cust::event::{Event, EventFlags};
use cust::memory::DeviceBuffer;
use cust::module::Module;
use cust::stream::{Stream, StreamFlags};
use glam::Vec3;
use graph::{BatchGraphs, BatchStart};
use grid::GridKernels;
use integrate::{CudaBatch, IntegrateKernels, ACCUMULATOR_EMPTY};
use launch::{alloc, from_float4, null, ptr, ptr_at, to_float4};
use mesh::{MeshBuffers, MeshKernels};
use scan::{ScanKernel, ScanScratch, SCAN_TOTAL_LIMIT};
use sph::SphKernels;
use std::cell::RefCell;
use std::rc::Rc;
use subparticles::{SubParticleBuffers, SubParticleKernels};
use turbulence::TurbulenceKernels;

pub use graph::GraphCounts;

mod ptx {
    include!(concat!(env!("OUT_DIR"), "/kernels.rs"));
}

/// CUDA could not be started: no driver or no device (`cust::quick_init` failed).
#[derive(Debug, thiserror::Error)]
#[error("no CUDA device: {0}")]
pub struct NoCudaDevice(pub CudaError);

/// The CUDA backend on the first device.
#[derive(Debug)]
pub struct CudaBackend {
    /// The graphs of the batches, where [`GpuSwitches::cuda_graph`] asks for them; declared
    /// first, so that they go before the stream and the modules.
    graphs: RefCell<Option<BatchGraphs>>,
    grid: GridKernels,
    sph: SphKernels,
    integrate: IntegrateKernels,
    turbulence: TurbulenceKernels,
    mesh: MeshKernels,
    scan: ScanKernel,
    subparticles: SubParticleKernels,
    /// `marching_tables()` of [`crate::mesh::device`], for the mesh kernels.
    tables: DeviceBuffer<u32>,
    stream: Stream,
    _modules: Vec<Module>,
    device: String,
    multiprocessors: u32,
    /// Threads per particle of the neighbour sums (`sph.rs`, `turbulence.rs`).
    lanes: LaneChoice,
    /// Whether the sort moves the sub-particles' rows one thread per row
    /// ([`crate::backend::switches::SUBPARTICLE_ROWS_VAR`]).
    subparticle_rows: bool,
    /// The extraction the surfaces take (`mesh.rs`).
    surface_path: SurfacePath,
    /// Whether meshes come back through page-locked memory ([`GpuSwitches::cuda_pinned_mesh`]).
    pinned_mesh: bool,
    /// Whether the forces sum the wavelet energy in their walk
    /// ([`crate::backend::switches::FUSED_ENERGY_VAR`]).
    fused_energy: bool,
    /// The events of [`Backend::mark_time`], created as marks are first asked for.
    clock: RefCell<Vec<Event>>,
    context: Rc<Context>,
}

/// Fluid fields, one buffer per [`FluidField`] (indexed by it), `capacity` long.
#[derive(Debug)]
struct FluidBuffers([FieldBuffer; FluidField::COUNT]);

/// The device buffer of one fluid field, of its [`FieldKind`]: vec3s as float4.
#[derive(Debug)]
enum FieldBuffer {
    /// A [`FieldKind::Vec3`] field.
    Vec4(DeviceBuffer<[f32; 4]>),
    /// A [`FieldKind::Scalar`] field.
    Scalar(DeviceBuffer<f32>),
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
    /// Fluid particles the sorts removed since the last reduction (they left the domain).
    removed: u32,
    /// The counts `kept` and `before` of the last fluid sort, where it removed particles.
    left: Option<(usize, usize)>,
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
    accumulator: DeviceBuffer<ExtremesAccumulator>,
    result: DeviceBuffer<ExtremesResult>,
    /// The length of the step under way in a batch of device-resident steps, which
    /// `record_step` writes at the end of each step and the stages read.
    step_dt: DeviceBuffer<f32>,
    /// The records of a batch's steps, grown to the longest batch.
    records: DeviceBuffer<DeviceStep>,
    /// The batch of device-resident steps under way, if any.
    batch: Option<CudaBatch>,
    /// Where the batch under way is captured as a graph, the state as it began.
    captured: Option<BatchStart>,
    /// The surface extraction's buffers, grown by [`Backend::fluid_surface`].
    mesh: RefCell<MeshBuffers>,
    /// The noise tile of Eq. 8 and its size, once uploaded.
    noise: Option<(u32, DeviceBuffer<f32>)>,
    /// The vortex sub-particles, where the fluid has them.
    subparticles: Option<SubParticleBuffers>,
    /// Declared last, so the buffers are freed before the context can be released.
    _context: Rc<Context>,
}

impl CudaState {
    /// The host's length and the pointer to the device's that a kernel takes for `dt`: null
    /// where the host gives it, in a batch the device's of the step under way.
    fn step_dt<P: DevicePointer<f32>>(&self, dt: StepDt) -> anyhow::Result<(f32, P)> {
        match (dt, &self.batch) {
            (StepDt::Host(dt), _) => Ok((dt, null())),
            (StepDt::Device, Some(_)) => Ok((0.0, ptr(&self.step_dt))),
            (StepDt::Device, None) => {
                bail!("cuda: a stage asks for the device's step length outside a batch")
            }
        }
    }

    /// In a batch, the count the last fluid sort kept where the kernels read it, the cell
    /// starts' entry past the last cell (the start of the particles it removed); null outside
    /// a batch, where the host knows the count.
    fn device_kept<P: DevicePointer<u32>>(&self) -> P {
        match self.batch {
            Some(_) => ptr_at(&self.fluid_start, self.cells),
            None => null(),
        }
    }
}

impl FluidBuffers {
    fn new(capacity: usize) -> anyhow::Result<Self> {
        let buffers = FluidField::ALL
            .into_iter()
            .map(|f| {
                Ok(match f.kind() {
                    FieldKind::Vec3 => FieldBuffer::Vec4(alloc(capacity)?),
                    FieldKind::Scalar => FieldBuffer::Scalar(alloc(capacity)?),
                })
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let buffers = buffers
            .try_into()
            .map_err(|_| anyhow::anyhow!("cuda: not one buffer per fluid field"))?;
        Ok(Self(buffers))
    }

    /// The buffer of vec3 field `f`.
    fn vec4(&self, f: FluidField) -> anyhow::Result<&DeviceBuffer<[f32; 4]>> {
        match &self[f] {
            FieldBuffer::Vec4(b) => Ok(b),
            FieldBuffer::Scalar(_) => bail!("cuda: the fluid's {} is not a vec3 field", f.name()),
        }
    }

    /// The buffer of scalar field `f`.
    fn scalar(&self, f: FluidField) -> anyhow::Result<&DeviceBuffer<f32>> {
        match &self[f] {
            FieldBuffer::Scalar(b) => Ok(b),
            FieldBuffer::Vec4(_) => bail!("cuda: the fluid's {} is not a scalar field", f.name()),
        }
    }
}

impl std::ops::Index<FluidField> for FluidBuffers {
    type Output = FieldBuffer;

    fn index(&self, f: FluidField) -> &FieldBuffer {
        &self.0[f as usize]
    }
}

impl std::ops::IndexMut<FluidField> for FluidBuffers {
    fn index_mut(&mut self, f: FluidField) -> &mut FieldBuffer {
        &mut self.0[f as usize]
    }
}

impl CudaBackend {
    /// Writes `values` of field `f` into its buffer from particle `at` on.
    fn upload_field(
        &self,
        fluid: &FluidBuffers,
        f: FluidField,
        at: usize,
        values: FieldRef,
    ) -> anyhow::Result<()> {
        match (&fluid[f], values) {
            (FieldBuffer::Vec4(b), FieldRef::Vec3(v)) => self.upload(b, at, &to_float4(v)),
            (FieldBuffer::Scalar(b), FieldRef::Scalar(v)) => self.upload(b, at, v),
            _ => bail!("cuda: the buffer of {} is not of its kind", f.name()),
        }
    }

    /// Appends the first `n` values of field `f` to `to`.
    fn download_field(
        &self,
        fluid: &FluidBuffers,
        f: FluidField,
        n: usize,
        to: FieldMut,
    ) -> anyhow::Result<()> {
        match (&fluid[f], to) {
            (FieldBuffer::Vec4(b), FieldMut::Vec3(v)) => {
                v.extend(from_float4(&self.download(b, n)?))
            }
            (FieldBuffer::Scalar(b), FieldMut::Scalar(v)) => v.extend(self.download(b, n)?),
            _ => bail!("cuda: the buffer of {} is not of its kind", f.name()),
        }
        Ok(())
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

impl CudaBackend {
    /// Runs `enqueue`, a stage of a step or another call that enqueues work on a state; where
    /// it fails inside a batch captured as a graph,
    /// the batch is abandoned (`graph.rs`): the capture ended, its graph destroyed, the state
    /// put back as it was before the batch.
    fn stage<T>(
        &self,
        s: &mut CudaState,
        enqueue: impl FnOnce(&Self, &mut CudaState) -> anyhow::Result<T>,
    ) -> anyhow::Result<T> {
        let r = enqueue(self, s);
        let Err(e) = r else {
            return r;
        };
        let Some(start) = s.captured.take() else {
            return Err(e);
        };
        if let Some(graphs) = self.graphs.borrow_mut().as_mut() {
            graphs.abort();
        }
        start.restore(s);
        Err(e.context(
            "the batch captured as a CUDA graph was abandoned: none of it ran, and the state \
             is the one before it",
        ))
    }

    /// An error naming `what` while a batch is being captured as a graph, which no read-back,
    /// wait or upload may enter.
    pub(super) fn outside_capture(&self, what: &str) -> anyhow::Result<()> {
        let capturing = self
            .graphs
            .borrow()
            .as_ref()
            .is_some_and(BatchGraphs::capturing);
        anyhow::ensure!(
            !capturing,
            "cuda: {what} inside a batch captured as a CUDA graph"
        );
        Ok(())
    }

    /// What the graphs of the batches cost so far; `None` where the backend runs its
    /// batches without graphs ([`GpuSwitches::cuda_graph`]).
    pub fn graph_counts(&self) -> Option<GraphCounts> {
        self.graphs.borrow().as_ref().map(BatchGraphs::counts)
    }
}

/// The environment variable of the lanes per particle of the neighbour sums
/// ([`crate::backend::lanes`]): 1 (the default), 2, 4, 8, 16 or 32, or `auto`.
pub const LANES_VAR: &str = "WAVESPH_CUDA_LANES";

impl CudaBackend {
    /// Starts CUDA on the first device and loads the kernels, with the switches the
    /// environment sets ([`GpuSwitches::from_env`], the lanes of [`LANES_VAR`]);
    /// [`NoCudaDevice`] when there is no driver or no device, an error naming the variable
    /// where one holds a value it does not take.
    pub fn new() -> anyhow::Result<Self> {
        Self::with_switches(GpuSwitches::from_env(LANES_VAR)?)
    }

    /// The backend extracting its surfaces on `path` whatever the environment says.
    pub fn with_surface_path(mut self, path: SurfacePath) -> Self {
        self.surface_path = path;
        self
    }

    /// The same backend, its meshes downloaded through page-locked memory or not
    /// ([`GpuSwitches::cuda_pinned_mesh`]); its states stay valid.
    pub fn with_pinned_mesh(mut self, pinned: bool) -> Self {
        self.pinned_mesh = pinned;
        self
    }

    /// As [`Self::with_switches`] of the measured paths but `lanes` threads per particle in the
    /// neighbour sums, whatever the environment says.
    pub fn with_lanes(lanes: impl Into<LaneChoice>) -> anyhow::Result<Self> {
        Self::with_switches(GpuSwitches {
            lanes: lanes.into(),
            ..GpuSwitches::default()
        })
    }

    /// As [`Self::new`], with `switches` whatever the environment says.
    pub fn with_switches(switches: GpuSwitches) -> anyhow::Result<Self> {
        let lanes = switches.lanes;
        let context = cust::quick_init().map_err(NoCudaDevice)?;
        let dev = Device::get_device(0)?;
        let attr = |a| dev.get_attribute(a);
        let mut device = format!(
            "{}, compute capability {}.{}, {:.1} GiB, {} multiprocessors",
            dev.name()?,
            attr(DeviceAttribute::ComputeCapabilityMajor)?,
            attr(DeviceAttribute::ComputeCapabilityMinor)?,
            dev.total_memory()? as f64 / (1u64 << 30) as f64,
            attr(DeviceAttribute::MultiprocessorCount)?,
        );
        device.push_str(&lanes.describe());
        if switches.cuda_graph {
            device.push_str(", batches as CUDA graphs");
        }
        if switches.cuda_pinned_mesh {
            device.push_str(", meshes through page-locked memory");
        }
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
        let stream = Stream::new(StreamFlags::NON_BLOCKING, None)?;
        Ok(Self {
            graphs: RefCell::new(switches.cuda_graph.then(|| BatchGraphs::new(&stream))),
            grid: GridKernels::find(&grid)?,
            sph: SphKernels::find(&sph)?,
            integrate: IntegrateKernels::find(&integrate, &extremes)?,
            turbulence: TurbulenceKernels::find(&turbulence)?,
            mesh: MeshKernels::find(&mesh)?,
            scan: ScanKernel::find(&scan)?,
            subparticles: SubParticleKernels::find(&subparticles)?,
            tables: DeviceBuffer::from_slice(&marching_tables())?,
            stream,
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
            lanes,
            subparticle_rows: switches.subparticle_rows,
            surface_path: switches.surface,
            pinned_mesh: switches.cuda_pinned_mesh,
            fused_energy: switches.fused_energy,
            clock: RefCell::new(Vec::new()),
            context: Rc::new(context),
        })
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
        self.outside_capture("creating a state")?;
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
            removed: 0,
            left: None,
            fluid: FluidBuffers::new(capacity)?,
            fluid_spare: FluidBuffers::new(capacity)?,
            fluid_start: alloc(cells + 2)?,
            boundary: BoundaryBuffers::new(nb)?,
            boundary_spare: BoundaryBuffers::new(nb)?,
            boundary_start: alloc(cells + 2)?,
            b_pressure: alloc(nb)?,
            b_wall_velocity: alloc(nb)?,
            counts: alloc(cells + 1)?,
            grid_scan: ScanScratch::new(self)?,
            keys: alloc(capacity.max(nb))?,
            ranks: alloc(capacity.max(nb))?,
            accumulator: alloc(1)?,
            result: alloc(1)?,
            step_dt: alloc(1)?,
            records: alloc(0)?,
            batch: None,
            captured: None,
            mesh: RefCell::new(MeshBuffers::new(self)?),
            noise: None,
            subparticles: SubParticleBuffers::new(capacity, fluid.subparticles.levels)?,
            _context: Rc::clone(&self.context),
        };
        for f in FluidField::ALL {
            self.upload_field(&s.fluid, f, 0, fluid.field(f))?;
        }
        self.upload_subparticles(&s, 0, &fluid.subparticles)?;
        self.upload(&s.boundary.pos, 0, &to_float4(&boundary.position))?;
        self.upload(&s.boundary.vel, 0, &to_float4(&boundary.velocity))?;
        self.upload(&s.boundary.psi, 0, &boundary.psi)?;
        self.upload(&s.boundary.body, 0, &boundary.body)?;
        self.upload(&s.boundary.local, 0, &super::local_and_wall(boundary))?;
        self.upload(&s.b_pressure, 0, &vec![0.0; nb])?;
        self.upload(&s.counts, 0, &vec![0; cells + 1])?;
        self.upload(&s.accumulator, 0, &[ACCUMULATOR_EMPTY])?;
        self.enqueue_sort_boundary(&mut s, params)?;
        self.enqueue_sort_fluid(&mut s, params)?;
        Ok(s)
    }

    fn fluid_count(&self, s: &CudaState) -> u32 {
        s.n_fluid as u32
    }

    fn download_fluid(&self, s: &CudaState) -> anyhow::Result<FluidParticles> {
        let mut fluid = FluidParticles::default();
        for f in FluidField::ALL {
            self.download_field(&s.fluid, f, s.n_fluid, fluid.field_mut(f))?;
        }
        fluid.subparticles = self.download_subparticles(s)?.unwrap_or_default();
        self.sync()?;
        Ok(fluid)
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
        for f in FluidField::ALL {
            self.upload_field(&s.fluid, f, at, new.field(f))?;
        }
        s.n_fluid += k;
        Ok(())
    }

    fn move_bodies(
        &self,
        s: &mut CudaState,
        _params: &SimParams,
        poses: &[(Vec3, Vec3)],
    ) -> anyhow::Result<()> {
        self.stage(s, |b, s| b.enqueue_move_bodies(s, poses))
    }

    fn sort_fluid(&self, s: &mut CudaState, params: &SimParams) -> anyhow::Result<()> {
        self.stage(s, |b, s| b.enqueue_sort_fluid(s, params))
    }

    fn sort_boundary(&self, s: &mut CudaState, params: &SimParams) -> anyhow::Result<()> {
        self.stage(s, |b, s| b.enqueue_sort_boundary(s, params))
    }

    fn density(&self, s: &mut CudaState, p: &SimParams, dt: StepDt) -> anyhow::Result<()> {
        self.stage(s, |b, s| b.enqueue_density(s, p, dt))
    }

    fn forces(
        &self,
        s: &mut CudaState,
        p: &SimParams,
        energy: Option<&TurbulenceParams>,
    ) -> anyhow::Result<()> {
        self.stage(s, |b, s| {
            b.enqueue_boundary_pressure(s, p)?;
            b.enqueue_forces(s, p, energy)
        })
    }

    fn fuses_wavelet_energy(&self) -> bool {
        self.fused_energy
    }

    fn set_noise(&self, s: &mut CudaState, tile: &[f32], n: u32) -> anyhow::Result<()> {
        self.stage(s, |b, s| b.upload_noise(s, tile, n))
    }

    fn wavelet_energy(
        &self,
        s: &mut CudaState,
        p: &SimParams,
        t: &TurbulenceParams,
    ) -> anyhow::Result<()> {
        self.stage(s, |b, s| b.enqueue_wavelet_energy(s, p, t))
    }

    fn turbulence_force(
        &self,
        s: &mut CudaState,
        p: &SimParams,
        t: &TurbulenceParams,
        dt: StepDt,
    ) -> anyhow::Result<()> {
        self.stage(s, |b, s| b.enqueue_turbulence_force(s, p, t, dt))
    }

    fn subparticles(
        &self,
        s: &mut CudaState,
        _params: &SimParams,
        subparticles: &SubParticleParams,
        dt: StepDt,
    ) -> anyhow::Result<()> {
        self.stage(s, |b, s| b.advance_subparticles(s, subparticles, dt))
    }

    fn kick_drift(
        &self,
        s: &mut CudaState,
        _p: &SimParams,
        dt: StepDt,
        half: LeapfrogHalf,
        keep: f32,
    ) -> anyhow::Result<()> {
        self.stage(s, |b, s| b.enqueue_kick_drift(s, dt, half, keep))
    }

    fn extremes(&self, s: &mut CudaState, _p: &SimParams) -> anyhow::Result<Extremes> {
        self.stage(s, Self::reduce_extremes)
    }

    fn removed_fluid(&self, s: &CudaState) -> anyhow::Result<Vec<(u32, Vec3)>> {
        self.removed_particles(s)
    }

    fn fluid_surface(
        &self,
        s: &CudaState,
        params: &SimParams,
        spec: &SurfaceSpec,
    ) -> anyhow::Result<Mesh> {
        self.outside_capture("extracting a surface")?;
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
        self.outside_capture("extracting a surface")?;
        let t = SplatParams::new(sub);
        let splats = self.subparticle_splats(s, &t)?;
        self.splat_surface(s, params, spec, &t, &splats)
    }

    fn surface_path(&self) -> SurfacePath {
        self.surface_path
    }

    fn surface_nodes(&self, s: &CudaState) -> Option<u64> {
        s.mesh.borrow().held
    }

    fn sync(&self) -> anyhow::Result<()> {
        self.outside_capture("waiting for the stream")?;
        self.stream
            .synchronize()
            .context("waiting for the CUDA stream (a kernel failed)")
    }

    fn resident(&self) -> bool {
        true
    }

    fn begin_batch(
        &self,
        s: &mut CudaState,
        _params: &SimParams,
        rule: &DtRule,
        dt: f32,
        steps: u64,
    ) -> anyhow::Result<()> {
        self.start_batch(s, rule, dt, steps)?;
        if let Some(graphs) = self.graphs.borrow_mut().as_mut() {
            let start = BatchStart::of(s);
            if let Err(e) = graphs.begin() {
                start.restore(s);
                return Err(e);
            }
            s.captured = Some(start);
        }
        Ok(())
    }

    fn reduce_on_device(&self, s: &mut CudaState, _params: &SimParams) -> anyhow::Result<()> {
        self.stage(s, Self::record_step)
    }

    fn end_batch(&self, s: &mut CudaState, _params: &SimParams) -> anyhow::Result<Vec<StepRecord>> {
        if s.captured.is_some() {
            self.stage(s, |b, _| match b.graphs.borrow_mut().as_mut() {
                Some(graphs) => graphs.end_and_launch(),
                None => bail!("cuda: a captured batch on a backend without graphs"),
            })?;
            s.captured = None;
        }
        self.finish_batch(s)
    }

    fn mark_time(&self, index: usize) -> anyhow::Result<bool> {
        self.outside_capture("a timing mark")?;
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
