//! The scenes of the integration tests, the files of tests/scenes/ and of paper-scenes/, and
//! their runs on the CPU reference backend.

use std::path::{Path, PathBuf};
use wavesph::backend::cpu::CpuBackend;
use wavesph::scene::Scene;
use wavesph::sim::Simulation;

/// The path of tests/scenes/`name`.toml.
pub fn path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenes")
        .join(format!("{name}.toml"))
}

/// tests/scenes/`name`.toml, read and validated.
pub fn load(name: &str) -> Scene {
    read(&path(name))
}

/// paper-scenes/`name`.toml, read and validated.
pub fn paper(name: &str) -> Scene {
    read(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("paper-scenes")
            .join(format!("{name}.toml")),
    )
}

fn read(path: &Path) -> Scene {
    Scene::load(path).unwrap_or_else(|e| panic!("{e}"))
}

/// `scene` after `steps` steps on the CPU backend.
pub fn run_on_cpu(scene: Scene, steps: usize) -> Simulation<CpuBackend> {
    let mut sim = Simulation::new(CpuBackend, scene).unwrap();
    for _ in 0..steps {
        sim.step().unwrap();
    }
    sim
}
