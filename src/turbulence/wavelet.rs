//! Particle wavelet analysis (Fujisawa et al. §3.2): the wavelet transform of the velocity at
//! each particle as a weighted sum over its neighbours (Eq. 6, the particle form of the
//! continuous transform of Eq. 5) and the energy e_i = 1/2 |u_hat_i|^2 of Eq. 4.
//!
//! What is summed, and why it differs in two places from Eq. 6 as printed:
//!
//! ```text
//! u_hat_i = 1 / (sqrt(s / h) Psi_sum) sum_j (u_j - u_i) psi(|x_i - x_j| / s),
//! Psi_sum = sum_j |psi(|x_i - x_j| / s)|,    over the fluid neighbours j with |x_i - x_j| < h
//! psi(q)  = (3 - q^2) exp(-q^2 / 2)           (the 3D Mexican hat)
//! ```
//!
//! - The mother wavelet is the 3D Mexican hat, psi = -laplacian of the Gaussian exp(-q^2/2)
//!   (the paper, §4), with no normalising constant: psi(0) = 3, zero at q = sqrt(3), negative
//!   beyond. Any constant factor of psi cancels between the sum and Psi_sum in Eq. 6, so the
//!   L2 normalisation (a factor (4 / (15 pi^(3/2)))^(1/2) at s = 1) would change nothing; the
//!   plain form is the one the GPU kernels write without constants.
//! - Psi_sum is the sum of |psi|, not of psi. The paper divides by Psi_sum so that the
//!   transform does not depend on how many neighbours a particle has (fewer near a free
//!   surface). But a wavelet has zero mean: over a full neighbourhood sum_j psi tends to zero,
//!   and dividing by it would blow up wherever it crosses zero. sum_j |psi| keeps the paper's
//!   intent (the total weight of the neighbours present, smaller where the neighbourhood is cut
//!   by a surface) and is never below psi(0) = 3, since the particle itself is one of its
//!   neighbours: an isolated particle has u_hat = 0, not 0 / 0.
//! - The sum runs over velocity differences u_j - u_i, not u_j. On the particles the wavelet
//!   is sampled coarsely (at the default s = h / 3 and h = 2 spacings, one spacing is 1.5 s)
//!   and cut at the neighbour radius h = 3 s, so sum_j psi is far from the zero of the
//!   continuous integral (on a lattice it is about 0.2 sum_j |psi|; cutting the continuous
//!   integral at 3 s alone leaves 0.15 of the integral of |psi|). With u_j, a fluid in uniform
//!   motion would carry wavelet energy in proportion to its speed. Differences make the
//!   transform exactly blind to a uniform velocity (Galilean invariant), as the continuous
//!   transform is; where sum_j psi = 0 they are Eq. 6 itself, since
//!   sum_j (u_j - u_i) psi_j = sum_j u_j psi_j - u_i sum_j psi_j. This is the usual SPH
//!   correction that makes a discrete sum exact for constant fields.
//! - 1 / sqrt(s) takes s in units of h, the particles' unit of length (as Kim et al. 2008 take
//!   it in grid cells), so that u_hat is a velocity and e_i a specific kinetic energy (m^2/s^2).
//!
//! The scale s must keep the wavelet within the neighbour radius h, which the grid reaches:
//! s <= h / 3, where |psi| has fallen to 6 exp(-4.5) = 0.067, 2% of psi(0). At scale s the
//! Mexican hat responds most to wavelength [`peak_wavelength`] = sqrt(2) pi s = 4.44 s (about
//! three spacings at the default), the smallest eddies the particles carry.

use glam::Vec3A;

/// The largest wavelet scale s, in units of the kernel support h: the wavelet is cut at h =
/// 3 s, where |psi| is 2% of its peak.
pub const MAX_SCALE: f32 = 1.0 / 3.0;

/// The 3D Mexican hat psi(q) = (3 - q^2) exp(-q^2 / 2) at q^2 = |x|^2 / s^2: minus the
/// Laplacian of the Gaussian exp(-q^2 / 2), zero-mean over space.
#[inline]
pub fn mexican_hat(q2: f32) -> f32 {
    (3.0 - q2) * (-0.5 * q2).exp()
}

