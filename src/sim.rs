//! The simulation driver: the one place the stage order of a time step is written.
//!
//! One step of length dt (paper §3, steps 1 to 4; leapfrog, kick-drift-kick):
//!
//! 1. kick and drift: v += a dt / 2, x += v dt (velocities damped while a scene settles)
//! 2. move kinematic bodies to their pose at t + dt
//! 3. emit inflow particles
//! 4. sort fluid (and, when bodies moved, boundary) particles into the neighbour grid, removing
//!    the fluid particles outside the domain
//! 5. density and pressure
//! 6. forces: wall pressures, then pressure, viscosity, gravity, boundaries -> a
//! 7. wavelet energy e_i (Eq. 4-6), when the scene has a `[turbulence]` table
//! 8. turbulence force (Eq. 8-9; the paper's a += A e_i y(x_i) / dt or the synthesis model),
//!    when its amplitude is positive
//! 9. vortex sub-particles: level energies from e_i, pair rotations (§3.4, Eq. 10-11), when the
//!    scene has a `[subparticles]` table
//! 10. kick: v += a dt / 2
//! 11. reduce to the extremes: count the particles the sort removed (they left the domain),
//!     stop on NaN, on a particle that left under `solver.on_exit = "error"` or on explosion,
//!     choose the next dt (CFL)
//!
//! Stages 7 to 9 are not called at all for a scene without turbulence or sub-particles, so that
//! such a run is the plain SPH run bit for bit, on backends that do not implement them too.
//! Sub-particles only ride on their particles: they change neither the flow nor the time step.

use crate::backend::{Backend, Extremes};
use crate::mesh::{Mesh, SurfaceSpec};
use crate::params::{SimParams, TurbulenceParams};
use crate::particles::{BoundaryParticles, FluidParticles};
use crate::scene::{OnExit, Scene};
use crate::setup::{self, EmitterState, Motion};
use crate::subparticles::{SubParticleParams, SubParticles};
use crate::turbulence::noise::WaveletNoise;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// The stages whose time is measured, in step order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// First half kick and drift.
    KickDrift,
    /// Kinematic bodies.
    Bodies,
    /// Inflow.
    Emit,
    /// Neighbour grids.
    Sort,
    /// Density and pressure.
    Density,
    /// Forces.
    Forces,
    /// Wavelet energy.
    WaveletEnergy,
    /// Turbulence force.
    TurbulenceForce,
    /// Vortex sub-particles.
    SubParticles,
    /// Second half kick.
    Kick,
    /// Reduction and time step.
    Reduce,
}

impl Stage {
    /// All stages, in step order.
    pub const ALL: [Stage; 11] = [
        Stage::KickDrift,
        Stage::Bodies,
        Stage::Emit,
        Stage::Sort,
        Stage::Density,
        Stage::Forces,
        Stage::WaveletEnergy,
        Stage::TurbulenceForce,
        Stage::SubParticles,
        Stage::Kick,
        Stage::Reduce,
    ];

    /// The stage's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Stage::KickDrift => "kick_drift",
            Stage::Bodies => "bodies",
            Stage::Emit => "emit",
            Stage::Sort => "sort",
            Stage::Density => "density",
            Stage::Forces => "forces",
            Stage::WaveletEnergy => "wavelet_energy",
            Stage::TurbulenceForce => "turbulence_force",
            Stage::SubParticles => "subparticles",
            Stage::Kick => "kick",
            Stage::Reduce => "reduce",
        }
    }
}

/// Milliseconds spent per stage in the last step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StageTimes(pub [f64; Stage::ALL.len()]);

impl StageTimes {
    /// Time of one stage (ms).
    pub fn get(&self, s: Stage) -> f64 {
        self.0[s as usize]
    }

    /// Total (ms).
    pub fn total(&self) -> f64 {
        self.0.iter().sum()
    }
}

