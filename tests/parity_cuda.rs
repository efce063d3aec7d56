//! The parity suite run against the CUDA backend. Without a device (CI has the driver
//! library but no GPU) every test says it was skipped and passes.
#![cfg(feature = "cuda")]

mod common;

use wavesph::backend::cuda::{CudaBackend, NoCudaDevice};

common::parity::parity_suite!(cuda());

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
