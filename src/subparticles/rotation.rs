//! The rotation of a pair of sub-particles about its axis a^{L,j}, perpendicular to c^{L,j}
//! (paper §3.4), and the random axes.
//!
//! The paper says only that "the axis a^{L,j} must be randomly rotated". We draw a fresh axis,
//! uniformly among the directions perpendicular to the current c^{L,j}, each time the pair has
//! turned [`TURN_PER_AXIS`] = 1 rad about the old one: one eddy turnover time r_{L+1} / |u_hat|
//! at the pair's own speed, about the lifetime of a Kolmogorov eddy. A pair's path is then a
//! chain of arcs of one radian in random planes through its parent, coherent over a turnover
//! and uncorrelated beyond it; since every axis is perpendicular to c, the children stay on the
//! sphere of radius r_{L+1} about their parent.
//!
//! The initial directions and axes, drawn on the host at setup, come from a PCG generator
//! (rand_pcg) seeded from the scene's seed and the particle's number, hashed by splitmix64. The
//! redraws of [`super::advance`] run in every backend's kernels, WGSL having no 64-bit integers:
//! they are a stateless 32-bit hash ([`pcg_hash`]) of the seed, the pair and the cell of c^{L,j}
//! on a grid of [`REDRAW_CELL`] ([`redraw_words`]), made a uniform angle ([`unit_float`]), which
//! `shaders-wgsl/subparticles.wgsl` and `kernels-cuda/subparticles.cu` mirror line by line. The
//! words are the cell of c rather than its bits so that backends whose sin and cos round
//! differently still draw alike, unless c lies within rounding of a cell face. Either way a
//! run's draws depend on neither the thread count nor the order in which the backend keeps its
//! particles.

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg32;
use std::f32::consts::TAU;

/// The angle (rad) a pair turns about one axis before the axis is drawn again.
pub const TURN_PER_AXIS: f32 = 1.0;

/// `c` rotated by `angle` about the unit axis `a` perpendicular to it (Rodrigues' formula with
/// a . c = 0: c cos(angle) + (a x c) sin(angle)), renormalised against rounding.
pub fn rotate(c: Vec3, a: Vec3, angle: f32) -> Vec3 {
    let (sin, cos) = angle.sin_cos();
    (c * cos + a.cross(c) * sin).normalize()
}

/// `a` made exactly perpendicular to the unit vector `c` and unit again, so that rounding over
/// many steps cannot tilt the rotation plane off the parent.
pub fn perpendicular_part(a: Vec3, c: Vec3) -> Vec3 {
    (a - a.dot(c) * c).normalize()
}

/// A unit vector uniformly distributed over the sphere.
pub fn random_direction(rng: &mut impl Rng) -> Vec3 {
    let z: f32 = rng.random_range(-1.0..1.0);
    let phi: f32 = rng.random_range(0.0..TAU);
    let s = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), z)
}

/// A unit vector uniformly distributed over the directions perpendicular to the unit `c`.
pub fn random_axis(c: Vec3, rng: &mut impl Rng) -> Vec3 {
    axis_at(c, rng.random_range(0.0..TAU))
}

/// The unit vector perpendicular to the unit `c` at angle `theta` in the plane of
/// [`orthonormal_pair`].
pub fn axis_at(c: Vec3, theta: f32) -> Vec3 {
    let (u, v) = orthonormal_pair(c);
    u * theta.cos() + v * theta.sin()
}

/// Two unit vectors perpendicular to the unit `c` and to each other (Duff et al. 2017,
/// "Building an orthonormal basis, revisited"), as glam's `any_orthonormal_pair` makes them,
/// written out for the kernels to mirror.
pub fn orthonormal_pair(c: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(c.z);
    let a = -1.0 / (sign + c.z);
    let b = c.x * c.y * a;
    (
        Vec3::new(1.0 + sign * c.x * c.x * a, sign * b, -sign * c.x),
        Vec3::new(b, sign + c.y * c.y * a, -c.y),
    )
}

/// The spacing of the grid whose cell of c^{L,j} seeds a redraw ([`redraw_words`]).
pub const REDRAW_CELL: f32 = 1.0 / 64.0;

