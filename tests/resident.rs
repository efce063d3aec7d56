//! Device-resident steps (`WAVESPH_STEPS_PER_READBACK`, [`Simulation::advance`]): batches of
//! K steps between two read-backs give the state, the output and the errors of one step at a
//! time. On the CPU backend, whose "device" is the host, bit for bit; scenes that need the
//! host between steps (moving bodies, an inflow still running) take them one at a time.

mod common;

use common::cli::{assert_ok, stderr, DAM};
use common::resident::{advanced, exploding_dam, parsed};
use std::path::Path;
use wavesph::backend::cpu::CpuBackend;
use wavesph::backend::Backend;
use wavesph::io::checkpoint::{self, Saved};
use wavesph::sim::Simulation;

/// The bytes of `sim`'s checkpoint file.
fn checkpoint_bytes<B: Backend>(sim: &Simulation<B>) -> Vec<u8> {
    let saved = Saved {
        frame: 0,
        sim: sim.checkpoint().unwrap(),
    };
    checkpoint::to_bytes(&saved).unwrap()
}

/// The files of folder `dir` under `out`, by name, with their bytes.
fn files(out: &Path, dir: &str) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(out.join(dir))
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// `wavesph run` of the small dam break to a time that is no multiple of a batch, a frame
/// every 7 steps (so that batches end at frames too): with 8 steps per read-back the frames and
/// checkpoints are those of one step at a time, byte for byte.
#[test]
fn a_cpu_run_in_batches_writes_the_files_of_a_run_step_by_step() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scene.toml"), DAM).unwrap();
    let run = |k: &str, out: &str| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_wavesph"))
            .args([
                "run",
                "scene.toml",
                "--backend",
                "cpu",
                "--time",
                "0.0123",
                "--every",
                "7",
                "--checkpoint-every",
                "2",
                "--out",
                out,
            ])
            .env("WAVESPH_STEPS_PER_READBACK", k)
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert_ok(&o);
        dir.path().join(out)
    };
    let (one, eight) = (run("1", "one"), run("8", "eight"));
    let frames = files(&one, "particles");
    assert!(frames.len() >= 4, "{} frames", frames.len());
    assert_eq!(frames, files(&eight, "particles"), "frames");
    assert_eq!(
        files(&one, "checkpoints"),
        files(&eight, "checkpoints"),
        "checkpoints"
    );
}

/// In the library: the same state after 53 steps, which the batches of 8 took all but the
/// first of (its dt came from the setup), and the same time-bounded stop.
#[test]
fn cpu_batches_give_the_state_of_single_steps_and_stop_at_the_same_time() {
    let scene = parsed(DAM);
    let one = advanced(CpuBackend, scene.clone(), 1, 53);
    let eight = advanced(CpuBackend, scene.clone(), 8, 53);
    assert_eq!(one.batched_steps(), 0);
    assert!(
        eight.batched_steps() >= 48,
        "{} steps batched",
        eight.batched_steps()
    );
    assert_eq!(checkpoint_bytes(&one), checkpoint_bytes(&eight));
    let until = |k| {
        let mut sim = Simulation::new(CpuBackend, scene.clone()).unwrap();
        sim.set_steps_per_readback(k).unwrap();
        sim.advance_until(1000, 0.0107).unwrap();
        sim
    };
    let (one, eight) = (until(1), until(8));
    assert!(one.time() >= 0.0107 && one.steps() < 1000);
    assert!(eight.batched_steps() > 0);
    assert_eq!((one.steps(), one.time()), (eight.steps(), eight.time()));
    assert_eq!(checkpoint_bytes(&one), checkpoint_bytes(&eight));
}

