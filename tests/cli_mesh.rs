//! `wavesph run --mesh`: the surface mesh of every frame in DIR/mesh (PLY, and OBJ with
//! `--obj`), its time and size in stats.jsonl, the same files from two runs, and the mesh
//! options refused when they make no sense.

mod common;

use common::cli::{assert_ok, wavesph, DAM};
use wavesph::io::ply;
use wavesph::mesh::topology::is_consistently_oriented;

#[test]
fn run_with_mesh_writes_a_ply_and_obj_mesh_per_frame_and_times_it() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dam.toml"), DAM).unwrap();
    let run = |out: &str| {
        let args = [
            "run",
            "dam.toml",
            "--backend",
            "cpu",
            "--steps",
            "20",
            "--every",
            "10",
            "--out",
            out,
            "--mesh",
            "--obj",
        ];
        assert_ok(&wavesph(&args, dir.path()));
    };
    run("a");
    let a = dir.path().join("a");
    for f in 0..3 {
        let mesh = ply::read_mesh(&a.join(format!("mesh/{f:06}.ply"))).unwrap();
        assert!(mesh.triangles.len() > 500, "frame {f}");
        assert_eq!(mesh.normals.len(), mesh.vertices.len());
        assert!(is_consistently_oriented(&mesh), "frame {f}");
        let obj = std::fs::read_to_string(a.join(format!("mesh/{f:06}.obj"))).unwrap();
        let faces = obj.lines().filter(|l| l.starts_with("f ")).count();
        assert_eq!(faces, mesh.triangles.len(), "frame {f}");
    }
    let stats = std::fs::read_to_string(a.join("stats.jsonl")).unwrap();
    for line in stats.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert!(v["mesh_ms"].as_f64().is_some_and(|ms| ms > 0.0), "{line}");
        assert!(
            v["mesh_triangles"].as_u64().is_some_and(|n| n > 500),
            "{line}"
        );
    }
    run("b");
    for f in ["000002.ply", "000002.obj"] {
        let (x, y) = (a.join("mesh").join(f), dir.path().join("b/mesh").join(f));
        assert!(
            std::fs::read(x).unwrap() == std::fs::read(y).unwrap(),
            "{f} differs"
        );
    }
}

/// On the wgpu backend the surface is extracted on the device: frame 0, the same state as the
/// CPU run's, has the CPU's triangle count within 1% (or the run says there is no adapter).
#[cfg(feature = "wgpu")]
#[test]
fn run_with_mesh_on_wgpu_meshes_the_first_frame_as_the_cpu_does() {
    frame_on_wgpu_is_the_cpus(DAM, 1, 0);
}

/// So is the turbulence-aware surface of the vortex sub-particles (Eq. 12-14), at frame 2 of a
/// run with `[turbulence]` and `[subparticles]`, where levels hold energy above e_cri.
#[cfg(feature = "wgpu")]
#[test]
fn run_with_subparticles_on_wgpu_meshes_as_the_cpu_does() {
    let split = format!("{DAM}\n[turbulence]\n\n[subparticles]\ne_cri = 1e-5\n");
    frame_on_wgpu_is_the_cpus(&split, 20, 2);
}

/// Runs `scene` for `steps` steps, a frame every 10, with `--mesh` on wgpu and on the CPU,
/// and compares their meshes of `frame`.
#[cfg(feature = "wgpu")]
fn frame_on_wgpu_is_the_cpus(scene: &str, steps: u32, frame: u32) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dam.toml"), scene).unwrap();
    let steps = steps.to_string();
    let run = |backend: &str| {
        let args = [
            "run",
            "dam.toml",
            "--backend",
            backend,
            "--steps",
            &steps,
            "--every",
            "10",
            "--out",
            backend,
            "--mesh",
        ];
        wavesph(&args, dir.path())
    };
    let gpu = run("wgpu");
    if !gpu.status.success() {
        let err = String::from_utf8_lossy(&gpu.stderr);
        assert!(err.contains("no wgpu adapter"), "wgpu failed:\n{err}");
        return;
    }
    assert_ok(&run("cpu"));
    let read = |backend: &str| {
        let file = dir
            .path()
            .join(backend)
            .join(format!("mesh/{frame:06}.ply"));
        ply::read_mesh(&file).unwrap()
    };
    let (cpu, wgpu) = (read("cpu"), read("wgpu"));
    let (c, g) = (cpu.triangles.len() as f64, wgpu.triangles.len() as f64);
    assert!(
        c > 500.0 && (c - g).abs() <= 0.01 * c,
        "{c} vs {g} triangles"
    );
    assert!(is_consistently_oriented(&wgpu));
}

