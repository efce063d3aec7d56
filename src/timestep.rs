//! The length of a time step, chosen after each step from its extremes: the one rule that the
//! host ([`crate::sim::Simulation`]), the CPU backend and the kernels of device-resident steps
//! (`kernels-cuda/extremes.cu` and `shaders-wgsl/integrate.wgsl`, each `next_dt`) apply, and
//! the bound that tells how many steps surely stay short of a time.

pub use crate::gpu::DtRule;
use crate::params::SimParams;

impl DtRule {
    /// The rule of a run of `params` with the scene's `solver.cfl` and `solver.max_dt`.
    pub fn new(params: &SimParams, cfl: f32, max_dt: f32) -> Self {
        let h = params.h;
        Self {
            cfl_h: cfl * h,
            sound_speed: params.sound_speed,
            h,
            viscous: 0.125 * (0.5 * h) * (0.5 * h) / params.kinematic_viscosity,
            max_dt,
            pad: [0.0; 3],
        }
    }

    /// dt = min(cfl h / (c_0 + v_max), 0.25 sqrt(h / a_max), 0.125 h_s^2 / nu, max_dt)
    /// (Monaghan 1992 and Becker & Teschner 2007 conditions; the viscous one of Morris et al.
    /// 1997 with h_s = h / 2, the cubic spline's smoothing length, where there is a laminar
    /// viscosity nu). The kernels write the same operations in the same order; with IEEE
    /// division and square root (CUDA without fast-math) they give the same bits.
    pub fn next_dt(&self, max_speed: f32, max_acceleration: f32) -> f32 {
        let cfl = self.cfl_h / (self.sound_speed + max_speed);
        let force = 0.25 * (self.h / max_acceleration.max(1e-6)).sqrt();
        cfl.min(force).min(self.viscous).min(self.max_dt)
    }

    /// A bound that [`Self::next_dt`] never exceeds for a non-negative `max_speed`:
    /// min(cfl h / c_0, 0.125 h_s^2 / nu, max_dt). Rounded division is monotone, so
    /// cfl h / (c_0 + v) <= cfl h / c_0 holds in floats too. (A NaN speed escapes it, but a
    /// NaN state stops the run at that step.)
    pub fn upper_bound(&self) -> f32 {
        (self.cfl_h / self.sound_speed)
            .min(self.viscous)
            .min(self.max_dt)
    }
}

/// How many of the next (at most `max`) steps from `time` surely end before `bound`, when no
/// step is longer than `dt_upper`: the k-th step's end time, the f64 sum of its steps' lengths
/// onto `time` as [`crate::sim::Simulation::step`] adds them, is at most the same sum of
/// `dt_upper`s (rounded addition is monotone in both operands), which this adds up. 0 where
/// `dt_upper` is no positive finite length.
pub fn steps_below(time: f64, dt_upper: f32, bound: f64, max: u64) -> u64 {
    if !(dt_upper > 0.0 && dt_upper.is_finite()) {
        return 0;
    }
    let mut t = time;
    let mut n = 0;
    while n < max {
        t += dt_upper as f64;
        if t >= bound {
            break;
        }
        n += 1;
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule() -> DtRule {
        DtRule {
            cfl_h: 0.4 * 0.04,
            sound_speed: 20.0,
            h: 0.04,
            viscous: f32::INFINITY,
            max_dt: 1e-3,
            pad: [0.0; 3],
        }
    }

    #[test]
    fn no_step_is_longer_than_the_upper_bound() {
        let r = rule();
        for v in [0.0, 1e-3, 0.5, 3.0, 19.0, 1e4] {
            for a in [0.0, 1e-7, 9.81, 1e3, 1e9] {
                assert!(r.next_dt(v, a) <= r.upper_bound(), "v {v}, a {a}");
            }
        }
        assert_eq!(
            r.upper_bound(),
            r.next_dt(0.0, 0.0),
            "at rest the CFL term binds"
        );
    }

    #[test]
    fn steps_below_a_bound_end_before_it_and_the_next_would_reach_it() {
        let dt = 1e-3_f32;
        let n = steps_below(0.0, dt, 0.0105, 100);
        assert_eq!(n, 10);
        assert!((0..n).fold(0.0, |t, _| t + dt as f64) < 0.0105);
        assert_eq!(steps_below(0.0, dt, 0.0105, 4), 4, "at most max");
        assert_eq!(steps_below(0.0, dt, f64::INFINITY, 7), 7);
        assert_eq!(steps_below(0.0, dt, 0.0005, 7), 0);
        assert_eq!(steps_below(0.0, f32::NAN, 1.0, 7), 0);
    }
}
