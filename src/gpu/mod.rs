//! The structs and constants that cross to the GPU kernels, each defined once in Rust.
//!
//! `structs.rs` defines what both GPU backends share ([`SimParams`], [`TurbulenceParams`],
//! [`SubParticleParams`], [`SplatParams`], [`SplatHead`], [`SurfaceParams`], [`MAX_LEVELS`]),
//! and the uniforms only the wgpu backend's shaders read ([`Leapfrog`], [`ParticleSet`],
//! [`StepLength`]);
//! `src/backend/cuda/args.rs` the CUDA backend's own: one argument struct per kernel and the
//! structs only its kernels read. build.rs `include!`s both files with [`declare`], the
//! generator, and writes into the build's output folder:
//!
//! - `gpu_structs.cuh` and `kernel_args.cuh`, which `kernels-cuda/common.cuh` includes: every
//!   struct with a `static_assert` of each member's offset and of its size and alignment
//!   against Rust's, and per kernel its declaration and the statement that unpacks its
//!   argument struct into locals (build.rs also checks that each kernel of the PTX takes
//!   exactly its argument struct);
//! - `gpu_structs.wgsl`, [`WGSL`], which the wgpu backend puts in front of every stage family,
//!   and whose layout `tests/wgsl.rs` checks member by member against Rust's with naga.
//!
//! Adding a member is one edit: the member in its struct here, with `pad` grown or shrunk to
//! keep the size a multiple of 16 bytes; the kernels that read it then name it.

pub mod declare;
pub(crate) mod structs;

pub use structs::*;

/// The WGSL declarations of the structs and constants of `structs.rs`, written by build.rs.
pub const WGSL: &str = include_str!(concat!(env!("OUT_DIR"), "/gpu_structs.wgsl"));
