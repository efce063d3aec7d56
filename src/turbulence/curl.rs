//! Curl noise (Bridson, Hourihan & Nordenstam 2007, "Curl-noise for procedural fluid flow"):
//! the divergence-free field w(x) of Eq. 8 (Fujisawa et al. §3.3) as the curl of a vector
//! potential psi whose three components are decorrelated copies of one wavelet-noise tile.

use glam::Vec3;

use super::noise::{eval_tile_grad, eval_tile_gradients, WaveletNoise};

/// Offsets of the potential's second and third components, as fractions of the tile size n:
/// `psi(p) = (N(p), N(p + n * CHANNEL_OFFSETS[0]), N(p + n * CHANNEL_OFFSETS[1]))`.
///
/// Half and quarter tiles keep the three lags (0 to each offset, and between the two) at
/// least n/4 cells apart in every axis, periodic distance included, far beyond the noise's
/// correlation length of about one cell, so the components are decorrelated; being fractions
/// of the period rather than large absolute offsets, they add no f32 rounding.
pub const CHANNEL_OFFSETS: [Vec3; 2] = [Vec3::new(0.5, 0.25, 0.75), Vec3::new(0.25, 0.75, 0.5)];

/// The points at which the three channels of the potential read one tile of size `n`: `p`
/// and `p` offset by [`CHANNEL_OFFSETS`] tile sizes.
#[inline(always)]
fn channel_points(n: usize, p: Vec3) -> [Vec3; 3] {
    let size = n as f32;
    [
        p,
        p + size * CHANNEL_OFFSETS[0],
        p + size * CHANNEL_OFFSETS[1],
    ]
}

/// The vector potential psi(p) of [`curl_tile`]: three decorrelated channels of one tile of
/// size `n`, with their analytic gradients (row k is grad psi_k), `p` in tile cells.
pub fn potential_tile(tile: &[f32], n: usize, p: Vec3) -> (Vec3, [Vec3; 3]) {
    let [px, py, pz] = channel_points(n, p);
    let (x, gx) = eval_tile_grad(tile, n, px);
    let (y, gy) = eval_tile_grad(tile, n, py);
    let (z, gz) = eval_tile_grad(tile, n, pz);
    (Vec3::new(x, y, z), [gx, gy, gz])
}

/// The curl-noise velocity w = curl psi (Bridson et al. 2007; the w(x) of Eq. 8) of a
/// tile of size `n`, from the analytic gradients of the channels of [`potential_tile`] (their
/// values are not needed), `p` and derivatives in tile cells:
/// w = (dpsi_z/dy - dpsi_y/dz, dpsi_x/dz - dpsi_z/dx, dpsi_y/dx - dpsi_x/dy).
/// The scalar form that GPU kernels mirror.
pub fn curl_tile(tile: &[f32], n: usize, p: Vec3) -> Vec3 {
    let [gx, gy, gz] = eval_tile_gradients(tile, n, channel_points(n, p));
    Vec3::new(gz.y - gy.z, gx.z - gz.x, gy.x - gx.y)
}

/// The divergence-free curl-noise velocity w(p) of Eq. 8 (Bridson et al. 2007), `p` in tile
/// cells of `noise`; see [`curl_tile`].
pub fn curl_noise(noise: &WaveletNoise, p: Vec3) -> Vec3 {
    curl_tile(noise.tile(), noise.size(), p)
}

#[cfg(test)]
mod tests {
    use super::super::noise::tests::{random_points, sample_grid, straddles_knot};
    use super::*;

    /// RMS over the grid of the central-difference divergence of `field`, over the RMS of
    /// the Frobenius norm of its central-difference Jacobian, both taken on the m^3 interior
    /// points of a grid of spacing h from `origin`.
    fn divergence_ratio(m: usize, h: f32, origin: Vec3, field: impl Fn(Vec3) -> Vec3) -> f64 {
        let s = m + 2;
        let values = sample_grid(s, h, |p| field(origin + p));
        let at = |i: usize, j: usize, k: usize| values[i + s * (j + s * k)];
        let (mut divergence, mut jacobian) = (0.0f64, 0.0f64);
        for k in 1..=m {
            for j in 1..=m {
                for i in 1..=m {
                    let dx = (at(i + 1, j, k) - at(i - 1, j, k)) / (2.0 * h);
                    let dy = (at(i, j + 1, k) - at(i, j - 1, k)) / (2.0 * h);
                    let dz = (at(i, j, k + 1) - at(i, j, k - 1)) / (2.0 * h);
                    divergence += ((dx.x + dy.y + dz.z) as f64).powi(2);
                    jacobian +=
                        (dx.length_squared() + dy.length_squared() + dz.length_squared()) as f64;
                }
            }
        }
        (divergence / jacobian).sqrt()
    }

