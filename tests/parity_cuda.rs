//! The parity suite run against the CUDA backend, its neighbour sums in 2, 4, 8 and 32
//! lanes per particle (`lanes_*`) and its GPU switches' paths. Without a device (CI has the driver
//! library but no GPU) every test says it was skipped and passes.
#![cfg(feature = "cuda")]

mod common;

use common::cli::DAM;
use common::parity::{self, RUN_TOL};
use common::resident::{advanced, jet, parsed};
use wavesph::backend::cuda::{CudaBackend, CudaState, GraphCounts, NoCudaDevice};
use wavesph::backend::switches::GpuSwitches;
use wavesph::backend::{Backend, LeapfrogHalf, StepDt};
use wavesph::mesh::{Mesh, SurfaceSpec, DEFAULT_CELL, DEFAULT_ISO};
use wavesph::subparticles::surface::default_cell;
use wavesph::subparticles::SubParticles;
use wavesph::timestep::DtRule;

common::parity::parity_suite!(cuda(CudaBackend::new()));
common::parity::lanes_suite!(|lanes| cuda(CudaBackend::with_lanes(lanes)));
common::parity::switches_suite!(|switches| cuda(CudaBackend::with_switches(switches)));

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
        common::resident::the_device_chooses_the_dt_of_the_rust_rule(&b, 0);
    }
}

/// A blow-up inside a batch names the step, particle and position of single steps.
#[test]
fn resident_blow_up_names_the_error_of_single_steps() {
    common::resident::a_blow_up_in_a_batch_names_the_error_of_single_steps(|| {
        cuda(CudaBackend::new())
    });
}

/// The backend capturing its batches as CUDA graphs (`WAVESPH_CUDA_GRAPH=1`).
fn graphed() -> Option<CudaBackend> {
    cuda(CudaBackend::with_switches(GpuSwitches {
        cuda_graph: true,
        ..GpuSwitches::default()
    }))
}

/// Batches of 8 steps launched as graphs against the same batches launched one kernel at a
/// time, 80 steps of the dam break, of the jet (which removes particles inside batches) and of
/// the dam break with wavelet turbulence and sub-particles (every stage of a step):
/// the same steps in batches, removals and time (within 1e-5 of itself), the kinetic energy
/// within the run tolerance (the sorts' atomic ranks order the sums differently in every run,
/// graph or not). Each shape of batch (8 steps, and a shorter last one) is instantiated once
/// and every later batch of it updates that graph, though the jet's removals change the
/// launches' grids between batches.
#[test]
fn graph_batches_agree_with_batches_of_single_launches() {
    let turbulent = format!(
        "{DAM}\n[turbulence]\namplitude = 0.2\n\n[subparticles]\nlevels = 2\ne_cri = 1e-3\n"
    );
    for scene in [parsed(DAM), jet(), parsed(&turbulent)] {
        let (Some(a), Some(b)) = (cuda(CudaBackend::new()), graphed()) else {
            return;
        };
        let (plain, graph) = (advanced(a, scene.clone(), 8, 80), advanced(b, scene, 8, 80));
        assert!(plain.backend().graph_counts().is_none());
        assert_eq!(plain.batched_steps(), graph.batched_steps());
        assert_eq!(plain.steps(), graph.steps());
        assert_eq!(plain.removed(), graph.removed(), "removed particles");
        assert_eq!(plain.params().n_fluid, graph.params().n_fluid);
        assert!((plain.time() - graph.time()).abs() <= 1e-5 * plain.time());
        let m = plain.params().mass;
        let (kp, kg) = (
            plain.fluid().unwrap().kinetic_energy(m),
            graph.fluid().unwrap().kinetic_energy(m),
        );
        let c = graph.backend().graph_counts().unwrap();
        println!("kinetic energy {kp} (launches) vs {kg} (graphs), {c:?}");
        assert!((kp - kg).abs() <= RUN_TOL * kp, "{kp} vs {kg}");
        let batched = graph.batched_steps();
        assert_eq!(c.launched, batched.div_ceil(8), "{c:?}");
        let shapes = 1 + u64::from(batched % 8 != 0);
        assert_eq!(c.instantiated, shapes, "a graph per shape of batch: {c:?}");
        assert_eq!(c.updated, c.launched - shapes, "{c:?}");
    }
}

/// The dt rule's five one-step batches as graphs: the device's dt to the bit, the first batch's
/// graph instantiated and updated by the four after it.
#[test]
fn graph_batches_update_the_graph_of_the_batch_before() {
    if let Some(b) = graphed() {
        common::resident::the_device_chooses_the_dt_of_the_rust_rule(&b, 0);
        let expected = GraphCounts {
            launched: 5,
            instantiated: 1,
            updated: 4,
        };
        assert_eq!(b.graph_counts(), Some(expected));
    }
}

