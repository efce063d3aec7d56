//! Particle wavelet turbulence (paper §3.2-3.3) on the CPU reference backend: the particle
//! wavelet energy against the grid reference of Fig. 1, and runs with the turbulence force on
//! against plain SPH. The noise, curl and band sum are tested with their modules.

use glam::Vec3;
use wavesph::backend::cpu::CpuBackend;
use wavesph::backend::Backend;
use wavesph::params::TurbulenceParams;
use wavesph::particles::FluidParticles;
use wavesph::scene::{Scene, Turbulence};
use wavesph::setup;
use wavesph::sim::Simulation;
use wavesph::turbulence::force::TurbulenceModel;
use wavesph::turbulence::grid_reference::{pearson, VelocityGrid};
use wavesph::turbulence::vorticity;

fn parse(text: &str) -> Scene {
    let scene = Scene::parse(text, "test.toml").unwrap();
    scene.validate("test.toml").unwrap();
    scene
}

/// A 20^3 block of still particles, no gravity, no walls, at the default wavelet scale.
const BLOCK: &str = r#"
    [domain]
    min = [0.0, 0.0, 0.0]
    max = [0.48, 0.48, 0.48]
    [particles]
    spacing = 0.02
    [solver]
    gravity = [0.0, 0.0, 0.0]
    sound_speed = 10.0
    [[fluid]]
    min = [0.04, 0.04, 0.04]
    max = [0.44, 0.44, 0.44]
    [turbulence]
"#;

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

/// VALIDATION.md "Wavelet turbulence", paper Fig. 1: on particles carrying the analytic
/// vortex, the particle wavelet energy (Eq. 6) and the grid reference (the velocities
/// projected onto a grid of half a spacing, Eq. 3, and transformed there, Eq. 5) correlate at
/// r >= 0.9 over the particles, and the two fields peak within one support radius h of each
/// other.
#[test]
fn particle_energy_follows_the_grid_reference() {
    let scene = parse(BLOCK);
    let dp = scene.particles.spacing;
    let setup = setup::build(&scene).unwrap();
    let (p, t) = (setup.params, TurbulenceParams::from_scene(&scene).unwrap());
    let mut fluid = setup.fluid;
    fluid.velocity = fluid.position.iter().map(|&x| vortex(x)).collect();
    let b = CpuBackend;
    let mut s = b.create(&p, &fluid, &setup.boundary, fluid.len()).unwrap();
    b.density(&mut s, &p, 0.0).unwrap();
    b.wavelet_energy(&mut s, &p, &t).unwrap();
    let f = b.download_fluid(&s).unwrap();
    let grid = VelocityGrid::project(&f, &p, 0.5 * dp).energy(&p, &t);
    let on_grid: Vec<f32> = f
        .position
        .iter()
        .map(|&x| {
            grid.at(x)
                .expect("every particle is inside the grid's fluid")
        })
        .collect();
    let as_f64 = |v: &[f32]| v.iter().map(|&e| e as f64).collect::<Vec<_>>();
    let r = pearson(&as_f64(&f.energy), &as_f64(&on_grid));
    let peak = |v: &[f32]| {
        let i = (0..v.len()).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
        f.position[i]
    };
    let (pp, pg) = (peak(&f.energy), peak(&on_grid));
    let (mp, mg) = (
        f.energy.iter().sum::<f32>() / f.len() as f32,
        on_grid.iter().sum::<f32>() / f.len() as f32,
    );
    println!(
        "r = {r:.4}; peaks at {pp} (particles) and {pg} (grid), {:.2} h apart; mean energy {mp:e} vs {mg:e}",
        pp.distance(pg) / p.h
    );
    assert!(r >= 0.9, "Pearson r = {r}");
    assert!(pp.distance(pg) <= p.h, "peaks {pp} and {pg}");
}

/// A small dam break with a moving ball (the parity suite's scene) and, optionally, a
/// turbulence table.
fn small(turbulence: Option<Turbulence>) -> Scene {
    let mut scene = parse(
        r#"
        [domain]
        min = [0.0, 0.0, 0.0]
        max = [0.6, 0.4, 0.12]
        [particles]
        spacing = 0.02
        [solver]
        boundary_viscosity = 0.1
        [[fluid]]
        min = [0.0, 0.0, 0.0]
        max = [0.2, 0.3, 0.12]
        [[boundary]]
        type = "box"
        min = [0.0, 0.0, 0.0]
        max = [0.6, 0.4, 0.12]
        [[boundary]]
        type = "moving-sphere"
        center = [0.4, 0.08, 0.06]
        radius = 0.05
        velocity = [-0.2, 0.0, 0.0]
    "#,
    );
    scene.turbulence = turbulence;
    scene.validate("test.toml").unwrap();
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

fn run(scene: Scene, steps: usize) -> Simulation<CpuBackend> {
    let mut sim = Simulation::new(CpuBackend, scene).unwrap();
    for _ in 0..steps {
        sim.step().unwrap();
    }
    sim
}

/// Everything but the wavelet energy and the synthesised velocity.
fn without_energy(f: &FluidParticles) -> FluidParticles {
    FluidParticles {
        energy: Vec::new(),
        turbulence: Vec::new(),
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
    assert!(a.energy.iter().all(|&e| e == 0.0), "no table, no energy");
    assert!(
        b.energy.iter().any(|&e| e > 0.0),
        "the flow has wavelet energy"
    );
}

/// The noise tile comes from the seed alone: two runs with the same seed agree bit for bit,
/// another seed gives another run, and the turbulence force adds small-scale motion: the
/// mean SPH vorticity rises above the plain run's (by 4% after 80 steps at A = 0.5 s/m, near
/// this scene's stability limit: the run blows up after about 120 steps, see
/// `wavesph::turbulence::force`).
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
    let scene = dir.path().join("scene.toml");
    std::fs::write(
        &scene,
        r#"
        [domain]
        min = [0.0, 0.0, 0.0]
        max = [0.6, 0.4, 0.12]
        [particles]
        spacing = 0.02
        [[fluid]]
        min = [0.0, 0.0, 0.0]
        max = [0.2, 0.3, 0.12]
        [[boundary]]
        type = "box"
        min = [0.0, 0.0, 0.0]
        max = [0.6, 0.4, 0.12]
    "#,
    )
    .unwrap();
    let out = dir.path().join("spectrum");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_wavesph"))
        .args([
            "spectrum",
            "scene.toml",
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
/// them, and the particles' motion u + d turns faster than plain SPH's: mean |omega| 7.50 1/s
/// against 5.92 (the test asks for 20% more). A particle without wavelet energy is given no
/// synthesised velocity.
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
    for (e, d) in synthesised.energy.iter().zip(&synthesised.turbulence) {
        assert!(*e > 0.0 || *d == Vec3::ZERO);
    }
}
