//! The parity suite against the wgpu backend, on whatever adapter wgpu finds (Mesa lavapipe
//! in CI, `WGPU_BACKEND=vulkan`). Without an adapter each test says so and passes; any other
//! failure to start the backend fails the test.
#![cfg(feature = "wgpu")]

mod common;

use bytemuck::Zeroable;
use common::parity;
use glam::Vec3;
use rand::{Rng, SeedableRng};
use wavesph::backend::cpu::CpuBackend;
use wavesph::backend::wgpu::{NoAdapter, WgpuBackend};
use wavesph::backend::{Backend, Extremes};
use wavesph::params::{SimParams, TurbulenceModel};
use wavesph::particles::{BoundaryParticles, FluidParticles};
use wavesph::sph::grid::GridSpec;
use wavesph::subparticles::Model;

/// The backend, or `None` after printing that there is no adapter.
fn started(opened: anyhow::Result<WgpuBackend>) -> Option<WgpuBackend> {
    match opened {
        Ok(b) => {
            println!("wgpu device: {}", b.device());
            Some(b)
        }
        Err(e) => match e.downcast_ref::<NoAdapter>() {
            Some(none) => {
                println!("skipped: no wgpu adapter ({})", none.reason);
                None
            }
            None => panic!("the wgpu backend did not start: {e:#}"),
        },
    }
}

fn backend() -> Option<WgpuBackend> {
    started(WgpuBackend::new())
}

#[test]
fn sort() {
    if let Some(b) = backend() {
        parity::sort_matches_cpu(&b);
    }
}

#[test]
fn density() {
    if let Some(b) = backend() {
        parity::density_matches_cpu(&b);
    }
}

#[test]
fn forces() {
    if let Some(b) = backend() {
        parity::forces_match_cpu(&b);
    }
}

#[test]
fn continuity_density() {
    if let Some(b) = backend() {
        parity::continuity_density_matches_cpu(&b);
    }
}

#[test]
fn wall_forces() {
    if let Some(b) = backend() {
        parity::wall_forces_match_cpu(&b);
    }
}

#[test]
fn walls_run() {
    if let Some(b) = backend() {
        parity::walls_run_matches_cpu(b);
    }
}

#[test]
fn kick_drift() {
    if let Some(b) = backend() {
        parity::kick_drift_matches_cpu(&b);
    }
}

#[test]
fn run() {
    if let Some(b) = backend() {
        parity::run_matches_cpu(b);
    }
}

#[test]
fn wavelet_energy() {
    if let Some(b) = backend() {
        parity::wavelet_energy_matches_cpu(&b);
    }
}

#[test]
fn turbulence_force_paper() {
    if let Some(b) = backend() {
        parity::turbulence_force_matches_cpu(&b, TurbulenceModel::Paper);
    }
}

#[test]
fn turbulence_force_synthesis() {
    if let Some(b) = backend() {
        parity::turbulence_force_matches_cpu(&b, TurbulenceModel::Synthesis);
    }
}

#[test]
fn turbulent_run_paper() {
    if let Some(b) = backend() {
        parity::turbulent_run_matches_cpu(b, TurbulenceModel::Paper);
    }
}

#[test]
fn turbulent_run_synthesis() {
    if let Some(b) = backend() {
        parity::turbulent_run_matches_cpu(b, TurbulenceModel::Synthesis);
    }
}

#[test]
fn surface() {
    if let Some(b) = backend() {
        parity::surface_matches_cpu(&b);
    }
}

#[test]
fn subparticle_surface() {
    if let Some(b) = backend() {
        parity::subparticle_surface_matches_cpu(&b);
    }
}

/// The suite's sort, forces, surface and run with dispatches in rows of 7 workgroups, the path that
/// grids beyond the adapter's 65,535 workgroups per dimension take.
#[test]
fn rows_of_workgroups() {
    let Some(b) = started(WgpuBackend::with_row_limit(7)) else {
        return;
    };
    parity::sort_matches_cpu(&b);
    parity::forces_match_cpu(&b);
    parity::surface_matches_cpu(&b);
    parity::run_matches_cpu(b);
}

/// The state after density and forces on `b`, its extremes and its download.
fn reduced<B: Backend>(b: &B, state: &parity::Flowing) -> (Extremes, FluidParticles) {
    let p = &state.params;
    let mut s = b
        .create(p, &state.fluid, &state.boundary, state.capacity)
        .unwrap();
    b.density(&mut s, p, 0.0).unwrap();
    b.boundary_pressure(&mut s, p).unwrap();
    b.forces(&mut s, p).unwrap();
    (b.extremes(&s, p).unwrap(), b.download_fluid(&s).unwrap())
}

/// The lowest index whose position, velocity or acceleration is not finite.
fn first_non_finite(f: &FluidParticles) -> Option<u32> {
    (0..f.len())
        .find(|&i| {
            !(f.position[i].is_finite()
                && f.velocity[i].is_finite()
                && f.acceleration[i].is_finite())
        })
        .map(|i| i as u32)
}

