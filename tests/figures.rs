//! `wavesph figure all --quick` and `wavesph bench --paper --quick` as a user runs them, on the
//! CPU backend and on wgpu (Mesa lavapipe where there is no GPU): every picture is there and
//! shows something (its pixels vary), every numbers file parses and holds what the picture
//! shows, and the paper table has a column for every backend, with numbers only for those
//! that ran.

mod common;

use common::cli::{assert_ok, stderr, stdout, wavesph};
use std::path::Path;

/// The fields of each line of a CSV text whose fields may be quoted.
fn csv_rows(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .map(|line| {
            let (mut fields, mut field, mut quoted) = (Vec::new(), String::new(), false);
            let mut chars = line.chars().peekable();
            while let Some(c) = chars.next() {
                match (c, quoted) {
                    ('"', true) if chars.peek() == Some(&'"') => {
                        field.push('"');
                        chars.next();
                    }
                    ('"', _) => quoted = !quoted,
                    (',', false) => fields.push(std::mem::take(&mut field)),
                    _ => field.push(c),
                }
            }
            fields.push(field);
            fields
        })
        .collect()
}

/// The rows of a CSV file under its header, each as many fields as the header, keyed by it.
fn read_csv(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let rows = csv_rows(&text);
    let (header, rows) = rows.split_first().expect("a header");
    assert!(!rows.is_empty(), "{} has no rows", path.display());
    rows.iter()
        .map(|r| {
            assert_eq!(r.len(), header.len(), "{}: {r:?}", path.display());
            header.iter().cloned().zip(r.iter().cloned()).collect()
        })
        .collect()
}

/// The variance of the grey levels of a PNG: 0 for a blank picture.
fn pixel_variance(path: &Path) -> f64 {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_luma8();
    let n = img.pixels().len() as f64;
    let mean = img.pixels().map(|p| p.0[0] as f64).sum::<f64>() / n;
    img.pixels()
        .map(|p| (p.0[0] as f64 - mean).powi(2))
        .sum::<f64>()
        / n
}

/// Runs `wavesph figure all --quick` on `backend`; false if wgpu has no adapter here.
fn figures_are_made(backend: &str) -> bool {
    let dir = tempfile::tempdir().unwrap();
    let o = wavesph(
        &[
            "figure",
            "all",
            "--quick",
            "--backend",
            backend,
            "--out",
            "figs",
        ],
        dir.path(),
    );
    if backend == "wgpu" && !o.status.success() && stderr(&o).contains("no wgpu adapter") {
        eprintln!("skipped: no wgpu adapter");
        return false;
    }
    assert_ok(&o);
    println!("{}", stdout(&o));
    let figs = dir.path().join("figs");
    for name in ["fig1.png", "scaling.png"] {
        assert!(figs.join(name).is_file(), "{name} missing");
    }
    for entry in std::fs::read_dir(&figs).unwrap() {
        let path = entry.unwrap().path();
        match path.extension().and_then(|e| e.to_str()) {
            Some("png") => {
                let v = pixel_variance(&path);
                assert!(v > 100.0, "{} is blank: variance {v}", path.display());
            }
            Some("csv") => {
                read_csv(&path);
            }
            Some("json") => {
                let text = std::fs::read_to_string(&path).unwrap();
                serde_json::from_str::<serde_json::Value>(&text)
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            }
            _ => {}
        }
    }

    let fig1: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(figs.join("fig1.json")).unwrap()).unwrap();
    assert_eq!(fig1["backend"], backend, "{fig1}");
    let r = fig1["pearson_r"].as_f64().unwrap();
    assert!(
        r > 0.0 && r <= 1.0,
        "the grid and particle energies agree: r = {r}"
    );
    let slice = read_csv(&figs.join("fig1-slice.csv"));
    let energies = |key: &str| -> Vec<f64> {
        slice
            .iter()
            .filter_map(|row| row[key].parse::<f64>().ok())
            .collect()
    };
    let (grid, particles) = (
        energies("grid_energy_m2_s2"),
        energies("particle_energy_m2_s2"),
    );
    assert!(!grid.is_empty() && grid.len() == particles.len());
    assert!(grid.iter().chain(&particles).all(|&e| e >= 0.0));
    let top = fig1["colour_scale_top"].as_f64().unwrap();
    let most = grid.iter().chain(&particles).fold(0f64, |m, &e| m.max(e));
    assert!(
        (most - top).abs() <= 1e-5 * top,
        "the colour scale tops at the larger maximum"
    );

    let scaling = read_csv(&figs.join("scaling.csv"));
    assert!(scaling.len() >= 4, "at least four resolutions");
    assert!(scaling.iter().all(|row| row["backend"] == backend));
    let particles: Vec<u64> = scaling
        .iter()
        .map(|row| row["fluid_particles"].parse().unwrap())
        .collect();
    assert!(
        particles.windows(2).all(|w| w[0] < w[1]),
        "finer spacings, more particles: {particles:?}"
    );
    for row in &scaling {
        let ms: f64 = row["median_step_ms"].parse().unwrap();
        assert!(ms > 0.0 && ms.is_finite(), "{row:?}");
    }
    true
}

#[test]
fn figures_quick_on_the_cpu() {
    figures_are_made("cpu");
}

