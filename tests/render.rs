//! `wavesph render` on lavapipe (or any adapter): a lit cube, particles in the colour map's
//! two ends, and the command line on a small run. Every test prints a note and passes where
//! there is no wgpu adapter.

#![cfg(feature = "wgpu")]

mod common;

use common::cli::{assert_ok, wavesph, DAM};
use glam::Vec3;
use image::RgbImage;
use wavesph::backend::wgpu::NoAdapter;
use wavesph::io::{ply, points::Points};
use wavesph::mesh::Mesh;
use wavesph::render::input::{Source, What};
use wavesph::render::pipeline::Renderer;
use wavesph::render::{frame_camera, Options};

/// The renderer, or `None` (with a note) where this machine has no adapter.
fn renderer() -> Option<Renderer> {
    match Renderer::new() {
        Ok(r) => Some(r),
        Err(e) => match e.downcast_ref::<NoAdapter>() {
            Some(none) => {
                println!("skipped: no wgpu adapter ({})", none.reason);
                None
            }
            None => panic!("{e:#}"),
        },
    }
}

const BACKGROUND: [u8; 3] = [10, 20, 30];

fn options() -> Options {
    Options {
        size: [160, 120],
        background: BACKGROUND,
        ..Options::default()
    }
}

/// A unit cube at the origin, four vertices per face with the face's normal, triangles
/// counter-clockwise seen from outside.
fn cube() -> Mesh {
    let mut mesh = Mesh::default();
    for n in [
        Vec3::X,
        Vec3::NEG_X,
        Vec3::Y,
        Vec3::NEG_Y,
        Vec3::Z,
        Vec3::NEG_Z,
    ] {
        let u = n.any_orthonormal_vector();
        let v = n.cross(u);
        let first = mesh.vertices.len() as u32;
        for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            mesh.vertices.push(0.5 * (n + a * u + b * v));
            mesh.normals.push(n);
        }
        mesh.triangles.push([first, first + 1, first + 2]);
        mesh.triangles.push([first, first + 2, first + 3]);
    }
    mesh
}

fn is_background(p: &image::Rgb<u8>) -> bool {
    p.0.iter().zip(BACKGROUND).all(|(&a, b)| a.abs_diff(b) <= 1)
}

fn brightness(p: &image::Rgb<u8>) -> u32 {
    p.0.iter().map(|&c| c as u32).sum()
}

/// The pixel where `point` lands.
fn at<'a>(
    picture: &'a RgbImage,
    frame: &wavesph::render::input::Frame,
    point: Vec3,
) -> &'a image::Rgb<u8> {
    let [x, y] = frame_camera(frame, &options())
        .pixel(point, picture.width())
        .unwrap();
    picture.get_pixel(x as u32, y as u32)
}

#[test]
fn a_cube_is_drawn_in_the_middle_its_lit_top_brighter_than_its_shaded_side() {
    let Some(renderer) = renderer() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cube.ply");
    ply::write_mesh(&path, &cube()).unwrap();
    let frame = Source::open(&path).unwrap().load(0, What::Auto).unwrap();
    assert!(frame.mesh.is_some() && frame.particles.is_none());
    let picture = renderer.render(&frame, &options()).unwrap();
    assert_eq!(picture.dimensions(), (160, 120));
    for (x, y) in [(0, 0), (159, 0), (0, 119), (159, 119)] {
        assert!(is_background(picture.get_pixel(x, y)), "corner {x},{y}");
    }
    assert!(!is_background(picture.get_pixel(80, 60)));
    let top = at(&picture, &frame, 0.5 * Vec3::Y);
    let side = at(&picture, &frame, 0.5 * Vec3::X);
    let front = at(&picture, &frame, 0.5 * Vec3::Z);
    assert!(brightness(top) > brightness(front), "{top:?} {front:?}");
    assert!(brightness(front) > brightness(side), "{front:?} {side:?}");
    assert!(!is_background(side));

    let flat = Mesh {
        normals: vec![],
        ..cube()
    };
    let flat_frame = wavesph::render::input::Frame {
        mesh: Some(flat),
        particles: None,
    };
    assert_eq!(
        renderer.render(&flat_frame, &options()).unwrap(),
        picture,
        "face normals where the mesh has none"
    );
}

