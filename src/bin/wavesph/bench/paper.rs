//! `wavesph bench --paper`: the timings of the paper's §4 measured here, our medians beside
//! the paper's figures (Fujisawa et al., a GTX 580 with CUDA):
//!
//! - the valley flood of Fig. 5 at its 40,000 fluid particles with wavelet turbulence:
//!   "approximately 15 ms per step", of which "the calculation of the energy spectrum and
//!   wavelet turbulence required about 70%";
//! - its surface: "Mesh construction required only about 15 ms with, at most, 80,000
//!   triangles" (Eq. 12 and marching cubes, on the grid `wavesph run --mesh` uses);
//! - the valley with vortex sub-particles, the surface meshed from them every step: "the total
//!   computational time was about 120 ms per step";
//! - the moving ball of Fig. 4 at about 23,000 (with wavelet turbulence) and 184,000 fluid
//!   particles, for which the paper gives no time.
//!
//! The valley's emitter needs ~1,500 steps to fill it to 40,000 particles. Here it starts
//! full instead: its reservoir is lengthened along the valley, a layer of particles at a time,
//! until it holds the 40,000 at t = 0, and the emitter is left out ([`prefilled_valley`]). The
//! steps are measured on the reservoir just released, whose neighbourhoods are fuller than
//! those of the spread flood.
//!
//! Every requested backend runs every case; the table has a column for every backend, and one
//! that was not run says so instead of a number. `--quick` runs the same cases at three times
//! the spacing (1/27 of the particles) and a few steps, to check that they run.

use super::{measure, median, ms_since, stage_cell, warm_up, Profile};
use crate::backends::{with_backend, BackendChoice, OnBackend};
use crate::paper_scenes::{MOVING_BALL, MOVING_BALL_184K, VALLEY};
use crate::progress;
use crate::provenance::Provenance;
use anyhow::Context;
use indicatif::{HumanCount, ProgressBar};
use std::io::Write;
use std::time::Instant;
use wavesph::backend::Backend;
use wavesph::mesh::{SurfaceSpec, DEFAULT_CELL, DEFAULT_ISO};
use wavesph::scene::{Scene, SubParticleTable};
use wavesph::setup;
use wavesph::sim::{Simulation, Stage};
use wavesph::subparticles::surface::default_cell;

/// The paper's figures (§4), as it states them.
#[derive(Debug, Clone, serde::Serialize)]
struct PaperFigures {
    /// "approximately 15 ms per step" at 40,000 fluid particles.
    valley_step_ms: f64,
    /// "about 70%" of the valley's step for the energy spectrum and the wavelet turbulence.
    valley_turbulence_share: f64,
    /// "about 15 ms" for the valley's surface mesh...
    surface_ms: f64,
    /// ...of "at most, 80,000 triangles".
    surface_triangles_at_most: usize,
    /// "about 120 ms per step" with the sub-particles meshed.
    subparticle_step_ms: f64,
    /// The moving ball's particles, "approximately 23,000" and "184,000" (no time given).
    moving_ball_particles: [usize; 2],
}

const PAPER: PaperFigures = PaperFigures {
    valley_step_ms: 15.0,
    valley_turbulence_share: 0.70,
    surface_ms: 15.0,
    surface_triangles_at_most: 80_000,
    subparticle_step_ms: 120.0,
    moving_ball_particles: [23_000, 184_000],
};

/// How much of each case is run.
#[derive(Debug, Clone, Copy, serde::Serialize)]
struct Sizes {
    /// The scenes' particle spacing relative to the paper scenes'.
    spacing_factor: f32,
    /// Steps run before the measured ones.
    warmup: u64,
    /// Steps profiled and steps timed unprofiled (taking turns), each.
    steps: u64,
    /// Surfaces timed, and steps with their surface timed.
    surfaces: u64,
}

impl Sizes {
    fn new(quick: bool) -> Self {
        if quick {
            Self {
                spacing_factor: 3.0,
                warmup: 2,
                steps: 3,
                surfaces: 2,
            }
        } else {
            Self {
                spacing_factor: 1.0,
                warmup: 10,
                steps: 30,
                surfaces: 10,
            }
        }
    }

    /// Progress units (steps and surfaces) of one backend's cases.
    fn units(&self) -> u64 {
        let step_case = self.warmup + 2 * self.steps;
        3 * step_case + self.surfaces + self.warmup + 2 * self.surfaces
    }
}

