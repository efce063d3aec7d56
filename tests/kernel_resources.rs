//! What each CUDA kernel costs an SM, learnt without a GPU: `ptxas -arch=sm_90 -v` (it comes
//! with nvcc) assembles the PTX the build wrote and reports every kernel's registers, shared
//! memory, stack frame and spills. The table is printed (`cargo test --release --features cuda
//! --test kernel_resources -- --nocapture`) with the occupancy those registers allow on a
//! Hopper SM at the launch's block size, and the test fails when a kernel spills registers to
//! local memory, which on the neighbour sums costs a memory round trip per spilled value.
#![cfg(feature = "cuda")]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The registers of one Hopper (sm_90) SM, its resident-thread and resident-block limits, and
/// the granule in which registers are allocated to a warp (CUDA C Programming Guide, "Compute
/// Capability 9.0").
const SM_REGISTERS: u32 = 65_536;
const SM_THREADS: u32 = 2_048;
const SM_BLOCKS: u32 = 32;
const WARP: u32 = 32;
const REGISTER_GRANULE: u32 = 256;

/// The block sizes the host launches with (`src/backend/cuda`): the neighbour sums and the
/// streaming kernels.
const BLOCKS: [u32; 2] = [128, 256];

/// One kernel's resources as ptxas reports them.
#[derive(Debug, Default, Clone)]
struct Resources {
    name: String,
    registers: u32,
    shared_bytes: u32,
    stack_bytes: u32,
    spill_stores: u32,
    spill_loads: u32,
}

impl Resources {
    /// Resident threads per SM at `block` threads a block, bounded by registers, threads and
    /// blocks (shared memory is small for these kernels and left out).
    fn resident_threads(&self, block: u32) -> u32 {
        let per_warp = (self.registers.max(1) * WARP).div_ceil(REGISTER_GRANULE) * REGISTER_GRANULE;
        let warps_per_block = block.div_ceil(WARP);
        let by_registers = SM_REGISTERS / (per_warp * warps_per_block);
        let blocks = by_registers.min(SM_THREADS / block).min(SM_BLOCKS);
        blocks * block
    }
}

/// ptxas, found beside nvcc as build.rs finds nvcc: `$NVCC`, `$CUDA_PATH/bin`, `PATH`.
fn ptxas() -> PathBuf {
    let beside_nvcc = std::env::var_os("NVCC")
        .map(PathBuf::from)
        .and_then(|nvcc| nvcc.parent().map(|d| d.join("ptxas")));
    let in_cuda_path =
        std::env::var_os("CUDA_PATH").map(|root| Path::new(&root).join("bin").join("ptxas"));
    let on_path = std::env::var_os("PATH")
        .into_iter()
        .flat_map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .map(|d| d.join("ptxas"));
    beside_nvcc
        .into_iter()
        .chain(in_cuda_path)
        .chain(on_path)
        .find(|p| p.is_file())
        .expect("the cuda feature was built with nvcc, so ptxas should be beside it ($NVCC, $CUDA_PATH/bin or PATH)")
}

/// Every `.ptx` file under `dir`.
fn ptx_files(dir: &Path, found: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("the build's OUT_DIR reads") {
        let path = entry.expect("a directory entry").path();
        if path.is_dir() {
            ptx_files(&path, found);
        } else if path.extension().is_some_and(|e| e == "ptx") {
            found.push(path);
        }
    }
}

/// The number before `unit` in `line` (ptxas writes "24 bytes stack frame", "Used 40 registers").
fn number_before(line: &str, unit: &str) -> Option<u32> {
    let head = &line[..line.find(unit)?];
    head.split(|c: char| !c.is_ascii_digit())
        .rfind(|s| !s.is_empty())?
        .parse()
        .ok()
}

