//! The neighbour search of the CPU backend's hot loops. It finds the neighbours that
//! [`grid::for_each_neighbour`] finds, in the same order (ascending sorted index: the nine
//! rows of cells are visited in key order), so sums over them are the same to the bit; it
//! only tests fewer candidates, and tests them faster:
//!
//! - a cell is skipped when its box lies at least `h` from the particle (the particle's
//!   offset inside its own cell tells how far each neighbouring cell is): each row of three
//!   cells along x loses the end cells out of reach, or is dropped whole, leaving about 21
//!   of the 27 cells for a particle in bulk fluid;
//! - the candidates of a row are tested [`LANES`] at a time from positions stored by axis,
//!   in `wide`'s vectors: the distance test runs as vector instructions and yields a bit
//!   mask of the neighbours, rather than a branch per candidate that goes either way (about
//!   one candidate in six is a neighbour);
//! - a search is skipped whole where the block of cells around the particle holds no particle
//!   of the set ([`SearchSet`]), and the rows are worked out once per particle ([`Probe`])
//!   for its searches of the fluid and of the walls, which share the grid.

use super::grid::{CellIndex, GridSpec};
use glam::Vec3A;
use rayon::prelude::*;
use wide::{f32x8, CmpLt};

/// Candidates tested together.
pub const LANES: usize = 8;

/// A sorted set as the search reads it: the positions stored by axis, followed by [`LANES`]
/// points at infinity, so that the last group of a range can be read whole (the lanes past
/// the range are masked off); and for each cell of the grid whether the 3 x 3 x 3 block of
/// cells around it holds a particle of the set, so that a particle with no candidate in the
/// set (a fluid particle far from the walls, a wall particle far from the fluid) skips its
/// search whole.
#[derive(Debug, Clone, Default)]
pub struct SearchSet {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    occupied: Vec<bool>,
    /// Whether the 3 x 3 block of cells around each cell in its z plane holds a particle.
    occupied_in_plane: Vec<bool>,
}

impl SearchSet {
    /// Copies `sorted` by axis and marks the occupied blocks of `index`, reusing the buffers.
    pub fn fill(&mut self, spec: &GridSpec, index: &CellIndex, sorted: &[Vec3A]) {
        let n = sorted.len();
        for out in [&mut self.x, &mut self.y, &mut self.z] {
            out.resize(n + LANES, f32::INFINITY);
            out[n..].fill(f32::INFINITY);
        }
        (&mut self.x[..n], &mut self.y[..n], &mut self.z[..n], sorted)
            .into_par_iter()
            .for_each(|(x, y, z, p)| (*x, *y, *z) = (p.x, p.y, p.z));
        let [nx, ny, nz] = spec.dims.map(|d| d as usize);
        let (plane, start) = (nx * ny, &index.start);
        // A row of three cells along x is one range of the sorted set: three such rows per
        // cell make the block in its plane, and three planes the whole block.
        self.occupied_in_plane.resize(spec.cell_count(), false);
        self.occupied_in_plane
            .par_chunks_mut(plane)
            .enumerate()
            .for_each(|(z, out)| {
                for (k, occupied) in out.iter_mut().enumerate() {
                    let (x, y) = (k % nx, k / nx);
                    let (x0, x1) = (x.saturating_sub(1), (x + 1).min(nx - 1));
                    *occupied = (y.saturating_sub(1)..=(y + 1).min(ny - 1)).any(|y| {
                        let row = (y + ny * z) * nx;
                        start[row + x0] < start[row + x1 + 1]
                    });
                }
            });
        let in_plane = &self.occupied_in_plane;
        self.occupied.resize(spec.cell_count(), false);
        self.occupied
            .par_chunks_mut(plane)
            .enumerate()
            .for_each(|(z, out)| {
                let planes = z.saturating_sub(1)..=(z + 1).min(nz - 1);
                for (k, occupied) in out.iter_mut().enumerate() {
                    *occupied = planes.clone().any(|z| in_plane[z * plane + k]);
                }
            });
    }

    /// Whether the block of cells around the cell of `x` holds a particle of the set (true
    /// before the set is filled).
    #[inline]
    pub fn near(&self, spec: &GridSpec, x: Vec3A) -> bool {
        self.occupied_at(spec.key_of(x) as usize)
    }

    #[inline]
    fn occupied_at(&self, cell: usize) -> bool {
        self.occupied.get(cell).copied().unwrap_or(true)
    }
}

/// Slack on `h` when a cell is skipped, relative to `h` and to the size of the coordinates:
/// far above the rounding of cell bounds and coordinates, so that a skipped cell never holds
/// a particle that the distance test would take.
const SLACK_H: f32 = 1e-3;
const SLACK_COORD: f32 = 1e-5;

