//! Build script for wavesph.
//!
//! Always: writes the declarations of the structs and constants that cross to the GPU, from
//! their one Rust definition (`src/gpu/structs.rs`, `src/backend/cuda/args.rs`, with the
//! generator `src/gpu/declare.rs`; `src/gpu/mod.rs` tells the story), into `$OUT_DIR`:
//! `gpu_structs.wgsl` for the wgpu backend, `gpu_structs.cuh` and `kernel_args.cuh` for the
//! CUDA kernels.
//!
//! With the `cuda` feature (`CARGO_FEATURE_CUDA`): every `kernels-cuda/*.cu` is compiled to
//! PTX with nvcc into `$OUT_DIR/<stem>.ptx`; every kernel of the PTX must take exactly one
//! parameter, its argument struct of `src/backend/cuda/args.rs` (size and alignment checked),
//! and every argument struct must have its kernel. `$OUT_DIR/kernels.rs` gets one
//! `pub const <STEM>_PTX: &str = include_str!(...)` per kernel file, for the crate to
//! `include!(concat!(env!("OUT_DIR"), "/kernels.rs"))`. Without the feature nothing needs nvcc.
//!
//! nvcc is looked up as: `$NVCC`, else `$CUDA_PATH/bin/nvcc`, else `nvcc` on `PATH`.
//! `.ci/cuda-tools.sh` installs one (pip) and prints the matching exports.
//!
//! Flags: `-ptx -O3 -arch=compute_80 -std=c++17 -I kernels-cuda -I $OUT_DIR`, no
//! `--use_fast_math` (results are compared against the CPU reference).
//! compute_80 PTX is JIT-compiled by the driver for any sm_80+ GPU, the H100/H200
//! (sm_90) included; nvcc 13.0 writes PTX ISA `.version 9.0`, which driver 580
//! (CUDA 13.0) accepts. Newer nvcc releases write newer ISAs that driver 580
//! refuses, so keep nvcc at 13.0.x unless the GPU driver moves on.
//! Overrides: `WAVESPH_CUDA_ARCH` (e.g. `compute_90`) replaces the `-arch`
//! value, `WAVESPH_NVCC_FLAGS` (whitespace separated) is appended.

use std::env;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

// The definitions, compiled here for their layouts; the crate compiles the same files as
// `crate::gpu::{declare, structs}` and `crate::backend::cuda::args`.
#[allow(dead_code)]
mod gpu {
    pub mod declare {
        include!("src/gpu/declare.rs");
    }
    pub mod structs {
        include!("src/gpu/structs.rs");
    }
}
#[allow(dead_code)]
mod backend {
    pub mod cuda {
        pub mod args {
            include!("src/backend/cuda/args.rs");
        }
    }
}

use backend::cuda::args;
use gpu::declare::{cuda_header, wgsl_declarations, Layout};

