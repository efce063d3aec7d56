//! The turbulence-aware surface field of paper §3.5: the level L_i of each particle from the
//! criterion e_cri (Eq. 13) and the splats of W_sub (Eq. 14) that
//! [`crate::mesh::surface_field::surface_field`] sums into phi (Eq. 12).
//!
//! Eq. 13, e_cri = e(1/(2 r_L), x) (2^(-5/3))^{L_i}, puts L_i where the energy cascaded down
//! the levels falls to e_cri: L_i = log(e_0 / e_cri) / log(2^(5/3)) for the pure cascade. We
//! take the energies the levels actually hold, E_0 .. E_{L_max - 1} ([`super::level_energy`]),
//! and level L_max one cascade step below E_{L_max - 1}, and find where their log falls through
//! log e_cri, interpolating linearly in log between levels ([`surface_level`]). Under the pure
//! cascade E_L = e_0 (2^(-5/3))^L this is Eq. 13 exactly; under the paper's model a level keeps
//! the largest energy it was given, so the sub-particles of a calmed particle stay in the
//! surface (the lingering of Fig. 4); under the dissipative model they leave it as the level
//! energy decays.
//!
//! Eq. 14 in splats: level L contributes its 2^L sub-particles, each a splat of support
//! 2^(-L/3) h (the kernel radius scaled like the radius r_L) and weight V / 2^L (its volume),
//! times the level's weight: 1 for L_i <= 0 (the SPH particle alone) and L_i >= L_max, and for
//! L_down = floor(L_i) < L_i < L_up = L_down + 1 the weights L_up - L_i and L_i - L_down of
//! the two levels. The paper's sums run to j = 2^L, one past the last sub-particle; we read
//! them as over the 2^L sub-particles. Each level's splats hold the particle's volume V and the
//! two weights sum to one, so phi still integrates to the fluid volume and the surface level
//! phi = 1/2 keeps its meaning ([`crate::mesh::DEFAULT_ISO`]).

use super::cascade::LEVEL_ENERGY_RATIO;
use super::state::SubParticles;
use super::SubParticleParams;
use crate::mesh::surface_field::Splat;
use glam::Vec3;
use rayon::prelude::*;

/// Eq. 13: the surface level L_i of a particle whose levels hold `energies` (E_0 ..
/// E_{L_max - 1}) under the criterion `e_cri` (> 0). At most L_max (`energies.len()`); at most
/// 0 where E_0 <= e_cri.
pub fn surface_level(energies: &[f32], e_cri: f32) -> f32 {
    let top = energies.len();
    let at = |l: usize| match l {
        l if l < top => energies[l].max(0.0),
        _ => energies[top - 1].max(0.0) * LEVEL_ENERGY_RATIO,
    };
    let e0 = at(0);
    if e0 <= e_cri {
        return (e0 / e_cri).ln() / (1.0 / LEVEL_ENERGY_RATIO).ln();
    }
    for l in 0..top {
        let (a, b) = (at(l), at(l + 1));
        if b < e_cri {
            let t = if b > 0.0 {
                (a / e_cri).ln() / (a / b).ln()
            } else {
                0.0
            };
            return l as f32 + t;
        }
    }
    top as f32
}

/// The levels of Eq. 14 at surface level `level` in a hierarchy of `levels` levels and their
/// weights, summing to one: L_down with L_up - L_i and L_up with L_i - L_down between levels,
/// else one level of weight 1 (0 for L_i <= 0, L_max for L_i >= L_max) and a second of weight 0.
pub fn level_weights(level: f32, levels: u32) -> [(u32, f32); 2] {
    if level <= 0.0 {
        return [(0, 1.0), (1, 0.0)];
    }
    if level >= levels as f32 {
        return [(levels, 1.0), (levels, 0.0)];
    }
    let down = level.floor();
    let t = level - down;
    [(down as u32, 1.0 - t), (down as u32 + 1, t)]
}

/// Eq. 14 as splats for the particles at `positions` with sub-particles `sub`: each particle's
/// surface level from its level energies and e_cri (Eq. 13), then its levels' sub-particles, of
/// kernel support 2^(-L/3) h and weight V / 2^L times the level's weight, particle by particle
/// in order.
pub fn splats(positions: &[Vec3], sub: &SubParticles, params: &SubParticleParams) -> Vec<Splat> {
    assert_eq!(positions.len(), sub.len(), "particles with sub-particles");
    let tree = params.hierarchy();
    positions
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, &x)| {
            let level = surface_level(sub.level_energies(i), params.e_cri);
            let mut out = Vec::new();
            for (l, w) in level_weights(level, tree.levels()) {
                if w <= 0.0 {
                    continue;
                }
                let support = level_support(params.support, l);
                let weight = w * params.volume / (1u32 << l) as f32;
                tree.for_each_centre(x, sub.directions(i), l, |centre| {
                    out.push(Splat {
                        centre,
                        support,
                        weight,
                    })
                });
            }
            out
        })
        .collect()
}

/// The kernel support 2^(-L/3) h of the splats of level `level` below particles of support
/// `support` h: scaled like the radius r_L.
pub fn level_support(support: f32, level: u32) -> f32 {
    support * (-(level as f32) / 3.0).exp2()
}

/// How far from its particle's centre any of the particle's splats of Eq. 14 reaches (m): a
/// centre of level L lies at most r_1 + ... + r_L from it (each child sits r_{L+1} from its
/// parent, [`super::hierarchy`]), and its splat reaches [`level_support`] further; the reach is
/// the largest of these sums over L = 0 ..= L_max. The GPU backends size the surface grid and
/// the cells they gather splats from by it.
pub fn splat_reach(params: &SubParticleParams) -> f32 {
    let tree = params.hierarchy();
    let mut offset = 0.0;
    let mut reach = params.support;
    for l in 1..=tree.levels() {
        offset += tree.radius(l);
        reach = reach.max(offset + level_support(params.support, l));
    }
    reach
}

