//! Boundary geometry: every solid is sampled half a spacing behind its surface, terrains from
//! an expression and from a greyscale PNG agree, and kinematic bodies follow their motion.

mod common;

use common::scenes;
use glam::Vec3;
use wavesph::backend::cpu::CpuBackend;
use wavesph::scene::terrain::HeightField;
use wavesph::setup::{self, Motion};
use wavesph::sim::Simulation;

/// A ramp y = 0.1 + 0.2 x over [0, 1]^2, as an expression and as a 16-bit PNG, gives the same
/// heights (to the PNG's quantisation) and the same terrain particles.
#[test]
fn png_terrain_matches_the_expression_it_was_drawn_from() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ramp.png");
    let (w, h) = (65u32, 33u32);
    let img = image::ImageBuffer::from_fn(w, h, |i, _| {
        image::Luma([(i as f32 / (w - 1) as f32 * 65535.0).round() as u16])
    });
    img.save(&path).unwrap();
    let from_png = HeightField::from_image(&path, [0.1, 0.3], [0.0, 0.0], [1.0, 1.0]).unwrap();
    let from_expr = HeightField::from_expression("0.1 + 0.2 * x", [0.0, 0.0], [1.0, 1.0]).unwrap();
    for (x, z) in [(0.0, 0.0), (0.37, 0.5), (0.81, 0.12), (1.0, 1.0)] {
        let (a, b) = (from_png.height(x, z), from_expr.height(x, z));
        assert!(
            (a - b).abs() < 1e-4,
            "({x}, {z}): png {a} vs expression {b}"
        );
    }
    let pa = setup::sample_terrain(&from_png, [0.0, 0.0], [1.0, 1.0], 0.05);
    let pb = setup::sample_terrain(&from_expr, [0.0, 0.0], [1.0, 1.0], 0.05);
    assert_eq!(pa.len(), pb.len());
    for (a, b) in pa.iter().zip(&pb) {
        assert!((*a - *b).length() < 1e-4);
    }
}

/// A terrain expression that is not finite somewhere, or does not parse, is refused.
#[test]
fn bad_terrain_expressions_are_refused() {
    assert!(HeightField::from_expression("x +* 2", [0.0, 0.0], [1.0, 1.0]).is_err());
    let e = HeightField::from_expression("math::ln(x)", [0.0, 0.0], [1.0, 1.0])
        .err()
        .unwrap();
    assert!(
        e.contains("-inf") || e.contains("NaN") || e.contains("inf"),
        "{e}"
    );
}

/// Steep terrain is sampled without holes: every column reaches down to its lowest neighbour,
/// so no gap between vertically adjacent boundary particles exceeds one spacing.
#[test]
fn steep_terrain_columns_have_no_holes() {
    let dp = 0.02;
    let f = HeightField::from_expression("2 * x", [0.0, 0.0], [0.4, 0.2]).unwrap();
    let pts = setup::sample_terrain(&f, [0.0, 0.0], [0.4, 0.2], dp);
    let mut column: Vec<f32> = pts
        .iter()
        .filter(|p| (p.x - 0.2).abs() < 1e-4 && p.z.abs() < 1e-4)
        .map(|p| p.y)
        .collect();
    column.sort_by(f32::total_cmp);
    let top = f.height(0.2, 0.0) - 0.5 * dp;
    let lowest_neighbour = f.height(0.18, 0.0) - 0.5 * dp;
    assert!((column.last().unwrap() - top).abs() < 1e-5);
    assert!(*column.first().unwrap() <= lowest_neighbour + dp);
    assert!(column.windows(2).all(|w| w[1] - w[0] <= dp + 1e-5));
}

/// Spheres, walls and terrains put their particles half a spacing behind the surface.
#[test]
fn boundary_particles_sit_half_a_spacing_behind_each_surface() {
    let scene = scenes::load("sphere-and-terrain");
    let s = setup::build(&scene).unwrap();
    let c = Vec3::new(0.7, 0.7, 0.7);
    let (sphere, terrain): (Vec<Vec3>, Vec<Vec3>) = s
        .boundary
        .position
        .iter()
        .partition(|p| (**p - c).length() < 0.2);
    assert!(sphere
        .iter()
        .all(|p| ((*p - c).length() - 0.09).abs() < 1e-5));
    assert!(terrain.iter().all(|p| (p.y - 0.29).abs() < 1e-5));
}

/// A moving sphere's boundary particles follow its path rigidly, with the path's velocity, and
/// the fluid around it is pushed aside rather than penetrated.
#[test]
fn moving_sphere_follows_its_path() {
    let scene = scenes::load("ball-on-a-path");
    let motion = Motion::Path(vec![
        (0.0, Vec3::new(0.15, 0.1, 0.1)),
        (0.5, Vec3::new(0.45, 0.1, 0.1)),
    ]);
    let mut sim = Simulation::new(CpuBackend, scene).unwrap();
    while sim.time() < 0.1 {
        sim.step().unwrap();
    }
    let (c, u) = motion.pose(sim.time());
    let b = sim.boundary().unwrap();
    let body: Vec<usize> = (0..b.len()).filter(|&i| b.body[i] == 1).collect();
    assert!(!body.is_empty());
    for &i in &body {
        assert!(((b.position[i] - c).length() - 0.04).abs() < 1e-4);
        assert!((b.velocity[i] - u).length() < 1e-5);
    }
    let f = sim.fluid().unwrap();
    let closest = f
        .position
        .iter()
        .map(|x| (*x - c).length())
        .fold(f32::MAX, f32::min);
    assert!(
        closest > 0.05 - 0.5 * 0.02,
        "a fluid particle is {closest} m from the centre, inside the ball"
    );
}