/// A moving body needs its pose from the host every step, and an inflow that still emits
/// needs the host to place its particles: such scenes are stepped one at a time (the same
/// state, no step in a batch), and an inflow that stopped at the run's capacity lets the
/// batches begin.
#[test]
fn bodies_and_running_inflows_keep_single_steps() {
    let ball = parsed(include_str!("scenes/dam-break-with-ball.toml"));
    let (one, eight) = (
        advanced(CpuBackend, ball.clone(), 1, 20),
        advanced(CpuBackend, ball, 8, 20),
    );
    assert_eq!(eight.batched_steps(), 0, "a moving body");
    assert_eq!(checkpoint_bytes(&one), checkpoint_bytes(&eight));
    let inflow = DAM.replace(
        "[[boundary]]",
        "[solver]\nmax_particles = 1400\n\n[[emitter]]\ncenter = [0.3, 0.2, 0.03]\nvelocity = [0.0, -2.0, 0.0]\nsize = [0.06, 0.06]\nmax_count = 10000\n\n[[boundary]]",
    );
    let inflow = parsed(&inflow);
    let mut sim = Simulation::new(CpuBackend, inflow.clone()).unwrap();
    sim.set_steps_per_readback(8).unwrap();
    let mut single = Simulation::new(CpuBackend, inflow).unwrap();
    let mut filled = None;
    for _ in 0..40 {
        let before = sim.batched_steps();
        sim.advance(8).unwrap();
        single.advance(8).unwrap();
        if !sim.checkpoint().unwrap().emitters[0].full {
            assert_eq!(sim.batched_steps(), before, "the inflow runs: no batch");
        } else {
            filled.get_or_insert(sim.steps());
        }
    }
    let filled = filled.expect("the inflow stops at the capacity of 1400 particles");
    assert!(sim.batched_steps() > 0, "batches after step {filled}");
    assert_eq!(checkpoint_bytes(&single), checkpoint_bytes(&sim));
}

/// The dam break of tests/cli.rs that explodes (a speed of sound of 1 cm/s): the error names
/// the same step, particle and position with 8 steps per read-back as with one, though the
/// batch ran on past it.
#[test]
fn a_blow_up_in_a_batch_names_the_step_particle_and_position_of_single_steps() {
    let failed = |k| {
        let mut sim = Simulation::new(CpuBackend, exploding_dam()).unwrap();
        sim.set_steps_per_readback(k).unwrap();
        let e = sim.advance(500).expect_err("the run explodes");
        (e.to_string(), sim.batched_steps())
    };
    let ((one, _), (eight, batched)) = (failed(1), failed(8));
    assert!(
        one.contains("exploded") && one.contains("fluid particle"),
        "{one}"
    );
    assert!(batched > 0, "the failing step was one of a batch");
    assert_eq!(one, eight);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scene.toml"), DAM).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_wavesph"))
        .args(["run", "scene.toml", "--backend", "cpu", "--steps", "2"])
        .env("WAVESPH_STEPS_PER_READBACK", "0")
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("error: WAVESPH_STEPS_PER_READBACK=0"),
        "{}",
        stderr(&o)
    );
}

/// The wgpu backend on lavapipe (or whatever adapter wgpu finds); without one each test says
/// so and passes. The checks are those of every GPU backend (tests/common/resident.rs).
#[cfg(feature = "wgpu")]
mod on_wgpu {
    use crate::common::resident;
    use wavesph::backend::wgpu::{NoAdapter, WgpuBackend};

    fn wgpu() -> Option<WgpuBackend> {
        match WgpuBackend::new() {
            Ok(b) => Some(b),
            Err(e) => match e.downcast_ref::<NoAdapter>() {
                Some(none) => {
                    println!("skipped: no wgpu adapter ({})", none.reason);
                    None
                }
                None => panic!("the wgpu backend did not start: {e:#}"),
            },
        }
    }

    #[test]
    fn wgpu_batches_agree_with_single_steps() {
        resident::batches_agree_with_single_steps(wgpu);
    }

    #[test]
    fn wgpu_batches_remove_what_single_steps_remove() {
        resident::batches_remove_what_single_steps_remove(wgpu);
    }

    /// Equal to the bit on lavapipe (LLVM's IEEE division and square root); WGSL promises
    /// less, so elsewhere within 2 ulps.
    #[test]
    fn the_device_chooses_the_dt_of_the_rust_rule() {
        if let Some(b) = wgpu() {
            resident::the_device_chooses_the_dt_of_the_rust_rule(&b, 2);
        }
    }

    #[test]
    fn a_wgpu_blow_up_in_a_batch_names_the_step_particle_and_position_of_single_steps() {
        resident::a_blow_up_in_a_batch_names_the_error_of_single_steps(wgpu);
    }
}
