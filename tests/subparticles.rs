//! Vortex sub-particles (paper §3.4, Eq. 10-11) and the surface built from them (§3.5, Eq. 12-14),
//! as docs/validation.md "Vortex sub-particles" and issue 4 specify them: the volumes of every
//! level add up to the particle's, the energy falls by 2^(-5/3) a level, rotation keeps each
//! sub-particle at its distance from its parent, a higher L_max refines the surface only where the
//! energy is high, and the dissipative model's energy decays where the paper's stays; in a run,
//! sub-particles ride on their particles without changing the flow, and checkpoints keep them.

mod common;

use common::scenes::{self, run_on_cpu as run};
use glam::Vec3;
use std::f32::consts::PI;
use wavesph::backend::cpu::CpuBackend;
use wavesph::io::checkpoint::{self, Saved};
use wavesph::mesh::marching_cubes::marching_cubes;
use wavesph::mesh::surface_field::{surface_field, FieldGrid, WallBox};
use wavesph::mesh::topology::{area, boundary_edges, is_consistently_oriented};
use wavesph::mesh::{Mesh, DEFAULT_ISO};
use wavesph::particles::FluidParticles;
use wavesph::scene::{Scene, SubParticleTable};
use wavesph::setup::lattice_mass;
use wavesph::sim::Simulation;
use wavesph::subparticles::advance::advance;
use wavesph::subparticles::cascade::{particle_radius, LEVEL_ENERGY_RATIO};
use wavesph::subparticles::hierarchy::{pair_index, MAX_LEVELS};
use wavesph::subparticles::level_energy::kinematic_viscosity;
use wavesph::subparticles::surface::splats;
use wavesph::subparticles::{Model, SubParticleParams, SubParticles};

const DP: f32 = 0.01;
const H: f32 = 2.0 * DP;

/// The sub-particles of particles of spacing `DP`, support `H`, in a fluid of artificial
/// viscosity 0.05 and sound speed 20 m/s.
fn params(levels: u32, model: Model) -> SubParticleParams {
    let volume = lattice_mass(1000.0, DP, H) / 1000.0;
    SubParticleParams {
        levels,
        model: model as u32,
        seed: 11,
        e_cri: 1e-3,
        r0: particle_radius(volume),
        support: H,
        volume,
        viscosity: kinematic_viscosity(0.05, H, 20.0),
    }
}

/// The centre of every sub-particle of every level of particle `i` at `x`, level by level.
fn centres(sub: &SubParticles, p: &SubParticleParams, i: usize, x: Vec3) -> Vec<Vec<Vec3>> {
    let tree = p.hierarchy();
    (0..=p.levels)
        .map(|l| tree.centres(x, sub.directions(i), l))
        .collect()
}

/// docs/validation.md "Vortex sub-particles": r_L = 2^(-L/3) r_0, so the 2^L sub-particles of each
/// level hold the volume of the SPH particle, and so do the splats of Eq. 14 at every surface
/// level.
#[test]
fn sub_particle_volumes_sum_to_the_parent_volume() {
    for levels in 1..=MAX_LEVELS {
        let p = params(levels, Model::Paper);
        let tree = p.hierarchy();
        for level in 0..=levels {
            let n = 1u32 << level;
            let total = n as f32 * 4.0 / 3.0 * PI * tree.radius(level).powi(3);
            assert!(
                (total / p.volume - 1.0).abs() < 1e-5,
                "L_max {levels}, level {level}: {total} vs {}",
                p.volume
            );
        }
        let mut sub = SubParticles::new(levels, 1, 3, 0);
        for e0 in [0.0, 1e-3, 3e-3, 1e-2, 0.1, 10.0] {
            advance(&mut sub, &[e0], &p, 1e-4);
            let s = splats(&[Vec3::ZERO], &sub, &p);
            let total: f32 = s.iter().map(|s| s.weight).sum();
            assert!((total / p.volume - 1.0).abs() < 1e-5, "e0 {e0}: {total}");
        }
    }
}

