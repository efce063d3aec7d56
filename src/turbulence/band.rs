//! The band-limited turbulence function of Eq. 8 (Fujisawa et al. §3.3, after Kim et al.
//! 2008): y(x) = sum_{i = i_min}^{i_max} w(2^i x) 2^(-5/6 (i - i_min)), with w the curl
//! noise of [`super::curl`].

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::curl::curl_tile;
use super::noise::WaveletNoise;

/// Relative tolerance in log2 for treating a ratio of lengths as an exact power of two.
const LOG2_TOLERANCE: f32 = 1e-4;

/// The octave range [i_min, i_max] of Eq. 8, inclusive. Band i evaluates the noise at
/// 2^i x / base_cell, so its noise cell is base_cell * 2^(-i) wide in world units.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Bands {
    /// The coarsest octave, carrying weight 1 in Eq. 8.
    pub i_min: i32,
    /// The finest octave, carrying weight 2^(-5/6 (i_max - i_min)) in Eq. 8.
    pub i_max: i32,
}

impl Bands {
    /// Chooses the octaves of Eq. 8 from the paper's rule (§3.3): "i_max can be the
    /// resolution such that the width of a cell is the same as the particle diameter. i_min
    /// is determined based on the wavelet scale, s".
    ///
    /// Band i's noise cell is `base_cell` * 2^(-i) wide (world units). The bands kept are
    /// those whose cell width lies in [particle_diameter, wavelet_scale]:
    /// - i_max = floor(log2(base_cell / particle_diameter)): the finest cell that is not
    ///   narrower than a particle, exactly one diameter when the ratio is a power of two;
    /// - i_min = ceil(log2(base_cell / wavelet_scale)): the coarsest cell that is not wider
    ///   than s, the scale at which Eq. 5-6 measured the energy, exactly s when the ratio is
    ///   a power of two;
    /// - if no width base_cell 2^(-i) lies in that range (possible only when s < 2 d),
    ///   i_min = i_max: the single band at the particle scale.
    ///
    /// Ratios within 1e-4 (in log2) of a power of two count as exact. With
    /// `base_cell = wavelet_scale`, i_min = 0 and i_max = floor(log2(s / d)).
    ///
    /// Panics unless all three lengths are positive and finite.
    pub fn from_scales(particle_diameter: f32, wavelet_scale: f32, base_cell: f32) -> Bands {
        for (name, length) in [
            ("particle diameter", particle_diameter),
            ("wavelet scale", wavelet_scale),
            ("base cell", base_cell),
        ] {
            assert!(
                length.is_finite() && length > 0.0,
                "{name} must be positive and finite, got {length}"
            );
        }
        let i_max = ((base_cell / particle_diameter).log2() + LOG2_TOLERANCE).floor() as i32;
        let i_min = ((base_cell / wavelet_scale).log2() - LOG2_TOLERANCE).ceil() as i32;
        Bands {
            i_min: i_min.min(i_max),
            i_max,
        }
    }
}

/// The amplitude of octave i in Eq. 8, 2^(-5/6 (i - i_min)). Following Kim et al. 2008, Eq. 8
/// reads Kolmogorov's e(k) ~ k^(-5/3) (Eq. 7) per octave: each octave carries 2^(-5/3) of
/// the energy of the one below, and amplitude is the square root of energy. (A spectral
/// density k^(-5/3) integrated over each octave would instead give 2^(-2/3) per octave.)
pub fn band_weight(i: i32, i_min: i32) -> f32 {
    (-5.0 / 6.0 * (i - i_min) as f32).exp2()
}

/// The turbulence function y(x) of Eq. 8 at world position `x`, from a tile of size `n`: the
/// sum over bands i of w(2^i x / base_cell) band_weight(i, i_min), with w the curl noise of
/// [`curl_tile`] (derivatives in noise cells, as in Eq. 8). `base_cell` is the world width
/// of a noise cell at octave i = 0. The scalar form that GPU kernels mirror.
pub fn turbulence_field_tile(
    tile: &[f32],
    n: usize,
    bands: Bands,
    base_cell: f32,
    x: Vec3,
) -> Vec3 {
    let q = x / base_cell;
    (bands.i_min..=bands.i_max)
        .map(|i| curl_tile(tile, n, q * (i as f32).exp2()) * band_weight(i, bands.i_min))
        .sum()
}

