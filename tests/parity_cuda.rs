//! The parity suite run against the CUDA backend, and its neighbour sums in 2, 4, 8 and 32
//! lanes per particle (`lanes_*`). Without a device (CI has the driver
//! library but no GPU) every test says it was skipped and passes.
#![cfg(feature = "cuda")]

mod common;

use wavesph::backend::cuda::{CudaBackend, NoCudaDevice};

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
