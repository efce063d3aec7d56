//! `wavesph view` in a window of a virtual X server (Xvfb) on lavapipe: a scene run live for
//! 30 frames saves a picture that is not blank, with the particles' colours in it, and says
//! that the simulation advanced; on the wgpu backend with its surface extracted live too,
//! and with its particles drawn from the backend's buffers, a picture that matches the one
//! drawn from downloaded particles of the same state; a
//! run folder plays to its last frame, its surface mesh drawn; without a display, and on bad input (a field the particles lack among them), it
//! refuses with `error:` and exit code 1. Its restart (`r`) is the scene set up again, bit
//! for bit.
//!
//! The window tests print a note and pass where Xvfb is not installed (apt install xvfb) or
//! there is no wgpu adapter; in CI (`CI=true`, .ci/run installs both) they fail instead.

#![cfg(feature = "wgpu")]

mod common;

use common::cli::{assert_ok, assert_refused, stderr, stdout, wavesph, DAM};
use image::RgbImage;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use wavesph::backend::cpu::CpuBackend;
use wavesph::backend::wgpu::NoAdapter;
use wavesph::render::pipeline::Renderer;
use wavesph::scene::Scene;
use wavesph::sim::Simulation;

/// A virtual X server on a free display, killed when dropped.
struct Xvfb {
    child: Child,
    display: String,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Whether a missing tool is a failure rather than a skip: in CI, which installs it.
fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// Starts Xvfb on a display it picks itself (`-displayfd`: it writes the number to its
/// stdout once it takes connections); `None`, with a note, where it is not installed or
/// there is no wgpu adapter to draw with.
fn xvfb() -> Option<Xvfb> {
    if let Err(e) = Renderer::new() {
        let none = e
            .downcast_ref::<NoAdapter>()
            .unwrap_or_else(|| panic!("{e:#}"));
        assert!(!in_ci(), "no wgpu adapter in CI: {}", none.reason);
        println!("skipped: no wgpu adapter ({})", none.reason);
        return None;
    }
    let spawned = Command::new("Xvfb")
        .args([
            "-displayfd",
            "1",
            "-screen",
            "0",
            "1280x720x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn();
    let mut child = match spawned {
        Ok(child) => child,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            assert!(
                !in_ci(),
                "Xvfb is not installed in CI (.ci/run installs xvfb)"
            );
            println!("skipped: Xvfb is not installed (apt install xvfb)");
            return None;
        }
        Err(e) => panic!("cannot start Xvfb: {e}"),
    };
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let number = line.trim();
    assert!(
        !number.is_empty() && number.chars().all(|c| c.is_ascii_digit()),
        "Xvfb gave no display number: {line:?}"
    );
    Some(Xvfb {
        display: format!(":{number}"),
        child,
    })
}

/// Runs `wavesph args` in `cwd` on the display `display` (`None`: without any).
fn view(args: &[&str], cwd: &Path, display: Option<&str>) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_wavesph"));
    command
        .args(args)
        .current_dir(cwd)
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET");
    match display {
        Some(d) => command.env("DISPLAY", d),
        None => command.env_remove("DISPLAY"),
    };
    command.output().expect("the wavesph binary runs")
}

/// The number just before `word` in `text` ("29 steps" -> 29 for "steps").
fn number_before(text: &str, word: &str) -> Option<f64> {
    let at = text.find(&format!(" {word}"))?;
    text[..at].split_whitespace().last()?.parse().ok()
}

/// The number just after `prefix` in `text`.
fn number_after(text: &str, prefix: &str) -> Option<f64> {
    let at = text.find(prefix)? + prefix.len();
    text[at..].split_whitespace().next()?.parse().ok()
}

fn distinct_colours(p: &RgbImage) -> usize {
    let mut seen: Vec<[u8; 3]> = p.pixels().map(|p| p.0).collect();
    seen.sort_unstable();
    seen.dedup();
    seen.len()
}

/// Strongly coloured pixels below the top third (where the colour bar and the overlay are):
/// the jet colours of particles, or the blue of the water, not the white background, the
/// grey tank or the dark text.
fn coloured_below_the_top(p: &RgbImage, strong: impl Fn([i32; 3]) -> bool) -> usize {
    p.enumerate_pixels()
        .filter(|(_, y, px)| *y > p.height() / 3 && strong(px.0.map(|c| c as i32)))
        .count()
}

fn saturated([r, g, b]: [i32; 3]) -> bool {
    r.max(g).max(b) - r.min(g).min(b) > 100
}

#[test]
fn a_scene_runs_live_for_thirty_frames_and_the_last_is_saved() {
    let Some(x) = xvfb() else { return };
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dam.toml"), DAM).unwrap();
    let args = [
        "view",
        "dam.toml",
        "--backend",
        "cpu",
        "--size",
        "320x240",
        "--frames",
        "30",
        "--screenshot",
        "shot.png",
    ];
    let o = view(&args, dir.path(), Some(&x.display));
    assert_ok(&o);
    let out = stdout(&o);
    assert!(out.contains("30 frames drawn"), "{out}");
    assert!(out.contains("screenshot: shot.png"), "{out}");
    // The first frame is t = 0, each later one a step on.
    assert_eq!(number_before(&out, "steps to t"), Some(29.0), "{out}");
    let t = number_after(&out, "steps to t = ").unwrap();
    assert!(t > 0.0, "simulated time {t}: {out}");
    let picture = image::open(dir.path().join("shot.png")).unwrap().to_rgb8();
    assert_eq!(picture.dimensions(), (320, 240));
    assert!(
        distinct_colours(&picture) > 100,
        "blank: {} colours",
        distinct_colours(&picture)
    );
    let particles = coloured_below_the_top(&picture, saturated);
    assert!(
        particles > 500,
        "{particles} pixels in the particles' colours"
    );

    let missing = [
        "view",
        "dam.toml",
        "--backend",
        "cpu",
        "--colour",
        "sub_energy",
        "--frames",
        "1",
    ];
    let o = view(&missing, dir.path(), Some(&x.display));
    assert_refused(&o, &["no sub_energy to colour by", "[subparticles]"]);
}

#[test]
fn a_scene_runs_live_on_wgpu_with_its_surface_over_the_particles() {
    let Some(x) = xvfb() else { return };
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dam.toml"), DAM).unwrap();
    let args = [
        "view",
        "dam.toml",
        "--backend",
        "wgpu",
        "--what",
        "both",
        "--per-frame",
        "2",
        "--size",
        "320x240",
        "--frames",
        "5",
        "--screenshot",
        "both.png",
    ];
    let o = view(&args, dir.path(), Some(&x.display));
    assert_ok(&o);
    let out = stdout(&o);
    assert_eq!(number_before(&out, "steps to t"), Some(8.0), "{out}");
    assert!(out.contains("on wgpu"), "{out}");
    let both = image::open(dir.path().join("both.png")).unwrap().to_rgb8();
    assert!(coloured_below_the_top(&both, saturated) > 100);
    let mut alone = args;
    alone[5] = "particles";
    alone[13] = "alone.png";
    assert_ok(&view(&alone, dir.path(), Some(&x.display)));
    let alone = image::open(dir.path().join("alone.png")).unwrap().to_rgb8();
    let covered = both
        .pixels()
        .zip(alone.pixels())
        .filter(|(a, b)| a.0.iter().zip(b.0).any(|(x, y)| x.abs_diff(y) > 8))
        .count();
    assert!(covered > 1000, "the surface changes only {covered} pixels");
}

/// The pixels of the lower half (under the overlay, whose rates and stage times differ
/// between two runs) where `a` and `b` differ by more than `by` in a channel.
fn differing_in_the_lower_half(a: &RgbImage, b: &RgbImage, by: u8) -> usize {
    assert_eq!(a.dimensions(), b.dimensions());
    a.enumerate_pixels()
        .filter(|(x, y, p)| {
            *y >= a.height() / 2
                && p.0
                    .iter()
                    .zip(b.get_pixel(*x, *y).0)
                    .any(|(c, d)| c.abs_diff(d) > by)
        })
        .count()
}

#[test]
fn the_wgpu_backend_draws_its_particles_from_its_buffers_as_a_download_would() {
    let Some(x) = xvfb() else { return };
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dam.toml"), DAM).unwrap();
    // A scalar field on a linear scale, and a vector's length (the speed) on a log scale.
    for (field, range, log) in [("density", "900,1010", false), ("speed", "1e-3,0.1", true)] {
        let mut direct = vec![
            "view",
            "dam.toml",
            "--backend",
            "wgpu",
            "--colour",
            field,
            "--range",
            range,
            "--per-frame",
            "2",
            "--size",
            "320x240",
            "--frames",
            "5",
            "--screenshot",
            "direct.png",
        ];
        if log {
            direct.push("--log");
        }
        let o = view(&direct, dir.path(), Some(&x.display));
        assert_ok(&o);
        let out = stdout(&o);
        assert!(
            out.contains("particles drawn from the backend's buffers in 5 of 5 frames"),
            "{out}"
        );
        let mut downloaded = direct.clone();
        downloaded[15] = "downloaded.png";
        downloaded.push("--download");
        let o = view(&downloaded, dir.path(), Some(&x.display));
        assert_ok(&o);
        let down_out = stdout(&o);
        assert!(
            !down_out.contains("from the backend's buffers"),
            "{down_out}"
        );
        // The same steps to the same time: the same state, up to the order of the particles.
        let time = |out: &str| number_after(out, "steps to t = ");
        assert_eq!(number_before(&out, "steps to t"), Some(8.0), "{out}");
        assert_eq!(time(&out), time(&down_out), "{out}\n{down_out}");
        let picture = |name: &str| image::open(dir.path().join(name)).unwrap().to_rgb8();
        let (direct, downloaded) = (picture("direct.png"), picture("downloaded.png"));
        let particles = coloured_below_the_top(&direct, saturated);
        assert!(
            particles > 500,
            "{field}: {particles} pixels in the particles' colours"
        );
        assert!(distinct_colours(&direct) > 100, "{field}: blank");
        let half = (direct.width() * direct.height() / 2) as usize;
        let differ = differing_in_the_lower_half(&direct, &downloaded, 8);
        println!("{field}: {differ} of {half} pixels differ by more than 8 levels");
        assert!(
            100 * differ < half,
            "{field}: {differ} of {half} pixels differ"
        );
    }
}

#[test]
fn a_run_folder_plays_to_its_last_frame_with_its_mesh() {
    let Some(x) = xvfb() else { return };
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
    let args = [
        "view",
        "run",
        "--size",
        "320x240",
        "--frames",
        "5",
        "--screenshot",
        "play.png",
    ];
    let o = view(&args, dir.path(), Some(&x.display));
    assert_ok(&o);
    let out = stdout(&o);
    // Frames 0, 1 and 2, then the last one stays.
    assert!(out.contains("5 frames drawn, at frame 2"), "{out}");
    assert!(out.contains("3 of 3 in run"), "{out}");
    let picture = image::open(dir.path().join("play.png")).unwrap().to_rgb8();
    assert!(distinct_colours(&picture) > 50, "blank");
    let water = coloured_below_the_top(&picture, |[r, g, b]| b > r + 40 && b > g + 20);
    assert!(water > 500, "{water} pixels of the water's blue");

    let particles = [
        "view",
        "run",
        "--what",
        "particles",
        "--colour",
        "density",
        "--size",
        "160x120",
        "--frames",
        "2",
        "--screenshot",
        "particles.png",
    ];
    assert_ok(&view(&particles, dir.path(), Some(&x.display)));
    let picture = image::open(dir.path().join("particles.png"))
        .unwrap()
        .to_rgb8();
    assert!(coloured_below_the_top(&picture, saturated) > 100);
}

#[test]
fn without_a_display_it_says_so_and_points_to_render() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dam.toml"), DAM).unwrap();
    let o = view(&["view", "dam.toml", "--frames", "1"], dir.path(), None);
    assert_refused(&o, &["no display", "wavesph render"]);
    let o = view(
        &["view", "dam.toml", "--frames", "1"],
        dir.path(),
        Some(":99999"),
    );
    assert_refused(&o, &["cannot open the display", "wavesph render"]);
}

