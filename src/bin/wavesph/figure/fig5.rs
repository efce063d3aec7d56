//! Fig. 5 of the paper, the valley flood: its place in `wavesph figure`, filled by the branch
//! that draws it.

use super::opts::FigureOpts;
use super::NotBuilt;

/// Fig. 5: not built in this build.
pub fn fig5(_opts: &FigureOpts) -> anyhow::Result<()> {
    Err(NotBuilt("fig5").into())
}
