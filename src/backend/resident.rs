//! Device-resident steps: batches of steps that a GPU backend runs without reading anything
//! back in between, the device choosing each step's length itself ([`crate::timestep`]) and
//! recording each step's extremes, which the host reads once per batch and replays in order
//! ([`crate::sim::Simulation::advance`]). [`READBACK_VAR`] sets the batch length.
//!
//! Between two read-backs the host does not learn which fluid particles the sorts removed
//! (they left the domain): on the GPU backends they stay at the end of the arrays as inert
//! "ghosts" until [`super::Backend::end_batch`] commits the count. Every sort puts them past
//! the last cell again, so no neighbour sum meets them; the leapfrog update leaves the
//! particles past the count the last sort kept where they are (so that none drifts back into
//! the domain); the extremes reduce only the kept ones; the other kernels compute values of
//! the ghosts' own that no kept particle reads. The kept particles' steps are thus those of
//! the per-step path.

use super::Extremes;
use crate::gpu::DeviceStep;
use anyhow::bail;

/// The environment variable of the steps per read-back: 1 (the default), one step at a
/// time as before; K >= 2, batches of up to K device-resident steps where the scene allows.
pub const READBACK_VAR: &str = "WAVESPH_STEPS_PER_READBACK";

/// The steps per read-back that [`READBACK_VAR`] names, 1 where it is unset or empty; an
/// error that names the variable where it is anything but a positive count.
pub fn steps_per_readback_from_env() -> anyhow::Result<u64> {
    match super::switches::env_value(READBACK_VAR, "a count of steps")? {
        Some(v) => parse_steps_per_readback(READBACK_VAR, &v),
        None => Ok(1),
    }
}

/// The steps per read-back `value` of the variable `var`.
fn parse_steps_per_readback(var: &str, value: &str) -> anyhow::Result<u64> {
    match value.trim().parse::<u64>() {
        Ok(0) => bail!("{var}={value}: the steps per read-back are at least 1 (1: one step at a time)"),
        Ok(k) => Ok(k),
        Err(_) => bail!("{var}={value} is not a count of steps (1: one step at a time, K >= 2: batches of up to K steps)"),
    }
}

/// The length of the step a stage integrates over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepDt {
    /// Given by the host.
    Host(f32),
    /// The one the device chose at the end of the step before
    /// ([`super::Backend::reduce_on_device`], or [`super::Backend::begin_batch`] for a batch's
    /// first step).
    Device,
}

/// The two halves of a leapfrog step (kick-drift-kick) of length dt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LeapfrogHalf {
    /// v += a dt / 2, then x += (v + d) dt.
    KickDrift,
    /// v += a dt / 2.
    Kick,
}

impl LeapfrogHalf {
    /// The kick's and the drift's times of this half of a step of length `dt`: 0.5 dt and dt
    /// or 0, products that are exact, so that a device computing them from its dt gets the
    /// host's bits.
    pub fn times(self, dt: f32) -> (f32, f32) {
        let drift = match self {
            LeapfrogHalf::KickDrift => dt,
            LeapfrogHalf::Kick => 0.0,
        };
        (0.5 * dt, drift)
    }
}

/// What the device recorded of one step of a batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord {
    /// The step's length (s).
    pub dt: f32,
    /// Its extremes; `removed` counts the particles its sort removed.
    pub extremes: Extremes,
    /// The next step's length, chosen from them (s).
    pub next_dt: f32,
    /// The position of the particle `extremes.first_non_finite`, when there is one.
    pub non_finite_position: [f32; 3],
    /// The position of the particle `extremes.fastest`.
    pub fastest_position: [f32; 3],
}

/// "No particle" in a [`DeviceStep`]'s index slots.
pub const NO_PARTICLE: u32 = u32::MAX;

/// The records of a batch's `steps` as a GPU backend's record kernel wrote them, in step
/// order; `kept` is the fluid count before the first step, from which each step's removals
/// follow (the count its sort kept below the step before's).
pub fn device_records(steps: &[DeviceStep], mut kept: u32) -> Vec<StepRecord> {
    steps
        .iter()
        .map(|d| {
            let removed = kept.saturating_sub(d.kept);
            kept = d.kept;
            let xyz = |v: [f32; 4]| [v[0], v[1], v[2]];
            StepRecord {
                dt: d.dt,
                extremes: Extremes {
                    max_speed: d.max_speed,
                    max_acceleration: d.max_acceleration,
                    first_non_finite: (d.first_non_finite != NO_PARTICLE)
                        .then_some(d.first_non_finite),
                    fastest: if d.fastest == NO_PARTICLE {
                        0
                    } else {
                        d.fastest
                    },
                    removed,
                },
                next_dt: d.next_dt,
                non_finite_position: xyz(d.non_finite_position),
                fastest_position: xyz(d.fastest_position),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_variable_names_a_positive_count_or_is_an_error_that_names_it() {
        assert_eq!(parse_steps_per_readback("V", "16").unwrap(), 16);
        assert_eq!(parse_steps_per_readback("V", " 1 ").unwrap(), 1);
        for bad in ["0", "-2", "eight", "1.5"] {
            let e = parse_steps_per_readback("V", bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("V={bad}")), "{e}");
        }
    }

    #[test]
    fn device_records_count_each_steps_removals_from_the_kept_counts() {
        let step = |kept, first_non_finite, fastest| DeviceStep {
            dt: 1e-4,
            max_speed: 0.5,
            max_acceleration: 9.81,
            first_non_finite,
            fastest,
            kept,
            next_dt: 2e-4,
            pad: 0,
            non_finite_position: [1.0, 2.0, 3.0, 0.0],
            fastest_position: [4.0, 5.0, 6.0, 0.0],
        };
        let steps = [
            step(100, NO_PARTICLE, 7),
            step(97, NO_PARTICLE, 3),
            step(97, 12, NO_PARTICLE),
        ];
        let r = device_records(&steps, 100);
        let removed: Vec<u32> = r.iter().map(|r| r.extremes.removed).collect();
        assert_eq!(removed, [0, 3, 0]);
        assert_eq!(r[0].extremes.first_non_finite, None);
        assert_eq!(r[2].extremes.first_non_finite, Some(12));
        assert_eq!(r[2].non_finite_position, [1.0, 2.0, 3.0]);
        assert_eq!((r[1].extremes.fastest, r[2].extremes.fastest), (3, 0));
        assert_eq!(r[0].fastest_position, [4.0, 5.0, 6.0]);
        assert_eq!((r[0].dt, r[0].next_dt), (1e-4, 2e-4));
    }

    #[test]
    fn the_halves_of_a_step_kick_by_half_and_drift_by_all_or_nothing() {
        let dt = 3.7e-4_f32;
        assert_eq!(LeapfrogHalf::KickDrift.times(dt), (0.5 * dt, dt));
        assert_eq!(LeapfrogHalf::Kick.times(dt), (0.5 * dt, 0.0));
    }
}