/// Why a run cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A particle's state is NaN or infinite.
    #[error("step {step} (t = {time:.5} s): fluid particle {particle} has a non-finite state (at {position:?}); the run blew up")]
    NonFinite {
        /// The step that produced it.
        step: u64,
        /// Simulated time.
        time: f64,
        /// Particle index in the backend's order.
        particle: u32,
        /// Its position.
        position: [f32; 3],
    },
    /// A particle left the domain and the scene's `solver.on_exit` is `"error"`.
    #[error("step {step} (t = {time:.5} s): fluid particle {particle} (its index before the step's sort) left the domain at {position:?}{}; solver.on_exit = \"error\" stops the run (\"remove\", the default, removes such particles)", if *count > 1 { format!(", with {} more", count - 1) } else { String::new() })]
    LeftDomain {
        /// The step in which it left.
        step: u64,
        /// Simulated time.
        time: f64,
        /// Its index in the backend's order before the step's sort.
        particle: u32,
        /// Where it was.
        position: [f32; 3],
        /// How many particles left in that step.
        count: u32,
    },
    /// A particle moves faster than the scene's bound.
    #[error("step {step} (t = {time:.5} s): fluid particle {particle} at {position:?} moves at {speed:.3} m/s, above the limit of {limit:.3} m/s; the run exploded (try a smaller solver.cfl or solver.max_dt)")]
    Exploded {
        /// The step that produced it.
        step: u64,
        /// Simulated time.
        time: f64,
        /// Particle index in the backend's order.
        particle: u32,
        /// Its position.
        position: [f32; 3],
        /// Its speed (m/s).
        speed: f32,
        /// The limit (m/s).
        limit: f32,
    },
}

/// Everything needed to continue a run exactly where it stopped.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Steps taken.
    pub step: u64,
    /// Simulated time (s).
    pub time: f64,
    /// The next time step (s).
    pub dt: f32,
    /// The fluid state, in the backend's order.
    pub fluid: FluidParticles,
    /// The boundary state, in the backend's order.
    pub boundary: BoundaryParticles,
    /// The emitters' progress.
    pub emitters: Vec<EmitterState>,
    /// Fluid particles removed so far, having left the domain.
    pub removed: u64,
    /// The parameters of the run, [`SimParams`] then [`TurbulenceParams`] and
    /// [`SubParticleParams`] if any (checked against the scene on resume).
    pub params_bytes: Vec<u8>,
}

/// A running simulation on backend `B`.
pub struct Simulation<B: Backend> {
    backend: B,
    state: B::State,
    scene: Scene,
    params: SimParams,
    turbulence: Option<TurbulenceParams>,
    subparticles: Option<SubParticleParams>,
    bodies: Vec<Motion>,
    emitters: Vec<EmitterState>,
    capacity: usize,
    speed_limit: f32,
    time: f64,
    step: u64,
    dt: f32,
    /// Fluid particles removed so far, having left the domain.
    removed: u64,
    extremes: Extremes,
    times: StageTimes,
    profile: bool,
    /// Whether this step's profile is timed by the backend's device clock.
    device_clock: bool,
}

impl<B: Backend> Simulation<B> {
    /// Sets up a validated scene on `backend` and evaluates the initial forces and wavelet
    /// energy. The turbulence force needs a step's dt, so the first half kick goes without it.
    /// Sub-particles start in random directions, and their levels take their first energies
    /// from the initial wavelet energy in a step of length zero.
    pub fn new(backend: B, scene: Scene) -> anyhow::Result<Self> {
        let setup = setup::build(&scene)?;
        let turbulence = TurbulenceParams::from_scene(&scene);
        let subparticles = SubParticleParams::from_scene(&scene, &setup.params);
        let mut fluid = setup.fluid;
        if let Some(p) = &subparticles {
            fluid.subparticles = SubParticles::new(p.levels, fluid.len(), p.seed, 0);
        }
        let mut state = backend.create(&setup.params, &fluid, &setup.boundary, setup.capacity)?;
        upload_noise(&backend, &mut state, turbulence.as_ref())?;
        let mut sim = Self {
            backend,
            state,
            params: setup.params,
            turbulence,
            subparticles,
            bodies: setup.bodies,
            emitters: vec![EmitterState::new(); scene.emitter.len()],
            scene,
            capacity: setup.capacity,
            speed_limit: setup.speed_limit,
            time: 0.0,
            step: 0,
            dt: 0.0,
            removed: 0,
            extremes: Extremes {
                max_speed: 0.0,
                max_acceleration: 0.0,
                first_non_finite: None,
                fastest: 0,
                removed: 0,
            },
            times: StageTimes::default(),
            profile: false,
            device_clock: false,
        };
        sim.backend.density(&mut sim.state, &sim.params, 0.0)?;
        sim.backend.forces(&mut sim.state, &sim.params)?;
        if let Some(t) = &sim.turbulence {
            sim.backend.wavelet_energy(&mut sim.state, &sim.params, t)?;
        }
        if let Some(p) = &sim.subparticles {
            sim.backend
                .subparticles(&mut sim.state, &sim.params, p, 0.0)?;
        }
        sim.reduce()?;
        sim.check()?;
        sim.dt = sim.next_dt();
        Ok(sim)
    }

