//! What the GPU backends share of the surface extraction (paper §3.5): the parameters of the
//! node grid as the kernels read them, the marching-cubes tables flattened into one array, and
//! the order-preserving float encoding their bounds reduction uses.
//!
//! The kernels (`shaders-wgsl/mesh.wgsl`, `kernels-cuda/mesh.cu`) compute the mesh that
//! [`super::SurfaceSpec::fluid_surface`] computes on the host. The dense path (the default)
//! gives it in the same order:
//!
//! 1. bounds: the lowest and highest finite fluid position, reduced with u32 atomics on
//!    [`ordered_bits`]; the host turns them into the node grid with
//!    [`super::surface_field::FieldGrid::covering`], as the host path does from the splats;
//! 2. field: phi of Eq. 12 at every node, gathered over the neighbour grid's cells around the
//!    node (and around its mirror images across the walls it is near, for the mirrored splats
//!    of [`super::surface_field::WallBox`]);
//! 3. classify: for every node its crossed +x, +y, +z edges and the case of the cell it is the
//!    lowest corner of, with their vertex and triangle counts;
//! 4. two exclusive scans of the counts, giving every node's first vertex and first triangle;
//! 5. emit: the vertices (position and outward normal) of every node's crossed edges, and the
//!    triangles of every cell, at their scanned slots.
//!
//! The scans run over every node in linear order, x fastest, so that the vertices and
//! triangles come out in the order of [`super::marching_cubes`].
//!
//! The sparse path (`WAVESPH_SURFACE_BRICKS=1`, [`crate::backend::surface_path`]) spends the
//! field, classification and scans only where the liquid is. The node grid is cut into bricks
//! of [`SURFACE_BRICK`]^3 nodes (a workgroup of one thread per node; small bricks hug the
//! splats' reach, a few nodes of padding per face). After the bounds:
//!
//! 2. mark: every particle flags the bricks that hold a node within its splats' reach
//!    ([`SurfaceParams::reach`]) or one node below it on any axis ([`SurfaceParams::brick_span`]).
//!    A node of an unflagged brick is reached by no splat, so its phi is exactly 0, below any
//!    positive level; and a mirror image across a wall reaches no node inside the walls that its
//!    particle does not reach, so the particle's own reach covers its images. The node below
//!    is there for the cells and edges that straddle brick borders: any cell with a corner of
//!    phi > 0, and any edge with an end of phi > 0, has its lowest node in a flagged brick;
//! 3. one exclusive scan of the flags (a word per brick) and a compaction: each flagged brick's
//!    slot (in linear brick order) and the list of flagged bricks by slot, whose count comes
//!    back in a read-back of one word: it sizes the buffers of the flagged bricks' nodes (phi,
//!    class and offsets, a word each) and of their totals, so that the sparse path's memory
//!    follows the flagged bricks; before the count only the words of every brick
//!    ([`BYTES_PER_BRICK`]) are allocated;
//! 4. field: phi at the nodes of the flagged bricks only, each by the same gather as the dense
//!    path's, stored brick by brick; or (`WAVESPH_SURFACE_BRICKS=tiled`) with the gather shared
//!    by a brick's nodes: per mirror choice the workgroup walks once the cells within reach of
//!    the brick, keeps the splats that touch it in workgroup memory, and each node sums those
//!    with its own gather's tests, in its order, so that phi is the same;
//! 5. classify: per node of a flagged brick its crossed edges and its cell's case, from the
//!    true phi of all 8 corners (read from the neighbouring brick where a corner lies there,
//!    0 where that brick is unflagged), the node's vertex and triangle offsets within its
//!    brick (a workgroup scan), and the brick's totals;
//! 6. two exclusive scans of the bricks' totals, a word per flagged brick, whose two sums come
//!    back in one read-back that sizes the mesh;
//! 7. emit: per node of a flagged brick its vertices, and its cell's triangles, whose corners
//!    are the vertices of the nodes (in this brick or a neighbour) that own their edges.
//!
//! phi at every node and so the classification are those of the dense path; the mesh is the
//! same set of triangles, its vertices in brick order (flagged bricks in linear order, the
//! nodes of a brick in linear order, x fastest) instead of node order. The dense path reads
//! back three times: the bounds (which size the grid), the totals (which size the mesh), the
//! mesh. The sparse path reads back a fourth time, the count of flagged bricks (which sizes
//! their buffers), after the compaction. The stages between the read-backs go to the device
//! without a wait: the per-brick kernels run at most a fixed number of workgroups, each
//! striding over the flagged bricks of the list, whose count they read from its end.

use super::surface_field::FieldGrid;
use super::tables::{CASE_TRIANGLES, CORNER_OFFSETS, EDGE_AXIS, EDGE_ORIGIN, TRI_TABLE};
use super::SurfaceSpec;
pub use crate::gpu::{SurfaceParams, SURFACE_BRICK};
use glam::Vec3;