/// A blow-up inside a batch launched as a graph names the step, particle and position of
/// single steps.
#[test]
fn graph_blow_up_names_the_error_of_single_steps() {
    common::resident::a_blow_up_in_a_batch_names_the_error_of_single_steps(graphed);
}

/// A stage that fails inside a captured batch (a second record of a one-step batch) abandons
/// it: the error says so, none of the batch ran and the state, sub-particle rows included, is
/// the one before it, though the batch's sort and continuity density swapped buffers on the
/// host; the stream runs again, and the next batch is launched as a graph.
#[test]
fn a_failure_inside_a_captured_batch_puts_the_state_back() {
    let Some(b) = graphed() else {
        return;
    };
    let mut state = parity::flowing(40);
    state.fluid.subparticles = SubParticles::new(2, state.fluid.len(), 3, 0);
    let mut p = state.params;
    p.continuity = 1;
    let mut s = b
        .create(&p, &state.fluid, &state.boundary, state.capacity)
        .unwrap();
    let before = b.download_fluid(&s).unwrap();
    let rule = DtRule::new(&p, 0.4, 1e-3);
    let step = |s: &mut CudaState| {
        b.kick_drift(s, &p, StepDt::Device, LeapfrogHalf::KickDrift, 1.0)
            .unwrap();
        b.sort_fluid(s, &p).unwrap();
        b.density(s, &p, StepDt::Device).unwrap();
        b.forces(s, &p, None).unwrap();
        b.kick_drift(s, &p, StepDt::Device, LeapfrogHalf::Kick, 1.0)
            .unwrap();
        b.reduce_on_device(s, &p).unwrap();
    };
    b.begin_batch(&mut s, &p, &rule, 1e-5, 1).unwrap();
    step(&mut s);
    let e = b.reduce_on_device(&mut s, &p).unwrap_err();
    assert!(format!("{e:#}").contains("abandoned"), "{e:#}");
    b.sync().unwrap();
    assert_eq!(b.download_fluid(&s).unwrap(), before);
    assert_eq!(b.graph_counts().unwrap().launched, 0);
    b.begin_batch(&mut s, &p, &rule, 1e-5, 1).unwrap();
    step(&mut s);
    let records = b.end_batch(&mut s, &p).unwrap();
    assert_eq!(records.len(), 1);
    assert_eq!(records[0].dt, 1e-5);
    assert!(records[0].extremes.max_speed > 0.0);
    assert_ne!(b.download_fluid(&s).unwrap().position, before.position);
    assert_eq!(b.graph_counts().unwrap().launched, 1);
}

/// Meshes downloaded through page-locked memory (`WAVESPH_CUDA_PINNED_MESH=1`) are those
/// downloaded into new pageable memory, to the bit: on one state, the plain surface of the
/// block and ball, its sub-particle surface (more vertices and triangles, so that the
/// page-locked buffers grow), the plain one again from the grown buffers, and a surface above
/// every phi, which has no vertex.
#[test]
fn pinned_meshes_are_the_pageable_ones() {
    let Some(pageable) = cuda(CudaBackend::with_switches(GpuSwitches::default())) else {
        return;
    };
    let (state, sub, dp) = parity::block_and_ball_split();
    let spec = SurfaceSpec::for_run(&state.params, DEFAULT_CELL * dp, DEFAULT_ISO);
    let fine = SurfaceSpec::for_run(
        &state.params,
        default_cell(parity::SURFACE_LEVELS) * dp,
        DEFAULT_ISO,
    );
    let none = SurfaceSpec { iso: 1e9, ..spec };
    let s = pageable
        .create(&state.params, &state.fluid, &state.boundary, state.capacity)
        .unwrap();
    let meshes = |b: &CudaBackend| -> Vec<Mesh> {
        vec![
            b.fluid_surface(&s, &state.params, &spec).unwrap(),
            b.subparticle_surface(&s, &state.params, &fine, &sub)
                .unwrap(),
            b.fluid_surface(&s, &state.params, &spec).unwrap(),
            b.fluid_surface(&s, &state.params, &none).unwrap(),
        ]
    };
    let before = meshes(&pageable);
    let pinned = pageable.with_pinned_mesh(true);
    assert!(before[1].triangles.len() > before[0].triangles.len());
    assert_eq!(before[3], Mesh::default());
    for (i, (a, b)) in before.iter().zip(meshes(&pinned)).enumerate() {
        println!("surface {i}: {} triangles", a.triangles.len());
        assert!(*a == b, "surface {i}");
    }
}
