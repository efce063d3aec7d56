//! Test code shared by the integration tests. Each `tests/parity_*.rs` instantiates the suite
//! for its backend, the command-line tests run the binary, and the scenes come from files;
//! each uses what its own tests need, so parts of this go unused in some of them.
#[allow(dead_code)]
pub mod cli;
#[allow(dead_code)]
pub mod dam_break;
#[allow(dead_code)]
pub mod mesh_sets;
#[allow(dead_code, unused_imports, unused_macros)]
pub mod parity;
#[allow(dead_code)]
pub mod resident;
#[allow(dead_code)]
pub mod scenes;
