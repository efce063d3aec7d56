//! [`SubParticles`]: the vortex sub-particle state of every fluid particle, carried with the
//! particle (reordered with it, appended with it, written to checkpoints with it). A
//! sub-particle's position is not stored: it follows from its particle's position and the
//! directions c^{L,j} of the pairs above it ([`super::hierarchy`]), so sub-particles are
//! advected with their particle and never enter the neighbour search.

use super::hierarchy::{pair_count, MAX_LEVELS};
use super::rotation;
use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The sub-particle state of `len()` particles, each with 2^L_max - 1 pairs (pair (L, j) at
/// 2^L - 1 + j) and L_max level energies, structure of arrays with one fixed-length row per
/// particle. Empty, with `levels` 0, when the run has no sub-particles.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SubParticles {
    /// L_max, the levels below each particle; 0 without sub-particles.
    pub levels: u32,
    /// c^{L,j}: the unit vector from p^{L,j} to its child p^{L+1,2j}.
    pub direction: Vec<Vec3>,
    /// a^{L,j}: the unit axis, perpendicular to c^{L,j}, the pair turns about.
    pub axis: Vec<Vec3>,
    /// The angle (rad) each pair has turned about its axis since the axis was drawn.
    pub turned: Vec<f32>,
    /// E_L, L = 0 .. L_max - 1: the energy that spins the pairs of level L (m^2/s^2).
    pub energy: Vec<f32>,
}

impl SubParticles {
    /// `count` particles of `levels` levels (1 to [`MAX_LEVELS`]) with random pair directions
    /// and axes and no energy yet; particle k is numbered `first + k` in the draws, so that
    /// particles created at different times draw differently.
    pub fn new(levels: u32, count: usize, seed: u32, first: usize) -> Self {
        assert!((1..=MAX_LEVELS).contains(&levels), "{levels} levels");
        let pairs = pair_count(levels);
        let mut direction = vec![Vec3::ZERO; count * pairs];
        let mut axis = vec![Vec3::ZERO; count * pairs];
        direction
            .par_chunks_mut(pairs)
            .zip(axis.par_chunks_mut(pairs))
            .enumerate()
            .for_each(|(k, (c, a))| {
                let mut rng = rotation::generator(seed, &[(first + k) as u32]);
                for (c, a) in c.iter_mut().zip(a) {
                    *c = rotation::random_direction(&mut rng);
                    *a = rotation::random_axis(*c, &mut rng);
                }
            });
        Self {
            levels,
            direction,
            axis,
            turned: vec![0.0; count * pairs],
            energy: vec![0.0; count * levels as usize],
        }
    }

    /// Pairs per particle.
    pub fn pairs(&self) -> usize {
        if self.levels == 0 {
            0
        } else {
            pair_count(self.levels)
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        match self.levels {
            0 => 0,
            l => self.energy.len() / l as usize,
        }
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Particle `i`'s pair directions c^{L,j}.
    pub fn directions(&self, i: usize) -> &[Vec3] {
        let p = self.pairs();
        &self.direction[i * p..(i + 1) * p]
    }

    /// Particle `i`'s level energies E_0 .. E_{L_max - 1}.
    pub fn level_energies(&self, i: usize) -> &[f32] {
        let l = self.levels as usize;
        &self.energy[i * l..(i + 1) * l]
    }

    /// The sub-particle-scale energy of particle `i`, sum_L E_L (m^2/s^2): the kinetic energy
    /// per unit mass of its finest sub-particles relative to the particle, the motions of the
    /// levels being independent.
    pub fn scale_energy(&self, i: usize) -> f32 {
        self.level_energies(i).iter().sum()
    }

    /// Appends all of `other`, of the same levels (or empty).
    pub fn extend(&mut self, other: &SubParticles) {
        if other.levels == 0 {
            return;
        }
        if self.levels == 0 {
            self.levels = other.levels;
        }
        assert_eq!(
            self.levels, other.levels,
            "sub-particles of different levels"
        );
        self.direction.extend_from_slice(&other.direction);
        self.axis.extend_from_slice(&other.axis);
        self.turned.extend_from_slice(&other.turned);
        self.energy.extend_from_slice(&other.energy);
    }

    /// Reorders the particles as the neighbour sort does: particle k becomes old particle
    /// `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        if self.levels == 0 {
            return;
        }
        let (p, l) = (self.pairs(), self.levels as usize);
        permute_rows(&mut self.direction, p, order);
        permute_rows(&mut self.axis, p, order);
        permute_rows(&mut self.turned, p, order);
        permute_rows(&mut self.energy, l, order);
    }
}

/// Reorders the rows of `stride` elements of `v`: row k becomes old row `order[k]`.
fn permute_rows<T: Copy + Send + Sync>(v: &mut Vec<T>, stride: usize, order: &[u32]) {
    let old = std::mem::take(v);
    *v = order
        .par_iter()
        .flat_map_iter(|&i| {
            old[i as usize * stride..(i as usize + 1) * stride]
                .iter()
                .copied()
        })
        .collect();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_particles_have_unit_directions_perpendicular_axes_and_no_energy() {
        let s = SubParticles::new(3, 50, 9, 0);
        assert_eq!((s.len(), s.pairs()), (50, 7));
        for (c, a) in s.direction.iter().zip(&s.axis) {
            assert!((c.length() - 1.0).abs() < 1e-6 && a.dot(*c).abs() < 1e-6);
        }
        assert!(s.energy.iter().all(|&e| e == 0.0));
        assert_ne!(s.directions(0), s.directions(1));
        let later = SubParticles::new(3, 1, 9, 50);
        assert_ne!(later.directions(0), s.directions(0));
        assert_eq!(SubParticles::new(3, 50, 9, 0), s);
    }

    /// Permuting moves whole rows with their particle; extending appends rows.
    #[test]
    fn rows_follow_their_particle() {
        let mut s = SubParticles::new(2, 4, 1, 0);
        for (i, e) in s.energy.iter_mut().enumerate() {
            *e = i as f32;
        }
        let before = s.clone();
        s.permute(&[2, 0, 3, 1]);
        for (k, &old) in [2usize, 0, 3, 1].iter().enumerate() {
            assert_eq!(s.directions(k), before.directions(old));
            assert_eq!(s.level_energies(k), before.level_energies(old));
        }
        let mut t = SubParticles::default();
        t.extend(&before);
        t.extend(&SubParticles::new(2, 3, 1, 4));
        assert_eq!(t.len(), 7);
        assert_eq!(t.directions(3), before.directions(3));
        assert_eq!(before.scale_energy(1), 2.0 + 3.0);
    }
}