#[test]
fn run_without_mesh_writes_no_mesh_and_no_mesh_statistics() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dam.toml"), DAM).unwrap();
    let args = [
        "run",
        "dam.toml",
        "--backend",
        "cpu",
        "--steps",
        "10",
        "--out",
        "o",
    ];
    assert_ok(&wavesph(&args, dir.path()));
    assert!(!dir.path().join("o/mesh").exists());
    let stats = std::fs::read_to_string(dir.path().join("o/stats.jsonl")).unwrap();
    assert!(!stats.contains("mesh_ms"), "{stats}");
}

#[test]
fn mesh_options_without_mesh_or_out_of_range_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dam.toml"), DAM).unwrap();
    for (extra, needle) in [
        (&["--obj"][..], "--mesh"),
        (&["--mesh-cell", "0.5"][..], "--mesh"),
        (
            &["--mesh", "--iso", "1.5"][..],
            "between air (0) and bulk fluid (1)",
        ),
        (&["--mesh", "--mesh-cell", "0"][..], "at least 0.05"),
    ] {
        let mut args = vec!["run", "dam.toml", "--steps", "1", "--out", "o"];
        args.extend_from_slice(extra);
        let o = wavesph(&args, dir.path());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{extra:?} accepted");
        assert!(err.contains(needle), "{extra:?}: `{needle}` not in\n{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// With `[turbulence]` and `[subparticles]` tables, `--mesh` meshes the vortex sub-particles
/// (Eq. 13-14) on the sub-particles' finer default grid: the particles of each frame are those of
/// the run without sub-particles, with a `sub_energy` column more, and the surface differs.
#[test]
fn run_with_subparticles_meshes_them() {
    let dir = tempfile::tempdir().unwrap();
    let turbulent = format!("{DAM}\n[turbulence]\n");
    let split = format!("{turbulent}\n[subparticles]\ne_cri = 1e-5\n");
    std::fs::write(dir.path().join("plain.toml"), &turbulent).unwrap();
    std::fs::write(dir.path().join("split.toml"), &split).unwrap();
    for name in ["plain", "split"] {
        let scene = format!("{name}.toml");
        let args = [
            "run",
            &scene,
            "--backend",
            "cpu",
            "--steps",
            "20",
            "--every",
            "10",
            "--out",
            name,
            "--mesh",
        ];
        assert_ok(&wavesph(&args, dir.path()));
    }
    let read = |name: &str| {
        let points = ply::read_points(&dir.path().join(format!("{name}/particles/000002.ply")));
        let mesh = ply::read_mesh(&dir.path().join(format!("{name}/mesh/000002.ply")));
        (points.unwrap(), mesh.unwrap())
    };
    let ((plain, plain_mesh), (split, split_mesh)) = (read("plain"), read("split"));
    assert_eq!(plain.column("x"), split.column("x"));
    assert!(plain.column("sub_energy").is_none());
    let sub = split.column("sub_energy").expect("a sub_energy column");
    assert!(
        sub.iter().any(|&e| e > 1e-5),
        "no sub-particle energy above e_cri"
    );
    assert!(is_consistently_oriented(&split_mesh));
    assert!(
        split_mesh.triangles.len() > 2 * plain_mesh.triangles.len(),
        "{} triangles with sub-particles, {} without",
        split_mesh.triangles.len(),
        plain_mesh.triangles.len()
    );
}
