//! The `wavesph` command line: run a scene to frames and checkpoints, benchmark a backend,
//! check a scene, list what this build has, render frames to PNG, remake the paper's figures.
//! Every failure is reported as `error: ...` with its causes, and exit code 1.

mod backends;
mod bench;
mod check;
mod figure;
mod info;
mod paper_scenes;
mod progress;
mod provenance;
#[cfg(feature = "wgpu")]
mod render;
mod run;
mod spectrum;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// SPH with particle wavelet turbulence and vortex sub-particles (Fujisawa et al.).
#[derive(Parser)]
#[command(name = "wavesph", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene: frames to DIR/particles, statistics to DIR/stats.jsonl, checkpoints.
    Run(run::RunArgs),
    /// The backends this build has, their devices, the version and the features.
    Info,
    /// Median milliseconds per step and per stage of a scene on one backend; `--paper`: the
    /// paper's cases beside its timings.
    Bench(bench::BenchArgs),
    /// Parse and validate a scene and print what a run would set up.
    Check(check::CheckArgs),
    /// Wavelet energy from the particles against a background-grid reference (Fig. 1): PNG
    /// slices of both and how well they agree.
    Spectrum(spectrum::SpectrumArgs),
    /// PNG pictures of a run's frames or of a PLY file: the surface mesh, lit, and the
    /// particles coloured by their wavelet energy (wgpu, offscreen).
    #[cfg(feature = "wgpu")]
    Render(render::RenderArgs),
    /// The paper's figures (fig1, fig4, fig5) and the scaling of a step with the particles,
    /// each a PNG with its numbers beside it.
    Figure(figure::FigureArgs),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version go to stdout with success; bad arguments are errors like any
            // other, exit code 1.
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    // The main thread is the first of rayon's workers (RAYON_NUM_THREADS or one per core in
    // all), so that the CPU backend's parallel loops start on it, rather than each being
    // handed to a pool thread while the main thread sleeps until it is done.
    if let Err(e) = rayon::ThreadPoolBuilder::new()
        .use_current_thread()
        .build_global()
    {
        eprintln!("error: cannot start the worker threads: {e}");
        return ExitCode::FAILURE;
    }
    let mut out = std::io::stdout().lock();
    let result = match cli.command {
        Command::Run(args) => run::run(args, &mut out),
        Command::Info => info::info(&mut out),
        Command::Bench(args) => bench::bench(args, &mut out),
        Command::Check(args) => check::check(args, &mut out),
        Command::Spectrum(args) => spectrum::spectrum(args, &mut out),
        #[cfg(feature = "wgpu")]
        Command::Render(args) => render::render(args, &mut out),
        Command::Figure(args) => figure::figure(args, &mut out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}
