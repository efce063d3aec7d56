//! The uniform neighbour grid. Cells are `h` wide, so every neighbour of a particle lies in
//! the 3 x 3 x 3 block of cells around it. Particles are ordered by cell with a counting sort
//! (count per cell, exclusive prefix sum, scatter), the algorithm every backend runs; the
//! cell ranges `start[c]..start[c + 1]` then index the reordered arrays.

use glam::{Vec3, Vec3A};

/// Geometry of the grid: origin, cell width and cell counts per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    /// Lower corner of cell (0, 0, 0).
    pub origin: Vec3,
    /// Cell width (the kernel support radius).
    pub cell: f32,
    /// Cells along x, y and z.
    pub dims: [u32; 3],
}

impl GridSpec {
    /// The grid covering `[min, max]` with cells of width `cell`.
    pub fn covering(min: Vec3, max: Vec3, cell: f32) -> Self {
        let n = ((max - min) / cell).ceil().max(Vec3::ONE);
        Self {
            origin: min,
            cell,
            dims: [n.x as u32, n.y as u32, n.z as u32],
        }
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.dims.iter().map(|&d| d as usize).product()
    }

    /// Integer cell coordinates of `p`, clamped into the grid (positions outside the domain
    /// fall in its border cells, so they still find their neighbours): the floor of the
    /// offset in cells, clamped. The cast truncates towards zero, which is the floor from 0
    /// up and lands below the grid on 0 as the clamped floor does (NaN on 0 too); it is one
    /// instruction where `floor` is a library call on x86-64 without SSE4.1.
    #[inline]
    pub fn coords(&self, p: Vec3A) -> [i32; 3] {
        let c = (p - Vec3A::from(self.origin)) / self.cell;
        [
            (c.x as i32).clamp(0, self.dims[0] as i32 - 1),
            (c.y as i32).clamp(0, self.dims[1] as i32 - 1),
            (c.z as i32).clamp(0, self.dims[2] as i32 - 1),
        ]
    }

    /// The linear cell key of integer coordinates, x fastest.
    #[inline]
    pub fn key(&self, c: [i32; 3]) -> u32 {
        c[0] as u32 + self.dims[0] * (c[1] as u32 + self.dims[1] * c[2] as u32)
    }

    /// The cell key of a position.
    #[inline]
    pub fn key_of(&self, p: Vec3A) -> u32 {
        self.key(self.coords(p))
    }
}

/// The result of the counting sort: `order[k]` is the old index of the particle now at `k`,
/// and the particles of cell `c` are `start[c]..start[c + 1]`.
#[derive(Debug, Clone, Default)]
pub struct CellIndex {
    /// Old index of each particle in sorted order.
    pub order: Vec<u32>,
    /// Start of each cell's range in sorted order; `cell_count + 1` entries.
    pub start: Vec<u32>,
    /// The sort's working buffers: each particle's cell key, each cell's next free slot, the
    /// particles [`Self::sort_within`] left out.
    keys: Vec<u32>,
    next: Vec<u32>,
    left: Vec<u32>,
}

impl CellIndex {
    /// Sorts `positions` into this index ([`counting_sort`]), reusing its buffers.
    pub fn sort(&mut self, spec: &GridSpec, positions: &[Vec3A]) {
        self.sort_keys(spec.cell_count(), positions, |p| spec.key_of(p));
    }

    /// As [`Self::sort`], leaving out the particles outside the box `[min, max]` (the domain
    /// they left): they take the key one past the last cell, so they sort after every cell
    /// and `order` ends before them, as the GPU backends' sorts place them at the end of their
    /// arrays. Returns the left-out particles' indices, in increasing order. A NaN position
    /// compares as inside, so that the step's non-finite check still finds it.
    pub fn sort_within(
        &mut self,
        spec: &GridSpec,
        positions: &[Vec3A],
        min: Vec3A,
        max: Vec3A,
    ) -> &[u32] {
        let cells = spec.cell_count();
        self.sort_keys(cells, positions, |p| {
            if p.cmplt(min).any() || p.cmpgt(max).any() {
                cells as u32
            } else {
                spec.key_of(p)
            }
        });
        &self.left
    }

