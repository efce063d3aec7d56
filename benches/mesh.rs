//! Surface extraction on the CPU (paper §3.5: the surface field of Eq. 12 for plain SPH
//! particles, then marching cubes), against the paper's 15 ms for 80,000 triangles on a GTX 580.
//!
//! The frame is a valley flood frame: the file named by `WAVESPH_MESH_FRAME`, else the newest
//! frame of `out/valley` (`wavesph run paper-scenes/valley.toml --steps 4200`), else the state
//! after 300 CPU steps of paper-scenes/valley.toml, simulated here. A lattice ball of 38,673
//! particles is timed as well. The valley frame is timed again with vortex sub-particles
//! (§3.4-3.5, Eq. 13-14) at L_max = 3 (the paper's Fig. 5(c), about 120 ms a step on the GPU
//! with the meshing of the sub-particles): every particle split to the finest level, on the
//! sub-particle surface's default grid of 0.25 spacings and on the plain surface's 0.5, and, when
//! the frame has a wavelet `energy` column (a run with `[turbulence]`), each particle split as
//! far as its own energy takes it.
//! With the `wgpu` feature (the default) and with `cuda`, the valley frame's surface is timed
//! on those backends too, where a device is found: `Backend::fluid_surface` on the frame
//! uploaded once (bounds, field and marching cubes on the device, the mesh downloaded), in the
//! `device surface/<backend>` group, and `Backend::subparticle_surface` of its sub-particles all
//! split on their default grid (splats, field and marching cubes on the device), in the
//! `device sub-particle surface/<backend>` group; both again on the sparse path
//! (`WAVESPH_SURFACE_BRICKS=1`, [`wavesph::mesh::device`]) in the `device surface bricks` and
//! `device sub-particle surface bricks` groups, with the share of the grid's nodes that lie in
//! marked bricks (computed on the host), and with the field gathered per brick
//! (`WAVESPH_SURFACE_BRICKS=tiled`) in the `... tiled bricks` groups.
//! `cargo bench --bench mesh`; the GPU groups alone:
//! `cargo bench --bench mesh --features cuda -- "device "`.

use criterion::{criterion_group, criterion_main, Criterion};
use glam::Vec3;
use std::path::{Path, PathBuf};
use std::time::Duration;
use wavesph::backend::cpu::CpuBackend;
use wavesph::backend::surface_path::SurfacePath;
use wavesph::backend::Backend;
use wavesph::io::{frames::OutputDir, ply};
use wavesph::mesh::device::{SurfaceParams, SURFACE_BRICK};
use wavesph::mesh::marching_cubes::marching_cubes;
use wavesph::mesh::surface_field::{particle_splats, surface_field, FieldGrid};
use wavesph::mesh::{SurfaceSpec, DEFAULT_CELL, DEFAULT_ISO};
use wavesph::params::SimParams;
use wavesph::particles::FluidParticles;
use wavesph::scene::Scene;
use wavesph::setup;
use wavesph::sim::Simulation;
use wavesph::subparticles::cascade::{cascade_energy, particle_radius};
use wavesph::subparticles::surface::{default_cell, splat_reach, splats};
use wavesph::subparticles::{Model, SubParticleParams, SubParticles};

/// The valley frame's particle positions, their wavelet energies if the frame has them (a run
/// with a `[turbulence]` table), and where they came from.
fn valley_frame(scene: &Scene, root: &Path) -> (Vec<Vec3>, Option<Vec<f32>>, String) {
    let file = std::env::var_os("WAVESPH_MESH_FRAME")
        .map(PathBuf::from)
        .or_else(|| {
            let out = OutputDir::new(&root.join("out/valley"), false);
            let newest = out.frames().ok()?.last().copied()?;
            Some(out.ply(newest))
        });
    if let Some(file) = file {
        let points = ply::read_points(&file).expect("the frame reads");
        let [x, y, z] = ["x", "y", "z"].map(|c| points.column(c).expect("positions"));
        let positions = (0..points.len())
            .map(|i| Vec3::new(x[i], y[i], z[i]))
            .collect();
        let energy = points
            .column("energy")
            .filter(|e| e.iter().any(|&e| e > 0.0))
            .map(<[f32]>::to_vec);
        return (positions, energy, file.display().to_string());
    }
    let mut sim = Simulation::new(CpuBackend, scene.clone()).expect("the valley sets up");
    for _ in 0..300 {
        sim.step().expect("the step succeeds");
    }
    let fluid = sim.fluid().expect("the fluid downloads");
    (fluid.position, None, "300 CPU steps".to_string())
}

fn lattice_ball(radius: f32, dp: f32) -> Vec<Vec3> {
    let n = (radius / dp).ceil() as i32;
    let mut out = Vec::new();
    for k in -n..=n {
        for j in -n..=n {
            for i in -n..=n {
                let p = Vec3::new(i as f32, j as f32, k as f32) * dp;
                if p.length() < radius {
                    out.push(p);
                }
            }
        }
    }
    out
}