const KERNEL_DIR: &str = "kernels-cuda";
const DEFAULT_ARCH: &str = "compute_80";
const STRUCTS: &str = "src/gpu/structs.rs";
const ARGS: &str = "src/backend/cuda/args.rs";

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src/gpu/declare.rs");
    println!("cargo:rerun-if-changed={STRUCTS}");
    println!("cargo:rerun-if-changed={ARGS}");
    let out_dir = PathBuf::from(env::var_os("OUT_DIR").unwrap());
    write_declarations(&out_dir);
    if env::var_os("CARGO_FEATURE_CUDA").is_none() {
        return;
    }
    for var in [
        "NVCC",
        "CUDA_PATH",
        "WAVESPH_CUDA_ARCH",
        "WAVESPH_NVCC_FLAGS",
    ] {
        println!("cargo:rerun-if-env-changed={var}");
    }

    let manifest_dir = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").unwrap());
    let kernel_dir = manifest_dir.join(KERNEL_DIR);
    // Directory entry: catches kernel files being added or removed.
    println!("cargo:rerun-if-changed={}", kernel_dir.display());

    let mut kernels = Vec::new(); // (stem, path)
    let entries = match fs::read_dir(&kernel_dir) {
        Ok(entries) => entries.collect::<Vec<_>>(),
        // git keeps no empty directories: no kernels yet is not an error.
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            println!("cargo:warning={KERNEL_DIR}/ does not exist: no CUDA kernels built");
            Vec::new()
        }
        Err(e) => panic!("cannot read {}: {e}", kernel_dir.display()),
    };
    for entry in entries {
        let path = entry.expect("reading kernels-cuda").path();
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ext == "cu" || ext == "cuh" {
            println!("cargo:rerun-if-changed={}", path.display());
        }
        if ext == "cu" {
            let stem = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or_else(|| panic!("kernel file name is not UTF-8: {}", path.display()))
                .to_owned();
            kernels.push((stem, path));
        }
    }
    kernels.sort();

    let nvcc = find_nvcc();
    let arch = env::var("WAVESPH_CUDA_ARCH").unwrap_or_else(|_| DEFAULT_ARCH.to_owned());
    let extra: Vec<String> = env::var("WAVESPH_NVCC_FLAGS")
        .map(|s| s.split_whitespace().map(str::to_owned).collect())
        .unwrap_or_default();

    // nvcc is single-threaded; compile the kernel files in parallel.
    let results: Vec<Result<(), String>> = std::thread::scope(|s| {
        let handles: Vec<_> = kernels
            .iter()
            .map(|(stem, src)| {
                let out = out_dir.join(format!("{stem}.ptx"));
                let includes = [kernel_dir.as_path(), out_dir.as_path()];
                let (nvcc, arch, extra) = (&nvcc, &arch, &extra);
                s.spawn(move || compile(nvcc, src, &out, arch, extra, &includes))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let errors: Vec<String> = results.into_iter().filter_map(Result::err).collect();
    if !errors.is_empty() {
        panic!("\n{}", errors.join("\n\n"));
    }
    check_kernel_parameters(&out_dir, &kernels);

    fs::write(out_dir.join("kernels.rs"), generate_rs(&kernels)).expect("writing kernels.rs");
}

fn find_nvcc() -> PathBuf {
    if let Some(p) = env::var_os("NVCC").filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        // A bare name (NVCC=nvcc-13) is left to the OS's PATH lookup.
        if p.components().count() > 1 && !p.is_file() {
            panic!(
                "NVCC is set to {} but that file does not exist.\n\
                 Run `exports=\"$(bash .ci/cuda-tools.sh)\" && eval \"$exports\"` or point NVCC at nvcc.",
                p.display()
            );
        }
        return p;
    }
    if let Some(root) = env::var_os("CUDA_PATH").filter(|p| !p.is_empty()) {
        let p = Path::new(&root).join("bin").join("nvcc");
        if p.is_file() {
            return p;
        }
    }
    // Only when it comes to PATH does PATH matter (re-running on every PATH
    // change would otherwise rebuild the crate whenever a shell differs).
    println!("cargo:rerun-if-env-changed=PATH");
    if let Some(paths) = env::var_os("PATH") {
        for dir in env::split_paths(&paths) {
            let p = dir.join("nvcc");
            if p.is_file() {
                return p;
            }
        }
    }
    panic!(
        "the `cuda` feature needs nvcc to compile {KERNEL_DIR}/*.cu to PTX, and none was found.\n\
         Looked in: (1) $NVCC, (2) $CUDA_PATH/bin/nvcc, (3) `nvcc` on PATH.\n\
         To install one: \
         `exports=\"$(bash .ci/cuda-tools.sh)\" && eval \"$exports\"`, or build without `--features cuda`."
    );
}

fn compile(
    nvcc: &Path,
    src: &Path,
    out: &Path,
    arch: &str,
    extra: &[String],
    includes: &[&Path],
) -> Result<(), String> {
    let mut cmd = Command::new(nvcc);
    cmd.arg("-ptx")
        .arg("-O3")
        .arg(format!("-arch={arch}"))
        .arg("-std=c++17");
    for include in includes {
        cmd.arg("-I").arg(include);
    }
    cmd.args(extra).arg("-o").arg(out).arg(src);
    let shown = format!("{cmd:?}");
    let output = cmd
        .output()
        .map_err(|e| format!("could not run {}: {e}\n  command: {shown}", nvcc.display()))?;
    // nvcc warnings go to stderr even on success; surface them.
    for line in String::from_utf8_lossy(&output.stderr).lines() {
        if output.status.success() && !line.trim().is_empty() {
            println!("cargo:warning={}: {line}", src.display());
        }
    }
    if !output.status.success() {
        return Err(format!(
            "nvcc failed on {} ({})\n  command: {shown}\n{}{}",
            src.display(),
            output.status,
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        ));
    }
    Ok(())
}

fn const_name(stem: &str) -> String {
    let mut name: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_uppercase()
            } else {
                '_'
            }
        })
        .collect();
    if name.starts_with(|c: char| c.is_ascii_digit()) {
        name.insert(0, '_');
    }
    name.push_str("_PTX");
    name
}