    /// The counting sort by `key`, below `cells` for the particles kept and `cells` itself
    /// for those left out: those are counted in a bin past the last cell, where the stable
    /// scatter places them in increasing order; they are moved from the order to `left`.
    fn sort_keys(
        &mut self,
        cells: usize,
        positions: &[Vec3A],
        key: impl Fn(Vec3A) -> u32 + Sync + Send,
    ) {
        use rayon::prelude::*;
        self.keys.resize(positions.len(), 0);
        self.keys
            .par_iter_mut()
            .zip(positions.par_iter())
            .for_each(|(k, &p)| *k = key(p));
        self.start.clear();
        self.start.resize(cells + 2, 0);
        for &k in &self.keys {
            self.start[k as usize + 1] += 1;
        }
        for c in 0..=cells {
            self.start[c + 1] += self.start[c];
        }
        self.next.clone_from(&self.start);
        self.order.resize(positions.len(), 0);
        for (i, &k) in self.keys.iter().enumerate() {
            let slot = &mut self.next[k as usize];
            self.order[*slot as usize] = i as u32;
            *slot += 1;
        }
        let kept = self.start[cells] as usize;
        self.left.clear();
        self.left.extend_from_slice(&self.order[kept..]);
        self.order.truncate(kept);
        self.start.truncate(cells + 1);
    }
}

/// Counting sort of `positions` by cell key: count, exclusive prefix sum, stable scatter.
/// Stable, so the result does not depend on thread scheduling.
pub fn counting_sort(spec: &GridSpec, positions: &[Vec3A]) -> CellIndex {
    let mut index = CellIndex::default();
    index.sort(spec, positions);
    index
}

/// Reorders `v` so that `v_new[k] = v_old[order[k]]`.
pub fn permute<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[u32]) {
    use rayon::prelude::*;
    let old = std::mem::take(v);
    *v = order.par_iter().map(|&i| old[i as usize]).collect();
}