    /// The same scene set up again at t = 0 on the same backend (`wavesph view`'s restart);
    /// this run's state is freed first.
    pub fn restart(self) -> anyhow::Result<Self> {
        let Simulation {
            backend,
            state,
            scene,
            ..
        } = self;
        drop(state);
        Self::new(backend, scene)
    }

    /// Continues from a checkpoint of the same scene.
    pub fn resume(backend: B, scene: Scene, ck: Checkpoint) -> anyhow::Result<Self> {
        let setup = setup::build(&scene)?;
        let mut params = setup.params;
        params.n_fluid = ck.fluid.len() as u32;
        let turbulence = TurbulenceParams::from_scene(&scene);
        let subparticles = SubParticleParams::from_scene(&scene, &params);
        if ck.params_bytes != params_bytes(&params, turbulence.as_ref(), subparticles.as_ref()) {
            anyhow::bail!("the checkpoint was written by a run of different scene parameters; resume it with the scene it came from");
        }
        let levels = subparticles.map_or(0, |p| p.levels);
        let sub = &ck.fluid.subparticles;
        if sub.levels != levels || (levels > 0 && sub.len() != ck.fluid.len()) {
            anyhow::bail!("the checkpoint's sub-particles do not match the scene's");
        }
        if ck.emitters.len() != scene.emitter.len() || ck.boundary.len() != setup.boundary.len() {
            anyhow::bail!("the checkpoint's emitters or boundaries do not match the scene");
        }
        let mut state = backend.create(&params, &ck.fluid, &ck.boundary, setup.capacity)?;
        upload_noise(&backend, &mut state, turbulence.as_ref())?;
        let mut sim = Self {
            backend,
            state,
            params,
            turbulence,
            subparticles,
            bodies: setup.bodies,
            emitters: ck.emitters,
            scene,
            capacity: setup.capacity,
            speed_limit: setup.speed_limit,
            time: ck.time,
            step: ck.step,
            dt: ck.dt,
            removed: ck.removed,
            extremes: Extremes {
                max_speed: 0.0,
                max_acceleration: 0.0,
                first_non_finite: None,
                fastest: 0,
                removed: 0,
            },
            times: StageTimes::default(),
            profile: false,
            device_clock: false,
        };
        sim.reduce()?;
        Ok(sim)
    }

    /// Times every stage for [`Self::stage_times`]: by the backend's device clock where it
    /// has one (CUDA events or wgpu timestamp queries between the stages), else on the host with a wait for the backend
    /// after every stage, so that each is measured alone (GPU backends otherwise overlap them).
    pub fn set_profiling(&mut self, on: bool) {
        self.profile = on;
    }

    fn timed(
        &mut self,
        stage: Stage,
        f: impl FnOnce(&mut Self) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let t0 = Instant::now();
        f(self)?;
        if self.device_clock {
            self.backend.mark_time(stage as usize + 1)?;
        } else if self.profile {
            self.backend.sync()?;
        }
        self.times.0[stage as usize] = t0.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }

    /// Replaces the host's stage times by the device clock's, when it timed this step.
    fn read_device_clock(&mut self) -> anyhow::Result<()> {
        if self.device_clock {
            let ms = self.backend.marked_intervals_ms(Stage::ALL.len())?;
            self.times.0.copy_from_slice(&ms);
        }
        Ok(())
    }

