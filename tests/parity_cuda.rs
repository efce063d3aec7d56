//! The parity suite run against the CUDA backend, and its neighbour sums in 2, 4, 8 and 32
//! lanes per particle (`lanes_*`). Without a device (CI has the driver
//! library but no GPU) every test says it was skipped and passes.
#![cfg(feature = "cuda")]

mod common;

use common::parity;
use wavesph::backend::cuda::{CudaBackend, NoCudaDevice};
use wavesph::backend::surface_path::SurfacePath;

common::parity::parity_suite!(cuda(CudaBackend::new()));
common::parity::lanes_suite!(|lanes| cuda(CudaBackend::with_lanes(lanes)));

/// The sort's per-row move of the sub-particles ([`wavesph::backend::switches`]) against the
/// per-particle one, to the bit.
#[test]
fn subparticle_rows() {
    common::parity::subparticle_rows_sort_as_particles(|switches| {
        cuda(CudaBackend::with_switches(switches))
    });
}

/// The backend, or `None` (with a message) when there is no CUDA device; any other failure
/// to start it fails the test.
fn cuda(opened: anyhow::Result<CudaBackend>) -> Option<CudaBackend> {
    match opened {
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

/// The backend extracting its surfaces on `path`.
fn on_path(path: SurfacePath) -> Option<CudaBackend> {
    cuda(CudaBackend::new()).map(|b| b.with_surface_path(path))
}

/// The sparse surface path (bricks) against the dense path and the CPU, plain and of
/// sub-particles, with walls and without.
#[test]
fn surface_bricks() {
    parity::surface_bricks_match(on_path);
}

/// No fluid, and a lone particle below the level, have no surface on either path.
#[test]
fn empty_surfaces() {
    parity::empty_surfaces_match(on_path);
}
