//! What the GPU backends share of the turbulence-aware surface (paper §3.5, Eq. 12-14): the
//! splats' parameters as the kernels read them.
//!
//! The kernels (`subparticle_splats` of `shaders-wgsl/subparticles.wgsl` and
//! `kernels-cuda/subparticles.cu`, `splat_field` of `mesh.wgsl` and `mesh.cu`) compute the phi
//! that [`super::surface::splats`] and [`crate::mesh::surface_field::surface_field`] compute on
//! the host:
//!
//! 1. splats: one thread per fluid particle, in the sorted order, finds its surface level L_i
//!    (Eq. 13, [`super::surface::surface_level`]) and writes the splats of its one or two levels
//!    (Eq. 14, [`super::surface::level_weights`]) into [`splat_slots`] slots of its own: the
//!    centres (with their supports) in the order of [`super::hierarchy::Hierarchy::for_each_centre`],
//!    and a head of the two levels' splat counts and weights;
//! 2. field: phi at every node, gathered over the particles of the neighbour cells that reach
//!    within [`super::surface::splat_reach`] of the node (and of its mirror images across the
//!    walls it is near), each particle's splats summed where the particle lies within the reach
//!    of the node;
//!
//! then the marching cubes of the plain surface ([`crate::mesh::device`]) on a grid covering the
//! fluid's bounds widened by the reach.

use super::hierarchy::MAX_LEVELS;
use super::surface::{level_support, splat_reach};
use super::SubParticleParams;
pub use crate::gpu::{SplatHead, SplatParams};

/// The most splats of Eq. 14 one particle of `levels` levels has: 2^(L_max - 1) + 2^L_max,
/// those of the two finest levels when L_i lies between them.
pub const fn splat_slots(levels: u32) -> u32 {
    3 << (levels - 1)
}

// The tiled surface field (`gather_tiled` of kernels-cuda/mesh.cu, its WGSL twin) flags a
// particle's splats that touch a brick in 64 bits.
const _: () = assert!(splat_slots(MAX_LEVELS) <= 64);

impl SplatParams {
    /// The kernels' parameters for the sub-particles `sub`.
    pub fn new(sub: &SubParticleParams) -> Self {
        let tree = sub.hierarchy();
        let mut level = [[0.0; 4]; MAX_LEVELS as usize + 1];
        for (l, row) in level.iter_mut().enumerate().take(sub.levels as usize + 1) {
            let l = l as u32;
            *row = [
                tree.radius(l),
                level_support(sub.support, l),
                (1u32 << l) as f32,
                0.0,
            ];
        }
        Self {
            level,
            levels: sub.levels,
            e_cri: sub.e_cri,
            volume: sub.volume,
            reach: splat_reach(sub),
            slots: splat_slots(sub.levels),
            pad: [0; 3],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_levels_of_splats_fit_the_slots() {
        assert_eq!(splat_slots(1), 3);
        assert_eq!(splat_slots(3), 12);
        assert_eq!(splat_slots(MAX_LEVELS), 48);
    }

    /// The table holds each level's radius, support and sub-particle count.
    #[test]
    fn splat_params_tabulate_the_levels() {
        let sub = SubParticleParams {
            levels: 3,
            model: 0,
            seed: 0,
            e_cri: 1e-3,
            r0: 0.0124,
            support: 0.04,
            volume: 8e-6,
            viscosity: 0.0,
        };
        let p = SplatParams::new(&sub);
        assert_eq!(p.level[0], [0.0124, 0.04, 1.0, 0.0]);
        assert_eq!(p.level[3][2], 8.0);
        assert!((p.level[3][1] - 0.02).abs() < 1e-7);
        assert_eq!(p.level[4], [0.0; 4]);
        assert_eq!((p.reach, p.slots), (splat_reach(&sub), 12));
    }
}
