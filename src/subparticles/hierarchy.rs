//! The binary tree of vortex sub-particles below one SPH particle (paper §3.4, Fig. 2-3).
//!
//! Sub-particle j of level L is p^{L,j}, j = 0 .. 2^L - 1; p^{0,0} is the SPH particle. Its
//! children are the pair p^{L+1,2j}, p^{L+1,2j+1}, and c^{L,j} is the unit vector from p^{L,j}
//! to p^{L+1,2j} (Fig. 3). The paper does not say how far the children sit from their parent;
//! we place them at the child radius r_{L+1}, on either side:
//!
//! x^{L+1,2j} = x^{L,j} + r_{L+1} c^{L,j},   x^{L+1,2j+1} = x^{L,j} - r_{L+1} c^{L,j},
//!
//! so that the two spheres of a pair touch at their parent's centre without overlapping, their
//! centroid is the parent's centre (the pair carries the parent's volume where the parent was),
//! and their rotation about an axis through that centre keeps each child at r_{L+1}. A particle
//! of L_max levels has 2^L_max - 1 pairs, stored level by level: pair (L, j) at 2^L - 1 + j.

use super::cascade;
use glam::Vec3;

pub use crate::gpu::MAX_LEVELS;

/// Pairs below one particle of `levels` levels: 2^levels - 1.
pub fn pair_count(levels: u32) -> usize {
    (1usize << levels) - 1
}

/// Where pair j of level L sits in a particle's list of pairs: 2^L - 1 + j.
pub fn pair_index(level: u32, j: usize) -> usize {
    (1usize << level) - 1 + j
}

/// The radii of a hierarchy of `levels` levels below particles of radius r_0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hierarchy {
    levels: u32,
    radius: [f32; MAX_LEVELS as usize + 1],
}

impl Hierarchy {
    /// L_max = `levels` levels (1 to [`MAX_LEVELS`]) below particles of radius `r0`.
    ///
    /// # Panics
    /// If `levels` is 0 or above [`MAX_LEVELS`].
    pub fn new(r0: f32, levels: u32) -> Self {
        assert!(
            (1..=MAX_LEVELS).contains(&levels),
            "a sub-particle hierarchy has 1 to {MAX_LEVELS} levels, not {levels}"
        );
        let mut radius = [0.0; MAX_LEVELS as usize + 1];
        for (l, r) in radius.iter_mut().enumerate() {
            *r = cascade::radius(r0, l as u32);
        }
        Self { levels, radius }
    }

    /// L_max.
    pub fn levels(&self) -> u32 {
        self.levels
    }

    /// Pairs per particle.
    pub fn pairs(&self) -> usize {
        pair_count(self.levels)
    }

    /// r_L (m), for L = 0 ..= L_max.
    pub fn radius(&self, level: u32) -> f32 {
        self.radius[level as usize]
    }

    /// Calls `f` with the centres of the 2^L sub-particles of level `level` (0 ..= L_max), in
    /// order j = 0 .. 2^L - 1, below the particle at `x` whose pairs point along `directions`
    /// (its 2^L_max - 1 vectors c^{L,j}).
    pub fn for_each_centre(
        &self,
        x: Vec3,
        directions: &[Vec3],
        level: u32,
        mut f: impl FnMut(Vec3),
    ) {
        debug_assert!(level <= self.levels && directions.len() == self.pairs());
        self.visit(x, directions, 0, 0, level, &mut f);
    }

    fn visit(
        &self,
        x: Vec3,
        directions: &[Vec3],
        l: u32,
        j: usize,
        level: u32,
        f: &mut impl FnMut(Vec3),
    ) {
        if l == level {
            f(x);
            return;
        }
        let offset = self.radius(l + 1) * directions[pair_index(l, j)];
        self.visit(x + offset, directions, l + 1, 2 * j, level, f);
        self.visit(x - offset, directions, l + 1, 2 * j + 1, level, f);
    }

    /// The centres of level `level`, as [`Self::for_each_centre`] visits them.
    pub fn centres(&self, x: Vec3, directions: &[Vec3], level: u32) -> Vec<Vec3> {
        let mut out = Vec::with_capacity(1 << level);
        self.for_each_centre(x, directions, level, |c| out.push(c));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn directions(levels: u32) -> Vec<Vec3> {
        (0..pair_count(levels))
            .map(|k| {
                let t = k as f32 * 1.7 + 0.3;
                Vec3::new(
                    t.cos() * (2.0 * t).sin(),
                    t.sin() * (2.0 * t).sin(),
                    (2.0 * t).cos(),
                )
                .normalize()
            })
            .collect()
    }

    /// Each child lies r_{L+1} from its parent along +-c^{L,j} (Fig. 3), so a pair's centroid
    /// is its parent's centre.
    #[test]
    fn children_sit_a_child_radius_either_side_of_their_parent() {
        let levels = 3;
        let tree = Hierarchy::new(0.01, levels);
        let dirs = directions(levels);
        let x = Vec3::new(0.3, -0.2, 1.0);
        for level in 0..levels {
            let parents = tree.centres(x, &dirs, level);
            let children = tree.centres(x, &dirs, level + 1);
            for (j, &p) in parents.iter().enumerate() {
                let c = dirs[pair_index(level, j)];
                let r = tree.radius(level + 1);
                assert!((children[2 * j] - (p + r * c)).length() < 1e-6);
                assert!((children[2 * j + 1] - (p - r * c)).length() < 1e-6);
                assert!((0.5 * (children[2 * j] + children[2 * j + 1]) - p).length() < 1e-6);
            }
        }
    }

    #[test]
    fn pairs_are_stored_level_by_level() {
        assert_eq!(pair_count(3), 7);
        assert_eq!(pair_index(0, 0), 0);
        assert_eq!(pair_index(1, 1), 2);
        assert_eq!(pair_index(2, 0), 3);
        assert_eq!(pair_index(2, 3), 6);
    }
}
