//! Test code shared by the integration tests. Each `tests/parity_*.rs` instantiates the stages
//! its backend runs (the GPU backends do not run the turbulence stages yet), so parts of the
//! suite go unused in some of them.
#[allow(dead_code)]
pub mod parity;