/// The valley with its reservoir (its first fluid block) lengthened along x a spacing at a
/// time until the scene holds, at t = 0, the particles its emitters would fill it to
/// (`solver.max_particles`), and no emitter; and how many it holds.
fn prefilled_valley(mut scene: Scene) -> anyhow::Result<(Scene, usize)> {
    let target = scene.solver.max_particles;
    let dp = scene.particles.spacing;
    scene.emitter.clear();
    scene.solver.max_particles = 0;
    let domain_max_x = scene.domain.max[0];
    let mut grown = scene
        .fluid
        .first()
        .context("the valley scene has no reservoir")?
        .clone();
    loop {
        scene.fluid[0] = grown.clone();
        let n = setup::build(&scene)?.fluid.len();
        if n >= target {
            return Ok((scene, n));
        }
        grown.max[0] += dp;
        if grown.max[0] > domain_max_x {
            anyhow::bail!("the valley's reservoir cannot hold {target} particles");
        }
    }
}

/// The scenes of the cases, prepared once for every backend.
struct Scenes {
    valley: Scene,
    valley_particles: usize,
    valley_subparticles: Scene,
    ball: Scene,
    ball_184k: Scene,
}

impl Scenes {
    fn new(sizes: &Sizes) -> anyhow::Result<Self> {
        let (valley, valley_particles) = prefilled_valley(VALLEY.scaled(sizes.spacing_factor)?)?;
        let mut valley_subparticles = valley.clone();
        valley_subparticles.subparticles = Some(SubParticleTable::default());
        Ok(Self {
            valley,
            valley_particles,
            valley_subparticles,
            ball: MOVING_BALL.scaled(sizes.spacing_factor)?,
            ball_184k: MOVING_BALL_184K.scaled(sizes.spacing_factor)?,
        })
    }
}

/// A step case: its particles, its unprofiled median, and its profile.
#[derive(Debug, Clone, serde::Serialize)]
struct StepResult {
    fluid_particles: u32,
    boundary_particles: u32,
    /// The median unprofiled step (ms): the speed a run gets.
    step_ms: f64,
    /// The profiled steps, each stage timed alone.
    profile: Profile,
}

/// The plain surface of the valley.
#[derive(Debug, Clone, serde::Serialize)]
struct SurfaceResult {
    /// The median surface (ms).
    ms: f64,
    triangles: usize,
    /// The surface grid's node spacing (m).
    cell_m: f32,
}

/// The valley with sub-particles, each step followed by the surface of its sub-particles.
#[derive(Debug, Clone, serde::Serialize)]
struct SubparticleResult {
    /// The median of step + surface (ms).
    total_ms: f64,
    /// The median of the step alone (ms).
    step_ms: f64,
    /// The median of the surface alone (ms).
    surface_ms: f64,
    /// The last surface's triangles.
    triangles: usize,
    /// The sub-particle levels L_max.
    levels: u32,
    /// The surface grid's node spacing (m).
    cell_m: f32,
}

/// Everything one backend measured.
#[derive(Debug, Clone, serde::Serialize)]
struct Results {
    valley: StepResult,
    /// Wavelet energy and turbulence force over the sum of the stages of the valley's step;
    /// the turbulence force alone where the forces computed the energy
    /// (`valley.profile.wavelet_energy_in_forces`).
    valley_turbulence_share: f64,
    surface: SurfaceResult,
    subparticles: SubparticleResult,
    moving_ball_23k: StepResult,
    moving_ball_184k: StepResult,
}

/// A backend's column: what it ran on and what it measured, or why it was not run.
#[derive(Debug, Clone, serde::Serialize)]
struct Column {
    backend: &'static str,
    device: Option<String>,
    not_run: Option<String>,
    results: Option<Results>,
}

/// What `bench --paper --json` prints.
#[derive(Debug, Clone, serde::Serialize)]
struct PaperReport {
    #[serde(flatten)]
    provenance: Provenance,
    quick: bool,
    sizes: Sizes,
    /// How the valley reaches its 40,000 particles.
    valley_start: String,
    paper: PaperFigures,
    columns: Vec<Column>,
}

/// Steps a simulation: warm-up, then the profile and the unprofiled speed in turns.
fn step_case<B: Backend>(
    sim: &mut Simulation<B>,
    sizes: &Sizes,
    bar: &ProgressBar,
) -> anyhow::Result<StepResult> {
    warm_up(sim, sizes.warmup, bar)?;
    let (profile, speed) = measure(sim, sizes.steps, bar)?;
    Ok(StepResult {
        fluid_particles: sim.params().n_fluid,
        boundary_particles: sim.params().n_boundary,
        step_ms: speed.unprofiled_median_step_ms,
        profile,
    })
}

