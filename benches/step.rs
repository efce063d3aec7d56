//! One CPU time step (`Simulation::step`: sort, density, forces, integration) on a small dam
//! break built here, and on the CI-size Martin & Moyce dam break `tests/scenes/dam-break.toml`
//! (paper-scenes/dam-break.toml at twice the spacing). Short by default (10 samples, 3 s):
//! `cargo bench --bench step`.

use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;
use std::time::Duration;
use wavesph::backend::cpu::CpuBackend;
use wavesph::scene::Scene;
use wavesph::sim::Simulation;

/// A water column of 15 x 15 x 6 particles collapsing in a closed box, the command-line
/// tests' scene.
const SMALL_DAM_BREAK: &str = include_str!("../tests/scenes/small-dam-break.toml");

fn bench_scene(c: &mut Criterion, name: &str, scene: Scene) {
    let mut sim = Simulation::new(CpuBackend, scene).expect("the scene sets up");
    let p = sim.params();
    let id = format!(
        "cpu step/{name} ({} + {} particles)",
        p.n_fluid, p.n_boundary
    );
    c.bench_function(&id, |b| b.iter(|| sim.step().expect("the step succeeds")));
}

fn step(c: &mut Criterion) {
    let small = Scene::parse(SMALL_DAM_BREAK, "small dam break").expect("the scene parses");
    small
        .validate("small dam break")
        .expect("the scene is valid");
    bench_scene(c, "small dam break", small);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/dam-break.toml");
    let scene = Scene::load(&path).expect("tests/scenes/dam-break.toml loads");
    bench_scene(c, "Martin & Moyce dam break", scene);
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = step
}
criterion_main!(benches);
