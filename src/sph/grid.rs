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
    /// fall in its border cells, so they still find their neighbours).
    #[inline]
    pub fn coords(&self, p: Vec3A) -> [i32; 3] {
        let c = (p - Vec3A::from(self.origin)) / self.cell;
        [
            (c.x.floor() as i32).clamp(0, self.dims[0] as i32 - 1),
            (c.y.floor() as i32).clamp(0, self.dims[1] as i32 - 1),
            (c.z.floor() as i32).clamp(0, self.dims[2] as i32 - 1),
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
}

/// Counting sort of `positions` by cell key: count, exclusive prefix sum, stable scatter.
/// Stable, so the result does not depend on thread scheduling.
pub fn counting_sort(spec: &GridSpec, positions: &[Vec3A]) -> CellIndex {
    use rayon::prelude::*;
    let keys: Vec<u32> = positions.par_iter().map(|&p| spec.key_of(p)).collect();
    sort_keys(spec.cell_count(), &keys)
}

/// As [`counting_sort`], leaving out the particles outside the box `[min, max]` (the domain
/// they left): they take the key one past the last cell, so they sort after every cell and
/// `order` ends before them, as the GPU backends' sorts place them at the end of their arrays.
/// Returns the index and the left-out particles' indices, in increasing order. A NaN position
/// compares as inside, so that the step's non-finite check still finds it.
pub fn counting_sort_within(
    spec: &GridSpec,
    positions: &[Vec3A],
    min: Vec3A,
    max: Vec3A,
) -> (CellIndex, Vec<u32>) {
    use rayon::prelude::*;
    let outside = spec.cell_count() as u32;
    let keys: Vec<u32> = positions
        .par_iter()
        .map(|&p| {
            if p.cmplt(min).any() || p.cmpgt(max).any() {
                outside
            } else {
                spec.key_of(p)
            }
        })
        .collect();
    let left = (0..keys.len() as u32)
        .filter(|&i| keys[i as usize] == outside)
        .collect();
    (sort_keys(spec.cell_count(), &keys), left)
}

/// The counting sort of keys below `cells`, and of `cells` itself for particles left out:
/// those are counted in a bin past the last cell and dropped from the order.
fn sort_keys(cells: usize, keys: &[u32]) -> CellIndex {
    let mut start = vec![0u32; cells + 2];
    for &k in keys {
        start[k as usize + 1] += 1;
    }
    for c in 0..=cells {
        start[c + 1] += start[c];
    }
    let mut next = start.clone();
    let mut order = vec![0u32; keys.len()];
    for (i, &k) in keys.iter().enumerate() {
        let slot = &mut next[k as usize];
        order[*slot as usize] = i as u32;
        *slot += 1;
    }
    order.truncate(start[cells] as usize);
    start.truncate(cells + 1);
    CellIndex { order, start }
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

    /// The sort within a box keeps the particles inside it in the order of the plain sort and
    /// names the rest; positions on the box's faces are inside.
    #[test]
    fn counting_sort_within_leaves_out_the_particles_outside_the_box() {
        let spec = GridSpec::covering(Vec3::ZERO, Vec3::ONE, 0.25);
        let mut pts = random_points(400, Vec3::splat(-0.2), Vec3::splat(1.2), 5);
        pts.push(Vec3A::ONE);
        pts.push(Vec3A::ZERO);
        let (index, left) = counting_sort_within(&spec, &pts, Vec3A::ZERO, Vec3A::ONE);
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
