//! Test code shared by the integration tests. Each `tests/parity_*.rs` instantiates the suite
//! for its backend and uses what its own tests need, so parts of the suite go unused in some
//! of them.
#[allow(dead_code)]
pub mod parity;
