//! Fig. 4 of the paper, the moving ball: its place in `wavesph figure`, filled by the branch
//! that draws it.

use super::opts::FigureOpts;
use super::NotBuilt;

/// Fig. 4: not built in this build.
pub fn fig4(_opts: &FigureOpts) -> anyhow::Result<()> {
    Err(NotBuilt("fig4").into())
}
