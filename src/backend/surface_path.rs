//! Which of their two surface extractions the GPU backends run (paper §3.5,
//! [`crate::mesh::device`]): the dense path, field and marching cubes over every node of the
//! grid around the fluid (the measured default), or the sparse path over the bricks of nodes
//! that some splat reaches. Both give the same mesh but for the order of its vertices and
//! triangles (the sparse path's is brick by brick).

/// The environment variable that selects the sparse path on both GPU backends: `1` the
/// bricks, `0` (or unset, or empty) the dense path.
pub const SURFACE_BRICKS_VAR: &str = "WAVESPH_SURFACE_BRICKS";

/// How a GPU backend extracts the liquid surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SurfacePath {
    /// Field, classification and scans over every node of the grid, in the host's order.
    #[default]
    Dense,
    /// Over the nodes of the marked bricks only ([`crate::mesh::device`]), in brick order.
    Bricks,
}

impl SurfacePath {
    /// The path [`SURFACE_BRICKS_VAR`] selects, [`SurfacePath::Dense`] where it is unset or
    /// empty; an error that names the variable where it is anything but 0 or 1.
    pub fn from_env() -> anyhow::Result<Self> {
        Ok(match super::switches::flag_from_env(SURFACE_BRICKS_VAR)? {
            true => SurfacePath::Bricks,
            false => SurfacePath::Dense,
        })
    }
}