/// Nodes of a brick of the sparse path, a workgroup of its per-brick kernels.
pub const BRICK_NODES: u32 = SURFACE_BRICK * SURFACE_BRICK * SURFACE_BRICK;

/// Bytes every brick of the grid takes on the sparse path before the flagged ones are
/// counted: its flag, their scan, its slot and its entry of the list, a word each as the CUDA
/// backend holds them (the wgpu backend scans the flags in place).
pub const BYTES_PER_BRICK: u64 = 16;

/// The error of a sparse surface whose `marked` bricks need `need` bytes of the device, more
/// than `have` bytes of `what` (its free memory, the largest buffer it binds).
pub fn marked_bricks_exceed(marked: u32, need: u64, have: u64, what: &str) -> anyhow::Error {
    let mib = |b: u64| b as f64 / 1048576.0;
    anyhow::anyhow!(
        "the sparse surface's {marked} marked bricks ({} nodes) need about {:.0} MiB on the device, more than the {:.0} MiB of {what}; give a larger --mesh-cell",
        marked as u64 * BRICK_NODES as u64,
        mib(need),
        mib(have)
    )
}

impl SurfaceParams {
    /// The kernels' parameters for `spec` over particles whose finite positions lie in
    /// `[lowest, highest]`: the node grid of [`FieldGrid::covering`] the splats' reach, or
    /// `None` when it has no cell (no particle, or all beyond the walls). Fails for a grid of
    /// more nodes than the kernels' u32 indices count.
    pub fn of(spec: &SurfaceSpec, lowest: Vec3, highest: Vec3) -> anyhow::Result<Option<Self>> {
        Self::reaching(spec, lowest, highest, spec.support)
    }

    /// As [`Self::of`], for splats that reach `reach` from their particles' centres (those of
    /// the sub-particles, [`crate::subparticles::surface::splat_reach`]).
    pub fn reaching(
        spec: &SurfaceSpec,
        lowest: Vec3,
        highest: Vec3,
        reach: f32,
    ) -> anyhow::Result<Option<Self>> {
        let FieldGrid { cell, walls } = spec.grid;
        let Some((origin, dims)) = spec.grid.covering(lowest - reach, highest + reach) else {
            return Ok(None);
        };
        let nodes = dims
            .iter()
            .try_fold(1u32, |n, &d| n.checked_mul(u32::try_from(d).ok()?));
        let Some(nodes) = nodes.filter(|&n| n < u32::MAX) else {
            anyhow::bail!(
                "the surface grid of {dims:?} nodes is too large for the GPU kernels; use a coarser --mesh-cell"
            );
        };
        let dims = dims.map(|n| n as u32);
        let bricks = dims.map(|n| n.div_ceil(SURFACE_BRICK));
        let (wall_min, wall_max) = walls.map_or((Vec3::ZERO, Vec3::ZERO), |w| (w.min, w.max));
        Ok(Some(Self {
            origin: origin.extend(0.0).to_array(),
            dims: [dims[0], dims[1], dims[2], nodes],
            bricks: [bricks[0], bricks[1], bricks[2], bricks.iter().product()],
            wall_min: wall_min.extend(0.0).to_array(),
            wall_max: wall_max.extend(0.0).to_array(),
            cell,
            support: spec.support,
            weight: spec.volume,
            iso: spec.iso,
            walls: u32::from(walls.is_some()),
            reach,
            pad: [0; 2],
        }))
    }

    /// Number of nodes.
    pub fn nodes(&self) -> u32 {
        self.dims[3]
    }

    /// Number of bricks of the sparse path.
    pub fn brick_count(&self) -> u32 {
        self.bricks[3]
    }

    /// The lowest and highest brick (per axis, inclusive) that a particle at `centre` flags on
    /// the sparse path, as the `mark_bricks` kernels compute it: those holding the nodes from
    /// one below the first node within [`Self::reach`] of the centre (rounded outwards by a
    /// node, against rounding) to the last one, clipped to the grid; `None` for a centre that
    /// is not finite or whose reach misses the grid.
    pub fn brick_span(&self, centre: Vec3) -> Option<([u32; 3], [u32; 3])> {
        if !centre.is_finite() {
            return None;
        }
        let origin = Vec3::from_slice(&self.origin[..3]);
        let top = Vec3::new(
            self.dims[0] as f32,
            self.dims[1] as f32,
            self.dims[2] as f32,
        ) - 1.0;
        let lo = ((centre - self.reach - origin) / self.cell).floor() - 1.0;
        let hi = ((centre + self.reach - origin) / self.cell).ceil();
        if hi.cmplt(Vec3::ZERO).any() || lo.cmpgt(top).any() {
            return None;
        }
        let brick = |v: Vec3| {
            let v = v.clamp(Vec3::ZERO, top);
            [v.x, v.y, v.z].map(|x| x as u32 / SURFACE_BRICK)
        };
        Some((brick(lo), brick(hi)))
    }