/// Eq. 10 and docs/validation.md "Vortex sub-particles": level L holds e_0 (2^(-5/3))^L, and its
/// pairs move relative to their parent with that kinetic energy, 1/2 |v|^2 = e_0 (2^(-5/3))^L,
/// measured from the children's positions over one short step; the energy ratio between successive
/// levels is 2^(-5/3) = 0.31498.
#[test]
fn the_energy_cascade_falls_by_two_to_the_minus_five_thirds_per_level() {
    let p = params(4, Model::Paper);
    let (e0, dt) = (0.08, 1e-4);
    let x = Vec3::ZERO;
    let mut sub = SubParticles::new(p.levels, 20, 1, 0);
    let before: Vec<_> = (0..20).map(|i| centres(&sub, &p, i, x)).collect();
    advance(&mut sub, &[e0; 20], &p, dt);
    for (i, before) in before.iter().enumerate() {
        let after = centres(&sub, &p, i, x);
        let mut previous: Option<f32> = None;
        for level in 0..p.levels as usize {
            let want = e0 * LEVEL_ENERGY_RATIO.powi(level as i32);
            let held = sub.level_energies(i)[level];
            assert!((held / want - 1.0).abs() < 1e-5, "E_{level} = {held}");
            let mut kinetic = 0.0f32;
            for (j, (&parent, &parent_after)) in before[level].iter().zip(&after[level]).enumerate()
            {
                let offset = before[level + 1][2 * j] - parent;
                let offset_after = after[level + 1][2 * j] - parent_after;
                let v = (offset_after - offset) / dt;
                kinetic += 0.5 * v.length_squared() / (1 << level) as f32;
            }
            assert!(
                (kinetic / want - 1.0).abs() < 1e-2,
                "level {level}: {kinetic} vs {want}"
            );
            if let Some(above) = previous {
                let ratio = kinetic / above;
                assert!(
                    (ratio - 0.31498).abs() < 5e-3,
                    "level {level}: ratio {ratio}"
                );
            }
            previous = Some(kinetic);
        }
    }
}

/// Eq. 11 turns each pair about an axis perpendicular to c, so however long it turns, and
/// however often its axis is drawn anew, every sub-particle stays r_{L+1} from its parent.
#[test]
fn rotation_keeps_each_sub_particle_at_its_distance_from_its_parent() {
    let p = params(3, Model::Paper);
    let tree = p.hierarchy();
    let (n, dt) = (50, 2e-4);
    let mut sub = SubParticles::new(p.levels, n, 2, 0);
    let start = sub.clone();
    let e0: Vec<f32> = (0..n).map(|i| 0.01 + 0.02 * i as f32).collect();
    let x = Vec3::ZERO;
    for _ in 0..3000 {
        advance(&mut sub, &e0, &p, dt);
    }
    for i in 0..n {
        let c = centres(&sub, &p, i, x);
        for level in 0..p.levels as usize {
            let r = tree.radius(level as u32 + 1);
            for (j, &parent) in c[level].iter().enumerate() {
                for child in [c[level + 1][2 * j], c[level + 1][2 * j + 1]] {
                    let d = (child - parent).length();
                    assert!(
                        (d / r - 1.0).abs() < 1e-5,
                        "particle {i} level {level}: {d} vs {r}"
                    );
                }
                let k = pair_index(level as u32, j);
                let (dir, axis) = (sub.directions(i)[k], sub.axis[i * tree.pairs() + k]);
                assert!(dir.dot(axis).abs() < 1e-5, "axis not perpendicular to c");
            }
        }
    }
    let moved = (0..n * tree.pairs())
        .filter(|&k| sub.direction[k].dot(start.direction[k]) < 0.9)
        .count();
    let redrawn = (0..n * tree.pairs())
        .filter(|&k| sub.axis[k].dot(start.axis[k]) < 0.99)
        .count();
    assert!(moved > n * tree.pairs() * 3 / 4, "{moved} pairs moved");
    assert!(redrawn > n * tree.pairs() * 3 / 4, "{redrawn} axes redrawn");
}