fn bench_surface(c: &mut Criterion, name: &str, spec: &SurfaceSpec, positions: &[Vec3]) {
    let splats = particle_splats(positions, spec.support, spec.volume);
    let field = surface_field(&splats, &spec.grid);
    let mesh = marching_cubes(&field, spec.iso).expect("the frame's mesh fits u32 indices");
    let [nx, ny, nz] = field.dims;
    let what = format!(
        "{name} ({} particles, {nx} x {ny} x {nz} nodes, {} triangles)",
        positions.len(),
        mesh.triangles.len()
    );
    c.bench_function(&format!("surface field/{what}"), |b| {
        b.iter(|| surface_field(&splats, &spec.grid))
    });
    c.bench_function(&format!("marching cubes/{what}"), |b| {
        b.iter(|| marching_cubes(&field, spec.iso))
    });
    c.bench_function(&format!("field + marching cubes/{what}"), |b| {
        b.iter(|| spec.fluid_surface(positions))
    });
}

/// Levels of the valley frame's sub-particles.
const LEVELS: u32 = 3;

/// The sub-particles of `positions` for the surface `spec`, [`LEVELS`] levels: with `energy`,
/// each particle's levels hold the pure cascade of its wavelet energy (Eq. 10) and split down
/// to e_cri = 1e-3 m^2/s^2 (Eq. 13); without, every particle is split to the finest level.
fn split(
    spec: &SurfaceSpec,
    positions: &[Vec3],
    energy: Option<&[f32]>,
) -> (SubParticleParams, SubParticles) {
    let params = SubParticleParams {
        levels: LEVELS,
        model: Model::Paper as u32,
        seed: 0,
        e_cri: 1e-3,
        r0: particle_radius(spec.volume),
        support: spec.support,
        volume: spec.volume,
        viscosity: 0.0,
    };
    let mut sub = SubParticles::new(LEVELS, positions.len(), 0, 0);
    match energy {
        Some(e) => {
            for (row, &e0) in sub.energy.chunks_mut(LEVELS as usize).zip(e) {
                for (l, held) in row.iter_mut().enumerate() {
                    *held = cascade_energy(e0, l as u32);
                }
            }
        }
        None => sub.energy.fill(1.0),
    }
    (params, sub)
}

/// The surface of `positions` split into sub-particles ([`split`]) on a grid of `cell` particle
/// spacings: splats (Eq. 14), field, marching cubes.
fn bench_subparticles(
    c: &mut Criterion,
    spec: &SurfaceSpec,
    positions: &[Vec3],
    energy: Option<&[f32]>,
    dp: f32,
    cell: f32,
) {
    let (params, sub) = split(spec, positions, energy);
    let split = match energy {
        Some(_) => "split by energy",
        None => "all split",
    };
    let spec = SurfaceSpec {
        grid: FieldGrid {
            cell: cell * dp,
            ..spec.grid
        },
        ..*spec
    };
    let s = splats(positions, &sub, &params);
    let field = surface_field(&s, &spec.grid);
    let mesh = marching_cubes(&field, spec.iso).expect("the frame's mesh fits u32 indices");
    let [nx, ny, nz] = field.dims;
    let what = format!("valley, sub-particles {split}, {cell} dp");
    eprintln!(
        "{what}: L_max {LEVELS}, {} splats, {nx} x {ny} x {nz} nodes, {} triangles",
        s.len(),
        mesh.triangles.len()
    );
    c.bench_function(&format!("splats/{what}"), |b| {
        b.iter(|| splats(positions, &sub, &params))
    });
    c.bench_function(&format!("surface field/{what}"), |b| {
        b.iter(|| surface_field(&s, &spec.grid))
    });
    c.bench_function(&format!("splats + field + marching cubes/{what}"), |b| {
        b.iter(|| spec.mesh(&splats(positions, &sub, &params)))
    });
}

/// The share of the grid's nodes in the bricks that the sparse path marks for particles at
/// `positions` whose splats reach `reach`, as text.
fn marked_share(spec: &SurfaceSpec, positions: &[Vec3], reach: f32) -> String {
    let finite = positions.iter().filter(|x| x.is_finite());
    let (lo, hi) = finite.fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &x| {
        (lo.min(x), hi.max(x))
    });
    match SurfaceParams::reaching(spec, lo, hi, reach) {
        Ok(Some(grid)) => {
            let marked = grid.marked_bricks(positions).iter().filter(|&&m| m).count();
            let nodes = marked as f64 * SURFACE_BRICK.pow(3) as f64;
            format!(
                "{marked} of {} bricks of {SURFACE_BRICK}^3 marked, {:.1}% of the {} nodes",
                grid.brick_count(),
                100.0 * nodes / grid.nodes() as f64,
                grid.nodes()
            )
        }
        _ => "no grid".to_string(),
    }
}