/// The valley's step and then its plain surface, on the state the steps left.
struct ValleyJob<'a> {
    scene: Scene,
    sizes: &'a Sizes,
    bar: &'a ProgressBar,
}

impl OnBackend for ValleyJob<'_> {
    type Output = (String, StepResult, SurfaceResult);

    fn run<B: Backend>(self, backend: B) -> anyhow::Result<Self::Output> {
        let dp = self.scene.particles.spacing;
        let mut sim = Simulation::new(backend, self.scene)?;
        let step = step_case(&mut sim, self.sizes, self.bar)?;
        let spec = SurfaceSpec::for_run(sim.params(), DEFAULT_CELL * dp, DEFAULT_ISO);
        let mut ms = Vec::new();
        let mut triangles = 0;
        for _ in 0..self.sizes.surfaces {
            let t0 = Instant::now();
            triangles = sim.fluid_surface(&spec)?.triangles.len();
            ms.push(ms_since(t0));
            self.bar.inc(1);
        }
        let surface = SurfaceResult {
            ms: median(ms),
            triangles,
            cell_m: spec.grid.cell,
        };
        Ok((sim.backend().device(), step, surface))
    }
}

/// The valley with sub-particles: each step followed by the surface of its sub-particles.
struct SubparticleJob<'a> {
    scene: Scene,
    sizes: &'a Sizes,
    bar: &'a ProgressBar,
}

impl OnBackend for SubparticleJob<'_> {
    type Output = SubparticleResult;

    fn run<B: Backend>(self, backend: B) -> anyhow::Result<SubparticleResult> {
        let dp = self.scene.particles.spacing;
        let levels = self.scene.subparticles.as_ref().map_or(0, |t| t.levels);
        let mut sim = Simulation::new(backend, self.scene)?;
        warm_up(&mut sim, self.sizes.warmup, self.bar)?;
        let spec = SurfaceSpec::for_run(sim.params(), default_cell(levels) * dp, DEFAULT_ISO);
        let (mut step_ms, mut surface_ms, mut total_ms) = (Vec::new(), Vec::new(), Vec::new());
        let mut triangles = 0;
        for _ in 0..self.sizes.surfaces {
            let t0 = Instant::now();
            sim.step()?;
            sim.backend().sync()?;
            let stepped = ms_since(t0);
            self.bar.inc(1);
            let t1 = Instant::now();
            triangles = sim.surface(&spec)?.triangles.len();
            surface_ms.push(ms_since(t1));
            total_ms.push(ms_since(t0));
            step_ms.push(stepped);
            self.bar.inc(1);
        }
        Ok(SubparticleResult {
            total_ms: median(total_ms),
            step_ms: median(step_ms),
            surface_ms: median(surface_ms),
            triangles,
            levels,
            cell_m: spec.grid.cell,
        })
    }
}

/// A scene's steps alone.
struct StepJob<'a> {
    scene: Scene,
    sizes: &'a Sizes,
    bar: &'a ProgressBar,
}

impl OnBackend for StepJob<'_> {
    type Output = StepResult;

    fn run<B: Backend>(self, backend: B) -> anyhow::Result<StepResult> {
        let mut sim = Simulation::new(backend, self.scene)?;
        step_case(&mut sim, self.sizes, self.bar)
    }
}

/// Every case on one backend; its name (auto resolved), device and results.
fn run_backend(
    choice: BackendChoice,
    scenes: &Scenes,
    sizes: &Sizes,
    bar: &ProgressBar,
) -> anyhow::Result<(&'static str, String, Results)> {
    struct Name;
    impl OnBackend for Name {
        type Output = &'static str;
        fn run<B: Backend>(self, backend: B) -> anyhow::Result<&'static str> {
            Ok(backend.name())
        }
    }
    let name = with_backend(choice, Name)?;
    let job = |case: &str| bar.set_message(format!("{name}: {case}"));
    job("valley");
    let (device, valley, surface) = with_backend(
        choice,
        ValleyJob {
            scene: scenes.valley.clone(),
            sizes,
            bar,
        },
    )
    .context("the valley")?;
    job("valley with sub-particles");
    let subparticles = with_backend(
        choice,
        SubparticleJob {
            scene: scenes.valley_subparticles.clone(),
            sizes,
            bar,
        },
    )
    .context("the valley with sub-particles")?;
    job("moving ball 23k");
    let moving_ball_23k = with_backend(
        choice,
        StepJob {
            scene: scenes.ball.clone(),
            sizes,
            bar,
        },
    )
    .context("the moving ball 23k")?;
    job("moving ball 184k");
    let moving_ball_184k = with_backend(
        choice,
        StepJob {
            scene: scenes.ball_184k.clone(),
            sizes,
            bar,
        },
    )
    .context("the moving ball 184k")?;
    let stages = &valley.profile.median_stage_ms.0;
    let total: f64 = stages.iter().sum();
    let turbulence =
        stages[Stage::WaveletEnergy as usize] + stages[Stage::TurbulenceForce as usize];
    Ok((
        name,
        device,
        Results {
            valley_turbulence_share: if total > 0.0 { turbulence / total } else { 0.0 },
            valley,
            surface,
            subparticles,
            moving_ball_23k,
            moving_ball_184k,
        },
    ))
}