    /// The bricks that particles at `centres` flag ([`Self::brick_span`]), in linear order (x
    /// fastest): what the sparse path computes phi over.
    pub fn marked_bricks(&self, centres: &[Vec3]) -> Vec<bool> {
        let [bx, by, _, n] = self.bricks.map(|b| b as usize);
        let mut marked = vec![false; n];
        for (lo, hi) in centres.iter().filter_map(|&c| self.brick_span(c)) {
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    let row = (z as usize * by + y as usize) * bx;
                    marked[row + lo[0] as usize..=row + hi[0] as usize].fill(true);
                }
            }
        }
        marked
    }
}

/// Where [`marching_tables`] puts each cube corner's node offset.
pub const TABLE_CORNERS: usize = 256;
/// Where [`marching_tables`] puts each cube edge's node offset and axis.
pub const TABLE_EDGES: usize = TABLE_CORNERS + 8;
/// Where [`marching_tables`] puts the triangle table.
pub const TABLE_TRIANGLES: usize = TABLE_EDGES + 12;

/// The marching-cubes tables of [`super::tables`] in one array for the kernels: the triangle
/// count of each of the 256 cases ([`CASE_TRIANGLES`]); from [`TABLE_CORNERS`], the offset of
/// each of the 8 cube corners from the cell's lowest node ([`CORNER_OFFSETS`]: bits 0-2 for x,
/// y, z); from [`TABLE_EDGES`], for each of the 12 cube edges, the offset of the node it leaves
/// ([`EDGE_ORIGIN`], bits 0-2) and its axis ([`EDGE_AXIS`], from bit 3); from
/// [`TABLE_TRIANGLES`], the 16 edge entries of each case of [`TRI_TABLE`] (`u32::MAX` where the
/// case's list ends).
pub fn marching_tables() -> Vec<u32> {
    let offset = |o: &[usize; 3]| (o[0] | o[1] << 1 | o[2] << 2) as u32;
    let counts = CASE_TRIANGLES.iter().map(|&n| u32::from(n));
    let corners = CORNER_OFFSETS.iter().map(offset);
    let edges = EDGE_ORIGIN
        .iter()
        .zip(EDGE_AXIS)
        .map(|(o, axis)| offset(o) | (axis as u32) << 3);
    let triangles = TRI_TABLE
        .iter()
        .flatten()
        .map(|&e| u32::try_from(e).unwrap_or(u32::MAX));
    counts
        .chain(corners)
        .chain(edges)
        .chain(triangles)
        .collect()
}

/// An order-preserving encoding of a finite float as a u32 (`a < b` exactly when
/// `ordered_bits(a) < ordered_bits(b)`), so that u32 atomics find minima and maxima: the sign
/// bit is flipped for non-negative numbers, every bit for negative ones.
pub fn ordered_bits(x: f32) -> u32 {
    let bits = x.to_bits();
    if bits >> 31 == 1 {
        !bits
    } else {
        bits | 1 << 31
    }
}

/// The float whose [`ordered_bits`] are `bits`.
pub fn from_ordered_bits(bits: u32) -> f32 {
    f32::from_bits(if bits >> 31 == 1 {
        bits & !(1 << 31)
    } else {
        !bits
    })
}

/// The initial value of the bounds reduction: the lowest corner's slots (0-2) at `u32::MAX`,
/// the highest corner's (3-5) at 0, so that any finite position replaces both.
pub const EMPTY_BOUNDS: [u32; 6] = [u32::MAX, u32::MAX, u32::MAX, 0, 0, 0];