    /// Advances one time step.
    pub fn step(&mut self) -> anyhow::Result<()> {
        let dt = self.dt;
        let half = 0.5 * dt;
        self.device_clock = self.profile && self.backend.mark_time(0)?;
        let keep = if self.time < self.scene.solver.settle_time as f64 {
            (-self.scene.solver.settle_damping * half).exp()
        } else {
            1.0
        };
        self.timed(Stage::KickDrift, |s| {
            s.backend
                .kick_drift(&mut s.state, &s.params, half, dt, keep)
        })?;
        let t_new = self.time + dt as f64;
        self.timed(Stage::Bodies, |s| {
            if s.bodies.is_empty() {
                return Ok(());
            }
            let poses: Vec<_> = s.bodies.iter().map(|m| m.pose(t_new)).collect();
            s.backend.move_bodies(&mut s.state, &s.params, &poses)
        })?;
        self.timed(Stage::Emit, |s| s.emit(dt))?;
        self.timed(Stage::Sort, |s| {
            if !s.bodies.is_empty() {
                s.backend.sort_boundary(&mut s.state, &s.params)?;
            }
            s.backend.sort_fluid(&mut s.state, &s.params)
        })?;
        self.timed(Stage::Density, |s| {
            s.backend.density(&mut s.state, &s.params, dt)
        })?;
        self.timed(Stage::Forces, |s| s.backend.forces(&mut s.state, &s.params))?;
        self.timed(Stage::WaveletEnergy, |s| match &s.turbulence {
            Some(t) => s.backend.wavelet_energy(&mut s.state, &s.params, t),
            None => Ok(()),
        })?;
        self.timed(Stage::TurbulenceForce, |s| match &s.turbulence {
            Some(t) if t.amplitude > 0.0 => {
                s.backend.turbulence_force(&mut s.state, &s.params, t, dt)
            }
            _ => Ok(()),
        })?;
        self.timed(Stage::SubParticles, |s| match &s.subparticles {
            Some(p) => s.backend.subparticles(&mut s.state, &s.params, p, dt),
            None => Ok(()),
        })?;
        self.timed(Stage::Kick, |s| {
            s.backend
                .kick_drift(&mut s.state, &s.params, half, 0.0, keep)
        })?;
        self.time = t_new;
        self.step += 1;
        self.timed(Stage::Reduce, Self::reduce)?;
        self.read_device_clock()?;
        self.check()?;
        self.dt = self.next_dt();
        Ok(())
    }

    fn emit(&mut self, dt: f32) -> anyhow::Result<()> {
        let mut new = FluidParticles::default();
        for (e, st) in self.scene.emitter.iter().zip(self.emitters.iter_mut()) {
            let room = self.capacity - self.params.n_fluid as usize - new.len();
            new.extend(&st.emit(
                e,
                self.time,
                dt,
                self.scene.particles.spacing,
                self.params.rest_density,
                room,
            ));
        }
        if !new.is_empty() {
            if let Some(p) = &self.subparticles {
                let first = self.params.n_fluid as usize;
                new.subparticles = SubParticles::new(p.levels, new.len(), p.seed, first);
            }
            self.backend
                .append_fluid(&mut self.state, &self.params, &new)?;
            self.params.n_fluid = self.backend.fluid_count(&self.state);
        }
        Ok(())
    }

    /// The backend's extremes, and the count of the particles its sorts kept.
    fn reduce(&mut self) -> anyhow::Result<()> {
        self.extremes = self.backend.extremes(&mut self.state, &self.params)?;
        self.params.n_fluid = self.backend.fluid_count(&self.state);
        self.removed += self.extremes.removed as u64;
        Ok(())
    }

    fn check(&self) -> anyhow::Result<()> {
        let e = self.extremes;
        if let Some(i) = e.first_non_finite {
            let f = self.backend.download_fluid(&self.state)?;
            return Err(RunError::NonFinite {
                step: self.step,
                time: self.time,
                particle: i,
                position: f.position[i as usize].into(),
            }
            .into());
        }
        if e.removed > 0 && self.scene.solver.on_exit == OnExit::Error {
            let left = self.backend.removed_fluid(&self.state)?;
            let (particle, position) = left.first().copied().unwrap_or_default();
            return Err(RunError::LeftDomain {
                step: self.step,
                time: self.time,
                particle,
                position: position.into(),
                count: e.removed,
            }
            .into());
        }
        if e.max_speed > self.speed_limit {
            let f = self.backend.download_fluid(&self.state)?;
            return Err(RunError::Exploded {
                step: self.step,
                time: self.time,
                particle: e.fastest,
                position: f.position[e.fastest as usize].into(),
                speed: e.max_speed,
                limit: self.speed_limit,
            }
            .into());
        }
        Ok(())
    }

    /// dt = min(cfl h / (c_0 + v_max), 0.25 sqrt(h / a_max), 0.125 h_s^2 / nu, max_dt)
    /// (Monaghan 1992 and Becker & Teschner 2007 conditions; the viscous one of Morris et al.
    /// 1997 with h_s = h / 2, the cubic spline's smoothing length, where there is a laminar
    /// viscosity nu).
    fn next_dt(&self) -> f32 {
        let p = &self.params;
        let cfl = self.scene.solver.cfl * p.h / (p.sound_speed + self.extremes.max_speed);
        let force = 0.25 * (p.h / self.extremes.max_acceleration.max(1e-6)).sqrt();
        let viscous = 0.125 * (0.5 * p.h) * (0.5 * p.h) / p.kinematic_viscosity;
        cfl.min(force).min(viscous).min(self.scene.solver.max_dt)
    }

