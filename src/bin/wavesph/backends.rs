//! Which backend a command runs on: the one place a backend name becomes a backend value.
//! A new backend is one more arm in [`with_backend`].

use anyhow::bail;
use wavesph::backend::cpu::CpuBackend;
#[cfg(feature = "cuda")]
use wavesph::backend::cuda::{CudaBackend, NoCudaDevice};
#[cfg(feature = "wgpu")]
use wavesph::backend::wgpu::WgpuBackend;
use wavesph::backend::Backend;

/// A backend named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendChoice {
    /// The fastest backend this build has: cuda when a CUDA device is present, else cpu.
    Auto,
    /// rayon threads on the host.
    Cpu,
    /// wgpu (Vulkan, Metal, DX12).
    Wgpu,
    /// CUDA, with the `cuda` feature.
    Cuda,
}

impl BackendChoice {
    /// The backends that can be named, `auto` aside.
    pub const CONCRETE: [BackendChoice; 3] =
        [BackendChoice::Cpu, BackendChoice::Wgpu, BackendChoice::Cuda];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            BackendChoice::Auto => "auto",
            BackendChoice::Cpu => "cpu",
            BackendChoice::Wgpu => "wgpu",
            BackendChoice::Cuda => "cuda",
        }
    }
}

/// Work that runs on whichever backend was chosen, written once, generic over it.
pub trait OnBackend {
    /// What the work returns.
    type Output;
    /// Does the work on `backend`.
    fn run<B: Backend>(self, backend: B) -> anyhow::Result<Self::Output>;
}

/// The wgpu backend, or why it cannot start.
#[cfg(feature = "wgpu")]
pub fn wgpu_backend() -> anyhow::Result<WgpuBackend> {
    WgpuBackend::new()
        .map_err(|e| anyhow::anyhow!("the wgpu backend cannot start: {e:#}; use --backend cpu"))
}

/// Runs `job` on the chosen backend, or says why this build cannot.
pub fn with_backend<J: OnBackend>(choice: BackendChoice, job: J) -> anyhow::Result<J::Output> {
    match choice {
        #[cfg(feature = "cuda")]
        BackendChoice::Auto => match CudaBackend::new() {
            Ok(cuda) => job.run(cuda),
            Err(e) if e.is::<NoCudaDevice>() => job.run(CpuBackend),
            Err(e) => Err(e),
        },
        #[cfg(not(feature = "cuda"))]
        BackendChoice::Auto => job.run(CpuBackend),
        BackendChoice::Cpu => job.run(CpuBackend),
        #[cfg(feature = "wgpu")]
        BackendChoice::Wgpu => job.run(wgpu_backend()?),
        #[cfg(not(feature = "wgpu"))]
        BackendChoice::Wgpu => bail!("built without the wgpu feature; use --backend cpu"),
        #[cfg(feature = "cuda")]
        BackendChoice::Cuda => match CudaBackend::new() {
            Ok(cuda) => job.run(cuda),
            Err(e) => bail!("the cuda backend cannot start: {e:#}; use --backend cpu"),
        },
        #[cfg(not(feature = "cuda"))]
        BackendChoice::Cuda => bail!(
            "built without the cuda feature (rebuild with `--features cuda`); use --backend cpu"
        ),
    }
}