    /// docs/validation.md "Wavelet turbulence": "the discrete divergence of w, sampled on a
    /// fine grid, is small compared with |grad w|" (Bridson et al. 2007, div curl = 0). On a
    /// 4^3-cell block (generic origin) the RMS central-difference divergence over the RMS
    /// |grad w| is < 1% at spacing 1/16 cell and falls faster than h from spacing 1/8: what
    /// remains is the difference error of stencils that straddle a B-spline knot (w is only C0
    /// there; elsewhere the central difference is exact), not divergence. The potential psi
    /// itself, a non-solenoidal field of the same noise, gives more than 0.3.
    #[test]
    fn curl_noise_is_divergence_free() {
        let noise = WaveletNoise::new(16, 11);
        let origin = Vec3::new(0.31, 2.77, 5.13);
        let curl = |p| curl_noise(&noise, p);
        let coarse = divergence_ratio(32, 0.125, origin, curl);
        let fine = divergence_ratio(64, 0.0625, origin, curl);
        let control = divergence_ratio(32, 0.125, origin, |p| {
            potential_tile(noise.tile(), noise.size(), p).0
        });
        println!(
            "RMS div / RMS |grad|: curl noise {coarse:.4} (h = 1/8), {fine:.4} (h = 1/16); \
             potential {control:.4}"
        );
        assert!(fine < 0.01, "divergence ratio {fine} at h = 1/16");
        assert!(
            fine < 0.5 * coarse,
            "divergence ratio does not converge: {coarse} -> {fine}"
        );
        assert!(control > 0.3, "non-solenoidal control {control}");
    }

    /// Bridson et al. 2007: the analytic w equals the curl of psi taken by central
    /// differences of the potential (h = 1e-2 cells, step as rounded in f32), component by component, to 2e-3 of
    /// max(|w|, 1), at points whose stencils stay inside one spline piece (see
    /// `eval_grad_matches_central_differences`).
    #[test]
    fn curl_matches_curl_of_finite_difference_potential() {
        let noise = WaveletNoise::new(16, 12);
        let (tile, n) = (noise.tile(), noise.size());
        let h = 1e-2;
        let psi = |p| potential_tile(tile, n, p).0;
        let mut worst = 0.0f32;
        for p in random_points(500, 20.0, 13) {
            if (0..3).any(|k| straddles_knot(p[k], h)) {
                continue;
            }
            let d = |axis: Vec3| {
                let (above, below) = (p + h * axis, p - h * axis);
                (psi(above) - psi(below)) / (above - below).dot(axis)
            };
            let (dx, dy, dz) = (d(Vec3::X), d(Vec3::Y), d(Vec3::Z));
            let fd = Vec3::new(dy.z - dz.y, dz.x - dx.z, dx.y - dy.x);
            let w = curl_noise(&noise, p);
            worst = worst.max((w - fd).abs().max_element() / w.length().max(1.0));
        }
        println!("largest curl error {worst:e}");
        assert!(worst < 5e-4, "curl error {worst}");
    }

    /// Bridson et al. 2007 (independent potential components): over a whole tile the
    /// three channels of psi have pairwise correlation coefficients within ~5 standard errors
    /// (1/sqrt(n^3)) of zero: |rho| < 0.2 for the smallest tile n = 8 and < 0.03 for n = 32.
    #[test]
    fn potential_channels_are_decorrelated() {
        for (n, bound) in [(8, 0.2), (32, 0.03)] {
            let noise = WaveletNoise::new(n, 14);
            let psi = sample_grid(2 * n, 0.5, |p| potential_tile(noise.tile(), n, p).0);
            let mean_product = |a: usize, b: usize| {
                psi.iter().map(|v| (v[a] * v[b]) as f64).sum::<f64>() / psi.len() as f64
            };
            for (a, b) in [(0, 1), (0, 2), (1, 2)] {
                let rho = mean_product(a, b) / (mean_product(a, a) * mean_product(b, b)).sqrt();
                println!("n {n}: rho({a}, {b}) = {rho:.4}");
                assert!(
                    rho.abs() < bound,
                    "n {n}: channels {a}, {b} correlate: {rho}"
                );
            }
        }
    }
}