/// Issue 4, beyond the paper: once the particle's energy falls to zero, the paper's levels keep
/// what they were given (forward scattering only, the lingering vortices of Fig. 4), while the
/// dissipative model's decay, every level, every step, towards nothing.
#[test]
fn the_dissipative_energy_decays_while_the_papers_stays() {
    let (e0, dt) = (0.05, 2e-4);
    let mut paper = SubParticles::new(3, 1, 4, 0);
    let mut dissipative = paper.clone();
    let (pp, pd) = (params(3, Model::Paper), params(3, Model::Dissipative));
    for _ in 0..500 {
        advance(&mut paper, &[e0], &pp, dt);
        advance(&mut dissipative, &[e0], &pd, dt);
    }
    let given = paper.energy.clone();
    let start = dissipative.energy.clone();
    assert!(start.iter().all(|&e| e > 0.0), "{start:?}");
    for _ in 0..2500 {
        let before = dissipative.energy.clone();
        advance(&mut paper, &[0.0], &pp, dt);
        advance(&mut dissipative, &[0.0], &pd, dt);
        assert_eq!(paper.energy, given);
        for (now, then) in dissipative.energy.iter().zip(&before) {
            assert!(now < then || *now < f32::MIN_POSITIVE, "{now} after {then}");
        }
    }
    for (now, then) in dissipative.energy.iter().zip(&start) {
        assert!(*now < 1e-3 * then, "{now} of {then} left after 0.5 s");
    }
}

/// A block of fluid in the corner of a box, whose left half is turbulent (e_0 far above e_cri)
/// and right half calm (e_0 = 0), meshed on one grid with L_max = 1 and L_max = 3: the calm
/// half's triangles are the same, the turbulent half's are more and smaller, and both meshes
/// are closed but where they meet the walls. (The walls anchor both grids at the box's corner,
/// so that the calm half's nodes sit at the same points in both.)
#[test]
fn a_higher_l_max_refines_the_surface_only_where_the_energy_is_high() {
    let (nx, ny, nz) = (24, 10, 10);
    let mut positions = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                positions.push((Vec3::new(i as f32, j as f32, k as f32) + 0.5) * DP);
            }
        }
    }
    let split = 0.5 * nx as f32 * DP;
    let e0: Vec<f32> = positions
        .iter()
        .map(|x| if x.x < split { 0.5 } else { 0.0 })
        .collect();
    let grid = FieldGrid {
        cell: 0.25 * DP,
        walls: Some(WallBox {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        }),
    };
    let mesh_with = |levels: u32| -> Mesh {
        let p = params(levels, Model::Paper);
        let mut sub = SubParticles::new(levels, positions.len(), 5, 0);
        for _ in 0..20 {
            advance(&mut sub, &e0, &p, 1e-3);
        }
        let s = splats(&positions, &sub, &p);
        marching_cubes(&surface_field(&s, &grid), DEFAULT_ISO).unwrap()
    };
    let (coarse, fine) = (mesh_with(1), mesh_with(3));
    for m in [&coarse, &fine] {
        assert!(is_consistently_oriented(m));
        for edge in boundary_edges(m) {
            for v in edge.map(|v| m.vertices[v as usize]) {
                assert!(v.min_element() < 1e-6, "an open edge off the walls at {v}");
            }
        }
    }
    // A splat of level L reaches 2^(-L/3) h from a sub-particle, which lies at most
    // r_1 + r_2 + r_3 < 1.2 DP from its particle: nothing turbulent reaches past split + 3 DP.
    let margin = H + 1.2 * DP + grid.cell;
    let calm = |m: &Mesh| -> Vec<[[u32; 3]; 3]> {
        let mut t: Vec<_> = m
            .triangles
            .iter()
            .map(|t| t.map(|v| m.vertices[v as usize]))
            .filter(|t| t.iter().all(|v| v.x > split + margin))
            .map(|t| t.map(|v| v.to_array().map(f32::to_bits)))
            .collect();
        t.sort_unstable();
        t
    };
    let (calm_coarse, calm_fine) = (calm(&coarse), calm(&fine));
    assert!(
        calm_coarse.len() > 1000,
        "{} calm triangles",
        calm_coarse.len()
    );
    assert!(
        calm_coarse == calm_fine,
        "the calm half's surface changed: {} triangles at L_max 1, {} at 3",
        calm_coarse.len(),
        calm_fine.len()
    );
    let turbulent = |m: &Mesh| -> (usize, f32) {
        let part = Mesh {
            triangles: m
                .triangles
                .iter()
                .filter(|t| t.iter().all(|&v| m.vertices[v as usize].x < split - margin))
                .copied()
                .collect(),
            ..m.clone()
        };
        let n = part.triangles.len();
        (n, area(&part) / n as f32)
    };
    let ((n1, a1), (n3, a3)) = (turbulent(&coarse), turbulent(&fine));
    assert!(
        n3 as f32 > 1.3 * n1 as f32,
        "{n3} triangles at L_max 3, {n1} at 1"
    );
    assert!(a3 < 0.9 * a1, "mean area {a3} at L_max 3, {a1} at 1");
}

