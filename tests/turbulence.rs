//! Particle wavelet turbulence (paper §3.2-3.3) on the CPU reference backend: the particle
//! wavelet energy against the grid reference of Fig. 1, and runs with the turbulence force on
//! against plain SPH. The noise, curl and band sum are tested with their modules.

mod common;

use common::scenes::{self, run_on_cpu as run};
use glam::Vec3;
use wavesph::backend::cpu::CpuBackend;
use wavesph::backend::{Backend, StepDt};
use wavesph::params::{SimParams, TurbulenceParams};
use wavesph::particles::FluidParticles;
use wavesph::scene::{Scene, Turbulence};
use wavesph::setup;
use wavesph::sim::Simulation;
use wavesph::turbulence::comparison::Comparison;
use wavesph::turbulence::force::TurbulenceModel;
use wavesph::turbulence::vorticity;

/// The analytic field: a Taylor-Green vortex of wavelength 4 spacings (near the wavelet's
/// peak wavelength of 3) under a Gaussian envelope of width 3 spacings centred off the block's
/// centre, so that its small-scale energy has one place to peak.
fn vortex(x: Vec3) -> Vec3 {
    let centre = Vec3::new(0.21, 0.25, 0.23);
    let k = std::f32::consts::TAU / 0.08;
    let envelope = (-(x - centre).length_squared() / (2.0 * 0.06 * 0.06)).exp();
    let (s, c) = (
        (k * x).to_array().map(f32::sin),
        (k * x).to_array().map(f32::cos),
    );
    Vec3::new(s[0] * c[1] * c[2], -c[0] * s[1] * c[2], 0.0) * envelope
}

/// The still block carrying the analytic vortex, its particle wavelet energy (Eq. 6) computed
/// on the CPU: the particles, the run's and the turbulence's parameters, and the spacing.
fn vortex_energy() -> (FluidParticles, SimParams, TurbulenceParams, f32) {
    let scene = scenes::load("still-block");
    let dp = scene.particles.spacing;
    let setup = setup::build(&scene).unwrap();
    let (p, t) = (setup.params, TurbulenceParams::from_scene(&scene).unwrap());
    let mut fluid = setup.fluid;
    fluid.velocity = fluid.position.iter().map(|&x| vortex(x)).collect();
    let b = CpuBackend;
    let mut s = b.create(&p, &fluid, &setup.boundary, fluid.len()).unwrap();
    b.density(&mut s, &p, StepDt::Host(0.0)).unwrap();
    b.wavelet_energy(&mut s, &p, &t).unwrap();
    let f = b.download_fluid(&s).unwrap();
    (f, p, t, dp)
}

/// docs/validation.md "Wavelet turbulence", paper Fig. 1: on particles carrying the analytic
/// vortex, the particle wavelet energy (Eq. 6) and the grid reference (the velocities
/// projected onto a grid of half a spacing, Eq. 3, and transformed there, Eq. 5) correlate at
/// r >= 0.9 over the particles, and the two fields peak within one support radius h of each
/// other.
#[test]
fn particle_energy_follows_the_grid_reference() {
    let (f, p, t, dp) = vortex_energy();
    let c = Comparison::new(&f, &p, &t, 0.5 * dp);
    assert_eq!(
        c.inside,
        f.len(),
        "every particle is inside the grid's fluid"
    );
    let apart = c.peaks_apart(&f).unwrap();
    println!(
        "r = {:.4}; peaks {:.2} h apart; mean energy {:e} (particles) vs {:e} (grid)",
        c.r,
        apart / p.h,
        c.mean_particles,
        c.mean_grid
    );
    assert!(c.r >= 0.9, "Pearson r = {}", c.r);
    assert!(apart <= p.h, "peaks {apart} m apart");
}

