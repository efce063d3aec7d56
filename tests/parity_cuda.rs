//! The parity suite run against the CUDA backend. Without a device (CI has the driver
//! library but no GPU) every test says it was skipped and passes.
#![cfg(feature = "cuda")]

mod common;

use common::parity;
use wavesph::backend::cuda::{CudaBackend, NoCudaDevice};
use wavesph::params::TurbulenceModel;
use wavesph::subparticles::Model;

/// The backend, or `None` (with a message) when there is no CUDA device; any other failure
/// to start it fails the test.
fn cuda() -> Option<CudaBackend> {
    match CudaBackend::new() {
        Ok(b) => Some(b),
        Err(e) => match e.downcast_ref::<NoCudaDevice>() {
            Some(NoCudaDevice(why)) => {
                println!("skipped: no CUDA device ({why})");
                None
            }
            None => panic!("the CUDA backend failed to start: {e:#}"),
        },
    }
}

#[test]
fn sort() {
    if let Some(b) = cuda() {
        parity::sort_matches_cpu(&b);
    }
}

#[test]
fn density() {
    if let Some(b) = cuda() {
        parity::density_matches_cpu(&b);
    }
}

#[test]
fn forces() {
    if let Some(b) = cuda() {
        parity::forces_match_cpu(&b);
    }
}

#[test]
fn continuity_density() {
    if let Some(b) = cuda() {
        parity::continuity_density_matches_cpu(&b);
    }
}

#[test]
fn wall_forces() {
    if let Some(b) = cuda() {
        parity::wall_forces_match_cpu(&b);
    }
}

#[test]
fn walls_run() {
    if let Some(b) = cuda() {
        parity::walls_run_matches_cpu(b);
    }
}

#[test]
fn kick_drift() {
    if let Some(b) = cuda() {
        parity::kick_drift_matches_cpu(&b);
    }
}

#[test]
fn run() {
    if let Some(b) = cuda() {
        parity::run_matches_cpu(b);
    }
}

#[test]
fn wavelet_energy() {
    if let Some(b) = cuda() {
        parity::wavelet_energy_matches_cpu(&b);
    }
}

#[test]
fn turbulence_force_paper() {
    if let Some(b) = cuda() {
        parity::turbulence_force_matches_cpu(&b, TurbulenceModel::Paper);
    }
}

#[test]
fn turbulence_force_synthesis() {
    if let Some(b) = cuda() {
        parity::turbulence_force_matches_cpu(&b, TurbulenceModel::Synthesis);
    }
}

#[test]
fn turbulent_run_paper() {
    if let Some(b) = cuda() {
        parity::turbulent_run_matches_cpu(b, TurbulenceModel::Paper);
    }
}

#[test]
fn turbulent_run_synthesis() {
    if let Some(b) = cuda() {
        parity::turbulent_run_matches_cpu(b, TurbulenceModel::Synthesis);
    }
}

#[test]
fn surface() {
    if let Some(b) = cuda() {
        parity::surface_matches_cpu(&b);
    }
}

#[test]
fn subparticle_surface() {
    if let Some(b) = cuda() {
        parity::subparticle_surface_matches_cpu(&b);
    }
}

#[test]
fn subparticles_paper() {
    if let Some(b) = cuda() {
        parity::subparticles_match_cpu(&b, Model::Paper);
    }
}

#[test]
fn subparticles_dissipative() {
    if let Some(b) = cuda() {
        parity::subparticles_match_cpu(&b, Model::Dissipative);
    }
}

#[test]
fn sub_particle_run() {
    if let Some(b) = cuda() {
        parity::sub_particle_run_matches_cpu(b);
    }
}