/// The surface of `positions` extracted by `backend` from the state it uploads them to (with
/// the scene's boundary), which sorts them once: what `wavesph run --mesh` pays per frame. With
/// `split`, the turbulence-aware surface of those sub-particles. `path` names the backend's
/// surface path in the group (nothing for the dense one).
fn bench_device<B: Backend>(
    c: &mut Criterion,
    backend: &B,
    path: SurfacePath,
    setup: &setup::Setup,
    spec: &SurfaceSpec,
    positions: &[Vec3],
    split: Option<&(SubParticleParams, SubParticles)>,
) {
    let n = positions.len();
    let mut fluid = FluidParticles::at_rest(
        positions.to_vec(),
        vec![Vec3::ZERO; n],
        setup.params.rest_density,
    );
    if let Some((_, sub)) = split {
        fluid.subparticles = sub.clone();
    }
    let params = SimParams {
        n_fluid: n as u32,
        ..setup.params
    };
    let state = backend
        .create(&params, &fluid, &setup.boundary, n)
        .expect("the frame uploads");
    let surface = || {
        match split {
            Some((sub, _)) => backend.subparticle_surface(&state, &params, spec, sub),
            None => backend.fluid_surface(&state, &params, spec),
        }
        .expect("the surface extracts")
    };
    let (group, frame) = match split {
        Some(_) => (
            "device sub-particle surface",
            format!(
                "valley, sub-particles all split, {} dp",
                default_cell(LEVELS)
            ),
        ),
        None => ("device surface", "valley frame".to_string()),
    };
    let what = format!(
        "{frame} ({n} particles, {} triangles)",
        surface().triangles.len()
    );
    eprintln!("{}: {}", backend.name(), backend.device());
    let group = match path {
        SurfacePath::Dense => group.to_string(),
        SurfacePath::Bricks | SurfacePath::TiledBricks => {
            let reach = split.map_or(spec.support, |(sub, _)| splat_reach(sub));
            eprintln!(
                "{group} bricks, {frame}: {}",
                marked_share(spec, positions, reach)
            );
            match path {
                SurfacePath::TiledBricks => format!("{group} tiled bricks"),
                _ => format!("{group} bricks"),
            }
        }
    };
    c.bench_function(&format!("{group}/{}/{what}", backend.name()), |b| {
        b.iter(surface)
    });
}

/// The plain and the sub-particle surface of the valley frame on the dense and the sparse path
/// of the backends `open` opens for each path (plain surfaces first), or the error that none
/// opened.
fn bench_device_surfaces<B: Backend>(
    c: &mut Criterion,
    open: impl Fn(SurfacePath) -> anyhow::Result<B>,
    setup: &setup::Setup,
    spec: &SurfaceSpec,
    positions: &[Vec3],
    dp: f32,
) -> anyhow::Result<()> {
    let paths = [
        SurfacePath::Dense,
        SurfacePath::Bricks,
        SurfacePath::TiledBricks,
    ];
    let backends = paths
        .iter()
        .map(|&path| Ok((open(path)?, path)))
        .collect::<anyhow::Result<Vec<_>>>()?;
    for (backend, path) in &backends {
        bench_device(c, backend, *path, setup, spec, positions, None);
    }
    let fine = SurfaceSpec {
        grid: FieldGrid {
            cell: default_cell(LEVELS) * dp,
            ..spec.grid
        },
        ..*spec
    };
    let all_split = split(spec, positions, None);
    for (backend, path) in &backends {
        bench_device(c, backend, *path, setup, &fine, positions, Some(&all_split));
    }
    Ok(())
}

fn mesh(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = Scene::load(&root.join("paper-scenes/valley.toml")).expect("valley.toml loads");
    let valley = setup::build(&scene).expect("the valley sets up");
    let dp = scene.particles.spacing;
    let spec = SurfaceSpec::for_run(&valley.params, DEFAULT_CELL * dp, DEFAULT_ISO);
    let (positions, energy, source) = valley_frame(&scene, root);
    eprintln!("valley frame: {source}");
    bench_surface(c, "valley frame", &spec, &positions);
    #[cfg(feature = "wgpu")]
    if let Err(e) = bench_device_surfaces(
        c,
        |path| wavesph::backend::wgpu::WgpuBackend::new().map(|b| b.with_surface_path(path)),
        &valley,
        &spec,
        &positions,
        dp,
    ) {
        eprintln!("no wgpu surface benchmark: {e:#}");
    }
    #[cfg(feature = "cuda")]
    if let Err(e) = bench_device_surfaces(
        c,
        |path| wavesph::backend::cuda::CudaBackend::new().map(|b| b.with_surface_path(path)),
        &valley,
        &spec,
        &positions,
        dp,
    ) {
        eprintln!("no CUDA surface benchmark: {e:#}");
    }
    for cell in [default_cell(LEVELS), DEFAULT_CELL] {
        bench_subparticles(c, &spec, &positions, None, dp, cell);
    }
    if let Some(e) = &energy {
        bench_subparticles(c, &spec, &positions, Some(e), dp, default_cell(LEVELS));
    }
    let ball = SurfaceSpec {
        grid: FieldGrid {
            walls: None,
            ..spec.grid
        },
        ..spec
    };
    bench_surface(c, "lattice ball", &ball, &lattice_ball(21.0 * dp, dp));
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = mesh
}
criterion_main!(benches);
