//! The paper's scenes as this binary carries them (paper-scenes/*.toml, compiled in), so that
//! `figure` and `bench --paper` run from any folder, and the same scene at another
//! resolution.

use wavesph::scene::Scene;

/// A scene of paper-scenes/: its path in the repository and its text.
#[derive(Debug, Clone, Copy)]
pub struct PaperScene {
    /// Where the file is in the repository.
    pub file: &'static str,
    text: &'static str,
}

/// The valley flood of Fig. 5.
pub const VALLEY: PaperScene = PaperScene {
    file: "paper-scenes/valley.toml",
    text: include_str!("../../../paper-scenes/valley.toml"),
};

/// The moving ball of Fig. 4 at about 23,000 fluid particles, with wavelet turbulence.
pub const MOVING_BALL: PaperScene = PaperScene {
    file: "paper-scenes/moving-ball.toml",
    text: include_str!("../../../paper-scenes/moving-ball.toml"),
};

/// The moving ball of Fig. 4(d) at about 184,000 fluid particles.
pub const MOVING_BALL_184K: PaperScene = PaperScene {
    file: "paper-scenes/moving-ball-184k.toml",
    text: include_str!("../../../paper-scenes/moving-ball-184k.toml"),
};

impl PaperScene {
    /// The scene as its file has it.
    pub fn load(self) -> anyhow::Result<Scene> {
        let scene = Scene::parse(self.text, self.file)?;
        scene.validate(self.file)?;
        Ok(scene)
    }

    /// The scene with its particle spacing multiplied by `factor` (above 1: coarser), the
    /// particle counts its emitters and capacity allow scaled by 1 / factor^3 with it.
    pub fn scaled(self, factor: f32) -> anyhow::Result<Scene> {
        let mut scene = self.load()?;
        if factor != 1.0 {
            let dp = scene.particles.spacing * factor;
            with_spacing(&mut scene, dp);
            scene.validate(self.file)?;
        }
        Ok(scene)
    }
}

/// Sets the particle spacing of `scene` to `dp` (m), with the particle counts its emitters and
/// capacity allow scaled by the cube of the ratio, so that they fill the same volumes.
pub fn with_spacing(scene: &mut Scene, dp: f32) {
    let ratio = (scene.particles.spacing / dp).powi(3);
    let scale = |n: usize| (n as f32 * ratio).round() as usize;
    scene.particles.spacing = dp;
    scene.solver.max_particles = scale(scene.solver.max_particles);
    for e in &mut scene.emitter {
        e.max_count = scale(e.max_count);
    }
}
