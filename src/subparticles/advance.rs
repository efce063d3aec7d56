//! One step of the vortex sub-particles (paper §3.4), the CPU reference of
//! [`crate::backend::Backend::subparticles`]: each level's energy follows the particle's wavelet
//! energy e_0 under the run's model ([`super::level_energy`]), then every pair of the level
//! turns about its axis by the angle of Eq. 10-11, and a pair that has turned a radian since
//! its axis was drawn draws a new one ([`super::rotation`]).

use super::hierarchy::{pair_index, Hierarchy, MAX_LEVELS};
use super::state::SubParticles;
use super::{cascade, level_energy, rotation, Model, SubParticleParams};
use rayon::prelude::*;

/// Advances the sub-particles of every particle by a step of length `dt`, particle i of
/// wavelet energy `e0[i]` (Eq. 4, the energy at the particle's scale).
///
/// # Panics
/// If `e0` and `sub` hold different numbers of particles, or their levels differ from
/// `params`.
pub fn advance(sub: &mut SubParticles, e0: &[f32], params: &SubParticleParams, dt: f32) {
    assert_eq!(sub.levels, params.levels, "sub-particle levels");
    assert_eq!(sub.len(), e0.len(), "particles with sub-particles");
    let tree = Hierarchy::new(params.r0, params.levels);
    let model = params.model();
    let (pairs, levels) = (tree.pairs(), params.levels as usize);
    sub.direction
        .par_chunks_mut(pairs)
        .zip(sub.axis.par_chunks_mut(pairs))
        .zip(sub.turned.par_chunks_mut(pairs))
        .zip(sub.energy.par_chunks_mut(levels))
        .zip(e0.par_iter())
        .for_each(|((((c, a), turned), energy), &e0)| {
            for level in 0..params.levels {
                let r = tree.radius(level + 1);
                let target = cascade::cascade_energy(e0, level);
                let held = &mut energy[level as usize];
                *held = match model {
                    Model::Paper => level_energy::forward_scatter(*held, target),
                    Model::Dissipative => {
                        level_energy::dissipative(*held, target, r, params.viscosity, dt)
                    }
                };
                let angle = cascade::rotation_angle(*held, r, dt);
                if angle == 0.0 {
                    continue;
                }
                for j in 0..1usize << level {
                    let k = pair_index(level, j);
                    c[k] = rotation::rotate(c[k], a[k], angle);
                    turned[k] += angle;
                    if turned[k] >= rotation::TURN_PER_AXIS {
                        turned[k] %= rotation::TURN_PER_AXIS;
                        a[k] = rotation::redrawn_axis(c[k], params.seed, k as u32);
                    } else {
                        a[k] = rotation::perpendicular_part(a[k], c[k]);
                    }
                }
            }
        });
}

/// The per-level constants of the backends' kernels for a step of length `dt`: for level L,
/// the child radius r_{L+1}, the cascade factor (2^(-5/3))^L of
/// [`cascade::cascade_energy`] and `dt`, computed here as [`advance`] computes them, so that
/// only the kernels' own arithmetic can differ from it.
pub fn level_table(params: &SubParticleParams, dt: f32) -> [[f32; 4]; MAX_LEVELS as usize] {
    let tree = Hierarchy::new(params.r0, params.levels);
    std::array::from_fn(|l| {
        let level = l as u32;
        if level < params.levels {
            [
                tree.radius(level + 1),
                cascade::cascade_energy(1.0, level),
                dt,
                0.0,
            ]
        } else {
            [0.0; 4]
        }
    })
}
