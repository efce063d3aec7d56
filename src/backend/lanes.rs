//! Threads per particle in the GPU backends' neighbour sums: the density, continuity density,
//! wall pressure, force, wavelet energy and turbulence force kernels may run `L` threads per
//! particle ("lanes"), each walking every L-th neighbour of the particle's 27 cells, the group
//! then adding its partial sums (CUDA: warp shuffles, `kernels-cuda/common.cuh` `LaneGroup`;
//! WGSL: workgroup memory, `shaders-wgsl/common.wgsl` `lane_sum`). At 40,000 particles one
//! thread each fills a sixth of an H100 or H200, and the sums wait on memory; more lanes per
//! particle keep more loads in flight. One lane is one thread per particle, the sums in grid
//! order. Summing in another order changes the results by float rounding only.
//!
//! A variable may also say `auto` ([`LaneChoice::Auto`]): the lanes are then chosen from the
//! particle count ([`Lanes::for_particles`]), many while the particles leave most of the card's
//! thread slots empty and one once they fill them several times over.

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

    /// The lanes for a neighbour sum over `particles` items on a device that keeps
    /// `resident_threads` threads of the heaviest sum (the forces) in flight at once: the
    /// most lanes, up to [`AUTO_MAX`], whose threads still fit in two such waves, and one lane
    /// where even one thread per particle does not. Two waves, since the lane walks are bound
    /// by the latency of their loads, not by the slots: on the H200 the valley's 40,000
    /// particles ran fastest at 4 and 8 lanes (a half and over two such waves) and the dam
    /// break's million at one (paper-scenes/README.md, "lanes measured").
    pub fn for_particles(particles: usize, resident_threads: usize) -> Self {
        let room = 2 * resident_threads;
        let mut lanes = 1;
        while lanes < AUTO_MAX && particles * (2 * lanes as usize) <= room {
            lanes *= 2;
        }
        Lanes(lanes)
    }

    /// The threads per particle.
    pub fn get(self) -> u32 {
        self.0
    }
}

/// The most lanes [`Lanes::for_particles`] chooses: eight was the fastest count measured on
/// the small scenes; more shorten each lane's walk below a few neighbours per cell.
pub const AUTO_MAX: u32 = 8;

/// What a backend's lane variable asks for: a fixed count, or one chosen for each neighbour
/// sum from its particle count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LaneChoice {
    /// The same lanes for every scene.
    Fixed(Lanes),
    /// [`Lanes::for_particles`] of each sum's particles.
    Auto,
}

impl LaneChoice {
    /// The choice the environment variable `var` names: a lane count or `auto`,
    /// [`Lanes::ONE`] where it is unset or empty; an error that names the variable where it
    /// is anything else.
    pub fn from_env(var: &str) -> anyhow::Result<Self> {
        match super::switches::env_value(var, "a lane count")? {
            Some(v) => Self::parse(var, &v),
            None => Ok(LaneChoice::Fixed(Lanes::ONE)),
        }
    }

    /// The choice `value` of the variable `var`.
    fn parse(var: &str, value: &str) -> anyhow::Result<Self> {
        let value = value.trim();
        if value.eq_ignore_ascii_case("auto") {
            return Ok(LaneChoice::Auto);
        }
        match value.parse::<u32>() {
            Ok(n) => Lanes::new(n)
                .map(LaneChoice::Fixed)
                .map_err(|e| anyhow::anyhow!("{var}={value}: {e}")),
            Err(_) => bail!("{var}={value} is not a lane count, one of {LANE_COUNTS:?}, or auto"),
        }
    }

    /// The lanes of a sum over `particles` on a device of `resident_threads` threads in flight.
    pub fn lanes(self, particles: usize, resident_threads: usize) -> Lanes {
        match self {
            LaneChoice::Fixed(lanes) => lanes,
            LaneChoice::Auto => Lanes::for_particles(particles, resident_threads),
        }
    }

    /// In words, for a backend's device line: "" for one lane.
    pub fn describe(self) -> String {
        match self {
            LaneChoice::Fixed(Lanes::ONE) => String::new(),
            LaneChoice::Fixed(lanes) => format!(", {} lanes per particle", lanes.get()),
            LaneChoice::Auto => ", lanes per particle chosen by particle count".to_string(),
        }
    }
}

impl From<Lanes> for LaneChoice {
    fn from(lanes: Lanes) -> Self {
        LaneChoice::Fixed(lanes)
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
    fn a_variable_names_a_lane_count_or_auto_or_is_an_error_that_names_it() {
        assert_eq!(
            LaneChoice::parse("V", "4").unwrap(),
            LaneChoice::Fixed(Lanes(4))
        );
        assert_eq!(
            LaneChoice::parse("V", " 8 ").unwrap(),
            LaneChoice::Fixed(Lanes(8))
        );
        assert_eq!(LaneChoice::parse("V", "auto").unwrap(), LaneChoice::Auto);
        assert_eq!(LaneChoice::parse("V", " AUTO").unwrap(), LaneChoice::Auto);
        for bad in ["3", "0", "64", "four", "-1", "autox"] {
            let e = LaneChoice::parse("V", bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("V={}", bad.trim())), "{e}");
        }
    }

    /// On a card of 132 multiprocessors keeping 1,024 threads of the forces each (an H100 or
    /// H200): many lanes for the small scenes, where one thread per particle leaves most slots
    /// empty, one lane for the million-particle ones, and never more than two waves of threads.
    #[test]
    fn auto_lanes_fill_about_two_waves_of_the_card() {
        let resident = 132 * 1024;
        let lanes = |n| Lanes::for_particles(n, resident).get();
        assert_eq!(lanes(24_368), 8, "the moving ball");
        assert_eq!(lanes(40_000), 4, "the valley");
        assert_eq!(lanes(1_000_000), 1, "the 1M dam break");
        assert_eq!(lanes(195_232), 1, "the 184k moving ball");
        assert_eq!(lanes(0), AUTO_MAX);
        for n in [
            1, 1_000, 33_792, 33_793, 67_584, 67_585, 135_168, 135_169, 10_000_000,
        ] {
            let l = lanes(n);
            assert!(LANE_COUNTS.contains(&l) && l <= AUTO_MAX, "{n}: {l}");
            assert!(
                l == 1 || n * l as usize <= 2 * resident,
                "{n}: {l} lanes overfill"
            );
            assert!(
                l == AUTO_MAX || n * 2 * l as usize > 2 * resident,
                "{n}: {l} lanes, twice as many would still fit"
            );
        }
        assert_eq!(
            LaneChoice::Fixed(Lanes(2)).lanes(1_000_000, resident),
            Lanes(2)
        );
    }
}
