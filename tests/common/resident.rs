//! The checks of device-resident steps ([`Simulation::advance`] at K steps per read-back)
//! that every GPU backend passes: tests/resident.rs runs them on wgpu, tests/parity_cuda.rs
//! on CUDA. `open` gives a fresh backend, or `None` (having said why) where there is none, and
//! the check then passes.

use super::cli::DAM;
use super::parity::{self, Step, RUN_TOL};
use wavesph::backend::Backend;
use wavesph::scene::Scene;
use wavesph::sim::Simulation;
use wavesph::timestep::DtRule;

/// The scene of `text`, parsed and validated.
pub fn parsed(text: &str) -> Scene {
    let scene = Scene::parse(text, "scene.toml").unwrap();
    scene.validate("scene.toml").unwrap();
    scene
}

/// `scene` on `backend` after `steps` steps ([`Simulation::advance`]) at `k` steps per
/// read-back.
pub fn advanced<B: Backend>(backend: B, scene: Scene, k: u64, steps: u64) -> Simulation<B> {
    let mut sim = Simulation::new(backend, scene).unwrap();
    sim.set_steps_per_readback(k).unwrap();
    sim.advance(steps).unwrap();
    sim
}

/// The jet of tests/scenes/open-top-jet.toml: its top layers leave the domain in the first
/// tens of steps, inside batches, as ghosts until the batch ends.
pub fn jet() -> Scene {
    parsed(include_str!("../scenes/open-top-jet.toml"))
}

/// The dam break of tests/cli.rs that explodes (a speed of sound of 1 cm/s).
pub fn exploding_dam() -> Scene {
    parsed(
        &DAM.replace("max = [0.15, 0.15, 0.06]", "max = [0.1, 0.29, 0.06]")
            .replace(
                "[[boundary]]",
                "[solver]\nsound_speed = 0.01\nmax_speed = 0.5\n\n[[boundary]]",
            ),
    )
}

/// 8 steps per read-back against one, 80 steps of the dam break and of the jet: the same
/// steps and removals, the kinetic energy within the parity suite's run tolerance
/// ([`RUN_TOL`]) and the time within 1e-5 of itself. Not bit for bit: the sort's ranks within
/// a cell come from atomics, so two runs of the same K differ already in the order of the
/// sums.
pub fn batches_agree_with_single_steps<B: Backend>(open: impl Fn() -> Option<B>) {
    for scene in [parsed(DAM), jet()] {
        let (Some(a), Some(b)) = (open(), open()) else {
            return;
        };
        let (one, eight) = (advanced(a, scene.clone(), 1, 80), advanced(b, scene, 8, 80));
        assert!(
            eight.batched_steps() >= 48,
            "{} batched",
            eight.batched_steps()
        );
        assert_eq!(one.steps(), eight.steps());
        assert_eq!(one.removed(), eight.removed(), "removed particles");
        assert_eq!(one.params().n_fluid, eight.params().n_fluid);
        assert!((one.time() - eight.time()).abs() <= 1e-5 * one.time());
        let m = one.params().mass;
        let (k1, k8) = (
            one.fluid().unwrap().kinetic_energy(m),
            eight.fluid().unwrap().kinetic_energy(m),
        );
        println!(
            "kinetic energy {k1} (K = 1) vs {k8} (K = 8), {} removed",
            one.removed()
        );
        assert!((k1 - k8).abs() <= RUN_TOL * k1, "{k1} vs {k8}");
    }
}

/// The jet's removals: the batches remove the particles that single steps remove.
pub fn batches_remove_what_single_steps_remove<B: Backend>(open: impl Fn() -> Option<B>) {
    let (Some(a), Some(b)) = (open(), open()) else {
        return;
    };
    let (one, eight) = (advanced(a, jet(), 1, 80), advanced(b, jet(), 8, 80));
    assert!(one.removed() > 0, "the jet leaves the domain");
    assert_eq!(one.removed(), eight.removed());
}

/// The record kernel's dt (the backend's `next_dt`) against [`DtRule::next_dt`] of the
/// extremes it recorded, in a flowing state, under rules in which each term binds in turn:
/// within `max_ulps` of it (0: to the bit). Five batches of one step each.
pub fn the_device_chooses_the_dt_of_the_rust_rule<B: Backend>(b: &B, max_ulps: i64) {
    let state = parity::flowing(40);
    let p = &state.params;
    let mut s = parity::state_after(b, &state, &[Step::Density, Step::Forces]);
    let base = DtRule::new(p, 0.4, 1e-3);
    let rules = [
        base,
        DtRule {
            max_dt: 1e-6,
            ..base
        },
        DtRule {
            viscous: 2e-6,
            ..base
        },
        DtRule {
            cfl_h: 1e-6,
            ..base
        },
        DtRule {
            cfl_h: 1.0,
            sound_speed: 1e-3,
            h: 1e-9,
            ..base
        },
    ];
    let mut binding = std::collections::BTreeSet::new();
    for rule in rules {
        b.begin_batch(&mut s, p, &rule, 1e-4, 1).unwrap();
        b.reduce_on_device(&mut s, p).unwrap();
        let [r] = b.end_batch(&mut s, p).unwrap()[..] else {
            panic!("one record");
        };
        let e = r.extremes;
        assert!(e.max_speed > 0.0 && e.max_acceleration > 0.0);
        let host = rule.next_dt(e.max_speed, e.max_acceleration);
        let ulps = (host.to_bits() as i64 - r.next_dt.to_bits() as i64).abs();
        println!(
            "dt {host:e} (rust) vs {:e} ({}), {ulps} ulps",
            r.next_dt,
            b.name()
        );
        assert!(ulps <= max_ulps, "{host:e} vs {:e}", r.next_dt);
        assert_eq!(r.dt, 1e-4, "the batch's first dt");
        binding.insert(host.to_bits());
    }
    assert_eq!(binding.len(), rules.len(), "each rule binds another term");
}

/// The exploding dam break ([`exploding_dam`]): the error names the same step, particle and
/// position with 8 steps per read-back as with one, though the batch ran on past it.
pub fn a_blow_up_in_a_batch_names_the_error_of_single_steps<B: Backend>(
    open: impl Fn() -> Option<B>,
) {
    let failed = |b: B, k| {
        let mut sim = Simulation::new(b, exploding_dam()).unwrap();
        sim.set_steps_per_readback(k).unwrap();
        let e = sim.advance(500).expect_err("the run explodes");
        (e.to_string(), sim.batched_steps())
    };
    let (Some(a), Some(b)) = (open(), open()) else {
        return;
    };
    let ((one, _), (eight, batched)) = (failed(a, 1), failed(b, 8));
    assert!(batched > 0, "the failing step was one of a batch");
    println!("{eight}");
    assert_eq!(one, eight);
}