/// The wavelength the Mexican hat at scale `s` responds to most: its 3D Fourier transform is
/// proportional to (k s)^2 exp(-(k s)^2 / 2), largest at k = sqrt(2) / s.
pub fn peak_wavelength(s: f32) -> f32 {
    std::f32::consts::SQRT_2 * std::f32::consts::PI * s
}

/// The running sums of Eq. 6 for one particle: sum_j (u_j - u_i) psi_j and Psi_sum =
/// sum_j |psi_j|. The GPU kernels keep the same two accumulators.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WaveletSum {
    /// sum_j (u_j - u_i) psi(r_ij / s) (m/s).
    pub weighted: Vec3A,
    /// Psi_sum = sum_j |psi(r_ij / s)|.
    pub total: f32,
}

impl WaveletSum {
    /// Adds neighbour j at distance `r`, with velocity difference `du` = u_j - u_i;
    /// `inv_scale` = 1 / s.
    #[inline]
    pub fn add(&mut self, du: Vec3A, r: f32, inv_scale: f32) {
        let q = r * inv_scale;
        let psi = mexican_hat(q * q);
        self.weighted += du * psi;
        self.total += psi.abs();
    }

    /// u_hat_i of Eq. 6; `norm` = 1 / sqrt(s / h). Zero when nothing was added.
    #[inline]
    pub fn transform(&self, norm: f32) -> Vec3A {
        if self.total > 0.0 {
            self.weighted * (norm / self.total)
        } else {
            Vec3A::ZERO
        }
    }