/// The pictures of Fig. 1: the mid-plane slice shows the particle energy exactly where the
/// grid has fluid, on one scale whose top is the larger of the two slices' maxima.
#[test]
fn the_fig1_slice_shows_both_energies_on_one_scale() {
    let (f, p, t, dp) = vortex_energy();
    let slice = Comparison::new(&f, &p, &t, 0.5 * dp).mid_slice(&f, &p);
    let [nx, ny] = slice.dims;
    assert_eq!(
        (slice.grid.len(), slice.particles.len()),
        (nx * ny, nx * ny)
    );
    for (g, q) in slice.grid.iter().zip(&slice.particles) {
        assert_eq!(g.is_some(), q.is_some(), "both show the same fluid");
    }
    let most = |v: &[Option<f32>]| v.iter().flatten().fold(0.0f32, |m, &e| m.max(e));
    assert_eq!(slice.top, most(&slice.grid).max(most(&slice.particles)));
    assert!(slice.top > 0.0);
    let inside = slice.grid.iter().flatten().count();
    assert!(
        inside > nx * ny / 4,
        "the block fills the middle of the plane: {inside} of {} nodes",
        nx * ny
    );
}

/// The dam break with a ball of tests/scenes/dam-break-with-ball.toml (the parity suite's
/// scene) and, optionally, a turbulence table.
fn small(turbulence: Option<Turbulence>) -> Scene {
    let mut scene = scenes::load("dam-break-with-ball");
    scene.turbulence = turbulence;
    scene.validate("dam-break-with-ball.toml").unwrap();
    scene
}

fn turbulent(amplitude: f32, seed: u32) -> Option<Turbulence> {
    Some(Turbulence {
        amplitude,
        model: TurbulenceModel::Paper,
        tile_size: 16,
        seed,
        ..Default::default()
    })
}

/// Everything but the wavelet energy and the synthesised velocity.
fn without_energy(f: &FluidParticles) -> FluidParticles {
    FluidParticles {
        wavelet_energy: Vec::new(),
        synthesis_velocity: Vec::new(),
        ..f.clone()
    }
}

/// A `[turbulence]` table with amplitude 0 computes the wavelet energy and leaves the run
/// the plain SPH run bit for bit, time step included.
#[test]
fn amplitude_zero_is_the_plain_run_bit_for_bit() {
    let plain = run(small(None), 60);
    let measured = run(small(turbulent(0.0, 1)), 60);
    let (a, b) = (plain.fluid().unwrap(), measured.fluid().unwrap());
    assert_eq!(without_energy(&a), without_energy(&b));
    assert_eq!(plain.time().to_bits(), measured.time().to_bits());
    assert!(
        a.wavelet_energy.iter().all(|&e| e == 0.0),
        "no table, no energy"
    );
    assert!(
        b.wavelet_energy.iter().any(|&e| e > 0.0),
        "the flow has wavelet energy"
    );
}

/// The noise tile comes from the seed alone: two runs with the same seed agree bit for bit,
/// another seed gives another run, and the turbulence force adds small-scale motion: after 80
/// steps at A = 0.5 s/m, near this scene's stability limit (`wavesph::turbulence::force`), the
/// mean SPH vorticity exceeds the plain run's by more than 2%.
#[test]
fn the_same_seed_gives_the_same_run_and_the_force_adds_vorticity() {
    let steps = 80;
    let a = run(small(turbulent(0.5, 3)), steps).fluid().unwrap();
    let b = run(small(turbulent(0.5, 3)), steps).fluid().unwrap();
    assert_eq!(a, b);
    let c = run(small(turbulent(0.5, 4)), steps).fluid().unwrap();
    assert_ne!(a.position, c.position);
    let plain = run(small(None), steps);
    let p = *plain.params();
    let mean = |f: &FluidParticles| vorticity::mean_magnitude(&vorticity::vorticity(f, &p));
    let (turbulent, still) = (mean(&a), mean(&plain.fluid().unwrap()));
    println!("mean |omega|: {turbulent:.4} 1/s with turbulence, {still:.4} 1/s without");
    assert!(turbulent > 1.02 * still, "{turbulent} vs {still}");
}

