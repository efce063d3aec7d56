//! Threads per particle in the GPU backends' neighbour sums: the density, continuity density,
//! wall pressure, force, wavelet energy and turbulence force kernels may run `L` threads per
//! particle ("lanes"), each walking every L-th neighbour of the particle's 27 cells, the group
//! then adding its partial sums (CUDA: warp shuffles, `kernels-cuda/common.cuh` `LaneGroup`;
//! WGSL: workgroup memory, `shaders-wgsl/common.wgsl` `lane_sum`). At 40,000 particles one
//! thread each fills a sixth of an H100 or H200, and the sums wait on memory; more lanes per
//! particle keep more loads in flight. One lane is one thread per particle, the sums in grid
//! order. Summing in another order changes the results by float rounding only.

use anyhow::bail;

/// The lane counts a backend takes: powers of two up to a warp of 32 threads, so that a
/// particle's lanes are an aligned run of one warp (and of one 64-thread WGSL workgroup).
pub const LANE_COUNTS: [u32; 6] = [1, 2, 4, 8, 16, 32];

/// The threads per particle of the neighbour sums, one of [`LANE_COUNTS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lanes(u32);

impl Lanes {
    /// One thread per particle: the default.
    pub const ONE: Lanes = Lanes(1);

    /// `lanes` threads per particle; an error unless it is one of [`LANE_COUNTS`].
    pub fn new(lanes: u32) -> anyhow::Result<Self> {
        if !LANE_COUNTS.contains(&lanes) {
            bail!("{lanes} lanes per particle: the lane count is one of {LANE_COUNTS:?}");
        }
        Ok(Lanes(lanes))
    }

    /// The lane count the environment variable `var` names, [`Lanes::ONE`] where it is unset
    /// or empty; an error that names the variable where it is anything but a lane count.
    pub fn from_env(var: &str) -> anyhow::Result<Self> {
        match std::env::var(var) {
            Ok(v) if !v.trim().is_empty() => Self::parse(var, &v),
            Ok(_) | Err(std::env::VarError::NotPresent) => Ok(Lanes::ONE),
            Err(std::env::VarError::NotUnicode(v)) => bail!("{var}={v:?} is not a lane count"),
        }
    }

    /// The lane count `value` of the variable `var`.
    fn parse(var: &str, value: &str) -> anyhow::Result<Self> {
        match value.trim().parse::<u32>() {
            Ok(n) => Self::new(n).map_err(|e| anyhow::anyhow!("{var}={value}: {e}")),
            Err(_) => bail!("{var}={value} is not a lane count, one of {LANE_COUNTS:?}"),
        }
    }

    /// The threads per particle.
    pub fn get(self) -> u32 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_counts_are_powers_of_two_up_to_a_warp() {
        for n in 0..=64 {
            assert_eq!(
                Lanes::new(n).is_ok(),
                n.is_power_of_two() && n <= 32,
                "{n} lanes"
            );
        }
    }

    #[test]
    fn a_variable_names_a_lane_count_or_is_an_error_that_names_it() {
        assert_eq!(Lanes::parse("V", "4").unwrap(), Lanes(4));
        assert_eq!(Lanes::parse("V", " 8 ").unwrap(), Lanes(8));
        for bad in ["3", "0", "64", "four", "-1"] {
            let e = Lanes::parse("V", bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("V={bad}")), "{e}");
        }
    }
}
