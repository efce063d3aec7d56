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
//! Random draws are made by a PCG generator (rand_pcg) seeded from the scene's seed and the
//! bits of the state being redrawn, hashed by splitmix64, so a run's draws depend on neither the
//! thread count nor the order in which the backend keeps its particles.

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
    let (u, v) = c.any_orthonormal_pair();
    let theta: f32 = rng.random_range(0.0..TAU);
    u * theta.cos() + v * theta.sin()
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

    #[test]
    fn perpendicular_part_removes_the_component_along_c() {
        let c = Vec3::new(1.0, 2.0, 2.0) / 3.0;
        let a = perpendicular_part(Vec3::new(0.1, 1.0, -0.7), c);
        assert!(a.dot(c).abs() < 1e-6 && (a.length() - 1.0).abs() < 1e-6);
    }
}
