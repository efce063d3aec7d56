// The CUDA kernels' arguments: one struct per kernel, its only parameter, and the structs and
// constants only the CUDA kernels share with the host. build.rs `include!`s this file and
// writes `kernel_args.cuh` from it (crate::gpu says how); the host launches a kernel with its
// struct alone (`Kernel` of the backend). Device pointers are `Ptr` (read), `PtrMut` (written)
// or `PtrAliased` (written, and may alias another argument).

use crate::gpu::declare::{gpu_constants, gpu_structs, kernel_args, Ptr, PtrAliased, PtrMut};
use crate::gpu::structs::{
    DeviceStep, DtRule, SimParams, SplatHead, SplatParams, SubParticleParams, SurfaceParams,
    TurbulenceParams, MAX_LEVELS,
};

gpu_constants! {
    /// The bodies `move_bodies` places per launch.
    pub const BODY_POSES: u32 = 32;
    /// Threads per block of `extremes`, its launch bound.
    pub const EXTREMES_THREADS: u32 = 256;
    /// Threads per block of `exclusive_scan`, its launch bound.
    pub const SCAN_THREADS: u32 = 256;
    /// Elements each thread of `exclusive_scan` scans: a block's tile is
    /// SCAN_THREADS * SCAN_ITEMS.
    pub const SCAN_ITEMS: u32 = 8;
    /// Threads per block of the neighbour sums (`launch.rs` `NEIGHBOUR_BLOCK` is this), the
    /// launch bound of `forces_energy`.
    pub const NEIGHBOUR_THREADS: u32 = 128;
    /// The blocks of `forces_energy` its launch bound keeps resident on a multiprocessor: its
    /// registers held to 64, so that it keeps the 1,024 threads `forces` keeps
    /// (`RESIDENT_PER_MULTIPROCESSOR` of `launch.rs`; its sums alone would take 65).
    pub const FORCES_ENERGY_BLOCKS: u32 = 8;
}

gpu_structs! {
    /// The running reduction of `extremes` (extremes.cu). `fastest` packs the speed's bits
    /// (high word) over the complement of the particle index (low word): its maximum is the
    /// fastest particle, the lowest index among equals, as the CPU reduction chooses.
    pub struct ExtremesAccumulator {
        pub fastest: u64,
        pub max_acceleration: u32,
        pub first_non_finite: u32,
        pub blocks_done: u32,
        pub pad: [u32; 3],
    }

    /// What the host downloads of `extremes`; first_non_finite is 0xffffffff when every
    /// particle is finite.
    pub struct ExtremesResult {
        pub max_speed: f32,
        pub max_acceleration: f32,
        pub first_non_finite: u32,
        pub fastest: u32,
    }

    /// The poses of up to [`BODY_POSES`] moving bodies, passed by value with the launch.
    pub struct BodyPoses {
        pub centre: [[f32; 4]; BODY_POSES as usize],
        pub velocity: [[f32; 4]; BODY_POSES as usize],
    }

    /// Per level L: x = r_{L+1}, y = (2^(-5/3))^L, z = dt of the step
    /// (`crate::subparticles::advance::level_table`).
    pub struct LevelTable {
        pub level: [[f32; 4]; MAX_LEVELS as usize],
    }
}