/// A run with turbulence resumed from a checkpoint continues bit for bit (the noise tile is
/// rebuilt from the seed), and a checkpoint is refused by a scene with other turbulence.
#[test]
fn a_turbulent_run_resumes_exactly() {
    let scene = small(turbulent(0.5, 3));
    let whole = run(scene.clone(), 30);
    let first = run(scene.clone(), 12);
    let ck = first.checkpoint().unwrap();
    let other = small(turbulent(0.5, 9));
    let refused = Simulation::resume(CpuBackend, other, ck.clone())
        .err()
        .unwrap();
    assert!(
        refused.to_string().contains("different scene parameters"),
        "{refused}"
    );
    let mut second = Simulation::resume(CpuBackend, scene, ck).unwrap();
    for _ in 12..30 {
        second.step().unwrap();
    }
    assert_eq!(second.time(), whole.time());
    assert_eq!(second.fluid().unwrap(), whole.fluid().unwrap());
}

/// `wavesph spectrum` writes the grid and particle slices as PNGs of one size and prints the
/// correlation, the peaks and the mean vorticity; a scene without a `[turbulence]` table is
/// analysed at the default scale.
#[test]
fn spectrum_writes_both_slices_and_prints_the_agreement() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scenes::path("dam-break-with-ball");
    let out = dir.path().join("spectrum");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_wavesph"))
        .args([
            "spectrum",
            scene.to_str().unwrap(),
            "--step",
            "20",
            "--out",
            "spectrum",
        ])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for line in [
        "after 20 steps",
        "Pearson r at the particles: ",
        "peak ",
        "mean vorticity",
    ] {
        assert!(text.contains(line), "`{line}` not in:\n{text}");
    }
    let (grid, particles) = (
        image::open(out.join("energy-grid.png")).unwrap(),
        image::open(out.join("energy-particles.png")).unwrap(),
    );
    assert_eq!(
        (grid.width(), grid.height()),
        (particles.width(), particles.height())
    );
    assert!(grid.width() >= 256);
}

fn synthesis(amplitude: f32) -> Option<Turbulence> {
    Some(Turbulence {
        amplitude,
        model: TurbulenceModel::Synthesis,
        tile_size: 16,
        seed: 3,
        ..Default::default()
    })
}

/// The synthesis model adds small-scale motion without the paper's runaway: where Eq. 9
/// taken literally at A = 0.5 s/m blows up within 240 steps, the synthesis at A = 0.5 runs
/// them, and the particles' motion u + d turns faster than plain SPH's, its mean |omega| more
/// than 20% above. A particle without wavelet energy is given no synthesised velocity.
#[test]
fn the_synthesis_adds_vorticity_where_the_paper_force_runs_away() {
    let steps = 240;
    let mut paper = Simulation::new(CpuBackend, small(turbulent(0.5, 3))).unwrap();
    let blown = (0..steps).find_map(|_| paper.step().err());
    assert!(blown.is_some(), "the literal Eq. 9 ran {steps} steps");
    let plain = run(small(None), steps);
    let synthesised = run(small(synthesis(0.5)), steps).fluid().unwrap();
    let p = *plain.params();
    let mean = |f: &FluidParticles| vorticity::mean_magnitude(&vorticity::vorticity(f, &p));
    let (turbulent, still) = (mean(&synthesised.moving()), mean(&plain.fluid().unwrap()));
    println!(
        "mean |omega| of u + d: {turbulent:.4} 1/s with the synthesis, {still:.4} 1/s without"
    );
    assert!(turbulent > 1.2 * still, "{turbulent} vs {still}");
    for (e, d) in synthesised
        .wavelet_energy
        .iter()
        .zip(&synthesised.synthesis_velocity)
    {
        assert!(*e > 0.0 || *d == Vec3::ZERO);
    }
}
