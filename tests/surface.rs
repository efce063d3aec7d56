//! docs/validation.md "Surface" for plain SPH particles (paper §3.5, Eq. 12 with the `L_i <= 0`
//! branch of Eq. 14): a still ball of fluid meshes to a closed surface enclosing its volume, a
//! dam-break frame meshes to a surface that is open only where it meets the domain's walls,
//! and the mesh is deterministic.

mod common;

use common::scenes;
use glam::Vec3;
use std::f32::consts::PI;
use wavesph::backend::cpu::CpuBackend;
use wavesph::mesh::grid_field::ScalarGrid;
use wavesph::mesh::marching_cubes::marching_cubes;
use wavesph::mesh::surface_field::{particle_splats, surface_field, FieldGrid};
use wavesph::mesh::topology::{
    boundary_edges, degenerate_triangles, enclosed_volume, is_closed, is_consistently_oriented,
};
use wavesph::mesh::{Mesh, SurfaceSpec, DEFAULT_CELL, DEFAULT_ISO};
use wavesph::setup::lattice_mass;
use wavesph::sim::Simulation;

const DP: f32 = 0.01;
const SUPPORT: f32 = 2.0 * DP;

/// The particles of a lattice of spacing `DP` whose centres lie within `radius` of a centre
/// off the lattice's symmetry planes: a ball of fluid of physical radius `radius`, each
/// particle standing for the cube DP^3 around it, so the outermost centres lie about half a
/// spacing inside the ball's surface.
fn lattice_ball(radius: f32) -> Vec<Vec3> {
    let centre = Vec3::new(0.13, -0.21, 0.07) * DP;
    let n = (radius / DP).ceil() as i32 + 1;
    let mut out = Vec::new();
    for k in -n..=n {
        for j in -n..=n {
            for i in -n..=n {
                let p = Vec3::new(i as f32, j as f32, k as f32) * DP;
                if p.length() < radius {
                    out.push(centre + p);
                }
            }
        }
    }
    out
}

/// The default surface of particles of spacing `DP` and support 2 `DP`, on an unbounded grid.
fn free_surface() -> SurfaceSpec {
    SurfaceSpec {
        support: SUPPORT,
        volume: lattice_mass(1000.0, DP, SUPPORT) / 1000.0,
        grid: FieldGrid {
            cell: DEFAULT_CELL * DP,
            walls: None,
        },
        iso: DEFAULT_ISO,
    }
}

fn assert_clean(mesh: &Mesh, cell: f32, what: &str) {
    assert!(!mesh.triangles.is_empty(), "{what}: empty mesh");
    assert!(
        is_consistently_oriented(mesh),
        "{what}: inconsistent orientation"
    );
    assert_eq!(
        degenerate_triangles(mesh, 1e-7 * cell * cell),
        0,
        "{what}: degenerate triangles"
    );
}

/// A still ball of R = 10 spacings (4,139 particles) meshes to a closed, consistently oriented
/// surface without degenerate triangles, enclosing 4/3 pi R^3 within 3% and the fluid volume
/// N dp^3 within 1.5%. The level 1/2 lies where a flat surface's particle volumes end; over the
/// ball the kernel's curvature pulls it in by O(h^2 / R), so the volume error falls as 1/R^2:
/// halving from R = 20 to R = 10 and R = 5 spacings multiplies it by about four.
#[test]
fn a_still_ball_meshes_to_a_closed_surface_enclosing_its_volume() {
    let spec = free_surface();
    let mut errors = Vec::new();
    for radius_dp in [5.0, 10.0, 20.0] {
        let radius = radius_dp * DP;
        let ball = lattice_ball(radius);
        let mesh = spec.fluid_surface(&ball).unwrap();
        let what = format!("R = {radius_dp} dp");
        assert_clean(&mesh, spec.grid.cell, &what);
        assert!(is_closed(&mesh), "{what}: not closed");
        let volume = enclosed_volume(&mesh);
        let sphere = 4.0 / 3.0 * PI * radius.powi(3);
        let fluid = ball.len() as f32 * DP.powi(3);
        let (vs_sphere, vs_fluid) = (volume / sphere - 1.0, volume / fluid - 1.0);
        if radius_dp == 10.0 {
            assert!(
                vs_sphere.abs() < 0.03,
                "{what}: {vs_sphere:+.4} vs 4/3 pi R^3"
            );
            assert!(vs_fluid.abs() < 0.015, "{what}: {vs_fluid:+.4} vs N dp^3");
        }
        errors.push(vs_fluid);
    }
    assert!(
        errors.iter().all(|&e| e < 0.0),
        "the ball shrinks: {errors:?}"
    );
    assert!(
        errors[0] / errors[1] > 3.0 && errors[1] / errors[2] > 3.0,
        "{errors:?}"
    );
    assert!(errors[2].abs() < 0.005, "R = 20 dp: {:+.4}", errors[2]);
}