/// Runs the paper's cases on `backends` (none: auto) and prints the table, or the report as
/// JSON. A backend that fails is reported as not run, with why, and the command then fails.
pub fn bench_paper(
    backends: &[BackendChoice],
    quick: bool,
    json: bool,
    out: &mut dyn Write,
) -> anyhow::Result<()> {
    let mut choices = if backends.is_empty() {
        vec![BackendChoice::Auto]
    } else {
        backends.to_vec()
    };
    choices.dedup();
    let sizes = Sizes::new(quick);
    let scenes = Scenes::new(&sizes)?;
    let valley_start = format!(
        "pre-filled: the reservoir lengthened to x = {:.2} m, {} fluid particles at t = 0, no emitter",
        scenes.valley.fluid[0].max[0],
        count(scenes.valley_particles)
    );
    let provenance = Provenance::now();
    let bar = progress::bar(sizes.units() * choices.len() as u64);
    let mut columns: Vec<Column> = BackendChoice::CONCRETE
        .iter()
        .map(|c| Column {
            backend: c.name(),
            device: None,
            not_run: Some("not run".to_string()),
            results: None,
        })
        .collect();
    let mut failed = Vec::new();
    for choice in choices {
        match run_backend(choice, &scenes, &sizes, &bar) {
            Ok((name, device, results)) => {
                if let Some(c) = columns.iter_mut().find(|c| c.backend == name) {
                    *c = Column {
                        backend: name,
                        device: Some(device),
                        not_run: None,
                        results: Some(results),
                    };
                }
            }
            Err(e) => {
                let why = format!("{e:#}");
                if let Some(c) = columns.iter_mut().find(|c| c.backend == choice.name()) {
                    c.not_run = Some(format!("not run: {why}"));
                }
                failed.push(format!("{}: {why}", choice.name()));
            }
        }
    }
    bar.finish_and_clear();
    let report = PaperReport {
        provenance,
        quick,
        sizes,
        valley_start,
        paper: PAPER,
        columns,
    };
    if json {
        writeln!(out, "{}", serde_json::to_string(&report)?)?;
    } else {
        write_table(&report, out)?;
    }
    if !failed.is_empty() {
        anyhow::bail!("{}", failed.join("; "));
    }
    Ok(())
}

/// A thousands-separated count.
fn count(n: usize) -> String {
    HumanCount(n as u64).to_string()
}