#[cfg(feature = "wgpu")]
#[test]
fn figures_quick_on_wgpu() {
    figures_are_made("wgpu");
}

/// `bench --paper --quick --json` on `backend`: that backend's column has every case, the
/// others say they were not run and carry no numbers.
fn paper_bench_runs(backend: &str) -> Option<serde_json::Value> {
    let dir = tempfile::tempdir().unwrap();
    let o = wavesph(
        &[
            "bench",
            "--paper",
            "--quick",
            "--json",
            "--backend",
            backend,
        ],
        dir.path(),
    );
    if backend == "wgpu" && !o.status.success() && stderr(&o).contains("no wgpu adapter") {
        eprintln!("skipped: no wgpu adapter");
        return None;
    }
    assert_ok(&o);
    let r: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    assert!(r["date"].as_str().is_some_and(|d| d.len() >= 10), "{r}");
    assert!(r["commit"].as_str().is_some_and(|c| !c.is_empty()), "{r}");
    assert_eq!(r["paper"]["valley_step_ms"], 15.0);
    let columns = r["columns"].as_array().unwrap();
    assert_eq!(columns.len(), 3, "a column for every backend");
    for c in columns {
        if c["backend"] == backend {
            assert!(c["not_run"].is_null(), "{c}");
            let res = &c["results"];
            for case in ["valley", "moving_ball_23k", "moving_ball_184k"] {
                assert!(res[case]["step_ms"].as_f64().unwrap() > 0.0, "{case}: {c}");
            }
            assert!(res["surface"]["triangles"].as_u64().unwrap() > 0, "{c}");
            assert!(
                res["subparticles"]["total_ms"].as_f64().unwrap() > 0.0,
                "{c}"
            );
            let share = res["valley_turbulence_share"].as_f64().unwrap();
            assert!(share > 0.0 && share < 1.0, "{c}");
            let valley = res["valley"]["fluid_particles"].as_u64().unwrap();
            let ball = res["moving_ball_23k"]["fluid_particles"].as_u64().unwrap();
            let big = res["moving_ball_184k"]["fluid_particles"].as_u64().unwrap();
            assert!(
                (7..=9).contains(&(big / ball)),
                "the 184k ball has eight times the 23k's particles: {ball}, {big}"
            );
            assert!(valley > 0);
        } else {
            assert!(c["results"].is_null(), "{c}");
            assert!(c["not_run"].as_str().unwrap().starts_with("not run"), "{c}");
        }
    }
    Some(r)
}

#[test]
fn paper_bench_quick_on_the_cpu() {
    paper_bench_runs("cpu");
}

#[cfg(feature = "wgpu")]
#[test]
fn paper_bench_quick_on_wgpu() {
    paper_bench_runs("wgpu");
}

/// The table as printed: the paper's figure in each row and "not run" where a backend was not
/// asked for.
#[test]
fn paper_bench_prints_the_paper_beside_each_case() {
    let dir = tempfile::tempdir().unwrap();
    let o = wavesph(
        &["bench", "--paper", "--quick", "--backend", "cpu"],
        dir.path(),
    );
    assert_ok(&o);
    let text = stdout(&o);
    assert!(
        text.contains("| case | paper (GTX 580) | cpu | wgpu | cuda |"),
        "{text}"
    );
    for row in [
        "| valley step, wavelet turbulence",
        "| ~15 ms |",
        "| ~70% |",
        "<= 80,000 triangles",
        "| ~120 ms |",
        "| moving ball 23k step",
        "| moving ball 184k step",
    ] {
        assert!(text.contains(row), "`{row}` not in:\n{text}");
    }
    let valley = text
        .lines()
        .find(|l| l.starts_with("| valley step, wavelet turbulence"))
        .unwrap();
    assert!(
        valley.ends_with("ms | not run | not run |"),
        "cpu has a number, wgpu and cuda say not run: {valley}"
    );
}

/// A backend that cannot run here (cuda without a device, or a build without it) gets its
/// column's reason instead of numbers, and the command fails.
#[test]
fn paper_bench_says_why_a_backend_did_not_run() {
    let dir = tempfile::tempdir().unwrap();
    let o = wavesph(
        &["bench", "--paper", "--quick", "--backend", "cuda"],
        dir.path(),
    );
    if o.status.success() {
        eprintln!("skipped: this machine runs CUDA");
        return;
    }
    let text = stdout(&o);
    let valley = text
        .lines()
        .find(|l| l.starts_with("| valley step, wavelet turbulence"))
        .unwrap_or_else(|| panic!("no table in:\n{text}"));
    let cells: Vec<&str> = valley.split('|').map(str::trim).collect();
    assert_eq!(
        &cells[2..5],
        ["~15 ms", "not run", "not run"],
        "paper, cpu, wgpu: {valley}"
    );
    assert!(
        cells[5].starts_with("not run: ") && cells[5].contains("cuda"),
        "the cuda column says why: {valley}"
    );
    assert!(stderr(&o).contains("error: cuda: "), "{}", stderr(&o));
}

/// A folder that cannot be made is refused before anything runs.
#[test]
fn figure_refuses_an_out_folder_it_cannot_make() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("taken"), "a file").unwrap();
    common::cli::assert_refused(
        &wavesph(&["figure", "fig1", "--quick", "--out", "taken"], dir.path()),
        &["cannot create taken"],
    );
}
