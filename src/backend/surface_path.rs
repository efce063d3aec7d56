//! Which of their surface extractions the GPU backends run (paper §3.5,
//! [`crate::mesh::device`]): the dense path, field and marching cubes over every node of the
//! grid around the fluid (the measured default), or the sparse path over the bricks of nodes
//! that some splat reaches, whose field each node gathers on its own or a brick's nodes gather
//! together. All give the same mesh but for the order of its vertices and triangles (the
//! sparse path's is brick by brick).

use anyhow::bail;

/// The environment variable that selects the surface path on both GPU backends: `1` the
/// bricks, `tiled` the bricks with the field gathered per brick, `0` (or unset, or empty) the
/// dense path.
pub const SURFACE_BRICKS_VAR: &str = "WAVESPH_SURFACE_BRICKS";

/// How a GPU backend extracts the liquid surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SurfacePath {
    /// Field, classification and scans over every node of the grid, in the host's order.
    #[default]
    Dense,
    /// Over the nodes of the marked bricks only ([`crate::mesh::device`]), in brick order, each
    /// node gathering its field over the neighbour grid's cells as the dense path does.
    Bricks,
    /// As [`SurfacePath::Bricks`], the field's gather shared by a brick's nodes: the workgroup
    /// walks the cells around the brick once and keeps the splats that touch the brick in
    /// workgroup memory, over which each node sums (the same terms in the same order).
    TiledBricks,
}

impl SurfacePath {
    /// The path [`SURFACE_BRICKS_VAR`] selects, [`SurfacePath::Dense`] where it is unset or
    /// empty; an error that names the variable where it is anything but 0, 1 or tiled.
    pub fn from_env() -> anyhow::Result<Self> {
        match super::switches::env_value(SURFACE_BRICKS_VAR, "0, 1 or tiled")? {
            Some(v) => Self::parse(&v),
            None => Ok(SurfacePath::Dense),
        }
    }

    fn parse(value: &str) -> anyhow::Result<Self> {
        Ok(match value.trim() {
            "" | "0" => SurfacePath::Dense,
            "1" => SurfacePath::Bricks,
            "tiled" => SurfacePath::TiledBricks,
            other => bail!("{SURFACE_BRICKS_VAR}={other} is not 0, 1 or tiled"),
        })
    }

    /// Whether the path runs over the marked bricks only (its memory follows them).
    pub fn is_sparse(self) -> bool {
        self != SurfacePath::Dense
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_variable_takes_0_1_or_tiled_and_names_itself_otherwise() {
        assert_eq!(SurfacePath::parse("0").unwrap(), SurfacePath::Dense);
        assert_eq!(SurfacePath::parse("").unwrap(), SurfacePath::Dense);
        assert_eq!(SurfacePath::parse(" 1 ").unwrap(), SurfacePath::Bricks);
        assert_eq!(
            SurfacePath::parse("tiled").unwrap(),
            SurfacePath::TiledBricks
        );
        for bad in ["2", "yes", "Tiled", "tiles"] {
            let e = SurfacePath::parse(bad).unwrap_err().to_string();
            assert_eq!(
                e,
                format!("{SURFACE_BRICKS_VAR}={bad} is not 0, 1 or tiled")
            );
        }
        assert!(!SurfacePath::Dense.is_sparse());
        assert!(SurfacePath::Bricks.is_sparse() && SurfacePath::TiledBricks.is_sparse());
    }
}