/// The default node spacing of the surface grid for sub-particles of `levels` levels, in
/// particle spacings: [`crate::mesh::DEFAULT_CELL`] 2^(-L_max/3), so that the finest splats, of
/// support 2^(-L_max/3) h, span as many nodes as an SPH particle's splat does on the plain
/// surface's grid (0.25 spacings at L_max = 3).
pub fn default_cell(levels: u32) -> f32 {
    crate::mesh::DEFAULT_CELL * (-(levels as f32) / 3.0).exp2()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::subparticles::cascade::cascade_energy;

    /// Under the pure cascade E_L = e_0 (2^(-5/3))^L the level is Eq. 13's,
    /// L_i = log(e_0 / e_cri) / log(2^(5/3)), clamped at L_max.
    #[test]
    fn the_level_of_a_pure_cascade_is_that_of_eq_13() {
        let e_cri = 1e-3;
        for e0 in [2e-3, 5e-3, 1e-2, 3e-2, 0.1, 1.0] {
            let energies: Vec<f32> = (0..3).map(|l| cascade_energy(e0, l)).collect();
            let eq13 = (e0 / e_cri).ln() / (2f32.powf(5.0 / 3.0)).ln();
            let got = surface_level(&energies, e_cri);
            assert!(
                (got - eq13.min(3.0)).abs() < 1e-4,
                "e0 {e0}: {got} vs {eq13}"
            );
        }
        assert!(surface_level(&[5e-4, 1e-4, 1e-5], e_cri) < 0.0);
        assert!(surface_level(&[0.0, 0.0, 0.0], e_cri) <= 0.0);
    }

    /// A level that holds nothing stops the descent at the level above it.
    #[test]
    fn an_empty_level_stops_the_descent() {
        assert_eq!(surface_level(&[1.0, 0.0, 0.5], 1e-3), 0.0);
        assert_eq!(surface_level(&[1.0, 1.0, 0.0], 1e-3), 1.0);
    }

    /// Eq. 14: one level, or two whose weights sum to one.
    #[test]
    fn level_weights_interpolate_between_floor_and_floor_plus_one() {
        assert_eq!(level_weights(-2.0, 3), [(0, 1.0), (1, 0.0)]);
        assert_eq!(level_weights(3.5, 3), [(3, 1.0), (3, 0.0)]);
        assert_eq!(level_weights(2.0, 3), [(2, 1.0), (3, 0.0)]);
        let [(a, wa), (b, wb)] = level_weights(1.25, 3);
        assert_eq!((a, b), (1, 2));
        assert!((wa - 0.75).abs() < 1e-6 && (wb - 0.25).abs() < 1e-6);
    }

    /// The splats of a particle at any surface level hold its volume, and the finest of them
    /// have the support of the finest level in use.
    #[test]
    fn the_splats_of_every_level_hold_the_particle_volume() {
        let params = SubParticleParams {
            levels: 3,
            model: 0,
            seed: 0,
            e_cri: 1e-3,
            r0: 0.01,
            support: 0.04,
            volume: 4e-6,
            viscosity: 0.0,
        };
        let mut sub = SubParticles::new(3, 1, 5, 0);
        for e0 in [0.0, 1.5e-3, 4e-3, 2e-2, 1.0] {
            for l in 0..3 {
                sub.energy[l] = cascade_energy(e0, l as u32);
            }
            let s = splats(&[Vec3::ZERO], &sub, &params);
            let total: f32 = s.iter().map(|s| s.weight).sum();
            assert!(
                (total / params.volume - 1.0).abs() < 1e-5,
                "e0 {e0}: {total}"
            );
            let level = surface_level(&sub.energy, params.e_cri);
            let finest = level.clamp(0.0, 3.0).ceil() as u32;
            let smallest = s.iter().map(|s| s.support).fold(f32::INFINITY, f32::min);
            let want = params.support * (-(finest as f32) / 3.0).exp2();
            assert!(
                (smallest - want).abs() < 1e-6,
                "e0 {e0}: {smallest} vs {want}"
            );
        }
    }

    /// Every splat of a particle split to any level lies within the reach of its centre, and
    /// the finest level's outermost splat reaches out to it.
    #[test]
    fn every_splat_lies_within_the_reach() {
        let params = SubParticleParams {
            levels: 4,
            model: 0,
            seed: 0,
            e_cri: 1e-3,
            r0: 0.0124,
            support: 0.04,
            volume: 8e-6,
            viscosity: 0.0,
        };
        let reach = splat_reach(&params);
        let x = Vec3::new(0.1, -0.3, 0.2);
        let mut sub = SubParticles::new(4, 1, 5, 0);
        sub.direction.fill(Vec3::X);
        let mut farthest = 0.0f32;
        for e0 in [0.0, 1.5e-3, 4e-3, 2e-2, 1.0] {
            for l in 0..4 {
                sub.energy[l] = cascade_energy(e0, l as u32);
            }
            for s in splats(&[x], &sub, &params) {
                farthest = farthest.max((s.centre - x).length() + s.support);
            }
        }
        assert!(
            farthest <= reach * (1.0 + 1e-6),
            "{farthest} beyond {reach}"
        );
        assert!(
            farthest >= reach * (1.0 - 1e-6),
            "{farthest} short of {reach}"
        );
    }

    #[test]
    fn the_default_cell_halves_at_three_levels() {
        assert!((default_cell(3) - 0.25).abs() < 1e-6);
    }
}