#[test]
fn particles_of_no_energy_are_blue_and_of_the_most_red() {
    let Some(renderer) = renderer() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("particles.ply");
    let mut points = Points::new();
    points.push("x", vec![0.0, 1.0, 0.0, 1.0]);
    points.push("y", vec![0.0; 4]);
    points.push("z", vec![0.0, 0.0, 1.0, 1.0]);
    points.push("energy", vec![0.0, 2.0, 0.0, 2.0]);
    ply::write_points(&path, &points).unwrap();
    let frame = Source::open(&path).unwrap().load(0, What::Auto).unwrap();
    let picture = renderer.render(&frame, &options()).unwrap();
    assert!(is_background(picture.get_pixel(0, 0)));
    for (point, red) in [
        (Vec3::ZERO, false),
        (Vec3::X, true),
        (Vec3::Z, false),
        (Vec3::new(1.0, 0.0, 1.0), true),
    ] {
        let [r, g, b] = at(&picture, &frame, point).0;
        let (hot, cold) = if red { (r, b) } else { (b, r) };
        assert!(hot > 100 && cold < 20 && g < 20, "{point}: {:?}", [r, g, b]);
    }

    let mut no_energy = Points::new();
    no_energy.push("x", vec![0.0]);
    no_energy.push("y", vec![0.0]);
    no_energy.push("z", vec![0.0]);
    ply::write_points(&path, &no_energy).unwrap();
    let e = Source::open(&path)
        .unwrap()
        .load(0, What::Auto)
        .unwrap_err();
    assert!(format!("{e:#}").contains("no `energy` property"), "{e:#}");
    let e = Source::open(&path)
        .unwrap()
        .load(0, What::Mesh)
        .unwrap_err();
    assert!(format!("{e:#}").contains("holds no mesh"), "{e:#}");
}

#[test]
fn render_draws_the_last_frame_of_a_run_and_every_frame_with_all() {
    if renderer().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dam.toml"), DAM).unwrap();
    let run = [
        "run",
        "dam.toml",
        "--backend",
        "cpu",
        "--steps",
        "10",
        "--every",
        "5",
        "--out",
        "run",
        "--mesh",
    ];
    assert_ok(&wavesph(&run, dir.path()));
    let one = wavesph(&["render", "run", "--size", "96x64"], dir.path());
    assert_ok(&one);
    let png = dir.path().join("run/render/000002.png");
    assert!(String::from_utf8_lossy(&one.stdout).contains("000002.png"));
    let picture = image::open(&png).unwrap().to_rgb8();
    assert_eq!(picture.dimensions(), (96, 64));
    assert!(
        picture.pixels().any(|p| p.0 != [255, 255, 255]),
        "nothing drawn"
    );

    let all = [
        "render", "run", "--all", "--what", "both", "--size", "32x32", "--out", "pictures",
    ];
    assert_ok(&wavesph(&all, dir.path()));
    for f in 0..3 {
        assert!(
            dir.path().join(format!("pictures/{f:06}.png")).is_file(),
            "frame {f}"
        );
    }
    let missing = wavesph(&["render", "run", "--frame", "9"], dir.path());
    assert!(!missing.status.success());
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(err.contains("has no frame 9 (it has 0 to 2)"), "{err}");
}

#[test]
fn render_of_a_missing_or_empty_folder_fails_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let o = wavesph(&["render", "nowhere"], dir.path());
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("error: cannot open nowhere"), "{err}");
    std::fs::create_dir(dir.path().join("empty")).unwrap();
    let o = wavesph(&["render", "empty"], dir.path());
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not a run folder"), "{err}");
}
