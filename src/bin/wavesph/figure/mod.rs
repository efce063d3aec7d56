//! `wavesph figure`: the paper's figures remade by one command each, every picture with the
//! numbers it shows written beside it (CSV or JSON), the scenes run with a progress bar on
//! the fastest backend present unless `--backend` says otherwise. `--quick` makes the same
//! figures at a tiny size (a check that they are made, for CI).
//!
//! - [`fig1`]: the wavelet energy from the grid and from the particles (paper Fig. 1);
//! - [`fig4`]: the moving ball with and without sub-particles (paper Fig. 4);
//! - [`fig5`]: the valley flood (paper Fig. 5);
//! - [`scaling`]: milliseconds per step against the number of particles, for every backend.

mod fig1;
#[cfg(feature = "wgpu")]
pub mod fig4;
#[cfg(feature = "wgpu")]
pub mod fig5;
pub mod opts;
mod plot;
mod scaling;
#[cfg(feature = "wgpu")]
mod shots;

/// Without the wgpu feature nothing renders the panels of Fig. 4 and 5.
#[cfg(not(feature = "wgpu"))]
mod fig4 {
    pub fn fig4(_: &super::FigureOpts) -> anyhow::Result<()> {
        Err(super::NotBuilt("fig4 (its panels render with the wgpu feature)").into())
    }
}
#[cfg(not(feature = "wgpu"))]
mod fig5 {
    pub fn fig5(_: &super::FigureOpts) -> anyhow::Result<()> {
        Err(super::NotBuilt("fig5 (its panels render with the wgpu feature)").into())
    }
}

use crate::backends::BackendChoice;
use anyhow::Context;
use opts::FigureOpts;
use std::io::Write;
use std::path::PathBuf;

/// A figure this build does not draw.
#[derive(Debug, thiserror::Error)]
#[error("{0} is not built in this build")]
pub struct NotBuilt(pub &'static str);

/// Which figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Which {
    /// Paper Fig. 1: the wavelet energy from a background grid and from the particles.
    Fig1,
    /// Paper Fig. 4: the moving ball.
    Fig4,
    /// Paper Fig. 5: the valley flood.
    Fig5,
    /// Milliseconds per step against particles, for every backend this build has.
    Scaling,
    /// All of them.
    All,
}

/// Arguments of `wavesph figure`.
#[derive(clap::Args)]
pub struct FigureArgs {
    /// The figure to make.
    #[arg(value_enum)]
    which: Which,
    /// The folder the pictures and their numbers go to (created if needed).
    #[arg(long)]
    out: PathBuf,
    /// The backend that runs the scenes (default: auto, the fastest present); `scaling` times
    /// every backend present unless one is named.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// The same figures at a tiny size, in seconds.
    #[arg(long)]
    quick: bool,
}

type Figure = fn(&FigureOpts) -> anyhow::Result<()>;

const FIGURES: [(Which, &str, Figure); 4] = [
    (Which::Fig1, "fig1", fig1::fig1),
    (Which::Fig4, "fig4", fig4::fig4),
    (Which::Fig5, "fig5", fig5::fig5),
    (Which::Scaling, "scaling", scaling::scaling),
];

/// Makes the figure, or all of them: `all` passes over a figure this build does not draw,
/// saying so.
pub fn figure(args: FigureArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let opts = FigureOpts {
        out: args.out,
        backend: args.backend,
        quick: args.quick,
    };
    for (which, name, make) in FIGURES {
        if args.which != which && args.which != Which::All {
            continue;
        }
        match make(&opts) {
            Err(e) if args.which == Which::All && e.is::<NotBuilt>() => {
                writeln!(out, "{name}: skipped, {e}")?;
            }
            result => result.with_context(|| format!("figure {name}"))?,
        }
    }
    Ok(())
}