    /// e_i = 1/2 |u_hat_i|^2 (Eq. 4) (m^2/s^2); `norm` = 1 / sqrt(s / h).
    #[inline]
    pub fn energy(&self, norm: f32) -> f32 {
        0.5 * self.transform(norm).length_squared()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The radial integral 4 pi int_0^R f(r) r^2 dr by the midpoint rule.
    fn radial(f: impl Fn(f64) -> f64, reach: f64) -> f64 {
        let n = 20_000;
        let dr = reach / n as f64;
        (0..n)
            .map(|k| {
                let r = (k as f64 + 0.5) * dr;
                f(r) * r * r
            })
            .sum::<f64>()
            * dr
            * 4.0
            * std::f64::consts::PI
    }

    fn psi(r: f64) -> f64 {
        mexican_hat((r * r) as f32) as f64
    }

    /// The Mexican hat: 3 at the centre, zero at sqrt(3), zero mean over space (the
    /// admissibility of a wavelet), and cutting it at 3 s keeps all but 2% of its peak and
    /// 13% of its absolute mass, but leaves a mean of 0.15 of that mass.
    #[test]
    fn mexican_hat_has_zero_mean_and_its_cut_at_three_scales_does_not() {
        assert_eq!(mexican_hat(0.0), 3.0);
        assert!(mexican_hat(3.0).abs() < 1e-7);
        assert!(mexican_hat(9.0).abs() / 3.0 < 0.023);
        let full_abs = radial(|r| psi(r).abs(), 12.0);
        let full = radial(psi, 12.0);
        assert!(full.abs() < 1e-5 * full_abs, "mean {full} of {full_abs}");
        let cut = radial(psi, 3.0) / radial(|r| psi(r).abs(), 3.0);
        assert!((0.14..0.16).contains(&cut), "cut mean / cut mass = {cut}");
        let kept = radial(|r| psi(r).abs(), 3.0) / full_abs;
        assert!((0.85..0.9).contains(&kept), "kept {kept}");
    }

    /// [`peak_wavelength`]: the radial Fourier transform 4 pi int psi(r) sin(k r) / (k r) r^2
    /// dr of the Mexican hat (s = 1) peaks at k = sqrt(2), wavelength sqrt(2) pi.
    #[test]
    fn mexican_hat_responds_most_at_its_peak_wavelength() {
        let response = |k: f64| radial(|r| psi(r) * (k * r).sin() / (k * r), 12.0);
        let best = (1..400)
            .map(|i| i as f64 * 0.01)
            .max_by(|a, b| response(*a).total_cmp(&response(*b)))
            .unwrap();
        assert!((best - 2f64.sqrt()).abs() < 0.011, "peak at k = {best}");
        let lambda = std::f64::consts::TAU / best;
        assert!((lambda / peak_wavelength(1.0) as f64 - 1.0).abs() < 0.01);
    }

    /// Neighbours of a particle on a cubic lattice of spacing `dp`, within `h`, itself
    /// included, as offsets x_i - x_j.
    fn lattice_neighbours(dp: f32, h: f32) -> Vec<Vec3A> {
        let reach = (h / dp).ceil() as i32;
        let mut out = Vec::new();
        for i in -reach..=reach {
            for j in -reach..=reach {
                for k in -reach..=reach {
                    let d = Vec3A::new(i as f32, j as f32, k as f32) * dp;
                    if d.length() < h {
                        out.push(d);
                    }
                }
            }
        }
        out
    }

    /// Why the sum runs over velocity differences: on the particle lattice (h = 2 spacings,
    /// s = h / 3) sum_j psi is about a fifth of sum_j |psi|, so Eq. 6 over u_j would give a
    /// fluid in uniform motion energy in proportion to its speed; over u_j - u_i a uniform
    /// velocity added to any field changes its energy only by rounding, and a uniform field
    /// has none.
    #[test]
    fn a_uniform_velocity_carries_no_wavelet_energy() {
        let (dp, h) = (0.02, 0.04);
        let s = h * MAX_SCALE;
        let offsets = lattice_neighbours(dp, h);
        let signed: f32 = offsets
            .iter()
            .map(|d| mexican_hat(d.length_squared() / (s * s)))
            .sum();
        let mut sum = WaveletSum::default();
        for d in &offsets {
            sum.add(Vec3A::ZERO, d.length(), 1.0 / s);
        }
        let leak = signed / sum.total;
        assert!((0.1..0.3).contains(&leak), "sum psi / sum |psi| = {leak}");

        let field = |x: Vec3A| Vec3A::new((40.0 * x.y).sin(), (30.0 * x.z).cos(), x.x * x.y);
        let energy = |shift: Vec3A| {
            let mut sum = WaveletSum::default();
            let u_i = field(Vec3A::ZERO) + shift;
            for d in &offsets {
                sum.add(field(-*d) + shift - u_i, d.length(), 1.0 / s);
            }
            sum.energy(1.0 / MAX_SCALE.sqrt())
        };
        let still = energy(Vec3A::ZERO);
        assert!(still > 0.0);
        let shift = Vec3A::new(3.0, -2.0, 0.5);
        assert!(((energy(shift) - still) / still).abs() < 1e-5);
        let mut uniform = WaveletSum::default();
        for d in &offsets {
            uniform.add(shift - shift, d.length(), 1.0 / s);
        }
        assert_eq!(uniform.energy(1.0), 0.0);
    }

    /// Psi_sum = sum |psi| includes the particle itself (psi(0) = 3), so a particle with no
    /// neighbour has zero energy, and an empty sum is zero rather than 0 / 0.
    #[test]
    fn an_isolated_particle_has_zero_energy() {
        let mut alone = WaveletSum::default();
        alone.add(Vec3A::ZERO, 0.0, 50.0);
        assert_eq!(alone.total, 3.0);
        assert_eq!(alone.energy(1.7), 0.0);
        assert_eq!(WaveletSum::default().energy(1.7), 0.0);
    }

    /// Normalising by Psi_sum makes u_hat independent of the number of neighbours: the same
    /// pattern of neighbours counted twice gives the same transform.
    #[test]
    fn the_transform_does_not_scale_with_the_neighbour_count() {
        let offsets = lattice_neighbours(0.02, 0.04);
        let du = |d: Vec3A| Vec3A::new(d.y * 100.0, 0.0, d.x * d.x * 1e3);
        let (mut once, mut twice) = (WaveletSum::default(), WaveletSum::default());
        for d in &offsets {
            once.add(du(*d), d.length(), 75.0);
            twice.add(du(*d), d.length(), 75.0);
            twice.add(du(*d), d.length(), 75.0);
        }
        let (a, b) = (once.transform(1.7), twice.transform(1.7));
        assert!((a - b).length() <= 1e-6 * a.length(), "{a} vs {b}");
    }
}
