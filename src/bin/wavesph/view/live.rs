//! A scene run live for `wavesph view`: steps on the chosen backend as the controls ask,
//! each drawn frame's particles downloaded, or, on the wgpu backend, reached on its device
//! (and, where drawn, its liquid surface extracted by the backend, as `wavesph run --mesh`
//! does), with the simulated time, the particles, the
//! steps per second and the milliseconds per stage for the overlay.

use super::state::{Draw, Move};
use super::{per_drawn_frame, Feed};
use crate::run::{default_mesh_cell, frame_surface, surface_fits};
use std::time::Instant;
use wavesph::backend::wgpu::{FluidView, GpuHandles};
use wavesph::backend::Backend;
use wavesph::mesh::DEFAULT_ISO;
use wavesph::render::input::{Frame, Particles};
use wavesph::sim::{RunError, Simulation, Stage, StageTimes};

/// Seconds over which the steps per second are counted.
const RATE_WINDOW: f64 = 0.5;

/// Stages per line of the overlay: three, so that it stays clear of the colour bar.
const STAGES_PER_LINE: usize = 3;

/// How the fluid of a backend's state is reached on its device.
pub type FluidOnDevice<B> = fn(&Simulation<B>) -> anyhow::Result<FluidView<'_>>;

/// A simulation and what the overlay says of it.
pub struct Live<B: Backend> {
    /// `None` only while a restart replaces it.
    sim: Option<Simulation<B>>,
    name: String,
    /// Why the surface cannot be extracted (its grid would not fit), where it cannot.
    no_mesh: Option<String>,
    /// Why the run stopped (it blew up, say), until it is restarted.
    stopped: Option<String>,
    /// Milliseconds the last surface took.
    mesh_ms: Option<f64>,
    /// Steps taken since the viewer opened, restarts included, and the seconds they took.
    steps: u64,
    stepping: f64,
    rate: Rate,
    /// The backend's device and the fluid on it, where its particles are drawn from there.
    on_device: Option<(GpuHandles, FluidOnDevice<B>)>,
}

/// Steps per second of the simulation alone (the time spent stepping, not drawing or paused),
/// over the steps since the current window of [`RATE_WINDOW`] of wall time began.
struct Rate {
    since: Instant,
    steps: u64,
    stepping: f64,
    per_s: f64,
}

impl Rate {
    fn new() -> Rate {
        Rate {
            since: Instant::now(),
            steps: 0,
            stepping: 0.0,
            per_s: 0.0,
        }
    }

    /// Counts `steps` taken in `seconds`; a window without steps (paused) keeps the last rate.
    fn add(&mut self, steps: u64, seconds: f64) {
        self.steps += steps;
        self.stepping += seconds;
        if self.steps > 0 {
            self.per_s = self.steps as f64 / self.stepping.max(1e-9);
        }
        if self.since.elapsed().as_secs_f64() >= RATE_WINDOW {
            *self = Rate {
                per_s: self.per_s,
                ..Rate::new()
            };
        }
    }
}

impl<B: Backend> Live<B> {
    /// The scene of `sim`, called `name` in the title; stage times are measured.
    pub fn new(mut sim: Simulation<B>, name: String) -> Live<B> {
        sim.set_profiling(true);
        let scene = sim.scene();
        let path = sim.backend().surface_path();
        let no_mesh = surface_fits(scene, default_mesh_cell(scene), false, path)
            .err()
            .map(|e| format!("{e:#}"));
        Live {
            sim: Some(sim),
            name,
            no_mesh,
            stopped: None,
            mesh_ms: None,
            steps: 0,
            stepping: 0.0,
            rate: Rate::new(),
            on_device: None,
        }
    }

    /// The run with its particles drawn from the buffers of its backend on `gpu`, reached by
    /// `fluid`.
    pub fn drawn_on_device(self, gpu: GpuHandles, fluid: FluidOnDevice<B>) -> Live<B> {
        Live {
            on_device: Some((gpu, fluid)),
            ..self
        }
    }

    fn sim(&self) -> &Simulation<B> {
        self.sim.as_ref().expect("a simulation between restarts")
    }

    /// Steps `n` times ([`Simulation::advance`]); a run that blows up stops (and says why)
    /// until restarted.
    fn forward(&mut self, n: u32) -> anyhow::Result<()> {
        if self.stopped.is_some() {
            return Ok(());
        }
        let sim = self.sim.as_mut().expect("a simulation between restarts");
        let (started, before, first) = (Instant::now(), self.steps, sim.steps());
        let advanced = sim.advance(n as u64);
        self.steps += sim.steps() - first;
        match advanced {
            Ok(()) => {}
            Err(e) if e.is::<RunError>() => {
                eprintln!("the run stopped: {e}; press r to restart it");
                self.stopped = Some(e.to_string());
            }
            Err(e) => return Err(e),
        }
        let seconds = started.elapsed().as_secs_f64();
        self.stepping += seconds;
        self.rate.add(self.steps - before, seconds);
        Ok(())
    }
}