/// Calls `f(j, x_i - x_j, |x_i - x_j|)` for every particle `j` of the sorted set within
/// distance `h` of `x_i` (strictly less than `h`, itself included if it is in the set).
/// Each row of three cells along x is one contiguous range, so nine ranges are visited.
#[inline]
pub fn for_each_neighbour(
    spec: &GridSpec,
    index: &CellIndex,
    sorted: &[Vec3A],
    x_i: Vec3A,
    h: f32,
    mut f: impl FnMut(usize, Vec3A, f32),
) {
    let c = spec.coords(x_i);
    let h2 = h * h;
    let x0 = (c[0] - 1).max(0);
    let x1 = (c[0] + 1).min(spec.dims[0] as i32 - 1);
    for z in (c[2] - 1).max(0)..=(c[2] + 1).min(spec.dims[2] as i32 - 1) {
        for y in (c[1] - 1).max(0)..=(c[1] + 1).min(spec.dims[1] as i32 - 1) {
            let a = index.start[spec.key([x0, y, z]) as usize] as usize;
            let b = index.start[spec.key([x1, y, z]) as usize + 1] as usize;
            for (j, &x_j) in sorted[a..b].iter().enumerate() {
                let d = x_i - x_j;
                let r2 = d.length_squared();
                if r2 < h2 {
                    f(a + j, d, r2.sqrt());
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_points(n: usize, lo: Vec3, hi: Vec3, seed: u64) -> Vec<Vec3A> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let t = Vec3::new(rng.random(), rng.random(), rng.random());
                Vec3A::from(lo + (hi - lo) * t)
            })
            .collect()
    }

    /// The grid's neighbour sets equal a brute-force O(N^2) search, including points outside
    /// the grid's box, which fall in its border cells.
    #[test]
    fn neighbour_sets_equal_brute_force() {
        let h = 0.1;
        let spec = GridSpec::covering(Vec3::ZERO, Vec3::new(1.0, 0.5, 0.7), h);
        let mut pts = random_points(3000, Vec3::splat(-0.05), Vec3::new(1.05, 0.55, 0.75), 7);
        let index = counting_sort(&spec, &pts);
        permute(&mut pts, &index.order);
        for (i, &x_i) in pts.iter().enumerate() {
            let mut grid: Vec<usize> = Vec::new();
            for_each_neighbour(&spec, &index, &pts, x_i, h, |j, _, _| grid.push(j));
            grid.sort_unstable();
            let brute: Vec<usize> = (0..pts.len())
                .filter(|&j| (x_i - pts[j]).length_squared() < h * h)
                .collect();
            assert_eq!(grid, brute, "particle {i}");
        }
    }

    /// The cell coordinates are the floor of the offset in cells, clamped into the grid: for
    /// points inside, on cell faces, just below and above the grid, far outside and NaN.
    #[test]
    fn coords_are_the_clamped_floor() {
        let spec = GridSpec::covering(Vec3::new(-1.0, 0.5, 2.0), Vec3::new(1.0, 1.5, 2.5), 0.1);
        let floor = |p: Vec3A| {
            let c = (p - Vec3A::from(spec.origin)) / spec.cell;
            [0, 1, 2].map(|a| (c[a].floor() as i32).clamp(0, spec.dims[a] as i32 - 1))
        };
        let mut pts = random_points(2000, Vec3::new(-1.3, 0.2, 1.7), Vec3::new(1.3, 1.8, 2.8), 9);
        for k in -3..25 {
            let on_face = spec.origin + Vec3::splat(k as f32 * spec.cell);
            pts.extend([-1e-7, 0.0, 1e-7].map(|e| Vec3A::from(on_face + Vec3::splat(e))));
        }
        pts.extend([
            Vec3A::splat(f32::NAN),
            Vec3A::splat(1e30),
            Vec3A::splat(-1e30),
        ]);
        for p in pts {
            assert_eq!(spec.coords(p), floor(p), "cell of {p}");
        }
    }

    /// The sort within a box keeps the particles inside it in the order of the plain sort and
    /// names the rest; positions on the box's faces are inside. The index has sorted other
    /// points before, as the step's index has.
    #[test]
    fn sort_within_leaves_out_the_particles_outside_the_box() {
        let spec = GridSpec::covering(Vec3::ZERO, Vec3::ONE, 0.25);
        let mut pts = random_points(400, Vec3::splat(-0.2), Vec3::splat(1.2), 5);
        pts.push(Vec3A::ONE);
        pts.push(Vec3A::ZERO);
        let mut index = counting_sort(&spec, &random_points(900, Vec3::ZERO, Vec3::ONE, 6));
        let left = index
            .sort_within(&spec, &pts, Vec3A::ZERO, Vec3A::ONE)
            .to_vec();
        let outside = |p: Vec3A| p.cmplt(Vec3A::ZERO).any() || p.cmpgt(Vec3A::ONE).any();
        let expected: Vec<u32> = (0..pts.len() as u32)
            .filter(|&i| outside(pts[i as usize]))
            .collect();
        assert!(!expected.is_empty() && expected.len() < pts.len() - 2);
        assert_eq!(left, expected);
        let inside: Vec<Vec3A> = pts.iter().copied().filter(|&p| !outside(p)).collect();
        let plain = counting_sort(&spec, &inside);
        let kept: Vec<Vec3A> = index.order.iter().map(|&i| pts[i as usize]).collect();
        let plain_kept: Vec<Vec3A> = plain.order.iter().map(|&i| inside[i as usize]).collect();
        assert_eq!(kept, plain_kept);
        assert_eq!(index.start, plain.start);
    }

    /// After the sort, each cell's range holds exactly the particles whose key is that cell,
    /// in their original relative order.
    #[test]
    fn counting_sort_groups_by_cell_stably() {
        let spec = GridSpec::covering(Vec3::ZERO, Vec3::ONE, 0.25);
        let pts = random_points(500, Vec3::ZERO, Vec3::ONE, 3);
        let index = counting_sort(&spec, &pts);
        assert_eq!(index.start[0], 0);
        assert_eq!(*index.start.last().unwrap() as usize, pts.len());
        for c in 0..spec.cell_count() {
            let range = index.start[c] as usize..index.start[c + 1] as usize;
            let members = &index.order[range];
            assert!(members
                .iter()
                .all(|&i| spec.key_of(pts[i as usize]) == c as u32));
            assert!(members.windows(2).all(|w| w[0] < w[1]));
        }
    }
}