fn generate_rs(kernels: &[(String, PathBuf)]) -> String {
    let mut rs = String::from("// @generated by build.rs from kernels-cuda/*.cu; do not edit.\n");
    let mut seen = std::collections::HashMap::new();
    for (stem, _) in kernels {
        let name = const_name(stem);
        if let Some(other) = seen.insert(name.clone(), stem.clone()) {
            panic!("kernels-cuda/{other}.cu and kernels-cuda/{stem}.cu both map to `{name}`; rename one");
        }
        writeln!(
            rs,
            "/// PTX compiled from `kernels-cuda/{stem}.cu`.\n\
             pub const {name}: &str = include_str!(concat!(env!(\"OUT_DIR\"), \"/{stem}.ptx\"));"
        )
        .unwrap();
    }
    rs
}

/// Writes `gpu_structs.wgsl`, `gpu_structs.cuh` and `kernel_args.cuh` into `out_dir`.
fn write_declarations(out_dir: &Path) {
    let write = |file: &str, text: String| {
        fs::write(out_dir.join(file), text).unwrap_or_else(|e| panic!("writing {file}: {e}"))
    };
    let (constants, structs) = (gpu::structs::constants(), gpu::structs::layouts());
    write(
        "gpu_structs.wgsl",
        wgsl_declarations(STRUCTS, &constants, &structs),
    );
    write(
        "gpu_structs.cuh",
        cuda_header(STRUCTS, &[], &constants, &structs, &[]),
    );
    write(
        "kernel_args.cuh",
        cuda_header(
            ARGS,
            &["gpu_structs.cuh"],
            &args::constants(),
            &args::layouts(),
            &args::kernels(),
        ),
    );
}

/// Fails the build unless every kernel of the PTX files in `out_dir` takes exactly one
/// parameter of the size and alignment of its argument struct in `src/backend/cuda/args.rs`,
/// and every argument struct has its kernel.
fn check_kernel_parameters(out_dir: &Path, kernels: &[(String, PathBuf)]) {
    let structs: std::collections::HashMap<&str, Layout> = args::kernels().into_iter().collect();
    let mut defined = std::collections::HashSet::new();
    let mut errors = Vec::new();
    for (stem, _) in kernels {
        let path = out_dir.join(format!("{stem}.ptx"));
        let ptx =
            fs::read_to_string(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
        for (name, params) in ptx_entries(&ptx) {
            let file = format!("{KERNEL_DIR}/{stem}.cu");
            let Some(layout) = structs.get(name.as_str()) else {
                errors.push(format!(
                    "kernel `{name}` of {file} has no argument struct in {ARGS}"
                ));
                continue;
            };
            let expected = format!(
                ".param .align {} .b8 {name}_param_0[{}]",
                layout.align, layout.size
            );
            if params != [expected.as_str()] {
                errors.push(format!(
                    "kernel `{name}` of {file} takes {params:?} in its PTX, not its {} of \
                     {ARGS} ({expected})",
                    layout.name
                ));
            }
            defined.insert(name);
        }
    }
    for name in structs.keys() {
        if !defined.contains(*name) {
            errors.push(format!(
                "kernel `{name}` of {ARGS} is in no {KERNEL_DIR}/*.cu"
            ));
        }
    }
    if !errors.is_empty() {
        panic!("\n{}", errors.join("\n"));
    }
}

/// Every `.entry` of a PTX file with the declarations of its parameters.
fn ptx_entries(ptx: &str) -> Vec<(String, Vec<String>)> {
    let mut entries = Vec::new();
    let mut lines = ptx.lines().map(str::trim);
    while let Some(line) = lines.next() {
        let Some(head) = line.strip_prefix(".visible .entry ") else {
            continue;
        };
        let (name, rest) = head.split_once('(').unwrap_or((head, ""));
        let mut params = Vec::new();
        if !rest.starts_with(')') {
            for line in lines.by_ref() {
                if line.starts_with(')') {
                    break;
                }
                params.push(line.trim_end_matches(',').to_string());
            }
        }
        entries.push((name.to_string(), params));
    }
    entries
}