/// The mesh's vertices lie on the surface of the physical ball, half a spacing outside the
/// outermost centres: at R on average (within a tenth of a spacing), each within the lattice's
/// facets (0.75 spacings) of it; and its normals point away from the centre.
#[test]
fn the_ball_surface_lies_half_a_spacing_outside_the_outermost_particles() {
    let spec = free_surface();
    let radius = 10.0 * DP;
    let ball = lattice_ball(radius);
    let centre = ball.iter().sum::<Vec3>() / ball.len() as f32;
    let mesh = spec.fluid_surface(&ball).unwrap();
    let mut sum = 0.0;
    for (v, n) in mesh.vertices.iter().zip(&mesh.normals) {
        let r = (*v - centre).length();
        assert!((r - radius).abs() < 0.75 * DP, "vertex at r = {r}");
        assert!(n.dot(*v - centre) > 0.0, "inward normal at {v}");
        sum += r;
    }
    let mean = sum / mesh.vertices.len() as f32;
    assert!(
        (mean - radius).abs() < 0.1 * DP,
        "mean vertex radius {mean}"
    );
}

/// The CI-size dam break (tests/scenes/dam-break.toml) after `steps` steps on the CPU: its
/// surface spec at the defaults (the grid clipped to the domain), the surface field and the
/// mesh.
fn dam_break_surface(steps: usize) -> (SurfaceSpec, ScalarGrid, Mesh) {
    let scene = scenes::load("dam-break");
    let dp = scene.particles.spacing;
    let mut sim = Simulation::new(CpuBackend, scene).expect("the dam break sets up");
    for _ in 0..steps {
        sim.step().expect("the step succeeds");
    }
    let spec = SurfaceSpec::for_run(sim.params(), DEFAULT_CELL * dp, DEFAULT_ISO);
    let fluid = sim.fluid().expect("the fluid downloads");
    let splats = particle_splats(&fluid.position, spec.support, spec.volume);
    let field = surface_field(&splats, &spec.grid);
    let mesh = marching_cubes(&field, spec.iso).unwrap();
    assert_eq!(mesh, spec.fluid_surface(&fluid.position).unwrap());
    (spec, field, mesh)
}

/// A dam-break frame (300 steps, the column collapsing onto the floor): consistently oriented,
/// no degenerate triangle, and closed except where the liquid meets the domain's walls: every
/// boundary edge has both ends on one outer face of the grid, and those faces lie on the
/// walls (within a cell, where the wall is not on a grid node).
#[test]
fn a_dam_break_frame_is_closed_except_where_it_meets_the_walls() {
    let (spec, field, mesh) = dam_break_surface(300);
    assert_clean(&mesh, spec.grid.cell, "dam break");
    let walls = spec.grid.walls.expect("the run's surface has walls");
    let (lo, hi) = (field.origin, field.upper_corner());
    let faces_of = |p: Vec3| -> Vec<(usize, f32)> {
        (0..3)
            .flat_map(|a| [(a, lo[a]), (a, hi[a])])
            .filter(|&(a, plane)| p[a] == plane)
            .collect()
    };
    let boundary = boundary_edges(&mesh);
    assert!(
        boundary.len() > 100,
        "the liquid lies on the floor and against the walls: {} boundary edges",
        boundary.len()
    );
    for [a, b] in boundary {
        let (pa, pb) = (mesh.vertices[a as usize], mesh.vertices[b as usize]);
        let face = faces_of(pa).into_iter().find(|f| faces_of(pb).contains(f));
        let Some((axis, plane)) = face else {
            panic!("boundary edge {pa} - {pb} not on an outer face of the grid");
        };
        let wall = (plane - walls.min[axis])
            .abs()
            .min((plane - walls.max[axis]).abs());
        assert!(
            wall < spec.grid.cell,
            "the face {axis} = {plane} is no wall"
        );
    }
}

/// The mesh of a frame does not depend on the thread count, and two runs give the same mesh.
#[test]
fn the_surface_is_deterministic() {
    let (_, _, first) = dam_break_surface(40);
    let (_, _, again) = dam_break_surface(40);
    assert_eq!(first, again, "two runs");
    let ball = lattice_ball(8.0 * DP);
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool")
            .install(|| free_surface().fluid_surface(&ball).unwrap())
    };
    assert_eq!(on(1), on(3), "one and three threads");
}
