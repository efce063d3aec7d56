//! Scalar field sampled on a regular grid: the surface field phi of paper Eq. 12, summed at grid
//! nodes, which marching cubes (Lorensen & Cline 1987) polygonises.

use glam::Vec3;
use rayon::prelude::*;

/// A scalar field sampled at the nodes of a regular, axis-aligned grid.
///
/// Node `(i, j, k)` sits at `origin + spacing * (i, j, k)` and its value is
/// `values[i + dims[0] * (j + dims[1] * k)]` (x fastest, then y, then z). Values must be finite.
#[derive(Clone, Debug, PartialEq)]
pub struct ScalarGrid {
    /// Position of node `(0, 0, 0)`.
    pub origin: Vec3,
    /// Distance between neighbouring nodes along every axis (positive).
    pub spacing: f32,
    /// Number of nodes along x, y and z.
    pub dims: [usize; 3],
    /// Node values, x fastest; `dims[0] * dims[1] * dims[2]` of them.
    pub values: Vec<f32>,
}

impl ScalarGrid {
    /// A grid of `dims` nodes with every value zero.
    ///
    /// # Panics
    /// If `spacing` is not positive and finite.
    pub fn new(origin: Vec3, spacing: f32, dims: [usize; 3]) -> Self {
        assert!(
            spacing.is_finite() && spacing > 0.0,
            "grid spacing must be positive and finite, got {spacing}"
        );
        let values = vec![0.0; dims[0] * dims[1] * dims[2]];
        Self {
            origin,
            spacing,
            dims,
            values,
        }
    }

    /// A grid whose node values are `field(position)`, sampled in parallel over z-slabs.
    ///
    /// # Panics
    /// If `spacing` is not positive and finite.
    pub fn from_fn(
        origin: Vec3,
        spacing: f32,
        dims: [usize; 3],
        field: impl Fn(Vec3) -> f32 + Sync,
    ) -> Self {
        let mut grid = Self::new(origin, spacing, dims);
        let slab = dims[0] * dims[1];
        if slab > 0 {
            let mut values = std::mem::take(&mut grid.values);
            values
                .par_chunks_mut(slab)
                .enumerate()
                .for_each(|(k, plane)| {
                    for j in 0..dims[1] {
                        for i in 0..dims[0] {
                            plane[i + dims[0] * j] = field(grid.position(i, j, k));
                        }
                    }
                });
            grid.values = values;
        }
        grid
    }

    /// Number of nodes, `dims[0] * dims[1] * dims[2]`.
    pub fn node_count(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Number of cells along each axis (one fewer than nodes, zero for an empty axis).
    pub fn cell_dims(&self) -> [usize; 3] {
        self.dims.map(|n| n.saturating_sub(1))
    }

    /// Linear index of node `(i, j, k)` in [`ScalarGrid::values`].
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        debug_assert!(i < self.dims[0] && j < self.dims[1] && k < self.dims[2]);
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// Position of node `(i, j, k)`.
    #[inline]
    pub fn position(&self, i: usize, j: usize, k: usize) -> Vec3 {
        self.origin + self.spacing * Vec3::new(i as f32, j as f32, k as f32)
    }

    /// Position of the node opposite `origin`, the upper corner of the grid's box.
    pub fn upper_corner(&self) -> Vec3 {
        let [cx, cy, cz] = self.cell_dims();
        self.position(cx, cy, cz)
    }

    /// Value at node `(i, j, k)`.
    #[inline]
    pub fn value(&self, i: usize, j: usize, k: usize) -> f32 {
        self.values[self.index(i, j, k)]
    }

    /// Gradient of the field at node `(i, j, k)` by central differences, one-sided on the grid's
    /// faces (zero along an axis with a single node).
    pub fn gradient(&self, i: usize, j: usize, k: usize) -> Vec3 {
        let node = [i, j, k];
        let derivative = |axis: usize| {
            let last = self.dims[axis] - 1;
            let (mut lo, mut hi) = (node, node);
            lo[axis] = node[axis].saturating_sub(1);
            hi[axis] = (node[axis] + 1).min(last);
            let steps = hi[axis] - lo[axis];
            if steps == 0 {
                return 0.0;
            }
            let rise = self.value(hi[0], hi[1], hi[2]) - self.value(lo[0], lo[1], lo[2]);
            rise / (steps as f32 * self.spacing)
        };
        Vec3::new(derivative(0), derivative(1), derivative(2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_is_x_fastest_and_position_follows_origin_and_spacing() {
        let grid = ScalarGrid::new(Vec3::new(1.0, -2.0, 0.5), 0.25, [4, 3, 2]);
        assert_eq!(grid.node_count(), 24);
        assert_eq!(grid.cell_dims(), [3, 2, 1]);
        assert_eq!(grid.index(1, 0, 0), 1);
        assert_eq!(grid.index(0, 1, 0), 4);
        assert_eq!(grid.index(0, 0, 1), 12);
        assert_eq!(grid.index(3, 2, 1), 23);
        assert_eq!(grid.position(2, 1, 1), Vec3::new(1.5, -1.75, 0.75));
        assert_eq!(grid.upper_corner(), Vec3::new(1.75, -1.5, 0.75));
    }

    #[test]
    fn from_fn_samples_each_node_at_its_position() {
        let grid = ScalarGrid::from_fn(Vec3::ZERO, 0.5, [3, 4, 5], |p| {
            p.x + 10.0 * p.y + 100.0 * p.z
        });
        for k in 0..5 {
            for j in 0..4 {
                for i in 0..3 {
                    let p = grid.position(i, j, k);
                    assert_eq!(grid.value(i, j, k), p.x + 10.0 * p.y + 100.0 * p.z);
                }
            }
        }
    }

    /// Central and one-sided differences are exact for a linear field.
    #[test]
    fn gradient_of_a_linear_field_is_exact_inside_and_on_faces() {
        let slope = Vec3::new(0.5, -2.0, 3.0);
        let grid = ScalarGrid::from_fn(Vec3::splat(-1.0), 0.5, [5, 5, 5], |p| slope.dot(p) + 1.0);
        for (i, j, k) in [(0, 0, 0), (2, 2, 2), (4, 1, 3), (4, 4, 4)] {
            assert!((grid.gradient(i, j, k) - slope).abs().max_element() < 1e-5);
        }
        let flat = ScalarGrid::from_fn(Vec3::ZERO, 1.0, [3, 1, 2], |p| p.x);
        assert_eq!(flat.gradient(1, 0, 1), Vec3::X);
    }
}