    /// The state needed to resume (downloads from the backend).
    pub fn checkpoint(&self) -> anyhow::Result<Checkpoint> {
        Ok(Checkpoint {
            step: self.step,
            time: self.time,
            dt: self.dt,
            fluid: self.backend.download_fluid(&self.state)?,
            boundary: self.backend.download_boundary(&self.state)?,
            emitters: self.emitters.clone(),
            removed: self.removed,
            params_bytes: params_bytes(
                &self.params,
                self.turbulence.as_ref(),
                self.subparticles.as_ref(),
            ),
        })
    }

    /// Downloads the fluid particles.
    pub fn fluid(&self) -> anyhow::Result<FluidParticles> {
        self.backend.download_fluid(&self.state)
    }

    /// The liquid surface of the fluid as `spec` says, extracted by the backend
    /// ([`Backend::fluid_surface`]).
    pub fn fluid_surface(&self, spec: &SurfaceSpec) -> anyhow::Result<Mesh> {
        self.backend.fluid_surface(&self.state, &self.params, spec)
    }

    /// The liquid surface of the frame as `spec` says, extracted by the backend: the
    /// turbulence-aware surface of the vortex sub-particles where the scene has them
    /// ([`Backend::subparticle_surface`]), else the fluid's ([`Backend::fluid_surface`]).
    pub fn surface(&self, spec: &SurfaceSpec) -> anyhow::Result<Mesh> {
        match &self.subparticles {
            Some(sub) => self
                .backend
                .subparticle_surface(&self.state, &self.params, spec, sub),
            None => self.fluid_surface(spec),
        }
    }

    /// Downloads the boundary particles.
    pub fn boundary(&self) -> anyhow::Result<BoundaryParticles> {
        self.backend.download_boundary(&self.state)
    }

    /// The backend.
    pub fn backend(&self) -> &B {
        &self.backend
    }

    /// The run's state as the backend holds it, for reading it where it is (the wgpu
    /// backend's buffers, drawn by `wavesph view`).
    pub fn state(&self) -> &B::State {
        &self.state
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The current parameters.
    pub fn params(&self) -> &SimParams {
        &self.params
    }

    /// The vortex sub-particles, if the scene has a `[subparticles]` table.
    pub fn subparticles(&self) -> Option<&SubParticleParams> {
        self.subparticles.as_ref()
    }

    /// The turbulence parameters, if the scene has a `[turbulence]` table.
    pub fn turbulence(&self) -> Option<&TurbulenceParams> {
        self.turbulence.as_ref()
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The next time step (s).
    pub fn dt(&self) -> f32 {
        self.dt
    }

    /// Fluid particles removed so far, having left the domain.
    pub fn removed(&self) -> u64 {
        self.removed
    }

    /// Extremes after the last step.
    pub fn extremes(&self) -> Extremes {
        self.extremes
    }

    /// Milliseconds per stage of the last step.
    pub fn stage_times(&self) -> &StageTimes {
        &self.times
    }

    /// Whether the last step's [`Self::stage_times`] came from the backend's device clock.
    pub fn stage_times_on_device(&self) -> bool {
        self.device_clock
    }
}

/// The bytes a checkpoint records of the run's parameters.
fn params_bytes(
    params: &SimParams,
    turbulence: Option<&TurbulenceParams>,
    subparticles: Option<&SubParticleParams>,
) -> Vec<u8> {
    let mut bytes = bytemuck::bytes_of(params).to_vec();
    if let Some(t) = turbulence {
        bytes.extend_from_slice(bytemuck::bytes_of(t));
    }
    if let Some(p) = subparticles {
        bytes.extend_from_slice(bytemuck::bytes_of(p));
    }
    bytes
}

/// Builds the noise tile of Eq. 8 (Cook & DeRose 2005) and uploads it, when the turbulence
/// force is on.
fn upload_noise<B: Backend>(
    backend: &B,
    state: &mut B::State,
    turbulence: Option<&TurbulenceParams>,
) -> anyhow::Result<()> {
    match turbulence {
        Some(t) if t.amplitude > 0.0 => {
            let noise = WaveletNoise::new(t.tile_size as usize, t.seed as u64);
            backend.set_noise(state, noise.tile(), t.tile_size)
        }
        _ => Ok(()),
    }
}
