//! `wavesph bench`: W warm-up steps, then N profiled steps (each stage timed alone: by the
//! device's clock between the stages, CUDA events or wgpu timestamp queries, or on the host
//! with a wait after every stage), reporting medians per step and per stage, and N steps
//! unprofiled: the speed a run gets, since GPU backends overlap stages when nobody waits
//! between them. The two kinds of step take turns, so that both figures come from the same
//! stretch of the run: the scene in the same state, the machine as busy and as warm (when
//! all the profiled steps came first, a short bench's later, unprofiled steps ran slower for
//! no reason of their own). `--resume DIR` starts from the newest checkpoint of a run's
//! folder, so that a scene is measured in the state it reaches later (the valley's emitter
//! needs ~1500 steps to fill it to its 40,000 particles).

use crate::backends::{with_backend, BackendChoice, OnBackend};
use anyhow::Context;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;
use wavesph::backend::Backend;
use wavesph::io::checkpoint;
use wavesph::io::stats::StageMs;
use wavesph::scene::Scene;
use wavesph::sim::{Checkpoint, Simulation, Stage};

/// Arguments of `wavesph bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// The scene file (TOML).
    scene: PathBuf,
    /// The backend to measure.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// Steps measured, profiled and as many unprofiled.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
    steps: u64,
    /// Steps run first and not measured.
    #[arg(long, default_value_t = 10)]
    warmup: u64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Plain SPH: leave out the scene's `[turbulence]` and `[subparticles]` tables.
    #[arg(long)]
    plain: bool,
    /// Start from the newest checkpoint of the run folder DIR (written by `wavesph run` of
    /// the same scene) instead of t = 0.
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
}

/// What a benchmark measured.
#[derive(serde::Serialize)]
struct Report {
    scene: String,
    backend: &'static str,
    device: String,
    fluid_particles: u32,
    boundary_particles: u32,
    /// The step the warm-up starts from: 0, or the checkpoint's.
    start_step: u64,
    warmup: u64,
    steps: u64,
    median_step_ms: f64,
    min_step_ms: f64,
    median_stage_ms: StageMs,
    /// How the stages were timed: "device clock" (CUDA events or wgpu timestamp queries, no
    /// waits between the stages) or "host, waiting after each".
    stage_clock: &'static str,
    /// The median and the mean of the unprofiled steps (each ends in the extremes' read-back,
    /// so each is timed whole), which take turns with the profiled ones.
    unprofiled_median_step_ms: f64,
    unprofiled_step_ms: f64,
}

struct Bench {
    scene: Scene,
    start: Option<Checkpoint>,
    name: String,
    warmup: u64,
    steps: u64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

impl OnBackend for Bench {
    type Output = Report;

    fn run<B: Backend>(self, backend: B) -> anyhow::Result<Report> {
        let mut sim = match self.start {
            Some(ck) => Simulation::resume(backend, self.scene, ck)?,
            None => Simulation::new(backend, self.scene)?,
        };
        let start_step = sim.steps();
        sim.set_profiling(true);
        for _ in 0..self.warmup {
            sim.step()?;
        }
        let mut step_ms = Vec::with_capacity(self.steps as usize);
        let mut stage_ms: Vec<Vec<f64>> =
            vec![Vec::with_capacity(self.steps as usize); Stage::ALL.len()];
        let mut unprofiled_ms = Vec::with_capacity(self.steps as usize);
        let mut stage_clock = "host, waiting after each";
        for _ in 0..self.steps {
            sim.set_profiling(true);
            let t0 = Instant::now();
            sim.step()?;
            step_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            for (v, &t) in stage_ms.iter_mut().zip(&sim.stage_times().0) {
                v.push(t);
            }
            if sim.stage_times_on_device() {
                stage_clock = "device clock";
            }
            sim.set_profiling(false);
            let t0 = Instant::now();
            sim.step()?;
            sim.backend().sync()?;
            unprofiled_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let unprofiled_step_ms = unprofiled_ms.iter().sum::<f64>() / self.steps as f64;
        let p = sim.params();
        let mut stages = StageMs::default();
        for (m, v) in stages.0.iter_mut().zip(stage_ms) {
            *m = median(v);
        }
        Ok(Report {
            scene: self.name,
            backend: sim.backend().name(),
            device: sim.backend().device(),
            fluid_particles: p.n_fluid,
            boundary_particles: p.n_boundary,
            start_step,
            warmup: self.warmup,
            steps: self.steps,
            min_step_ms: step_ms.iter().copied().fold(f64::INFINITY, f64::min),
            median_step_ms: median(step_ms),
            median_stage_ms: stages,
            stage_clock,
            unprofiled_median_step_ms: median(unprofiled_ms),
            unprofiled_step_ms,
        })
    }
}

/// The state of the newest checkpoint in the run folder `dir`.
fn newest_checkpoint(dir: &Path) -> anyhow::Result<Checkpoint> {
    let folder = checkpoint::folder(dir);
    let path = checkpoint::latest(&folder)?
        .with_context(|| format!("{} holds no checkpoint", folder.display()))?;
    Ok(checkpoint::load(&path)
        .with_context(|| format!("cannot start from {}", path.display()))?
        .sim)
}

/// Benchmarks a scene on a backend.
pub fn bench(args: BenchArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let mut scene = Scene::load(&args.scene)?;
    if args.plain {
        scene.turbulence = None;
        scene.subparticles = None;
    }
    let start = args.resume.as_deref().map(newest_checkpoint).transpose()?;
    let job = Bench {
        name: args.scene.display().to_string(),
        scene,
        start,
        warmup: args.warmup,
        steps: args.steps,
    };
    let r = with_backend(args.backend, job)?;
    if args.json {
        writeln!(out, "{}", serde_json::to_string(&r)?)?;
        return Ok(());
    }
    writeln!(out, "scene: {}", r.scene)?;
    writeln!(out, "backend: {} ({})", r.backend, r.device)?;
    writeln!(
        out,
        "particles: {} fluid + {} boundary",
        r.fluid_particles, r.boundary_particles
    )?;
    writeln!(
        out,
        "steps: {} measured after {} warm-up, from step {}",
        r.steps, r.warmup, r.start_step
    )?;
    writeln!(
        out,
        "median ms per step: {:.3} (min {:.3})",
        r.median_step_ms, r.min_step_ms
    )?;
    writeln!(
        out,
        "unprofiled ms per step: median {:.3}, mean {:.3} ({} steps)",
        r.unprofiled_median_step_ms, r.unprofiled_step_ms, r.steps
    )?;
    writeln!(out, "median ms per stage ({}):", r.stage_clock)?;
    for stage in Stage::ALL {
        writeln!(
            out,
            "  {:<16} {:.4}",
            stage.name(),
            r.median_stage_ms.0[stage as usize]
        )?;
    }
    Ok(())
}