/// The turbulence function y(x) of Eq. 8 at world position `x`; see
/// [`turbulence_field_tile`]. `base_cell` is the world width of a noise cell at octave 0.
pub fn turbulence_field(noise: &WaveletNoise, bands: Bands, base_cell: f32, x: Vec3) -> Vec3 {
    turbulence_field_tile(noise.tile(), noise.size(), bands, base_cell, x)
}

#[cfg(test)]
mod tests {
    use super::super::curl::curl_noise;
    use super::super::noise::tests::random_points;
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;
    use rustfft::{num_complex::Complex, FftPlanner};

    /// Lines per spectrum in `octave_energies_fall_by_two_to_the_minus_five_thirds`.
    const LINES: usize = 1024;

    /// One-sided power spectrum, summed over the three components and over `lines` random
    /// lines (along x, y or z, at random transverse positions in [0, n)^2), of Eq. 8's y
    /// (base_cell = 1) sampled at m points over its period n along the line; index k is k
    /// cycles per period. Band i repeats every m / 2^(i - i_min) samples along the line, so
    /// it is evaluated over one repeat and tiled; the first line checks the tiled sum
    /// against `turbulence_field`.
    fn line_spectrum(noise: &WaveletNoise, bands: Bands, m: usize, lines: usize) -> Vec<f64> {
        let period = noise.size() as f32;
        let fft = FftPlanner::<f64>::new().plan_fft_forward(m);
        let mut rng = Pcg64::seed_from_u64(2);
        let mut power = vec![0.0; m / 2 + 1];
        let mut data = vec![Complex::new(0.0, 0.0); m];
        for line in 0..lines {
            let axis = rng.random_range(0..3);
            let mut origin = Vec3::new(rng.random(), rng.random(), rng.random()) * period;
            origin[axis] = 0.0;
            let point = |k: usize| {
                let mut p = origin;
                p[axis] = k as f32 * period / m as f32;
                p
            };
            let mut samples = vec![Vec3::ZERO; m];
            for i in bands.i_min..=bands.i_max {
                let repeat = m >> (i - bands.i_min);
                let scale = (i as f32).exp2();
                let weight = band_weight(i, bands.i_min);
                let band: Vec<Vec3> = (0..repeat)
                    .map(|k| curl_noise(noise, point(k) * scale) * weight)
                    .collect();
                for (k, v) in samples.iter_mut().enumerate() {
                    *v += band[k % repeat];
                }
            }
            if line == 0 {
                for k in (0..m).step_by(37) {
                    let y = turbulence_field(noise, bands, 1.0, point(k));
                    assert!((y - samples[k]).length() < 1e-4 * (1.0 + y.length()));
                }
            }
            for c in 0..3 {
                for (d, v) in data.iter_mut().zip(&samples) {
                    *d = Complex::new(v[c] as f64, 0.0);
                }
                fft.process(&mut data);
                for (k, p) in power.iter_mut().enumerate() {
                    let mirror = if k > 0 && k < m / 2 {
                        data[m - k].norm_sqr()
                    } else {
                        0.0
                    };
                    *p += data[k].norm_sqr() + mirror;
                }
            }
        }
        power
    }

    /// Energy of the spectrum in the index octave [lo, 2 lo).
    fn octave(power: &[f64], lo: usize) -> f64 {
        power[lo.min(power.len())..(2 * lo).min(power.len())]
            .iter()
            .sum()
    }

    /// docs/validation.md "Wavelet turbulence", Kolmogorov, measured on y itself: 1D spectra of
    /// Eq. 8's y (bands 0..=5 of a 16-tile, base_cell = 1, 2 samples per finest cell) along
    /// 1024 random axis-aligned lines through one period. Octave m is [k0 2^m, k0 2^(m+1)), k0
    /// the octave holding most of a single band's energy on the same lines ([0.25, 0.5) cycles
    /// per cell). Every octave from the second on carries 2^(-5/3) = 0.31498 of the energy of
    /// the one below within 10%. The first pair is an edge of the finite sum: octave 1 also
    /// holds band 0's upper tail, while octave 0 lacks the tail of the absent band -1, so its
    /// ratio is larger; it is only bounded to [1, 2].
    #[test]
    fn octave_energies_fall_by_two_to_the_minus_five_thirds() {
        let n = 16;
        let noise = WaveletNoise::new(n, 1);
        let bands = Bands { i_min: 0, i_max: 5 };
        let period = n as f32;
        let single = line_spectrum(&noise, Bands { i_min: 0, i_max: 0 }, 4 * n, LINES);
        let home = (1..=n)
            .max_by(|&a, &b| octave(&single, a).total_cmp(&octave(&single, b)))
            .expect("non-empty range");
        let power = line_spectrum(&noise, bands, (2 * n) << bands.i_max, LINES);
        let energies: Vec<f64> = (0..=bands.i_max)
            .map(|i| octave(&power, home << i))
            .collect();
        let kolmogorov = (-5.0f64 / 3.0).exp2();
        let ratios: Vec<f64> = energies
            .windows(2)
            .map(|e| e[1] / e[0] / kolmogorov)
            .collect();
        println!(
            "octaves from {:.3} cycles/cell; ratio / 2^(-5/3) per octave: {ratios:.3?}",
            home as f32 / period
        );
        assert_eq!(
            home,
            n / 4,
            "single-band octave starts at {home} cycles per tile"
        );
        assert!(
            (1.0..2.0).contains(&ratios[0]),
            "first octave ratio {}",
            ratios[0]
        );
        for (m, r) in ratios.iter().enumerate().skip(1) {
            assert!(
                (r - 1.0).abs() < 0.1,
                "octave {m} -> {}: ratio {r} of 2^(-5/3)",
                m + 1
            );
        }
    }