/// The device reduction: the CPU's maxima, the fastest particle, and the first non-finite
/// particle (in the device's order) once a velocity is NaN.
#[test]
fn extremes() {
    let Some(b) = backend() else {
        return;
    };
    let mut state = parity::flowing(40);
    let (cpu, _) = reduced(&CpuBackend, &state);
    let (dev, f) = reduced(&b, &state);
    assert!(
        parity::close(cpu.max_speed, dev.max_speed, 1e-6, 0.0),
        "{cpu:?} vs {dev:?}"
    );
    assert!(
        (cpu.max_acceleration - dev.max_acceleration).abs()
            <= parity::FORCE_TOL * cpu.max_acceleration,
        "{cpu:?} vs {dev:?}"
    );
    assert_eq!(dev.first_non_finite, None);
    let fastest = f.velocity[dev.fastest as usize].length();
    assert!(parity::close(fastest, dev.max_speed, 1e-6, 0.0), "{dev:?}");
    state.fluid.velocity[123].y = f32::NAN;
    let (dev, f) = reduced(&b, &state);
    assert!(dev.first_non_finite.is_some());
    assert_eq!(dev.first_non_finite, first_non_finite(&f));
}

/// `n` random positions, some outside the grid of [`sort_on_a_large_grid`].
fn scattered(n: usize, seed: u64) -> Vec<Vec3> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    (0..n)
        .map(|_| Vec3::new(rng.random(), rng.random(), rng.random()) * 4.6 - 0.1)
        .collect()
}

/// Fluid particles whose every field is a function of the particle's index, so that a
/// sorted copy tells where each field came from.
fn tagged_fluid(n: usize) -> FluidParticles {
    let position = scattered(n, 11);
    FluidParticles {
        velocity: position.iter().map(|&x| 2.0 * x).collect(),
        acceleration: position.iter().map(|&x| -x).collect(),
        density: (0..n).map(|i| i as f32).collect(),
        pressure: (0..n).map(|i| 0.5 * i as f32).collect(),
        energy: (0..n).map(|i| 0.25 * i as f32).collect(),
        turbulence: position.iter().map(|&x| x - Vec3::ONE).collect(),
        subparticles: Default::default(),
        position,
    }
}

/// Boundary particles tagged the same way, the index in `body`.
fn tagged_boundary(n: usize) -> BoundaryParticles {
    let position = scattered(n, 12);
    BoundaryParticles {
        velocity: position.iter().map(|&x| 3.0 * x).collect(),
        psi: (0..n).map(|i| 0.25 * i as f32).collect(),
        body: (0..n as u32).collect(),
        local: position.iter().map(|&x| x + Vec3::ONE).collect(),
        no_slip: (0..n).map(|i| i % 3 == 0).collect(),
        position,
    }
}

/// The counting sort over 110^3 cells, whose prefix sum takes four levels of block scans,
/// in rows of 16 workgroups: every field moves with its particle, bit for bit, and the
/// particles end grouped by cell in key order.
#[test]
fn sort_on_a_large_grid() {
    let Some(b) = started(WgpuBackend::with_row_limit(16)) else {
        return;
    };
    let spec = GridSpec::covering(Vec3::ZERO, Vec3::splat(4.4), 0.04);
    assert!(spec.cell_count() > 1024 * 1024);
    let (fluid, boundary) = (tagged_fluid(20_000), tagged_boundary(5_000));
    let params = SimParams {
        grid_dims: [
            spec.dims[0],
            spec.dims[1],
            spec.dims[2],
            spec.cell_count() as u32,
        ],
        h: spec.cell,
        n_fluid: fluid.len() as u32,
        n_boundary: boundary.len() as u32,
        ..SimParams::zeroed()
    };
    let s = b.create(&params, &fluid, &boundary, fluid.len()).unwrap();
    let (f, bd) = (
        b.download_fluid(&s).unwrap(),
        b.download_boundary(&s).unwrap(),
    );
    for positions in [&f.position, &bd.position] {
        let keys: Vec<u32> = positions.iter().map(|&x| spec.key_of(x.into())).collect();
        assert!(keys.windows(2).all(|w| w[0] <= w[1]), "not grouped by cell");
    }
    let mut seen = vec![false; fluid.len()];
    for k in 0..f.len() {
        let i = f.density[k] as usize;
        assert!(!std::mem::replace(&mut seen[i], true), "particle {i} twice");
        assert_eq!(f.position[k], fluid.position[i]);
        assert_eq!(f.velocity[k], fluid.velocity[i]);
        assert_eq!(f.acceleration[k], fluid.acceleration[i]);
        assert_eq!(f.pressure[k], fluid.pressure[i]);
        assert_eq!(f.energy[k], fluid.energy[i]);
        assert_eq!(f.turbulence[k], fluid.turbulence[i]);
    }
    assert_eq!(f.len(), fluid.len());
    assert_eq!(bd.len(), boundary.len());
    let mut seen = vec![false; boundary.len()];
    for k in 0..bd.len() {
        let i = bd.body[k] as usize;
        assert!(
            !std::mem::replace(&mut seen[i], true),
            "boundary particle {i} twice"
        );
        assert_eq!(bd.position[k], boundary.position[i]);
        assert_eq!(bd.velocity[k], boundary.velocity[i]);
        assert_eq!(bd.local[k], boundary.local[i]);
        assert_eq!(bd.no_slip[k], boundary.no_slip[i]);
        assert_eq!(bd.psi[k], boundary.psi[i]);
    }
}

#[test]
fn subparticles_paper() {
    if let Some(b) = backend() {
        parity::subparticles_match_cpu(&b, Model::Paper);
    }
}

#[test]
fn subparticles_dissipative() {
    if let Some(b) = backend() {
        parity::subparticles_match_cpu(&b, Model::Dissipative);
    }
}

#[test]
fn sub_particle_run() {
    if let Some(b) = backend() {
        parity::sub_particle_run_matches_cpu(b);
    }
}
