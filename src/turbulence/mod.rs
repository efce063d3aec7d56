//! Particle wavelet turbulence (Fujisawa et al. §3.2-3.3, Eq. 4-9).
//!
//! Each step, after the SPH forces:
//!
//! 1. [`wavelet`]: the particle wavelet transform of the velocity (Eq. 6, the particle form of
//!    the continuous transform of Eq. 5) with the Mexican-hat mother wavelet at scale s, and
//!    the energy e_i = 1/2 |u_hat_i|^2 of Eq. 4.
//! 2. [`band`]: Kolmogorov's spectrum e(k) = alpha eps^(2/3) k^(-5/3) (Eq. 7) synthesised,
//!    after Kim et al. 2008 ("Wavelet turbulence for fluid simulation"), as the band sum of
//!    Eq. 8, y(x) = sum_{i = i_min}^{i_max} w(2^i x) 2^(-5/6 (i - i_min)), from
//!    - [`noise`]: wavelet noise (Cook & DeRose 2005, "Wavelet Noise"), a periodic tile of
//!      Gaussian noise with its coarse band removed, N = R - up(down(R)), evaluated as a
//!      quadratic B-spline with analytic gradient; band-limited to about one octave;
//!    - [`curl`]: curl noise (Bridson, Hourihan & Nordenstam 2007, "Curl-noise for procedural
//!      fluid flow"), w = curl psi with psi three decorrelated offsets of one tile, so w is
//!      divergence-free.
//! 3. [`force`]: the turbulence force of Eq. 9, f_i = A (p_i / dt) e_i y(x_i), added to the
//!    acceleration.
//!
//! [`grid_reference`] is the check of Fig. 1: the same transform taken on a background grid
//! onto which the particle velocities are projected (Eq. 3), which [`comparison`] sets against
//! the particles' energies; [`vorticity`] measures the small-scale motion the force adds.
//!
//! Every evaluation is a free function over plain values and the raw tile (`wavelet_weight`,
//! `eval_tile_grad`, `curl_tile`, `turbulence_field_tile`, `acceleration`) that the CUDA and
//! WGSL kernels mirror line by line.

pub mod band;
pub mod comparison;
pub mod curl;
pub mod force;
pub mod grid_reference;
pub mod noise;
pub mod vorticity;
pub mod wavelet;
