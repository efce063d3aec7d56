//! The parity suite run against the CPU backend itself: the suite's own check (it must pass
//! trivially, and fails if the suite's matching is broken).

mod common;

common::parity::parity_suite!(Some(wavesph::backend::cpu::CpuBackend));
