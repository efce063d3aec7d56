//! Which of their two surface extractions the GPU backends run (paper §3.5,
//! [`crate::mesh::device`]): the dense path, field and marching cubes over every node of the
//! grid around the fluid (the measured default), or the sparse path over the bricks of nodes
//! that some splat reaches. Both give the same mesh but for the order of its vertices and
//! triangles (the sparse path's is brick by brick).

use anyhow::bail;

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
        let var = SURFACE_BRICKS_VAR;
        match std::env::var(var) {
            Ok(v) if !v.trim().is_empty() => Self::parse(var, &v),
            Ok(_) | Err(std::env::VarError::NotPresent) => Ok(SurfacePath::Dense),
            Err(std::env::VarError::NotUnicode(v)) => bail!("{var}={v:?} is neither 0 nor 1"),
        }
    }

    /// The path `value` of the variable `var` selects.
    fn parse(var: &str, value: &str) -> anyhow::Result<Self> {
        match value.trim() {
            "0" => Ok(SurfacePath::Dense),
            "1" => Ok(SurfacePath::Bricks),
            _ => bail!("{var}={value}: the surface path is 0 (dense, the default) or 1 (bricks)"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_variable_names_a_path_or_is_an_error_that_names_it() {
        assert_eq!(SurfacePath::parse("V", "0").unwrap(), SurfacePath::Dense);
        assert_eq!(SurfacePath::parse("V", " 1 ").unwrap(), SurfacePath::Bricks);
        for bad in ["2", "yes", "-1", "01x"] {
            let e = SurfacePath::parse("V", bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("V={bad}")), "{e}");
        }
    }
}
