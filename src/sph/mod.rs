//! The scalar math of SPH, shared by the CPU backend and the GPU kernels' reference tests.

pub mod batch;
pub mod continuity;
pub mod eos;
pub mod forces;
pub mod grid;
pub mod kernel;
pub mod search;
