//! The parity suite run against the CPU backend itself: the suite's own check (it must pass
//! trivially, and fails if the suite's matching is broken).

mod common;

use common::parity;
use wavesph::backend::cpu::CpuBackend;
use wavesph::params::TurbulenceModel;
use wavesph::subparticles::Model;

#[test]
fn sort() {
    parity::sort_matches_cpu(&CpuBackend);
}

#[test]
fn density() {
    parity::density_matches_cpu(&CpuBackend);
}

#[test]
fn forces() {
    parity::forces_match_cpu(&CpuBackend);
}

#[test]
fn continuity_density() {
    parity::continuity_density_matches_cpu(&CpuBackend);
}

#[test]
fn wall_forces() {
    parity::wall_forces_match_cpu(&CpuBackend);
}

#[test]
fn walls_run() {
    parity::walls_run_matches_cpu(CpuBackend);
}

#[test]
fn kick_drift() {
    parity::kick_drift_matches_cpu(&CpuBackend);
}

#[test]
fn run() {
    parity::run_matches_cpu(CpuBackend);
}

#[test]
fn wavelet_energy() {
    parity::wavelet_energy_matches_cpu(&CpuBackend);
}

#[test]
fn turbulence_force_paper() {
    parity::turbulence_force_matches_cpu(&CpuBackend, TurbulenceModel::Paper);
}

#[test]
fn turbulence_force_synthesis() {
    parity::turbulence_force_matches_cpu(&CpuBackend, TurbulenceModel::Synthesis);
}

#[test]
fn turbulent_run_paper() {
    parity::turbulent_run_matches_cpu(CpuBackend, TurbulenceModel::Paper);
}

#[test]
fn turbulent_run_synthesis() {
    parity::turbulent_run_matches_cpu(CpuBackend, TurbulenceModel::Synthesis);
}

#[test]
fn surface() {
    parity::surface_matches_cpu(&CpuBackend);
}

#[test]
fn subparticle_surface() {
    parity::subparticle_surface_matches_cpu(&CpuBackend);
}

#[test]
fn subparticles_paper() {
    parity::subparticles_match_cpu(&CpuBackend, Model::Paper);
}

#[test]
fn subparticles_dissipative() {
    parity::subparticles_match_cpu(&CpuBackend, Model::Dissipative);
}

#[test]
fn sub_particle_run() {
    parity::sub_particle_run_matches_cpu(CpuBackend);
}
