//! The cubic spline smoothing kernel (Monaghan 1992), written with its support radius `h`
//! (W vanishes for r >= h), as in SPlisHSPlasH. In 3D, with q = r / h:
//!
//! W(r, h) = 8 / (pi h^3) * { 6 (q^3 - q^2) + 1 for q <= 1/2;  2 (1 - q)^3 for q <= 1;  0 }.
//!
//! The same formulas are written in `kernels-cuda/common.cuh` and `shaders-wgsl/common.wgsl`;
//! tests compare the backends against these functions.

use glam::Vec3A;
use std::f32::consts::PI;

/// W(r, h) of the cubic spline, r >= 0.
#[inline]
pub fn w(r: f32, h: f32) -> f32 {
    let q = r / h;
    let k = 8.0 / (PI * h * h * h);
    if q <= 0.5 {
        k * (6.0 * (q * q * q - q * q) + 1.0)
    } else if q <= 1.0 {
        let f = 1.0 - q;
        k * 2.0 * f * f * f
    } else {
        0.0
    }
}

/// The gradient of W with respect to x_i, for the separation `d = x_i - x_j` of length `r`
/// (which the neighbour loop has already computed).
#[inline]
pub fn grad_w(d: Vec3A, r: f32, h: f32) -> Vec3A {
    let q = r / h;
    if r <= 1.0e-9 * h || q > 1.0 {
        return Vec3A::ZERO;
    }
    let l = 48.0 / (PI * h * h * h);
    let grad_q = d / (r * h);
    if q <= 0.5 {
        grad_q * (l * q * (3.0 * q - 2.0))
    } else {
        let f = 1.0 - q;
        grad_q * (-l * f * f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lattice(dx: f32, reach: i32) -> impl Iterator<Item = Vec3A> {
        let r = -reach..=reach;
        r.clone().flat_map(move |i| {
            let r = -reach..=reach;
            r.clone().flat_map(move |j| {
                (-reach..=reach).map(move |k| Vec3A::new(i as f32, j as f32, k as f32) * dx)
            })
        })
    }

    /// docs/validation.md "SPH kernels": sum_j W V ~= 1 on a regular lattice at the default support
    /// of two spacings (within 3%), and closer at a wider support.
    #[test]
    fn lattice_sum_of_w_times_volume_is_one() {
        let dx = 0.1;
        for (support, tol) in [(2.0, 0.03), (3.0, 0.01)] {
            let h = support * dx;
            let s: f32 = lattice(dx, 4)
                .map(|x| w(x.length(), h) * dx * dx * dx)
                .sum();
            assert!((s - 1.0).abs() < tol, "support {support} dx: sum W V = {s}");
        }
    }

    /// docs/validation.md "SPH kernels": sum_j grad W V ~= 0 at an interior lattice point.
    #[test]
    fn lattice_sum_of_grad_w_vanishes() {
        let dx = 0.1;
        let h = 2.0 * dx;
        let x_i = Vec3A::new(0.013, -0.021, 0.007);
        let s: Vec3A = lattice(dx, 4)
            .map(|x| grad_w(x_i - x, (x_i - x).length(), h) * dx * dx * dx)
            .sum();
        let scale: f32 = lattice(dx, 4)
            .map(|x| grad_w(x_i - x, (x_i - x).length(), h).length() * dx * dx * dx)
            .sum();
        assert!(
            s.length() < 0.05 * scale,
            "|sum grad W V| = {} vs {scale}",
            s.length()
        );
    }

    /// W integrates to one over space (checked by a fine midpoint rule) and is compact.
    #[test]
    fn w_is_normalised_and_compact() {
        let h = 1.0;
        let n = 400;
        let dr = h / n as f32;
        let integral: f32 = (0..n)
            .map(|i| {
                let r = (i as f32 + 0.5) * dr;
                4.0 * PI * r * r * w(r, h) * dr
            })
            .sum();
        assert!((integral - 1.0).abs() < 1e-3, "integral {integral}");
        assert_eq!(w(1.0001, h), 0.0);
        assert_eq!(grad_w(Vec3A::new(1.0001, 0.0, 0.0), 1.0001, h), Vec3A::ZERO);
    }

    /// grad W equals the central finite difference of W.
    #[test]
    fn grad_w_is_the_derivative_of_w() {
        let h = 0.7;
        for d in [
            Vec3A::new(0.1, 0.2, -0.05),
            Vec3A::new(0.3, -0.2, 0.3),
            Vec3A::new(0.0, 0.5, 0.1),
        ] {
            let e = 1e-3;
            let fd = Vec3A::new(
                (w((d + Vec3A::X * e).length(), h) - w((d - Vec3A::X * e).length(), h)) / (2.0 * e),
                (w((d + Vec3A::Y * e).length(), h) - w((d - Vec3A::Y * e).length(), h)) / (2.0 * e),
                (w((d + Vec3A::Z * e).length(), h) - w((d - Vec3A::Z * e).length(), h)) / (2.0 * e),
            );
            let g = grad_w(d, d.length(), h);
            assert!(
                (g - fd).length() < 1e-2 * g.length().max(1e-3),
                "{g} vs {fd}"
            );
        }
    }
}