/// A point's searches of the sets sorted on one grid (a fluid particle searches the fluid
/// and the walls): the rows of cells that can hold its neighbours, worked out once.
#[derive(Debug, Clone)]
pub struct Probe {
    x_i: Vec3A,
    h2: f32,
    /// The key of the cell of `x_i`.
    cell: usize,
    /// Each row as the cell keys `first..past` of its cells, in key order.
    rows: [(u32, u32); 9],
    n_rows: usize,
}

impl Probe {
    /// The rows of the cells within `h` of `x_i` on the grid `spec`: a cell is left out when
    /// its box lies at least `h` from `x_i`, which its offset inside its own cell tells.
    #[inline]
    pub fn new(spec: &GridSpec, x_i: Vec3A, h: f32) -> Self {
        let c = spec.coords(x_i);
        let (rows, n_rows) = rows(spec, c, x_i, h);
        Self {
            x_i,
            h2: h * h,
            cell: spec.key(c) as usize,
            rows,
            n_rows,
        }
    }

    /// Calls `f(j, |x_i - x_j|^2)` for every particle `j` of the set within distance `h` of
    /// `x_i` (strictly less than `h`, itself included if it is in the set), in ascending `j`:
    /// the set and order of [`grid::for_each_neighbour`], with the same squared distances.
    /// `set` is filled from `index` and the positions it sorted.
    ///
    /// [`grid::for_each_neighbour`]: super::grid::for_each_neighbour
    #[inline]
    pub fn for_each(&self, index: &CellIndex, set: &SearchSet, mut f: impl FnMut(usize, f32)) {
        if !set.occupied_at(self.cell) {
            return;
        }
        for &(first, past) in &self.rows[..self.n_rows] {
            let a = index.start[first as usize] as usize;
            let b = index.start[past as usize] as usize;
            scan(set, a, b, self.x_i, self.h2, &mut f);
        }
    }
}

/// The rows of cells of [`Probe::new`] around `x_i` in cell `c`, as cell keys
/// `first..past`, and their number. Inlined, so that the cell coordinates stay in registers:
/// passed through memory, their loads wait on the stores that wrote them.
#[inline(always)]
fn rows(spec: &GridSpec, c: [i32; 3], x_i: Vec3A, h: f32) -> ([(u32, u32); 9], usize) {
    let origin = Vec3A::from(spec.origin);
    let corner = origin + Vec3A::new(c[0] as f32, c[1] as f32, c[2] as f32) * spec.cell;
    // Squared distances from x_i to the cells below and above its own along each axis: lower
    // bounds on the distance to their particles, also for the border cells that hold the
    // particles outside the domain (those lie farther out).
    let below = (x_i - corner).max(Vec3A::ZERO);
    let above = (corner + spec.cell - x_i).max(Vec3A::ZERO);
    let (below, above) = (below * below, above * above);
    let extent = x_i.abs().max(origin.abs()).max_element()
        + spec.cell * spec.dims.iter().copied().max().unwrap_or(0) as f32;
    let reach2 = (h * (1.0 + SLACK_H) + extent * SLACK_COORD).powi(2);
    let [nx, ny, nz] = spec.dims.map(|d| d as i32);
    let zs = [(c[2] - 1, below.z), (c[2], 0.0), (c[2] + 1, above.z)];
    let ys = [(c[1] - 1, below.y), (c[1], 0.0), (c[1] + 1, above.y)];
    let (mut rows, mut n) = ([(0, 0); 9], 0);
    for (z, gz) in zs {
        for (y, gy) in ys {
            // Each row is written, and kept when it lies in the grid and within reach.
            let gyz = gz + gy;
            let x0 = c[0] - i32::from(c[0] > 0 && gyz + below.x < reach2);
            let x1 = c[0] + i32::from(c[0] < nx - 1 && gyz + above.x < reach2);
            let row = nx * (y + ny * z);
            rows[n] = ((row + x0) as u32, (row + x1 + 1) as u32);
            n += usize::from((0..nz).contains(&z) && (0..ny).contains(&y) && gyz < reach2);
        }
    }
    (rows, n)
}

/// Calls `f(j, |x_i - x_j|^2)` for every particle `j` of the sorted set within distance `h`
/// of `x_i`, in ascending `j` ([`Probe::for_each`] for one set).
#[inline]
pub fn for_each_neighbour(
    spec: &GridSpec,
    index: &CellIndex,
    set: &SearchSet,
    x_i: Vec3A,
    h: f32,
    f: impl FnMut(usize, f32),
) {
    Probe::new(spec, x_i, h).for_each(index, set, f);
}