kernel_args! {
    // ---------------------------------------------------------------------------- grid.cu

    /// `cell_count`: each particle's cell key and rank, and the cell counts.
    #[kernel(cell_count)]
    pub struct CellCountArgs {
        pub p: SimParams,
        pub n: u32,
        pub pos: Ptr<[f32; 4]>,
        pub counts: PtrMut<u32>,
        pub key: PtrMut<u32>,
        pub rank: PtrMut<u32>,
    }

    /// `reorder_fluid`: every fluid field from its place to the sorted one.
    #[kernel(reorder_fluid)]
    pub struct ReorderFluidArgs {
        pub n: u32,
        pub key: Ptr<u32>,
        pub rank: Ptr<u32>,
        pub start: Ptr<u32>,
        pub pos: Ptr<[f32; 4]>,
        pub vel: Ptr<[f32; 4]>,
        pub acc: Ptr<[f32; 4]>,
        pub density: Ptr<f32>,
        pub pressure: Ptr<f32>,
        pub energy: Ptr<f32>,
        pub synthesis_velocity: Ptr<[f32; 4]>,
        pub pos_out: PtrMut<[f32; 4]>,
        pub vel_out: PtrMut<[f32; 4]>,
        pub acc_out: PtrMut<[f32; 4]>,
        pub density_out: PtrMut<f32>,
        pub pressure_out: PtrMut<f32>,
        pub energy_out: PtrMut<f32>,
        pub synthesis_velocity_out: PtrMut<[f32; 4]>,
    }

    /// `reorder_boundary`: every boundary field from its place to the sorted one.
    #[kernel(reorder_boundary)]
    pub struct ReorderBoundaryArgs {
        pub n: u32,
        pub key: Ptr<u32>,
        pub rank: Ptr<u32>,
        pub start: Ptr<u32>,
        pub pos: Ptr<[f32; 4]>,
        pub vel: Ptr<[f32; 4]>,
        pub psi: Ptr<f32>,
        pub body: Ptr<u32>,
        pub local: Ptr<[f32; 4]>,
        pub pos_out: PtrMut<[f32; 4]>,
        pub vel_out: PtrMut<[f32; 4]>,
        pub psi_out: PtrMut<f32>,
        pub body_out: PtrMut<u32>,
        pub local_out: PtrMut<[f32; 4]>,
    }

    // ---------------------------------------------------------------------------- scan.cu

    /// `exclusive_scan`: the prefix sum of `in` into `out`, which may be the same buffer.
    #[kernel(exclusive_scan)]
    pub struct ExclusiveScanArgs {
        pub n: u32,
        pub r#in: PtrAliased<u32>,
        pub out: PtrAliased<u32>,
        pub clear: u32,
        pub status: PtrMut<u64>,
        pub ticket: PtrMut<u32>,
        pub epoch: u32,
    }

    // ----------------------------------------------------------------------------- sph.cu

    /// `density_pressure`: density and Tait pressure of every fluid particle.
    #[kernel(density_pressure)]
    pub struct DensityPressureArgs {
        pub p: SimParams,
        pub n: u32,
        /// Threads per particle, `crate::backend::lanes::Lanes` (common.cuh `LaneGroup`).
        pub lanes: u32,
        pub pos: Ptr<[f32; 4]>,
        pub fluid_start: Ptr<u32>,
        pub b_pos: Ptr<[f32; 4]>,
        pub boundary_start: Ptr<u32>,
        pub b_psi: Ptr<f32>,
        pub density: PtrMut<f32>,
        pub pressure: PtrMut<f32>,
    }

    /// `continuity_density`: the density of every fluid particle advanced over `dt` by the
    /// continuity equation into `density_next`, and its Tait pressure.
    #[kernel(continuity_density)]
    pub struct ContinuityDensityArgs {
        pub p: SimParams,
        pub n: u32,
        /// Threads per particle, `crate::backend::lanes::Lanes` (common.cuh `LaneGroup`).
        pub lanes: u32,
        pub dt: f32,
        /// The step's length the device chose, in a batch of device-resident steps (read in
        /// place of `dt`); null otherwise.
        pub dt_device: Ptr<f32>,
        pub pos: Ptr<[f32; 4]>,
        pub vel: Ptr<[f32; 4]>,
        pub fluid_start: Ptr<u32>,
        pub b_pos: Ptr<[f32; 4]>,
        pub b_vel: Ptr<[f32; 4]>,
        pub boundary_start: Ptr<u32>,
        pub b_psi: Ptr<f32>,
        pub density: Ptr<f32>,
        pub density_next: PtrMut<f32>,
        pub pressure: PtrMut<f32>,
    }

    /// `boundary_pressure`: the wall pressure of every boundary particle, and its velocity in
    /// the laminar term with its wall condition (from `b_local`'s w) in w.
    #[kernel(boundary_pressure)]
    pub struct BoundaryPressureArgs {
        pub p: SimParams,
        pub n_boundary: u32,
        /// Threads per particle, `crate::backend::lanes::Lanes` (common.cuh `LaneGroup`).
        pub lanes: u32,
        pub b_pos: Ptr<[f32; 4]>,
        pub b_vel: Ptr<[f32; 4]>,
        pub b_local: Ptr<[f32; 4]>,
        pub pos: Ptr<[f32; 4]>,
        pub vel: Ptr<[f32; 4]>,
        pub fluid_start: Ptr<u32>,
        pub density: Ptr<f32>,
        pub pressure: Ptr<f32>,
        pub b_pressure: PtrMut<f32>,
        pub b_wall_velocity: PtrMut<[f32; 4]>,
    }

    /// `forces`: the acceleration of every fluid particle.
    #[kernel(forces)]
    pub struct ForcesArgs {
        pub p: SimParams,
        pub n: u32,
        /// Threads per particle, `crate::backend::lanes::Lanes` (common.cuh `LaneGroup`).
        pub lanes: u32,
        pub pos: Ptr<[f32; 4]>,
        pub vel: Ptr<[f32; 4]>,
        pub density: Ptr<f32>,
        pub pressure: Ptr<f32>,
        pub fluid_start: Ptr<u32>,
        pub b_pos: Ptr<[f32; 4]>,
        pub b_vel: Ptr<[f32; 4]>,
        pub b_psi: Ptr<f32>,
        pub b_pressure: Ptr<f32>,
        pub b_wall_velocity: Ptr<[f32; 4]>,
        pub boundary_start: Ptr<u32>,
        pub acc: PtrMut<[f32; 4]>,
    }

    /// `forces_energy`: the acceleration of every fluid particle, and its wavelet energy
    /// e_i of Eq. 4-6 from the same walk over the fluid neighbours.
    #[kernel(forces_energy)]
    pub struct ForcesEnergyArgs {
        pub forces: ForcesArgs,
        pub t: TurbulenceParams,
        pub energy: PtrMut<f32>,
    }

    // ----------------------------------------------------------------------- integrate.cu

    /// `kick_drift`: the leapfrog update of every fluid particle.
    #[kernel(kick_drift)]
    pub struct KickDriftArgs {
        pub n: u32,
        pub pos: PtrMut<[f32; 4]>,
        pub vel: PtrMut<[f32; 4]>,
        pub acc: Ptr<[f32; 4]>,
        pub synthesised: Ptr<[f32; 4]>,
        pub kick: f32,
        pub drift: f32,
        pub keep: f32,
        /// In a batch of device-resident steps, the step's length the device chose, from which
        /// the kick (0.5 dt) and the drift (dt where `drifts`, else 0) follow in place of
        /// `kick` and `drift` (`crate::backend::LeapfrogHalf::times`); null otherwise.
        pub dt_device: Ptr<f32>,
        pub drifts: u32,
        /// In a batch, the count the last fluid sort kept (its cell starts' entry past the
        /// last cell): the particles from it on stay where they are
        /// (`crate::backend::resident`); null otherwise.
        pub kept: Ptr<u32>,
    }

    /// `move_bodies`: the particles of bodies first + 1 ..= first + count at their poses.
    #[kernel(move_bodies)]
    pub struct MoveBodiesArgs {
        pub n_boundary: u32,
        pub b_pos: PtrMut<[f32; 4]>,
        pub b_vel: PtrMut<[f32; 4]>,
        pub b_body: Ptr<u32>,
        pub b_local: Ptr<[f32; 4]>,
        pub first: u32,
        pub count: u32,
        pub poses: BodyPoses,
    }

    // ------------------------------------------------------------------------ extremes.cu

    /// `extremes`: the fluid's fastest particle, largest acceleration and first non-finite
    /// particle.
    #[kernel(extremes)]
    pub struct ExtremesArgs {
        pub n: u32,
        /// In a batch of device-resident steps where the sorts remove, the count the last
        /// fluid sort kept, which the reduction covers in place of `n`; null otherwise.
        pub kept: Ptr<u32>,
        pub pos: Ptr<[f32; 4]>,
        pub vel: Ptr<[f32; 4]>,
        pub acc: Ptr<[f32; 4]>,
        pub total: PtrMut<ExtremesAccumulator>,
        pub result: PtrMut<ExtremesResult>,
    }

    /// `record_step`: ends a device-resident step after `extremes` (one thread): appends
    /// the step's record at `records[step]` and writes the next step's length, by `rule`,
    /// to `dt_device`, where the stages read it.
    #[kernel(record_step)]
    pub struct RecordStepArgs {
        pub rule: DtRule,
        pub n: u32,
        pub step: u32,
        /// The count the last fluid sort kept, as `ExtremesArgs::kept`; null: `n`.
        pub kept: Ptr<u32>,
        pub pos: Ptr<[f32; 4]>,
        pub result: Ptr<ExtremesResult>,
        pub dt_device: PtrMut<f32>,
        pub records: PtrMut<DeviceStep>,
    }

    // ---------------------------------------------------------------------- turbulence.cu

    /// `wavelet_energy`: e_i of Eq. 4-6 of every fluid particle.
    #[kernel(wavelet_energy)]
    pub struct WaveletEnergyArgs {
        pub p: SimParams,
        pub t: TurbulenceParams,
        pub n: u32,
        /// Threads per particle, `crate::backend::lanes::Lanes` (common.cuh `LaneGroup`).
        pub lanes: u32,
        pub pos: Ptr<[f32; 4]>,
        pub vel: Ptr<[f32; 4]>,
        pub fluid_start: Ptr<u32>,
        pub energy: PtrMut<f32>,
    }

    /// `turbulence_force`: the force of Eq. 8-9, or the synthesised velocity, of every fluid
    /// particle.
    #[kernel(turbulence_force)]
    pub struct TurbulenceForceArgs {
        pub p: SimParams,
        pub t: TurbulenceParams,
        pub n: u32,
        /// Threads per particle, `crate::backend::lanes::Lanes` (common.cuh `LaneGroup`).
        pub lanes: u32,
        pub dt: f32,
        /// The step's length the device chose, in a batch of device-resident steps (read in
        /// place of `dt`); null otherwise.
        pub dt_device: Ptr<f32>,
        pub tile: Ptr<f32>,
        pub pos: Ptr<[f32; 4]>,
        pub energy: Ptr<f32>,
        pub b_pos: Ptr<[f32; 4]>,
        pub boundary_start: Ptr<u32>,
        pub acc: PtrMut<[f32; 4]>,
        pub synthesised: PtrMut<[f32; 4]>,
    }

    // -------------------------------------------------------------------- subparticles.cu

    /// `advance_subparticles`: one step of every particle's sub-particles.
    #[kernel(advance_subparticles)]
    pub struct AdvanceSubparticlesArgs {
        pub sp: SubParticleParams,
        pub table: LevelTable,
        pub n: u32,
        /// The step's length the device chose, in a batch of device-resident steps (read in
        /// place of the table's dt column); null otherwise.
        pub dt_device: Ptr<f32>,
        pub energy: Ptr<f32>,
        pub direction: PtrMut<[f32; 4]>,
        pub axis: PtrMut<[f32; 4]>,
        pub turned: PtrMut<f32>,
        pub level_energy: PtrMut<f32>,
    }

    /// `reorder_subparticles`: every particle's rows to those of its sorted place, one thread
    /// per particle or, with `per_row`, one per row.
    #[kernel(reorder_subparticles)]
    pub struct ReorderSubparticlesArgs {
        pub n: u32,
        pub levels: u32,
        pub per_row: u32,
        pub key: Ptr<u32>,
        pub rank: Ptr<u32>,
        pub start: Ptr<u32>,
        pub direction: Ptr<[f32; 4]>,
        pub axis: Ptr<[f32; 4]>,
        pub turned: Ptr<f32>,
        pub level_energy: Ptr<f32>,
        pub direction_out: PtrMut<[f32; 4]>,
        pub axis_out: PtrMut<[f32; 4]>,
        pub turned_out: PtrMut<f32>,
        pub level_energy_out: PtrMut<f32>,
    }

    /// `subparticle_splats`: the splats of Eq. 13-14 of every fluid particle.
    #[kernel(subparticle_splats)]
    pub struct SubparticleSplatsArgs {
        pub t: SplatParams,
        pub n: u32,
        pub pos: Ptr<[f32; 4]>,
        pub direction: Ptr<[f32; 4]>,
        pub level_energy: Ptr<f32>,
        pub heads: PtrMut<SplatHead>,
        pub splats: PtrMut<[f32; 4]>,
    }

    // ---------------------------------------------------------------------------- mesh.cu

    /// `fluid_bounds`: the lowest and highest finite fluid position.
    #[kernel(fluid_bounds)]
    pub struct FluidBoundsArgs {
        pub n: u32,
        pub pos: Ptr<[f32; 4]>,
        pub bounds: PtrMut<u32>,
    }

    /// `surface_field`: phi of Eq. 12 at every node over the particles.
    #[kernel(surface_field)]
    pub struct SurfaceFieldArgs {
        pub p: SimParams,
        pub s: SurfaceParams,
        pub pos: Ptr<[f32; 4]>,
        pub start: Ptr<u32>,
        pub phi: PtrMut<f32>,
    }

    /// `splat_field`: phi of Eq. 12 at every node over the sub-particles' splats.
    #[kernel(splat_field)]
    pub struct SplatFieldArgs {
        pub p: SimParams,
        pub s: SurfaceParams,
        pub t: SplatParams,
        pub pos: Ptr<[f32; 4]>,
        pub start: Ptr<u32>,
        pub heads: Ptr<SplatHead>,
        pub splats: Ptr<[f32; 4]>,
        pub phi: PtrMut<f32>,
    }

    /// `classify`: every node's crossed edges and cell case, with their counts.
    #[kernel(classify)]
    pub struct ClassifyArgs {
        pub s: SurfaceParams,
        pub phi: Ptr<f32>,
        pub tables: Ptr<u32>,
        pub classes: PtrMut<u32>,
        pub vertex_counts: PtrMut<u32>,
        pub triangle_counts: PtrMut<u32>,
    }

    /// `emit_vertices`: the vertices of every node's crossed edges, 3 floats each.
    #[kernel(emit_vertices)]
    pub struct EmitVerticesArgs {
        pub s: SurfaceParams,
        pub phi: Ptr<f32>,
        pub classes: Ptr<u32>,
        pub vertex_offsets: Ptr<u32>,
        pub vertices: PtrMut<f32>,
        pub normals: PtrMut<f32>,
    }

    /// `emit_triangles`: the triangles of every cell, 3 indices each.
    #[kernel(emit_triangles)]
    pub struct EmitTrianglesArgs {
        pub s: SurfaceParams,
        pub tables: Ptr<u32>,
        pub classes: Ptr<u32>,
        pub vertex_offsets: Ptr<u32>,
        pub triangle_offsets: Ptr<u32>,
        pub triangles: PtrMut<u32>,
    }

    /// `mark_bricks`: the bricks each of `n` particles' splats reach (the sparse path).
    #[kernel(mark_bricks)]
    pub struct MarkBricksArgs {
        pub s: SurfaceParams,
        pub n: u32,
        pub pos: Ptr<[f32; 4]>,
        pub marks: PtrMut<u32>,
    }

    /// `compact_bricks`: every brick's slot among the marked ones, and their list and count.
    #[kernel(compact_bricks)]
    pub struct CompactBricksArgs {
        pub s: SurfaceParams,
        pub offsets: Ptr<u32>,
        pub slots: PtrMut<u32>,
        pub list: PtrMut<u32>,
    }

    /// `brick_field`: phi of Eq. 12 at the nodes of the marked bricks over the particles.
    #[kernel(brick_field)]
    pub struct BrickFieldArgs {
        pub p: SimParams,
        pub s: SurfaceParams,
        pub pos: Ptr<[f32; 4]>,
        pub start: Ptr<u32>,
        pub list: Ptr<u32>,
        pub phi: PtrMut<f32>,
    }

    /// `brick_splat_field`: phi of Eq. 12 at the nodes of the marked bricks over the
    /// sub-particles' splats.
    #[kernel(brick_splat_field)]
    pub struct BrickSplatFieldArgs {
        pub p: SimParams,
        pub s: SurfaceParams,
        pub t: SplatParams,
        pub pos: Ptr<[f32; 4]>,
        pub start: Ptr<u32>,
        pub heads: Ptr<SplatHead>,
        pub splats: Ptr<[f32; 4]>,
        pub list: Ptr<u32>,
        pub phi: PtrMut<f32>,
    }

    /// `tiled_field`: phi of Eq. 12 at the nodes of the marked bricks over the particles,
    /// gathered once per brick (`WAVESPH_SURFACE_BRICKS=tiled`).
    #[kernel(tiled_field)]
    pub struct TiledFieldArgs {
        pub p: SimParams,
        pub s: SurfaceParams,
        pub pos: Ptr<[f32; 4]>,
        pub start: Ptr<u32>,
        pub list: Ptr<u32>,
        pub phi: PtrMut<f32>,
    }

    /// `tiled_splat_field`: as `tiled_field`, over the sub-particles' splats.
    #[kernel(tiled_splat_field)]
    pub struct TiledSplatFieldArgs {
        pub p: SimParams,
        pub s: SurfaceParams,
        pub t: SplatParams,
        pub pos: Ptr<[f32; 4]>,
        pub start: Ptr<u32>,
        pub heads: Ptr<SplatHead>,
        pub splats: Ptr<[f32; 4]>,
        pub list: Ptr<u32>,
        pub phi: PtrMut<f32>,
    }

    /// `classify_bricks`: the classes of the marked bricks' nodes, their offsets within their
    /// brick and the bricks' vertex and triangle totals.
    #[kernel(classify_bricks)]
    pub struct ClassifyBricksArgs {
        pub s: SurfaceParams,
        pub phi: Ptr<f32>,
        pub tables: Ptr<u32>,
        pub slots: Ptr<u32>,
        pub list: Ptr<u32>,
        pub classes: PtrMut<u32>,
        pub node_offsets: PtrMut<u32>,
        pub vertex_totals: PtrMut<u32>,
        pub triangle_totals: PtrMut<u32>,
    }

    /// `emit_bricks`: the vertices and triangles of the marked bricks' nodes.
    #[kernel(emit_bricks)]
    pub struct EmitBricksArgs {
        pub s: SurfaceParams,
        pub phi: Ptr<f32>,
        pub tables: Ptr<u32>,
        pub slots: Ptr<u32>,
        pub list: Ptr<u32>,
        pub classes: Ptr<u32>,
        pub node_offsets: Ptr<u32>,
        pub vertex_offsets: Ptr<u32>,
        pub triangle_offsets: Ptr<u32>,
        pub vertices: PtrMut<f32>,
        pub normals: PtrMut<f32>,
        pub triangles: PtrMut<u32>,
    }
}