    /// docs/validation.md "Wavelet turbulence", Kolmogorov: "each octave's amplitude falls by
    /// 2^(-5/6) = 0.56123, so each octave's energy falls by 2^(-5/3) = 0.31498" (Eq. 8).
    #[test]
    fn band_weights_fall_by_two_to_the_minus_five_sixths() {
        assert_eq!(band_weight(3, 3), 1.0);
        for i in -2..6 {
            let ratio = band_weight(i + 1, -2) / band_weight(i, -2);
            assert!((ratio - 0.56123).abs() < 1e-5, "amplitude ratio {ratio}");
            assert!(
                (ratio * ratio - 0.31498).abs() < 1e-5,
                "energy ratio {}",
                ratio * ratio
            );
        }
    }

    /// §3.3's rule for [i_min, i_max] as implemented by `Bands::from_scales`: the octaves
    /// whose cell width base_cell 2^(-i) lies in [particle diameter, wavelet scale].
    #[test]
    fn bands_span_cell_widths_from_particle_diameter_to_wavelet_scale() {
        let cases = [
            (
                (0.01, 0.08, 0.08),
                (0, 3),
                "base_cell = s: cells 0.08 .. 0.01",
            ),
            (
                (0.01, 0.08, 0.32),
                (2, 5),
                "coarser base cell shifts both ends",
            ),
            (
                (0.01, 0.1, 0.05),
                (-1, 2),
                "s above base_cell: negative i_min",
            ),
            ((0.0125, 0.1, 0.1), (0, 3), "s / d = 8 up to f32 rounding"),
            (
                (0.01, 0.1, 0.1),
                (0, 3),
                "finest cell 0.0125 >= d, coarsest 0.1 <= s",
            ),
            (
                (0.03, 0.04, 1.0),
                (5, 5),
                "cell 1/32 is the only one in [d, s]",
            ),
            (
                (0.035, 0.06, 1.0),
                (4, 4),
                "no cell in [d, s]: the particle-scale one",
            ),
            ((0.02, 0.01, 1.0), (5, 5), "s < d: the particle-scale band"),
        ];
        for ((d, scale, base_cell), (i_min, i_max), why) in cases {
            assert_eq!(
                Bands::from_scales(d, scale, base_cell),
                Bands { i_min, i_max },
                "{why}"
            );
        }
    }

    /// The definition of base_cell: a single band i is the curl noise at 2^i x / base_cell
    /// with weight 1, and Eq. 8 is the weighted sum of such bands.
    #[test]
    fn bands_are_curl_noise_at_scaled_coordinates() {
        let noise = WaveletNoise::new(16, 3);
        let base_cell = 0.04;
        let bands = Bands {
            i_min: -1,
            i_max: 2,
        };
        for x in random_points(200, 1.0, 4) {
            let mut sum = Vec3::ZERO;
            for i in bands.i_min..=bands.i_max {
                let single = turbulence_field(&noise, Bands { i_min: i, i_max: i }, base_cell, x);
                let expected = curl_noise(&noise, x / base_cell * (i as f32).exp2());
                assert!((single - expected).length() < 1e-6, "band {i} at {x}");
                sum += single * band_weight(i, bands.i_min);
            }
            let y = turbulence_field(&noise, bands, base_cell, x);
            assert!(
                (y - sum).length() < 1e-4 * (1.0 + y.length()),
                "Eq. 8 sum at {x}"
            );
        }
    }
}
