//! The parity suite run against the CPU backend itself: the suite's own check (it must pass
//! trivially, and fails if the suite's matching is broken).

mod common;

common::parity::parity_suite!(Some(wavesph::backend::cpu::CpuBackend));

/// The CPU's forces with the wavelet energy in their walk, which every run with turbulence
/// takes, leave the bits of the two walks apart.
#[test]
fn fused_energy() {
    common::parity::fused_energy_is_the_same_bits_on_the_cpu();
}