/// The PCG-RXS-M-XS 32-bit hash "pcg_hash" of Jarzynski & Olano (2020, "Hash functions for
/// GPU rendering", JCGT 9(3)): one LCG step, then the output permutation of PCG.
pub fn pcg_hash(x: u32) -> u32 {
    let state = x.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

/// [`pcg_hash`] chained over the run's `seed` and `words`.
pub fn hash_words(seed: u32, words: &[u32]) -> u32 {
    words.iter().fold(pcg_hash(seed), |h, &w| pcg_hash(h ^ w))
}

/// A uniform float in [0, 1) from a hash: its top 24 bits times 2^-24.
pub fn unit_float(bits: u32) -> f32 {
    (bits >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// What seeds the redraw of pair `pair` (its index among its particle's pairs) pointing along
/// `c`: the integer cell of c on the grid of [`REDRAW_CELL`], and the pair.
pub fn redraw_words(c: Vec3, pair: u32) -> [u32; 4] {
    let cell = |x: f32| ((x / REDRAW_CELL).floor() as i32) as u32;
    [cell(c.x), cell(c.y), cell(c.z), pair]
}

/// The axis a pair pointing along the unit `c` draws when its turn about the old one is done:
/// uniform among the directions perpendicular to `c`, from the run's `seed` and
/// [`redraw_words`].
pub fn redrawn_axis(c: Vec3, seed: u32, pair: u32) -> Vec3 {
    let theta = TAU * unit_float(hash_words(seed, &redraw_words(c, pair)));
    axis_at(c, theta)
}

/// splitmix64 (Steele, Lea & Flood 2014): a well-mixed 64-bit hash step.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The generator of one draw: PCG-32 seeded from the run's `seed` and `words` (what is being
/// drawn: a particle number and a pair, or the bits of the vector being replaced).
pub fn generator(seed: u32, words: &[u32]) -> Pcg32 {
    let hash = words
        .iter()
        .fold(splitmix64(seed as u64), |h, &w| splitmix64(h ^ w as u64));
    Pcg32::seed_from_u64(hash)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rotation about a perpendicular axis keeps c a unit vector perpendicular to the axis
    /// and turns it through the angle.
    #[test]
    fn rotation_turns_c_in_the_plane_perpendicular_to_the_axis() {
        let mut rng = generator(1, &[2]);
        for _ in 0..100 {
            let c = random_direction(&mut rng);
            let a = random_axis(c, &mut rng);
            assert!(a.dot(c).abs() < 1e-6 && (a.length() - 1.0).abs() < 1e-6);
            let angle = rng.random_range(-3.0..3.0f32);
            let turned = rotate(c, a, angle);
            assert!((turned.length() - 1.0).abs() < 1e-6);
            assert!(turned.dot(a).abs() < 1e-5);
            assert!((turned.dot(c) - angle.cos()).abs() < 1e-5);
        }
    }

    /// Random directions cover the sphere evenly: their mean is near zero and each axis holds
    /// a third of |c|^2 on average.
    #[test]
    fn random_directions_are_isotropic() {
        let mut rng = generator(7, &[]);
        let n = 20_000;
        let (mut mean, mut squares) = (Vec3::ZERO, Vec3::ZERO);
        for _ in 0..n {
            let c = random_direction(&mut rng);
            mean += c;
            squares += c * c;
        }
        let (mean, squares) = (mean / n as f32, squares / n as f32);
        assert!(mean.abs().max_element() < 0.02, "{mean}");
        assert!(
            (squares - Vec3::splat(1.0 / 3.0)).abs().max_element() < 0.01,
            "{squares}"
        );
    }

    /// The same seed and words give the same draws; other words give others.
    #[test]
    fn generators_are_determined_by_seed_and_words() {
        let draw = |seed, words: &[u32]| random_direction(&mut generator(seed, words));
        assert_eq!(draw(3, &[1, 2]), draw(3, &[1, 2]));
        assert_ne!(draw(3, &[1, 2]), draw(3, &[2, 1]));
        assert_ne!(draw(3, &[1, 2]), draw(4, &[1, 2]));
    }

    /// Redrawn axes are unit and perpendicular to c, and their angles in the plane of
    /// [`orthonormal_pair`] cover the circle evenly over the cells of c.
    #[test]
    fn redrawn_axes_are_uniform_about_c() {
        let mut rng = generator(5, &[]);
        let n = 20_000;
        let mut bins = [0usize; 8];
        for _ in 0..n {
            let c = random_direction(&mut rng);
            let a = redrawn_axis(c, 3, 1);
            assert!(a.dot(c).abs() < 1e-5 && (a.length() - 1.0).abs() < 1e-5);
            let (u, v) = orthonormal_pair(c);
            let theta = a.dot(v).atan2(a.dot(u)).rem_euclid(TAU);
            bins[((theta / TAU * 8.0) as usize).min(7)] += 1;
        }
        for b in bins {
            assert!((b as f32 / n as f32 - 0.125).abs() < 0.01, "{bins:?}");
        }
    }

    /// The hash of 0 is the formula's, the floats lie in [0, 1), the words are chained in
    /// order, and the basis is glam's.
    #[test]
    fn the_hash_is_pcg_rxs_m_xs() {
        assert_eq!(pcg_hash(0), 129_708_002);
        assert_eq!(unit_float(u32::MAX), 1.0 - 1.0 / 16_777_216.0);
        assert_eq!(unit_float(255), 0.0);
        assert_ne!(hash_words(3, &[1, 2]), hash_words(3, &[2, 1]));
        assert_ne!(hash_words(3, &[1, 2]), hash_words(4, &[1, 2]));
        assert_eq!(orthonormal_pair(Vec3::Z), Vec3::Z.any_orthonormal_pair());
        let c = Vec3::new(0.3, -0.4, -0.5).normalize();
        assert_eq!(orthonormal_pair(c), c.any_orthonormal_pair());
    }

    #[test]
    fn perpendicular_part_removes_the_component_along_c() {
        let c = Vec3::new(1.0, 2.0, 2.0) / 3.0;
        let a = perpendicular_part(Vec3::new(0.1, 1.0, -0.7), c);
        assert!(a.dot(c).abs() < 1e-6 && (a.length() - 1.0).abs() < 1e-6);
    }
}