/// The lowest and highest corners of a reduced bounds array (x, y, z of the lowest corner,
/// then of the highest, as [`ordered_bits`]), or `None` if no position was finite.
pub fn decode_bounds(bounds: [u32; 6]) -> Option<(Vec3, Vec3)> {
    if bounds == EMPTY_BOUNDS {
        return None;
    }
    let corner = |b: &[u32]| Vec3::from_array([b[0], b[1], b[2]].map(from_ordered_bits));
    Some((corner(&bounds[..3]), corner(&bounds[3..])))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordered_bits_order_like_the_floats_and_invert() {
        let xs = [-1e30, -2.5, -1e-30, -0.0, 0.0, 1e-30, 0.75, 3.0, 1e30];
        for w in xs.windows(2) {
            assert!(ordered_bits(w[0]) <= ordered_bits(w[1]), "{w:?}");
        }
        for x in xs {
            assert_eq!(from_ordered_bits(ordered_bits(x)).to_bits(), x.to_bits());
        }
    }

    #[test]
    fn the_flattened_tables_hold_counts_edges_and_triangles() {
        let t = marching_tables();
        assert_eq!(t.len(), TABLE_TRIANGLES + 256 * 16);
        for case in 0..256 {
            let list = &t[TABLE_TRIANGLES + 16 * case..][..16];
            let used = list.iter().take_while(|&&e| e != u32::MAX).count();
            assert_eq!(used as u32, 3 * t[case], "case {case}");
        }
        // Corner 6 is the cell's highest node; edge 10 leaves node (1, 1, 0) along z.
        assert_eq!(t[TABLE_CORNERS + 6], 0b111);
        assert_eq!(t[TABLE_EDGES + 10], 0b10_011);
    }

    /// The grid covers the splats' reach, a support (or the reach asked for) beyond the
    /// particle bounds, on the lattice of the cell; none for no particles; an error beyond u32
    /// node indices.
    #[test]
    fn surface_params_cover_the_reach_of_the_particles() {
        let spec = SurfaceSpec {
            support: 0.04,
            volume: 8e-6,
            grid: FieldGrid {
                cell: 0.01,
                walls: None,
            },
            iso: 0.5,
        };
        let (lo, hi) = (Vec3::splat(0.0025), Vec3::splat(0.0975));
        let p = SurfaceParams::of(&spec, lo, hi).unwrap().unwrap();
        assert_eq!(p.dims, [19, 19, 19, 19 * 19 * 19]);
        assert!(
            (Vec3::from_slice(&p.origin[..3]) + 0.04)
                .abs()
                .max_element()
                < 1e-6
        );
        assert_eq!((p.walls, p.support, p.weight, p.iso), (0, 0.04, 8e-6, 0.5));
        let wide = SurfaceParams::reaching(&spec, lo, hi, 0.06)
            .unwrap()
            .unwrap();
        assert_eq!(wide.dims, [23, 23, 23, 23 * 23 * 23]);
        assert_eq!(SurfaceParams::of(&spec, hi + 1.0, lo).unwrap(), None);
        let fine = SurfaceSpec {
            grid: FieldGrid {
                cell: 1e-4,
                walls: None,
            },
            ..spec
        };
        assert!(SurfaceParams::of(&fine, lo, hi).is_err());
    }

    /// The flagged bricks hold every node within reach of a particle and the node below each
    /// of those along every axis; the bricks beyond hold none of them.
    #[test]
    fn marked_bricks_cover_the_reach_and_the_node_below() {
        let spec = SurfaceSpec {
            support: 0.04,
            volume: 8e-6,
            grid: FieldGrid {
                cell: 0.01,
                walls: None,
            },
            iso: 0.5,
        };
        let centres = [Vec3::new(0.013, 0.2, 0.05), Vec3::new(0.31, 0.02, 0.27)];
        let p = SurfaceParams::of(&spec, Vec3::ZERO, Vec3::splat(0.32))
            .unwrap()
            .unwrap();
        assert_eq!(p.bricks[0], p.dims[0].div_ceil(SURFACE_BRICK));
        let marked = p.marked_bricks(&centres);
        let b = SURFACE_BRICK as usize;
        let [nx, ny, nz, _] = p.dims.map(|d| d as usize);
        let [bx, by, _, _] = p.bricks.map(|d| d as usize);
        let origin = Vec3::from_slice(&p.origin[..3]);
        let mut needed = vec![false; marked.len()];
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let x = origin + p.cell * Vec3::new(i as f32, j as f32, k as f32);
                    if centres.iter().any(|c| (x - *c).length() < spec.support) {
                        for below in 0..8usize {
                            let n: [usize; 3] = std::array::from_fn(|a| {
                                [i, j, k][a].saturating_sub(below >> a & 1) / b
                            });
                            needed[(n[2] * by + n[1]) * bx + n[0]] = true;
                        }
                    }
                }
            }
        }
        for (brick, (&m, &n)) in marked.iter().zip(&needed).enumerate() {
            assert!(m || !n, "brick {brick} is needed but not marked");
        }
        let (m, n) = (
            marked.iter().filter(|&&m| m).count(),
            needed.iter().filter(|&&n| n).count(),
        );
        assert!(m < marked.len() / 4 && m <= 3 * n, "{m} marked, {n} needed");
        assert_eq!(p.brick_span(Vec3::splat(f32::NAN)), None);
        assert_eq!(p.brick_span(Vec3::splat(5.0)), None);
    }

    #[test]
    fn empty_bounds_decode_to_none() {
        assert_eq!(decode_bounds(EMPTY_BOUNDS), None);
        let b = [-1.0, 2.0, 0.5, 3.0, 4.0, 0.5].map(ordered_bits);
        assert_eq!(
            decode_bounds(b),
            Some((Vec3::new(-1.0, 2.0, 0.5), Vec3::new(3.0, 4.0, 0.5)))
        );
    }
}