impl<B: Backend> Feed for Live<B> {
    fn apply(&mut self, to: Move) -> anyhow::Result<()> {
        match to {
            Move::Forward(n) => self.forward(n),
            Move::First => {
                let sim = self.sim.take().expect("a simulation between restarts");
                let mut sim = sim.restart()?;
                sim.set_profiling(true);
                self.sim = Some(sim);
                self.stopped = None;
                Ok(())
            }
            Move::Back(_) | Move::Last => Ok(()),
        }
    }

    fn due(&mut self) -> bool {
        true
    }

    fn at_end(&self) -> bool {
        self.stopped.is_some()
    }

    fn frame(&mut self, draw: Draw, download: bool) -> anyhow::Result<Frame> {
        let sim = self.sim.as_ref().expect("a simulation between restarts");
        let mesh = match (draw.mesh(), &self.no_mesh) {
            (true, None) => {
                let started = Instant::now();
                let spec = frame_surface(sim, default_mesh_cell(sim.scene()), DEFAULT_ISO);
                let mesh = sim.surface(&spec)?;
                self.mesh_ms = Some(started.elapsed().as_secs_f64() * 1e3);
                Some(mesh)
            }
            _ => None,
        };
        // Where the mesh is not drawn or cannot be had: the particles.
        let particles = (download && (draw.particles() || mesh.is_none()))
            .then(|| sim.fluid().map(|f| Particles::from_fluid(&f)))
            .transpose()?;
        Ok(Frame {
            particles,
            mesh,
            scene: Some(sim.scene().clone()),
            time: Some(sim.time()),
        })
    }

    fn gpu(&self) -> Option<GpuHandles> {
        self.on_device.as_ref().map(|(gpu, _)| gpu.clone())
    }

    fn fluid_on_device(&self) -> anyhow::Result<Option<FluidView<'_>>> {
        self.on_device
            .as_ref()
            .map(|(_, fluid)| fluid(self.sim()))
            .transpose()
    }

    fn point_radius(&self) -> Option<f32> {
        Some(0.5 * self.sim().scene().particles.spacing)
    }

    fn overlay(&self, draw: Draw, per_frame: u32, paused: bool) -> Vec<String> {
        let sim = self.sim();
        let mut lines = vec![
            format!(
                "t = {:.4} s, step {}, {} particles on {}",
                sim.time(),
                sim.steps(),
                sim.params().n_fluid,
                sim.backend().name()
            ),
            match paused {
                true => format!("paused, {}", per_drawn_frame(per_frame, "step")),
                false => format!(
                    "{:.1} steps/s, {}",
                    self.rate.per_s,
                    per_drawn_frame(per_frame, "step")
                ),
            },
        ];
        lines.extend(stage_lines(sim.stage_times()));
        match (draw.mesh(), &self.no_mesh, self.mesh_ms) {
            (true, Some(why), _) => lines.push(format!("no mesh: {why}")),
            (true, None, Some(ms)) => lines.push(format!("mesh {ms:.1} ms")),
            _ => {}
        }
        if let Some(why) = &self.stopped {
            lines.push(format!("stopped: {why} (r restarts)"));
        }
        lines
    }

    fn title(&self) -> String {
        let sim = self.sim();
        format!(
            "wavesph view {}: t = {:.4} s, step {}, {} particles, {:.1} steps/s",
            self.name,
            sim.time(),
            sim.steps(),
            sim.params().n_fluid,
            self.rate.per_s
        )
    }

    fn summary(&self, drawn: u64) -> String {
        let sim = self.sim();
        format!(
            "{drawn} frames drawn, {} steps to t = {:.6} s on {}, {} particles, {:.1} steps/s",
            self.steps,
            sim.time(),
            sim.backend().name(),
            sim.params().n_fluid,
            self.steps as f64 / self.stepping.max(1e-9)
        )
    }
}

/// The milliseconds of the stages the last step took any time in, [`STAGES_PER_LINE`] a line.
fn stage_lines(times: &StageTimes) -> Vec<String> {
    let stages: Vec<String> = Stage::ALL
        .iter()
        .filter(|&&s| times.get(s) >= 5e-3)
        .map(|&s| format!("{} {:.2}", s.name(), times.get(s)))
        .collect();
    stages
        .chunks(STAGES_PER_LINE)
        .enumerate()
        .map(|(k, chunk)| {
            let prefix = if k == 0 { "ms per stage: " } else { "  " };
            format!("{prefix}{}", chunk.join(", "))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_lines_name_the_stages_that_took_time_three_a_line() {
        let mut times = StageTimes::default();
        for (k, s) in Stage::ALL.iter().enumerate().take(6) {
            times.0[*s as usize] = k as f64 + 0.5;
        }
        times.0[Stage::Bodies as usize] = 0.0;
        let lines = stage_lines(&times);
        assert_eq!(
            lines,
            [
                "ms per stage: kick_drift 0.50, emit 2.50, sort 3.50",
                "  density 4.50, forces 5.50"
            ]
        );
        assert!(stage_lines(&StageTimes::default()).is_empty());
    }
}
