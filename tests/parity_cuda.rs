//! The parity suite run against the CUDA backend, and its neighbour sums in 2, 4, 8 and 32
//! lanes per particle (`lanes_*`). Without a device (CI has the driver
//! library but no GPU) every test says it was skipped and passes.
#![cfg(feature = "cuda")]

mod common;

use common::parity;
use wavesph::backend::cuda::{CudaBackend, NoCudaDevice};
use wavesph::backend::lanes::{LaneChoice, Lanes};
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

/// The forces with the wavelet energy in their walk (`WAVESPH_FUSED_ENERGY=1`) against the
/// forces and the energy apart and against the CPU, in one lane per particle and in the lanes
/// chosen by particle count.
#[test]
fn fused_energy() {
    parity::fused_energy_matches(
        |switches| cuda(CudaBackend::with_switches(switches)),
        LaneChoice::Fixed(Lanes::ONE),
    );
}

#[test]
fn fused_energy_auto_lanes() {
    parity::fused_energy_matches(
        |switches| cuda(CudaBackend::with_switches(switches)),
        LaneChoice::Auto,
    );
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

/// Device-resident steps (tests/common/resident.rs): 8 steps per read-back against one on the
/// dam break and the jet within the run tolerance, with the same removals.
#[test]
fn resident_batches_agree_with_single_steps() {
    common::resident::batches_agree_with_single_steps(|| cuda(CudaBackend::new()));
}

#[test]
fn resident_batches_remove_what_single_steps_remove() {
    common::resident::batches_remove_what_single_steps_remove(|| cuda(CudaBackend::new()));
}

/// `record_step`'s dt (kernels-cuda/extremes.cu `next_dt`) equals [`wavesph::timestep::DtRule::next_dt`]
/// to the bit: the same operations in the same order, IEEE division and square root (no
/// fast-math).
#[test]
fn resident_dt_is_the_rust_rule_to_the_bit() {
    if let Some(b) = cuda(CudaBackend::new()) {
        common::resident::the_device_chooses_the_dt_of_the_rust_rule(b, 0);
    }
}

/// A blow-up inside a batch names the step, particle and position of single steps.
#[test]
fn resident_blow_up_names_the_error_of_single_steps() {
    common::resident::a_blow_up_in_a_batch_names_the_error_of_single_steps(|| {
        cuda(CudaBackend::new())
    });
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