/// Tests the candidates `a..b`, [`LANES`] at a time, and calls `f` for those closer than
/// `sqrt(h2)`. The squared distance is summed as glam's `length_squared` sums it,
/// (dx^2 + dy^2) + dz^2, so that it is the same float.
#[inline(always)]
fn scan(set: &SearchSet, a: usize, b: usize, x_i: Vec3A, h2: f32, f: &mut impl FnMut(usize, f32)) {
    if a >= b {
        return;
    }
    let splat = f32x8::splat;
    let (xi, yi, zi) = (splat(x_i.x), splat(x_i.y), splat(x_i.z));
    let h2 = splat(h2);
    // Whole groups from a: the last may reach past b into the padding.
    let end = a + (b - a).div_ceil(LANES) * LANES;
    let group = |v: &[f32]| f32x8::from(<[f32; LANES]>::try_from(v).unwrap());
    let groups = set.x[a..end]
        .chunks_exact(LANES)
        .zip(set.y[a..end].chunks_exact(LANES))
        .zip(set.z[a..end].chunks_exact(LANES));
    for (g, ((x, y), z)) in groups.enumerate() {
        let k = a + g * LANES;
        let (dx, dy, dz) = (xi - group(x), yi - group(y), zi - group(z));
        let r2 = dx * dx + dy * dy + dz * dz;
        let mut mask = r2.cmp_lt(h2).move_mask() as u32;
        let left = b - k;
        if left < LANES {
            mask &= (1 << left) - 1;
        }
        let r2 = r2.to_array();
        while mask != 0 {
            let l = mask.trailing_zeros() as usize;
            f(k + l, r2[l]);
            mask &= mask - 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::grid::{self, counting_sort, permute};
    use glam::Vec3;
    use rand::{Rng, SeedableRng};

    /// Random points, some outside the grid's box (they fall in its border cells), and some
    /// on cell faces and at exactly `h` from each other, where rounding decides.
    fn points(spec: &GridSpec, n: usize, seed: u64) -> Vec<Vec3A> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let [nx, ny, nz] = spec.dims.map(|d| d as f32);
        let size = spec.cell * Vec3::new(nx, ny, nz);
        let lo = spec.origin - 0.1 * size;
        let mut pts: Vec<Vec3A> = (0..n)
            .map(|_| {
                let t = Vec3::new(rng.random(), rng.random(), rng.random());
                Vec3A::from(lo + 1.2 * size * t)
            })
            .collect();
        for k in 0..n / 10 {
            let cell = Vec3::new(
                rng.random_range(0..spec.dims[0]) as f32,
                rng.random_range(0..spec.dims[1]) as f32,
                rng.random_range(0..spec.dims[2]) as f32,
            );
            let on_face = Vec3A::from(spec.origin + spec.cell * cell);
            pts.push(on_face);
            pts.push(on_face + Vec3A::X * spec.cell);
            if k % 2 == 0 {
                pts.push(on_face + Vec3A::new(0.6, 0.8, 0.0) * spec.cell);
            }
        }
        pts
    }

    /// The same neighbours in the same order, with the same squared distances, as the grid's
    /// plain search, and the same set as a brute-force O(N^2) search: for the points of the
    /// set itself, and for points of another set, many of them in blocks of cells that the
    /// searched set leaves empty (it fills only the lower half of the box in x).
    #[test]
    fn same_neighbours_in_the_same_order_as_the_plain_grid_search() {
        for (seed, origin, h) in [
            (1, Vec3::ZERO, 0.1),
            (2, Vec3::new(-3.0, 0.5, 10.0), 0.04),
            (3, Vec3::new(100.0, -50.0, 0.0), 0.25),
        ] {
            let spec = GridSpec::covering(origin, origin + Vec3::new(1.0, 0.5, 0.7), h);
            let mut pts = points(&spec, 2500, seed);
            let index = counting_sort(&spec, &pts);
            permute(&mut pts, &index.order);
            let mut set = SearchSet::default();
            set.fill(&spec, &index, &pts);
            let mid = origin.x + 0.5;
            let mut half: Vec<Vec3A> = pts.iter().copied().filter(|p| p.x < mid).collect();
            let half_index = counting_sort(&spec, &half);
            permute(&mut half, &half_index.order);
            let mut half_set = SearchSet::default();
            half_set.fill(&spec, &half_index, &half);
            let others = points(&spec, 1000, seed + 10);
            for (queries, set, index, sorted) in [
                (&pts, &set, &index, &pts),
                (&others, &half_set, &half_index, &half),
            ] {
                for &x_i in queries {
                    let mut fast = Vec::new();
                    for_each_neighbour(&spec, index, set, x_i, h, |j, r2| fast.push((j, r2)));
                    let mut plain = Vec::new();
                    grid::for_each_neighbour(&spec, index, sorted, x_i, h, |j, d, _| {
                        plain.push((j, d.length_squared()))
                    });
                    assert_eq!(fast, plain, "neighbours of {x_i} (seed {seed})");
                    let brute = (0..sorted.len())
                        .filter(|&j| (x_i - sorted[j]).length_squared() < h * h)
                        .count();
                    assert_eq!(fast.len(), brute, "neighbours of {x_i} (seed {seed})");
                }
            }
            let skipped = others
                .iter()
                .filter(|&&x| !half_set.occupied[spec.key_of(x) as usize])
                .count();
            assert!(
                skipped > 100,
                "only {skipped} searches skipped (seed {seed})"
            );
        }
    }
}