/// Prints the report as Markdown tables: the cases, then the valley's stages.
fn write_table(r: &PaperReport, out: &mut dyn Write) -> anyhow::Result<()> {
    writeln!(
        out,
        "wavesph bench --paper{}: {} (commit {})",
        if r.quick { " --quick" } else { "" },
        r.provenance.date,
        r.provenance.commit
    )?;
    for c in &r.columns {
        match &c.device {
            Some(d) => writeln!(out, "{}: {d}", c.backend)?,
            None => writeln!(
                out,
                "{}: {}",
                c.backend,
                c.not_run.as_deref().unwrap_or("not run")
            )?,
        }
    }
    writeln!(out, "valley: {}", r.valley_start)?;
    writeln!(
        out,
        "each step case: {} warm-up steps, then the median of {} unprofiled steps; surfaces: the median of {}",
        r.sizes.warmup, r.sizes.steps, r.sizes.surfaces
    )?;
    writeln!(out)?;
    let ran: Vec<&Results> = r
        .columns
        .iter()
        .filter_map(|c| c.results.as_ref())
        .collect();
    let first = ran.first();
    let particles = |f: &dyn Fn(&Results) -> &StepResult| {
        first.map_or(String::new(), |res| {
            let s = f(res);
            format!(
                ", {} + {} particles",
                count(s.fluid_particles as usize),
                count(s.boundary_particles as usize)
            )
        })
    };
    let p = &r.paper;
    type Cell = fn(&Results) -> String;
    let rows: [(String, String, Cell); 6] = [
        (
            format!(
                "valley step, wavelet turbulence{}",
                particles(&|r| &r.valley)
            ),
            format!("~{} ms", p.valley_step_ms),
            |r| format!("{:.2} ms", r.valley.step_ms),
        ),
        (
            "its wavelet energy + turbulence force".to_string(),
            format!("~{:.0}%", 100.0 * p.valley_turbulence_share),
            |r| {
                let share = 100.0 * r.valley_turbulence_share;
                if r.valley.profile.wavelet_energy_in_forces {
                    format!("{share:.0}% + the energy inside the forces")
                } else {
                    format!("{share:.0}%")
                }
            },
        ),
        (
            "valley surface mesh (Eq. 12, marching cubes)".to_string(),
            format!(
                "~{} ms, <= {} triangles",
                p.surface_ms,
                count(p.surface_triangles_at_most)
            ),
            |r| {
                format!(
                    "{:.2} ms, {} triangles",
                    r.surface.ms,
                    count(r.surface.triangles)
                )
            },
        ),
        (
            "valley step + surface of its sub-particles (L_max = 3)".to_string(),
            format!("~{} ms", p.subparticle_step_ms),
            |r| {
                format!(
                    "{:.2} ms ({:.2} + {:.2})",
                    r.subparticles.total_ms, r.subparticles.step_ms, r.subparticles.surface_ms
                )
            },
        ),
        (
            format!(
                "moving ball 23k step, wavelet turbulence{}",
                particles(&|r| &r.moving_ball_23k)
            ),
            format!(
                "not given ({} particles)",
                count(p.moving_ball_particles[0])
            ),
            |r| format!("{:.2} ms", r.moving_ball_23k.step_ms),
        ),
        (
            format!(
                "moving ball 184k step{}",
                particles(&|r| &r.moving_ball_184k)
            ),
            format!(
                "not given ({} particles)",
                count(p.moving_ball_particles[1])
            ),
            |r| format!("{:.2} ms", r.moving_ball_184k.step_ms),
        ),
    ];
    let names: Vec<&str> = r.columns.iter().map(|c| c.backend).collect();
    writeln!(out, "| case | paper (GTX 580) | {} |", names.join(" | "))?;
    writeln!(out, "|---|---|{}", "---|".repeat(names.len()))?;
    let cell = |c: &Column, f: Cell| match &c.results {
        Some(res) => f(res),
        None => c.not_run.clone().unwrap_or_else(|| "not run".to_string()),
    };
    for (case, paper, f) in rows {
        let cells: Vec<String> = r.columns.iter().map(|c| cell(c, f)).collect();
        writeln!(out, "| {case} | {paper} | {} |", cells.join(" | "))?;
    }
    if ran.is_empty() {
        return Ok(());
    }
    writeln!(out)?;
    writeln!(
        out,
        "the valley step's stages, profiled (median ms and share of their sum):"
    )?;
    writeln!(out)?;
    writeln!(out, "| stage | {} |", names.join(" | "))?;
    writeln!(out, "|---|{}", "---|".repeat(names.len()))?;
    for stage in Stage::ALL {
        let cells: Vec<String> = r
            .columns
            .iter()
            .map(|c| match &c.results {
                Some(res) => {
                    let profile = &res.valley.profile;
                    let total: f64 = profile.median_stage_ms.0.iter().sum();
                    stage_cell(profile, stage, |ms| {
                        format!(
                            "{ms:.3} ({:.0}%)",
                            100.0 * ms / total.max(f64::MIN_POSITIVE)
                        )
                    })
                }
                None => "not run".to_string(),
            })
            .collect();
        writeln!(out, "| {} | {} |", stage.name(), cells.join(" | "))?;
    }
    let clocks: Vec<String> = r
        .columns
        .iter()
        .filter_map(|c| {
            c.results
                .as_ref()
                .map(|res| format!("{}: {}", c.backend, res.valley.profile.stage_clock))
        })
        .collect();
    writeln!(out)?;
    writeln!(out, "stages timed by: {}", clocks.join(", "))?;
    Ok(())
}