/// The dam break with a ball and an inflow of tests/scenes/dam-break-with-ball-and-inflow.toml,
/// its wavelet energy measured (`[turbulence]`, amplitude 0), with the `[subparticles]` table
/// `table` if any.
fn dam(table: Option<SubParticleTable>) -> Scene {
    let mut scene = scenes::load("dam-break-with-ball-and-inflow");
    scene.subparticles = table;
    scene
        .validate("dam-break-with-ball-and-inflow.toml")
        .unwrap();
    scene
}

/// A `[subparticles]` table of `levels` levels in `model`.
fn table(levels: u32, model: Model) -> Option<SubParticleTable> {
    Some(SubParticleTable {
        levels,
        model,
        ..Default::default()
    })
}

/// Sub-particles ride on their particles and never enter the neighbour search: the run with
/// them is the run without them bit for bit, time step included. Every particle, the emitted
/// ones too, carries its sub-particles through the neighbour sort: under the paper's model each
/// level holds at least the cascade of its own particle's current energy.
#[test]
fn sub_particles_ride_on_the_flow_without_changing_it() {
    let plain = run(dam(None), 80);
    let split = run(dam(table(3, Model::Paper)), 80);
    let (a, b) = (plain.fluid().unwrap(), split.fluid().unwrap());
    assert!(a.subparticles.is_empty());
    assert_eq!(
        FluidParticles {
            subparticles: Default::default(),
            ..b.clone()
        },
        a
    );
    assert_eq!(plain.time().to_bits(), split.time().to_bits());
    assert!(b.len() > 864, "the inflow added no particle");
    assert_eq!(b.subparticles.len(), b.len());
    for i in 0..b.len() {
        for (l, &held) in b.subparticles.level_energies(i).iter().enumerate() {
            let cascade = b.wavelet_energy[i] * LEVEL_ENERGY_RATIO.powi(l as i32);
            assert!(
                held >= cascade,
                "particle {i} level {l}: {held} < {cascade}"
            );
        }
    }
    assert!(b.wavelet_energy.iter().any(|&e| e > 0.0));
}

/// A checkpoint keeps the sub-particle state: a run resumed from one continues exactly as the
/// run that was not interrupted, under either model.
#[test]
fn a_resumed_run_continues_its_sub_particles_bit_for_bit() {
    for model in [Model::Paper, Model::Dissipative] {
        let scene = dam(table(3, model));
        let straight = run(scene.clone(), 40);
        let half = run(scene.clone(), 20);
        let saved = Saved {
            frame: 1,
            sim: half.checkpoint().unwrap(),
        };
        let bytes = checkpoint::to_bytes(&saved).unwrap();
        let ck = checkpoint::from_bytes(&bytes).unwrap().sim;
        let mut resumed = Simulation::resume(CpuBackend, scene, ck).unwrap();
        for _ in 0..20 {
            resumed.step().unwrap();
        }
        let (a, b) = (straight.fluid().unwrap(), resumed.fluid().unwrap());
        assert!(!a.subparticles.is_empty());
        assert_eq!(a, b, "{model:?}");
    }
}

/// A checkpoint of a run without sub-particles, or of other levels, does not resume a scene
/// with them.
#[test]
fn a_checkpoint_of_other_sub_particles_is_refused() {
    let saved = run(dam(None), 2).checkpoint().unwrap();
    let e = Simulation::resume(CpuBackend, dam(table(2, Model::Paper)), saved)
        .err()
        .expect("resumed with sub-particles from a run without");
    assert!(e.to_string().contains("different scene parameters"), "{e}");
}