#[test]
fn bad_input_is_refused_before_a_window_opens() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dam.toml"), DAM).unwrap();
    std::fs::create_dir(dir.path().join("empty")).unwrap();
    let cases: [(&[&str], &str); 6] = [
        (&["view", "missing.toml"], "cannot open missing.toml"),
        (&["view", "empty"], "not a run folder"),
        (&["view", "dam.toml", "--frames", "0"], "--frames"),
        (&["view", "dam.toml", "--per-frame", "0"], "--per-frame"),
        (
            &["view", "dam.toml", "--log", "--range", "0,1"],
            "--log needs a range above zero",
        ),
        (
            &["view", "dam.toml", "--screenshot", "shot.jpg"],
            "give a .png file",
        ),
    ];
    for (args, needle) in cases {
        let o = view(args, dir.path(), None);
        assert_refused(&o, &[needle]);
        assert!(!stderr(&o).contains("no display"), "{}", stderr(&o));
    }
}

#[test]
fn a_restarted_simulation_is_the_scene_at_t_0_bit_for_bit() {
    let scene = Scene::parse(DAM, "dam.toml").unwrap();
    scene.validate("dam.toml").unwrap();
    let fresh = Simulation::new(CpuBackend, scene.clone()).unwrap();
    let mut sim = Simulation::new(CpuBackend, scene).unwrap();
    for _ in 0..5 {
        sim.step().unwrap();
    }
    assert!(sim.time() > 0.0);
    let before = sim.fluid().unwrap().position;
    let sim = sim.restart().unwrap();
    assert_eq!((sim.steps(), sim.time(), sim.dt()), (0, 0.0, fresh.dt()));
    let after = sim.fluid().unwrap();
    assert_eq!(after.position, fresh.fluid().unwrap().position);
    assert_eq!(after.velocity, fresh.fluid().unwrap().velocity);
    assert_ne!(after.position, before, "the steps moved the particles");
}
