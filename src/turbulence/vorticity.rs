//! The SPH vorticity omega_i = sum_j (m / rho_j) grad_i W_ij x (u_j - u_i) (the curl in the
//! difference form of Monaghan 1992, exact for a uniform velocity): the measure of the
//! small-scale motion that the turbulence force adds, computed on the host from a downloaded
//! state.

use crate::params::SimParams;
use crate::particles::FluidParticles;
use crate::sph::{grid, kernel};
use glam::{Vec3, Vec3A};
use rayon::prelude::*;

/// The vorticity of every fluid particle (1/s), in the order of `fluid`.
pub fn vorticity(fluid: &FluidParticles, params: &SimParams) -> Vec<Vec3> {
    let spec = params.grid();
    let h = params.h;
    let pos: Vec<Vec3A> = fluid.position.iter().map(|&x| x.into()).collect();
    let index = grid::counting_sort(&spec, &pos);
    let sorted: Vec<Vec3A> = index.order.iter().map(|&i| pos[i as usize]).collect();
    (0..fluid.len())
        .into_par_iter()
        .map(|i| {
            let u_i = Vec3A::from(fluid.velocity[i]);
            let mut omega = Vec3A::ZERO;
            grid::for_each_neighbour(&spec, &index, &sorted, pos[i], h, |k, d, r| {
                let j = index.order[k] as usize;
                let du = Vec3A::from(fluid.velocity[j]) - u_i;
                omega += kernel::grad_w(d, r, h).cross(du) * (params.mass / fluid.density[j]);
            });
            omega.into()
        })
        .collect()
}

/// The mean of |omega| over the particles (1/s); 0 for none.
pub fn mean_magnitude(omega: &[Vec3]) -> f64 {
    let sum: f64 = omega.iter().map(|w| w.length() as f64).sum();
    sum / omega.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    /// A block of 16^3 particles at rest density, no gravity, no walls.
    fn block() -> (FluidParticles, SimParams) {
        let text = r#"
            [domain]
            min = [0.0, 0.0, 0.0]
            max = [0.32, 0.32, 0.32]
            [particles]
            spacing = 0.02
            [solver]
            gravity = [0.0, 0.0, 0.0]
            [[fluid]]
            min = [0.0, 0.0, 0.0]
            max = [0.32, 0.32, 0.32]
        "#;
        let scene = Scene::parse(text, "block.toml").unwrap();
        scene.validate("block.toml").unwrap();
        let setup = crate::setup::build(&scene).unwrap();
        (setup.fluid, setup.params)
    }

    /// A rigid rotation u = Omega x (x - c) has vorticity 2 Omega: within 5% at particles
    /// a support away from the block's faces (the lattice's sum of grad W, 3% off at the
    /// default support); a uniform velocity has none.
    #[test]
    fn rigid_rotation_has_twice_its_angular_velocity() {
        let (mut fluid, params) = block();
        let (c, spin) = (Vec3::splat(0.16), Vec3::new(0.5, -1.0, 2.0));
        fluid.velocity = fluid.position.iter().map(|&x| spin.cross(x - c)).collect();
        let omega = vorticity(&fluid, &params);
        let inner = |x: Vec3| {
            x.cmpgt(Vec3::splat(params.h)).all() && x.cmplt(Vec3::splat(0.32 - params.h)).all()
        };
        let mut checked = 0;
        for (x, w) in fluid.position.iter().zip(&omega) {
            if inner(*x) {
                assert!(
                    (*w - 2.0 * spin).length() < 0.05 * 2.0 * spin.length(),
                    "{w} at {x}"
                );
                checked += 1;
            }
        }
        assert!(checked > 1000, "{checked} interior particles");
        fluid.velocity = vec![Vec3::new(3.0, 1.0, -2.0); fluid.len()];
        assert_eq!(mean_magnitude(&vorticity(&fluid, &params)), 0.0);
    }
}