/// Parses ptxas's `-v` report: per function a "Compiling entry function 'NAME'" line, then
/// "N bytes stack frame, N bytes spill stores, N bytes spill loads" and
/// "Used N registers, ... N bytes smem ...".
fn parse(report: &str) -> Vec<Resources> {
    let mut kernels: Vec<Resources> = Vec::new();
    for line in report.lines() {
        if let Some(rest) = line.split("Compiling entry function '").nth(1) {
            let name = rest.split('\'').next().unwrap_or(rest).to_owned();
            kernels.push(Resources {
                name,
                ..Resources::default()
            });
            continue;
        }
        let Some(k) = kernels.last_mut() else {
            continue;
        };
        if line.contains("bytes stack frame") {
            k.stack_bytes = number_before(line, "bytes stack frame").unwrap_or(0);
            k.spill_stores = number_before(line, "bytes spill stores").unwrap_or(0);
            k.spill_loads = number_before(line, "bytes spill loads").unwrap_or(0);
        } else if line.contains("Used") && line.contains("registers") {
            k.registers = number_before(line, "registers").unwrap_or(0);
            k.shared_bytes = number_before(line, "bytes smem").unwrap_or(0);
        }
    }
    kernels
}

/// Demangles the C++ names ptxas reports where they are mangled (`_Z12density...`) to the
/// identifier, enough to read the table.
fn short_name(name: &str) -> &str {
    let Some(rest) = name.strip_prefix("_Z") else {
        return name;
    };
    let digits = rest.chars().take_while(char::is_ascii_digit).count();
    let len: usize = rest[..digits].parse().unwrap_or(0);
    rest.get(digits..digits + len).unwrap_or(name)
}

#[test]
fn ptxas_parses_its_report() {
    let report = "ptxas info    : Compiling entry function '_Z7densityPKfPf' for 'sm_90'\n\
                  ptxas info    : Function properties for _Z7densityPKfPf\n\
                  \x20   16 bytes stack frame, 8 bytes spill stores, 4 bytes spill loads\n\
                  ptxas info    : Used 40 registers, 2560 bytes smem, 400 bytes cmem[0]\n";
    let k = &parse(report)[0];
    assert_eq!(short_name(&k.name), "density");
    assert_eq!(
        (
            k.registers,
            k.shared_bytes,
            k.stack_bytes,
            k.spill_stores,
            k.spill_loads
        ),
        (40, 2560, 16, 8, 4)
    );
    // 40 registers: 1,280 a warp, 8 warps a block of 256, 6 blocks by registers.
    assert_eq!(k.resident_threads(256), 1536);
}

#[test]
fn no_kernel_spills_registers() {
    let mut files = Vec::new();
    ptx_files(Path::new(env!("OUT_DIR")), &mut files);
    files.sort();
    assert!(
        !files.is_empty(),
        "the cuda build wrote no PTX under {}",
        env!("OUT_DIR")
    );
    let ptxas = ptxas();
    let mut spilling = Vec::new();
    println!(
        "{:<14} {:<34} {:>5} {:>7} {:>6} {:>6} {:>10} {:>10}",
        "file", "kernel", "regs", "smem B", "stack", "spill", "SM thr@128", "SM thr@256"
    );
    for file in &files {
        let output = Command::new(&ptxas)
            .args(["-arch=sm_90", "-v", "-o", "/dev/null"])
            .arg(file)
            .output()
            .expect("ptxas runs");
        let report = String::from_utf8_lossy(&output.stderr);
        assert!(
            output.status.success(),
            "ptxas failed on {}:\n{report}",
            file.display()
        );
        let stem = file.file_stem().unwrap().to_string_lossy();
        let kernels = parse(&report);
        assert!(
            !kernels.is_empty(),
            "ptxas reported no kernel of {}",
            file.display()
        );
        for k in kernels {
            println!(
                "{:<14} {:<34} {:>5} {:>7} {:>6} {:>6} {:>10} {:>10}",
                stem,
                short_name(&k.name),
                k.registers,
                k.shared_bytes,
                k.stack_bytes,
                k.spill_stores + k.spill_loads,
                k.resident_threads(BLOCKS[0]),
                k.resident_threads(BLOCKS[1])
            );
            if k.spill_stores + k.spill_loads > 0 {
                spilling.push(format!(
                    "{stem}: {} ({} bytes spill stores, {} bytes spill loads)",
                    short_name(&k.name),
                    k.spill_stores,
                    k.spill_loads
                ));
            }
        }
    }
    assert!(
        spilling.is_empty(),
        "kernels spill registers:\n{}",
        spilling.join("\n")
    );
}
