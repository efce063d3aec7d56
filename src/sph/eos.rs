//! The Tait equation of state of weakly compressible SPH (Becker & Teschner 2007, Eq. 6):
//! p = B ((rho / rho_0)^gamma - 1), with B = rho_0 c_0^2 / gamma so that density errors stay
//! near 1% while the fluid moves slower than c_0 / 10. Negative pressures are clamped to zero,
//! which keeps free surfaces from clumping (tensile instability).

/// Tait stiffness B = rho_0 c_0^2 / gamma.
pub fn stiffness(rest_density: f32, sound_speed: f32, gamma: f32) -> f32 {
    rest_density * sound_speed * sound_speed / gamma
}

/// Pressure of a particle of density `rho`, clamped at zero.
#[inline]
pub fn pressure(rho: f32, rest_density: f32, stiffness: f32, gamma: f32) -> f32 {
    (stiffness * ((rho / rest_density).powf(gamma) - 1.0)).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At rest density the pressure vanishes; 1% compression gives about gamma% of B.
    #[test]
    fn tait_pressure_is_zero_at_rest_and_stiff_under_compression() {
        let b = stiffness(1000.0, 20.0, 7.0);
        assert_eq!(pressure(1000.0, 1000.0, b, 7.0), 0.0);
        let p = pressure(1010.0, 1000.0, b, 7.0);
        assert!((p / b - (1.01f32.powi(7) - 1.0)).abs() < 1e-5);
        assert_eq!(pressure(990.0, 1000.0, b, 7.0), 0.0, "tension is clamped");
    }
}
