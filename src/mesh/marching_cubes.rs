//! Marching cubes (Lorensen & Cline 1987) with Bourke's 256-case tables, extracting the liquid
//! surface phi = iso of paper §3.5 from a [`ScalarGrid`].
//!
//! A liquid fills a small part of its grid, so the extractor works on row spans: for every row
//! of nodes along x, the range that the surface can reach, found from the nodes inside the
//! level set in it and in its neighbouring rows. Nodes and cells outside the spans are all
//! outside (case 255) and emit nothing; the per-node and per-cell data of the stages below are
//! stored for the spans only, row after row. The stages run in parallel over z-slabs with
//! rayon, each writing to positions fixed by the previous stage, so the output does not depend
//! on scheduling:
//!
//! 1. [`Spans`]: for every node row the edges that may cross the surface, and for every cell
//!    row the cells that may be cut by it.
//! 2. Classify: for every node of a span, which of its three +x, +y, +z grid edges the surface
//!    crosses (a 3-bit mask), and for every cell of a span its case index (bit `c` set when
//!    corner `c` is outside); its triangle count is [`CASE_TRIANGLES`]`[case]`. Each crossed
//!    grid edge carries exactly one vertex, shared by the up to four cells around it, so the
//!    mesh is indexed and watertight.
//! 3. [`exclusive_scan`] of the per-node vertex counts and per-cell triangle counts, giving each
//!    node's first vertex index and each cell's first triangle index.
//! 4. Emit: vertices (position and normal) at their scanned slots, in node order and +x, +y, +z
//!    order within a node; triangles at their scanned slots, in cell order and table order.
//!
//! The output is the one a pass over every node and cell gives, in the same order.
//!
//! The region where the field is at least `iso` is inside (the field is a density). Normals are
//! the central-difference gradient, interpolated along the edge and negated, so they point out.
//! Triangles are counter-clockwise seen from outside. The interpolation parameter along an edge
//! is clamped to `[EDGE_T_EPS, 1 - EDGE_T_EPS]`, so no vertex lands on a grid node and no
//! triangle has zero area, while connectivity (decided by the classification alone) is intact.

use glam::Vec3;
use rayon::prelude::*;

use super::grid_field::ScalarGrid;
use super::tables::{triangle_edges, CASE_TRIANGLES, CORNER_OFFSETS, EDGE_AXIS, EDGE_ORIGIN};
use super::Mesh;

/// A surface mesh with more vertices or triangles than its `u32` indices can number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "the surface mesh needs {count} {what}, more than u32 indices can number ({}); mesh it on a \
     coarser grid",
    u32::MAX
)]
pub struct MeshTooLarge {
    /// What overflowed: "vertices" or "triangles".
    pub what: &'static str,
    /// How many the mesh needs.
    pub count: u64,
}

/// Clamp on the interpolation parameter `t` of a vertex along its grid edge, in units of the
/// edge length: `t` stays in `[EDGE_T_EPS, 1 - EDGE_T_EPS]`. Where a node value equals the iso
/// level exactly, this keeps the vertices of its edges apart (a shift of at most a thousandth of
/// a cell), so triangles keep a positive area, at least about `0.87 (EDGE_T_EPS h)^2`.
pub const EDGE_T_EPS: f32 = 1.0e-3;

/// Whether a node of value `value` lies outside the level set `iso` (strictly below it); nodes
/// at exactly `iso` count as inside.
#[inline]
pub fn is_outside(value: f32, iso: f32) -> bool {
    value < iso
}

/// A half-open range `start..end` of node or cell indices along x; empty when `start >= end`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Span {
    /// First index.
    pub start: u32,
    /// One past the last index.
    pub end: u32,
}

impl Span {
    /// Number of indices.
    pub fn len(self) -> usize {
        self.end.saturating_sub(self.start) as usize
    }

    /// Whether it has no index.
    pub fn is_empty(self) -> bool {
        self.len() == 0
    }

    /// The smallest span holding both (an empty span adds nothing).
    fn hull(self, other: Span) -> Span {
        match (self.is_empty(), other.is_empty()) {
            (true, _) => other,
            (_, true) => self,
            _ => Span {
                start: self.start.min(other.start),
                end: self.end.max(other.end),
            },
        }
    }
}

/// Stage 1: the spans of a grid's rows along x, rows indexed `j + ny * k`, and where each
/// row's data starts in the span-packed arrays of stage 2.
#[derive(Clone, Debug, PartialEq)]
pub struct Spans {
    /// For node row `(j, k)`: the nodes whose +x, +y or +z edge may cross the surface.
    pub nodes: Vec<Span>,
    /// Start of each node row's data; one more entry than rows.
    pub node_base: Vec<usize>,
    /// For cell row `(j, k)`: the cells that may be cut by the surface.
    pub cells: Vec<Span>,
    /// Start of each cell row's data; one more entry than rows.
    pub cell_base: Vec<usize>,
}

impl Spans {
    /// The spans of `grid` at level `iso`: a node's edge can only cross the surface if an end
    /// is inside, and a cell can only be cut if a corner is inside, so each span is the range
    /// around the inside nodes of the rows concerned (the node's row and its +y and +z
    /// neighbours; the cell's four corner rows).
    ///
    /// # Panics
    /// If `grid.values.len()` does not match `grid.dims`.
    pub fn of(grid: &ScalarGrid, iso: f32) -> Self {
        assert_node_count(grid);
        let [nx, ny, nz] = grid.dims;
        let [cx, cy, cz] = grid.cell_dims();
        let inside: Vec<Span> = if nx == 0 {
            Vec::new()
        } else {
            grid.values
                .par_chunks(nx)
                .map(|row| inside_span(row, iso))
                .collect()
        };
        let row = |j: usize, k: usize| {
            if j < ny && k < nz {
                inside[j + ny * k]
            } else {
                Span::default()
            }
        };
        let widen = |s: Span, limit: usize| {
            if s.is_empty() {
                s
            } else {
                Span {
                    start: s.start.saturating_sub(1),
                    end: s.end.min(limit as u32),
                }
            }
        };
        let nodes: Vec<Span> = (0..ny * nz)
            .into_par_iter()
            .map(|r| {
                let (j, k) = (r % ny, r / ny);
                widen(row(j, k).hull(row(j + 1, k)).hull(row(j, k + 1)), nx)
            })
            .collect();
        let cells: Vec<Span> = (0..cy * cz)
            .into_par_iter()
            .map(|r| {
                let (j, k) = (r % cy, r / cy);
                let corners = row(j, k).hull(row(j + 1, k));
                widen(corners.hull(row(j, k + 1)).hull(row(j + 1, k + 1)), cx)
            })
            .collect();
        let base = |spans: &[Span]| -> Vec<usize> {
            std::iter::once(0)
                .chain(spans.iter().scan(0, |sum, s| {
                    *sum += s.len();
                    Some(*sum)
                }))
                .collect()
        };
        Self {
            node_base: base(&nodes),
            cell_base: base(&cells),
            nodes,
            cells,
        }
    }
}

/// The span from the first to the last node of `row` inside the level set `iso`. Whole blocks
/// of nodes are tested without branches (most rows hold no inside node), then the first and
/// last blocks with one are searched.
fn inside_span(row: &[f32], iso: f32) -> Span {
    const BLOCK: usize = 16;
    let any_inside = |b: &[f32]| b.iter().fold(false, |any, &v| any | !is_outside(v, iso));
    let (Some(first), Some(last)) = (
        row.chunks(BLOCK).position(any_inside),
        row.chunks(BLOCK).rposition(any_inside),
    ) else {
        return Span::default();
    };
    let inside = |&v: &f32| !is_outside(v, iso);
    let found = "the block holds an inside node";
    let a = first * BLOCK + row[first * BLOCK..].iter().position(inside).expect(found);
    let b = row[..(last * BLOCK + BLOCK).min(row.len())]
        .iter()
        .rposition(inside)
        .expect(found);
    Span {
        start: a as u32,
        end: b as u32 + 1,
    }
}

/// Stage 2, nodes: for every node of every node span, row after row, bit `a` set when the grid
/// edge leaving it along axis `a` (0 = x, 1 = y, 2 = z) joins an inside and an outside node.
pub fn classify_edges(grid: &ScalarGrid, iso: f32, spans: &Spans) -> Vec<u8> {
    let [nx, ny, nz] = grid.dims;
    let mut masks = vec![0u8; spans.node_base[ny * nz]];
    let bounds: Vec<usize> = (0..=nz).map(|k| spans.node_base[ny * k]).collect();
    split_at_bounds(&mut masks, &bounds)
        .into_par_iter()
        .enumerate()
        .for_each(|(k, slab)| {
            let mut slot = 0;
            for j in 0..ny {
                let span = spans.nodes[j + ny * k];
                for i in span.start as usize..span.end as usize {
                    let here = is_outside(grid.value(i, j, k), iso);
                    let mut mask = 0u8;
                    for (axis, (n, end)) in [(i, nx), (j, ny), (k, nz)].into_iter().enumerate() {
                        if n + 1 < end {
                            let mut next = [i, j, k];
                            next[axis] += 1;
                            if is_outside(grid.value(next[0], next[1], next[2]), iso) != here {
                                mask |= 1 << axis;
                            }
                        }
                    }
                    slab[slot] = mask;
                    slot += 1;
                }
            }
        });
    masks
}

/// Stage 2, cells: the marching-cubes case index of every cell of every cell span, row after
/// row (bit `c` set when corner `c` of [`CORNER_OFFSETS`] is outside).
pub fn classify_cells(grid: &ScalarGrid, iso: f32, spans: &Spans) -> Vec<u8> {
    let [_, cy, cz] = grid.cell_dims();
    let mut cases = vec![0u8; spans.cell_base[cy * cz]];
    let bounds: Vec<usize> = (0..=cz).map(|k| spans.cell_base[cy * k]).collect();
    split_at_bounds(&mut cases, &bounds)
        .into_par_iter()
        .enumerate()
        .for_each(|(k, slab)| {
            let mut slot = 0;
            for j in 0..cy {
                let span = spans.cells[j + cy * k];
                for i in span.start as usize..span.end as usize {
                    let mut case = 0u8;
                    for (corner, o) in CORNER_OFFSETS.iter().enumerate() {
                        if is_outside(grid.value(i + o[0], j + o[1], k + o[2]), iso) {
                            case |= 1 << corner;
                        }
                    }
                    slab[slot] = case;
                    slot += 1;
                }
            }
        });
    cases
}

const SCAN_BLOCK: usize = 1 << 14;

/// Stage 3: exclusive prefix sum of `count(item)` over `items`, returning each item's offset and
/// the total, or the total alone where it exceeds `u32::MAX` (mesh indices are `u32`). Computed
/// like a GPU scan: block sums, a scan of the block sums, then block-local scans, the blocks in
/// parallel.
pub fn exclusive_scan<T: Copy + Sync>(
    items: &[T],
    count: impl Fn(T) -> u32 + Sync,
) -> Result<(Vec<u32>, u32), u64> {
    let block_sums: Vec<u64> = items
        .par_chunks(SCAN_BLOCK)
        .map(|block| block.iter().map(|&x| u64::from(count(x))).sum())
        .collect();
    let mut block_bases = Vec::with_capacity(block_sums.len());
    let mut running = 0u64;
    for sum in block_sums {
        block_bases.push(running);
        running += sum;
    }
    let total = u32::try_from(running).map_err(|_| running)?;
    let mut offsets = vec![0u32; items.len()];
    offsets
        .par_chunks_mut(SCAN_BLOCK)
        .zip(items.par_chunks(SCAN_BLOCK))
        .zip(block_bases.par_iter())
        .for_each(|((out, block), &base)| {
            let mut offset = base as u32;
            for (slot, &x) in out.iter_mut().zip(block) {
                *slot = offset;
                offset += count(x);
            }
        });
    Ok((offsets, total))
}

/// Extracts the surface `field = iso` of `grid` as a consistently oriented, indexed triangle
/// mesh: one vertex per crossed grid edge, outward unit normals from the field gradient,
/// counter-clockwise triangles seen from outside, no zero-area triangle. The mesh is closed
/// unless the inside region reaches the grid's faces, where it is open along those faces. The
/// output order is fixed (see the module documentation) whatever the thread count.
///
/// Fails with [`MeshTooLarge`] where the mesh needs more than `u32::MAX` vertices or
/// triangles.
///
/// # Panics
/// If `grid.values.len()` does not match `grid.dims`.
pub fn marching_cubes(grid: &ScalarGrid, iso: f32) -> Result<Mesh, MeshTooLarge> {
    assert_node_count(grid);
    if grid.cell_dims().contains(&0) {
        return Ok(Mesh::default());
    }
    let spans = Spans::of(grid, iso);
    let edge_masks = classify_edges(grid, iso, &spans);
    let cases = classify_cells(grid, iso, &spans);
    let too_large = |what| move |count| MeshTooLarge { what, count };
    let (vertex_offsets, vertex_count) =
        exclusive_scan(&edge_masks, u8::count_ones).map_err(too_large("vertices"))?;
    let (triangle_offsets, triangle_count) =
        exclusive_scan(&cases, |c| u32::from(CASE_TRIANGLES[usize::from(c)]))
            .map_err(too_large("triangles"))?;
    let lookup = VertexLookup {
        grid,
        spans: &spans,
        edge_masks: &edge_masks,
        vertex_offsets: &vertex_offsets,
    };
    let mut vertices = vec![Vec3::ZERO; vertex_count as usize];
    let mut normals = vec![Vec3::ZERO; vertex_count as usize];
    emit_vertices(&lookup, iso, &mut vertices, &mut normals);
    let mut triangles = vec![[0u32; 3]; triangle_count as usize];
    emit_triangles(&lookup, &cases, &triangle_offsets, &mut triangles);
    Ok(Mesh {
        vertices,
        normals,
        triangles,
    })
}

fn assert_node_count(grid: &ScalarGrid) {
    assert_eq!(
        grid.values.len(),
        grid.node_count(),
        "ScalarGrid has {} values for dims {:?}",
        grid.values.len(),
        grid.dims
    );
}

/// Start of each z-slab's output range (plus the total at the end): the scanned offset of the
/// slab's first packed element, `starts[k]`, or the total if the slabs from there are empty.
fn slab_bounds(offsets: &[u32], starts: impl Iterator<Item = usize>, total: usize) -> Vec<usize> {
    starts
        .map(|c| offsets.get(c).map_or(total, |&o| o as usize))
        .chain(std::iter::once(total))
        .collect()
}

/// Splits `data` into consecutive pieces `bounds[s]..bounds[s + 1]`.
fn split_at_bounds<'a, T>(mut data: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut pieces = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (piece, rest) = std::mem::take(&mut data).split_at_mut(w[1] - w[0]);
        pieces.push(piece);
        data = rest;
    }
    pieces
}

/// Stage 4a: position and outward normal of the vertex on every crossed grid edge.
fn emit_vertices(lookup: &VertexLookup, iso: f32, vertices: &mut [Vec3], normals: &mut [Vec3]) {
    let grid = lookup.grid;
    let [_, ny, nz] = grid.dims;
    let starts = (0..nz).map(|k| lookup.spans.node_base[ny * k]);
    let bounds = slab_bounds(lookup.vertex_offsets, starts, vertices.len());
    split_at_bounds(vertices, &bounds)
        .into_par_iter()
        .zip(split_at_bounds(normals, &bounds))
        .enumerate()
        .for_each(|(k, (positions, directions))| {
            let mut slot = 0;
            for j in 0..ny {
                let r = j + ny * k;
                let span = lookup.spans.nodes[r];
                let masks = &lookup.edge_masks[lookup.spans.node_base[r]..][..span.len()];
                for (i, &mask) in (span.start as usize..).zip(masks) {
                    for axis in (0..3).filter(|a| mask & (1 << a) != 0) {
                        let (p, n) = edge_vertex(grid, iso, [i, j, k], axis);
                        positions[slot] = p;
                        directions[slot] = n;
                        slot += 1;
                    }
                }
            }
            debug_assert_eq!(slot, positions.len());
        });
}

/// The vertex on the grid edge leaving node `a` along `axis`, which the surface crosses.
fn edge_vertex(grid: &ScalarGrid, iso: f32, a: [usize; 3], axis: usize) -> (Vec3, Vec3) {
    let mut b = a;
    b[axis] += 1;
    let va = grid.value(a[0], a[1], a[2]);
    let vb = grid.value(b[0], b[1], b[2]);
    let t = ((iso - va) / (vb - va)).clamp(EDGE_T_EPS, 1.0 - EDGE_T_EPS);
    let unit = Vec3::AXES[axis];
    let position = grid.position(a[0], a[1], a[2]) + unit * (t * grid.spacing);
    let gradient = grid
        .gradient(a[0], a[1], a[2])
        .lerp(grid.gradient(b[0], b[1], b[2]), t);
    let toward_outside = if is_outside(va, iso) { -unit } else { unit };
    let normal = (-gradient).try_normalize().unwrap_or(toward_outside);
    (position, normal)
}

/// Maps a cell's cube edge to the index of the vertex that stage 4a emitted on it.
struct VertexLookup<'a> {
    grid: &'a ScalarGrid,
    spans: &'a Spans,
    edge_masks: &'a [u8],
    vertex_offsets: &'a [u32],
}

impl VertexLookup<'_> {
    fn vertex(&self, cell: [usize; 3], edge: usize) -> u32 {
        let o = EDGE_ORIGIN[edge];
        let [i, j, k] = [cell[0] + o[0], cell[1] + o[1], cell[2] + o[2]];
        let r = j + self.grid.dims[1] * k;
        let span = self.spans.nodes[r];
        debug_assert!(
            (span.start as usize..span.end as usize).contains(&i),
            "node {i} of row {r} outside its span {span:?}"
        );
        let node = self.spans.node_base[r] + i - span.start as usize;
        let axis = EDGE_AXIS[edge];
        let mask = u32::from(self.edge_masks[node]);
        debug_assert!(
            mask & (1 << axis) != 0,
            "edge {edge} of cell {cell:?} not crossed"
        );
        self.vertex_offsets[node] + (mask & ((1 << axis) - 1)).count_ones()
    }
}

/// Stage 4b: the triangles of every cell, from [`triangle_edges`] of its case.
fn emit_triangles(
    lookup: &VertexLookup,
    cases: &[u8],
    triangle_offsets: &[u32],
    triangles: &mut [[u32; 3]],
) {
    let spans = lookup.spans;
    let [_, cy, cz] = lookup.grid.cell_dims();
    let starts = (0..cz).map(|k| spans.cell_base[cy * k]);
    let bounds = slab_bounds(triangle_offsets, starts, triangles.len());
    split_at_bounds(triangles, &bounds)
        .into_par_iter()
        .enumerate()
        .for_each(|(k, out)| {
            let mut slot = 0;
            for j in 0..cy {
                let r = j + cy * k;
                let span = spans.cells[r];
                let row = &cases[spans.cell_base[r]..][..span.len()];
                for (i, &case) in (span.start as usize..).zip(row) {
                    for edges in triangle_edges(usize::from(case)) {
                        out[slot] = edges.map(|e| lookup.vertex([i, j, k], e));
                        slot += 1;
                    }
                }
            }
            debug_assert_eq!(slot, out.len());
        });
}

#[cfg(test)]
mod tests {
    use super::super::tables::{EDGE_CORNERS, EDGE_TABLE};
    use super::super::topology::{
        boundary_edges, degenerate_triangles, enclosed_volume, face_normal, is_closed,
        is_consistently_oriented,
    };
    use super::*;

    /// Tiny deterministic generator (64-bit LCG with Knuth's MMIX constants), to avoid a `rand`
    /// dependency in these tests.
    struct Lcg(u64);

    impl Lcg {
        fn new(seed: u64) -> Self {
            Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03)
        }

        /// Uniform in `[lo, hi)`.
        fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            lo + (hi - lo) * ((self.0 >> 40) as f32 / (1u64 << 24) as f32)
        }
    }

    /// Density of one SPH particle with the poly6 kernel shape: `(1 - r^2 / s^2)^3` within the
    /// support `s`, zero outside. Smooth and non-linear in `r`, unlike a distance field.
    fn poly6(r2: f32, support: f32) -> f32 {
        let q = 1.0 - r2 / (support * support);
        if q > 0.0 {
            q * q * q
        } else {
            0.0
        }
    }

    const RADIUS: f32 = 1.0;
    const SUPPORT: f32 = 1.5;
    const HALF_BOX: f32 = 1.6;
    /// Off the grid's symmetry planes, so cells meet the sphere in general position.
    const CENTRE: Vec3 = Vec3::new(0.0123, -0.0311, 0.0217);

    /// Level at which the sphere density crosses the radius `RADIUS`.
    fn sphere_iso() -> f32 {
        poly6(RADIUS * RADIUS, SUPPORT)
    }

    /// The sphere density on `cells` cells per axis spanning `[-HALF_BOX, HALF_BOX]^3`; it
    /// vanishes on the grid's faces.
    fn sphere_grid(cells: usize) -> ScalarGrid {
        let spacing = 2.0 * HALF_BOX / cells as f32;
        ScalarGrid::from_fn(Vec3::splat(-HALF_BOX), spacing, [cells + 1; 3], |p| {
            poly6((p - CENTRE).length_squared(), SUPPORT)
        })
    }

    /// A sum of 3 to 10 poly6 blobs of random centre, support and weight on `[0, 1]^3` with
    /// `nodes` nodes per axis; every blob's support stays clear of the grid's faces.
    fn blob_grid(seed: u64, nodes: usize) -> ScalarGrid {
        let mut rng = Lcg::new(seed);
        let count = 3 + (rng.uniform(0.0, 8.0) as usize);
        let blobs: Vec<(Vec3, f32, f32)> = (0..count)
            .map(|_| {
                let centre = Vec3::new(
                    rng.uniform(0.25, 0.75),
                    rng.uniform(0.25, 0.75),
                    rng.uniform(0.25, 0.75),
                );
                (centre, rng.uniform(0.06, 0.22), rng.uniform(0.5, 1.5))
            })
            .collect();
        let spacing = 1.0 / (nodes - 1) as f32;
        ScalarGrid::from_fn(Vec3::ZERO, spacing, [nodes; 3], |p| {
            blobs
                .iter()
                .map(|&(c, s, w)| w * poly6((p - c).length_squared(), s))
                .sum()
        })
    }

    fn assert_watertight(mesh: &Mesh, what: &str) {
        assert!(!mesh.triangles.is_empty(), "{what}: empty mesh");
        assert!(is_closed(mesh), "{what}: not closed");
        assert!(
            is_consistently_oriented(mesh),
            "{what}: inconsistent orientation"
        );
    }

    /// docs/validation.md "Surface": the mesh of a still sphere is closed and consistently
    /// oriented, with no zero-area triangle, at every resolution.
    #[test]
    fn sphere_mesh_is_closed_oriented_and_free_of_degenerate_triangles() {
        for cells in [8, 16, 32, 64, 128] {
            let grid = sphere_grid(cells);
            let mesh = marching_cubes(&grid, sphere_iso()).unwrap();
            assert_watertight(&mesh, &format!("{cells} cells"));
            let h2 = grid.spacing * grid.spacing;
            assert_eq!(degenerate_triangles(&mesh, 1e-7 * h2), 0, "{cells} cells");
        }
    }

    /// docs/validation.md "Surface": the enclosed volume approaches 4/3 pi R^3 as the grid refines.
    /// Within 3% already at five cells per radius, and second order: from there on each halving
    /// of the spacing divides the error by more than 3 (4 for an O(h^2) error).
    #[test]
    fn sphere_volume_converges_to_four_thirds_pi_r_cubed() {
        let exact = 4.0 / 3.0 * std::f32::consts::PI * RADIUS.powi(3);
        let mut previous = f32::INFINITY;
        for cells in [8, 16, 32, 64, 128] {
            let mesh = marching_cubes(&sphere_grid(cells), sphere_iso()).unwrap();
            let volume = enclosed_volume(&mesh);
            let error = (volume - exact).abs() / exact;
            assert!(volume > 0.0, "{cells} cells: volume {volume}");
            match cells {
                8 => assert!(error < 0.1, "R/h = 2.5: volume error {error}"),
                16 => assert!(error < 0.03, "R/h = 5: volume error {error}"),
                _ => assert!(
                    previous / error > 3.0,
                    "{cells} cells: {error} after {previous}"
                ),
            }
            previous = error;
        }
        assert!(previous < 5e-4, "R/h = 40: volume error {previous}");
    }

    /// Vertex normals are unit, point away from the sphere's centre (out of the dense region),
    /// and agree with the counter-clockwise winding of every triangle.
    #[test]
    fn sphere_normals_point_outward_and_match_the_winding() {
        for cells in [16, 64] {
            let mesh = marching_cubes(&sphere_grid(cells), sphere_iso()).unwrap();
            for (v, n) in mesh.vertices.iter().zip(&mesh.normals) {
                assert!(
                    (n.length() - 1.0).abs() < 1e-4,
                    "{cells} cells: |n| = {}",
                    n.length()
                );
                assert!(
                    n.dot(*v - CENTRE) > 0.0,
                    "{cells} cells: inward normal at {v}"
                );
            }
            for &t in &mesh.triangles {
                let vertex_normals: Vec3 = t.iter().map(|&v| mesh.normals[v as usize]).sum();
                assert!(
                    face_normal(&mesh, t).dot(vertex_normals) > 0.0,
                    "{cells} cells: {t:?}"
                );
            }
        }
    }

    /// docs/validation.md "Surface" (closedness) on arbitrary shapes: sums of random blobs that
    /// vanish on the grid's faces give closed, consistently oriented meshes of positive volume,
    /// so the table leaves no cracks between neighbouring cells.
    #[test]
    fn random_blob_fields_give_closed_oriented_meshes() {
        for seed in 0..50 {
            let mesh = marching_cubes(&blob_grid(seed, 25), 0.3).unwrap();
            assert_watertight(&mesh, &format!("seed {seed}"));
            assert!(enclosed_volume(&mesh) > 0.0, "seed {seed}");
        }
    }

    /// Independent random node values (zero on the grid's faces) put every case, ambiguous faces
    /// included, next to every other; the mesh must still be closed and consistently oriented.
    #[test]
    fn random_noise_fields_give_closed_oriented_meshes() {
        let nodes = 12;
        for seed in 0..50 {
            let mut rng = Lcg::new(1000 + seed);
            let mut grid = ScalarGrid::new(Vec3::ZERO, 1.0, [nodes; 3]);
            for k in 1..nodes - 1 {
                for j in 1..nodes - 1 {
                    for i in 1..nodes - 1 {
                        let n = grid.index(i, j, k);
                        grid.values[n] = rng.uniform(0.0, 1.0);
                    }
                }
            }
            let mesh = marching_cubes(&grid, 0.5).unwrap();
            assert_watertight(&mesh, &format!("seed {seed}"));
            assert!(enclosed_volume(&mesh) > 0.0, "seed {seed}");
        }
    }

    /// Values 1 (inside) and 0 (outside) at the corners of a single cube, case `case`.
    fn single_cube(case: usize) -> ScalarGrid {
        let mut grid = ScalarGrid::new(Vec3::ZERO, 1.0, [2, 2, 2]);
        for (corner, o) in CORNER_OFFSETS.iter().enumerate() {
            let n = grid.index(o[0], o[1], o[2]);
            grid.values[n] = if case & (1 << corner) != 0 { 0.0 } else { 1.0 };
        }
        grid
    }

    /// On a single cube, each case gets one vertex at the midpoint of every edge that
    /// `EDGE_TABLE` flags and none elsewhere, and its triangles join exactly the edges
    /// `TRI_TABLE` lists, in order.
    #[test]
    fn every_case_on_a_single_cube_puts_vertices_on_the_flagged_edges() {
        let midpoint = |e: usize| {
            let [a, b] = EDGE_CORNERS[e].map(|c| CORNER_OFFSETS[c].map(|x| x as f32));
            0.5 * (Vec3::from(a) + Vec3::from(b))
        };
        for (case, &edges) in EDGE_TABLE.iter().enumerate() {
            let mesh = marching_cubes(&single_cube(case), 0.5).unwrap();
            let flagged = u32::from(edges);
            assert_eq!(
                mesh.vertices.len() as u32,
                flagged.count_ones(),
                "case {case}"
            );
            let edge_of: Vec<usize> = mesh
                .vertices
                .iter()
                .map(|&v| {
                    let hits: Vec<usize> = (0..12).filter(|&e| midpoint(e) == v).collect();
                    assert_eq!(hits.len(), 1, "case {case}: vertex {v} not on one edge");
                    assert!(
                        flagged & (1 << hits[0]) != 0,
                        "case {case}: edge {}",
                        hits[0]
                    );
                    hits[0]
                })
                .collect();
            let emitted: Vec<[usize; 3]> = mesh
                .triangles
                .iter()
                .map(|t| t.map(|v| edge_of[v as usize]))
                .collect();
            let listed: Vec<[usize; 3]> = triangle_edges(case).collect();
            assert_eq!(emitted, listed, "case {case}");
        }
    }

    /// Each case, embedded as the only non-outside cube in a grid of outside nodes, encloses its
    /// inside corners: a closed, consistently oriented mesh of positive volume.
    #[test]
    fn every_case_embedded_in_outside_nodes_is_closed() {
        for case in 0..255 {
            let mut grid = ScalarGrid::new(Vec3::ZERO, 1.0, [4, 4, 4]);
            for (corner, o) in CORNER_OFFSETS.iter().enumerate() {
                let n = grid.index(1 + o[0], 1 + o[1], 1 + o[2]);
                grid.values[n] = if case & (1 << corner) != 0 { 0.0 } else { 1.0 };
            }
            let mesh = marching_cubes(&grid, 0.5).unwrap();
            assert_watertight(&mesh, &format!("case {case}"));
            assert!(enclosed_volume(&mesh) > 0.0, "case {case}");
        }
        let all_outside = ScalarGrid::new(Vec3::ZERO, 1.0, [4, 4, 4]);
        assert_eq!(marching_cubes(&all_outside, 0.5).unwrap(), Mesh::default());
    }

    /// Where the inside region reaches the grid's faces (a liquid layer filling the bottom of
    /// the box, with a drop above it), the mesh is open only there: every boundary edge has
    /// both ends on one outer face of the grid, and orientation stays consistent.
    #[test]
    fn inside_region_touching_the_grid_leaves_boundary_edges_only_on_outer_faces() {
        let drop = Vec3::new(0.52, 0.47, 0.76);
        let grid = ScalarGrid::from_fn(Vec3::ZERO, 1.0 / 32.0, [33; 3], |p| {
            let s = ((0.5 - p.z) / 0.2).clamp(0.0, 1.0);
            s * s * (3.0 - 2.0 * s) + poly6((p - drop).length_squared(), 0.15)
        });
        let mesh = marching_cubes(&grid, 0.5).unwrap();
        assert!(is_consistently_oriented(&mesh));
        let boundary = boundary_edges(&mesh);
        assert!(!boundary.is_empty());
        let (lo, hi) = (grid.origin, grid.upper_corner());
        let faces_of = |p: Vec3| -> Vec<(usize, bool)> {
            (0..3)
                .flat_map(|axis| [(axis, false, lo[axis]), (axis, true, hi[axis])])
                .filter(|&(axis, _, plane)| p[axis] == plane)
                .map(|(axis, upper, _)| (axis, upper))
                .collect()
        };
        for [a, b] in boundary {
            let (pa, pb) = (mesh.vertices[a as usize], mesh.vertices[b as usize]);
            let shared = faces_of(pa).into_iter().any(|f| faces_of(pb).contains(&f));
            assert!(shared, "boundary edge {pa} - {pb} not on an outer face");
        }
    }

    /// Uniform liquid with a spherical bubble: a closed mesh whose normals point into the
    /// bubble (out of the liquid), so its signed volume is minus the bubble's.
    #[test]
    fn bubble_in_liquid_has_normals_into_the_bubble_and_negative_volume() {
        let grid = ScalarGrid::from_fn(Vec3::splat(-1.0), 1.0 / 32.0, [65; 3], |p| {
            1.0 - poly6((p - CENTRE).length_squared(), 0.75)
        });
        let radius = 0.75 * (1.0 - 0.5f32.cbrt()).sqrt();
        let mesh = marching_cubes(&grid, 0.5).unwrap();
        assert_watertight(&mesh, "bubble");
        let bubble = 4.0 / 3.0 * std::f32::consts::PI * radius.powi(3);
        let volume = enclosed_volume(&mesh);
        assert!(
            (volume + bubble).abs() < 0.01 * bubble,
            "{volume} vs -{bubble}"
        );
        for (v, n) in mesh.vertices.iter().zip(&mesh.normals) {
            assert!(n.dot(*v - CENTRE) < 0.0, "normal {n} at {v}");
        }
    }

    /// The case of cell `(i, j, k)` and the crossed-edge mask of node `(i, j, k)`, computed
    /// directly: the oracle for the span-packed classification.
    fn dense_case(grid: &ScalarGrid, iso: f32, [i, j, k]: [usize; 3]) -> u8 {
        let mut case = 0u8;
        for (corner, o) in CORNER_OFFSETS.iter().enumerate() {
            if is_outside(grid.value(i + o[0], j + o[1], k + o[2]), iso) {
                case |= 1 << corner;
            }
        }
        case
    }

    fn dense_mask(grid: &ScalarGrid, iso: f32, node: [usize; 3]) -> u8 {
        let here = is_outside(grid.value(node[0], node[1], node[2]), iso);
        let mut mask = 0u8;
        for axis in 0..3 {
            if node[axis] + 1 < grid.dims[axis] {
                let mut next = node;
                next[axis] += 1;
                if is_outside(grid.value(next[0], next[1], next[2]), iso) != here {
                    mask |= 1 << axis;
                }
            }
        }
        mask
    }

    /// The span-packed stages equal a pass over every node and cell: inside the spans the masks
    /// and cases are the direct ones, outside them every mask is 0 and every case 255, and the
    /// mesh has one vertex per crossed edge and the triangles of every case, all vertices used.
    /// On blobs, a bubble in liquid (rows inside from end to end) and a layer touching the x,
    /// y and z faces of the grid.
    #[test]
    fn span_packed_classification_equals_the_direct_one() {
        let layer = ScalarGrid::from_fn(Vec3::ZERO, 1.0 / 24.0, [25, 20, 22], |p| {
            (0.6 - p.z + 0.2 * (7.0 * p.x).sin() * p.y) / 0.1
        });
        let bubble = ScalarGrid::from_fn(Vec3::splat(-1.0), 1.0 / 16.0, [33; 3], |p| {
            1.0 - poly6((p - CENTRE).length_squared(), 0.75)
        });
        for (what, grid, iso) in [
            ("blobs", blob_grid(7, 40), 0.3),
            ("bubble", bubble, 0.5),
            ("layer", layer, 0.5),
        ] {
            let spans = Spans::of(&grid, iso);
            let masks = classify_edges(&grid, iso, &spans);
            let cases = classify_cells(&grid, iso, &spans);
            let [nx, ny, nz] = grid.dims;
            let mut crossed = 0;
            for k in 0..nz {
                for j in 0..ny {
                    let r = j + ny * k;
                    let span = spans.nodes[r];
                    for i in 0..nx {
                        let mask = dense_mask(&grid, iso, [i, j, k]);
                        crossed += mask.count_ones() as usize;
                        if (span.start as usize..span.end as usize).contains(&i) {
                            let packed = masks[spans.node_base[r] + i - span.start as usize];
                            assert_eq!(packed, mask, "{what}: node {i} {j} {k}");
                        } else {
                            assert_eq!(mask, 0, "{what}: node {i} {j} {k} outside its span");
                        }
                    }
                }
            }
            let [cx, cy, cz] = grid.cell_dims();
            let mut listed = 0;
            for k in 0..cz {
                for j in 0..cy {
                    let r = j + cy * k;
                    let span = spans.cells[r];
                    for i in 0..cx {
                        let case = dense_case(&grid, iso, [i, j, k]);
                        listed += usize::from(CASE_TRIANGLES[usize::from(case)]);
                        if (span.start as usize..span.end as usize).contains(&i) {
                            let packed = cases[spans.cell_base[r] + i - span.start as usize];
                            assert_eq!(packed, case, "{what}: cell {i} {j} {k}");
                        } else {
                            assert_eq!(case, 255, "{what}: cell {i} {j} {k} outside its span");
                        }
                    }
                }
            }
            let mesh = marching_cubes(&grid, iso).unwrap();
            assert!(listed > 500, "{what}: {listed} triangles");
            assert_eq!(mesh.triangles.len(), listed, "{what}");
            assert_eq!(mesh.vertices.len(), crossed, "{what}");
            let (_, scanned) =
                exclusive_scan(&cases, |c| u32::from(CASE_TRIANGLES[usize::from(c)])).unwrap();
            assert_eq!(scanned as usize, listed, "{what}");
            let mut used = vec![false; mesh.vertices.len()];
            mesh.triangles
                .iter()
                .flatten()
                .for_each(|&v| used[v as usize] = true);
            assert!(used.iter().all(|&u| u), "{what}");
        }
    }

    /// The blocked parallel scan equals a sequential exclusive prefix sum, across block edges.
    #[test]
    fn exclusive_scan_matches_a_sequential_prefix_sum() {
        let mut rng = Lcg::new(3);
        let items: Vec<u8> = (0..3 * SCAN_BLOCK + 17)
            .map(|_| rng.uniform(0.0, 6.0) as u8)
            .collect();
        let (offsets, total) = exclusive_scan(&items, u32::from).unwrap();
        let mut running = 0;
        for (&o, &x) in offsets.iter().zip(&items) {
            assert_eq!(o, running);
            running += u32::from(x);
        }
        assert_eq!(total, running);
        assert_eq!(exclusive_scan(&[] as &[u8], u32::from), Ok((Vec::new(), 0)));
    }

    /// Counts whose sum passes `u32::MAX` give the sum instead of offsets that would wrap, and
    /// marching cubes turns it into an error that names what overflowed.
    #[test]
    fn a_total_beyond_u32_indices_is_an_error_not_a_wrap() {
        assert_eq!(
            exclusive_scan(&[u32::MAX, 0], |x| x),
            Ok((vec![0, u32::MAX], u32::MAX))
        );
        let total = 1u64 << 32;
        assert_eq!(exclusive_scan(&[u32::MAX, 1], |x| x), Err(total));
        let e = MeshTooLarge {
            what: "triangles",
            count: total,
        };
        let text = e.to_string();
        assert!(text.contains("4294967296 triangles"), "{text}");
        assert!(text.contains("coarser grid"), "{text}");
    }

    /// Nodes exactly at the level (a quantised field, with flat plateaus) would put several
    /// vertices on one node; the clamp `EDGE_T_EPS` keeps them apart, so the mesh stays closed
    /// with every triangle area above half the bound `0.87 (EDGE_T_EPS h)^2`, and the zero
    /// gradients of plateaus still give unit, outward normals.
    #[test]
    fn nodes_exactly_at_the_level_give_no_degenerate_triangles() {
        let grid = ScalarGrid::from_fn(Vec3::splat(-1.6), 0.1, [33; 3], |p| {
            let g = 0.5 + 0.9 * (RADIUS - (p - CENTRE).length());
            (8.0 * g).round().max(0.0) / 8.0
        });
        let at_level = grid.values.iter().filter(|&&v| v == 0.5).count();
        assert!(at_level > 100, "{at_level} nodes at the level");
        let mesh = marching_cubes(&grid, 0.5).unwrap();
        assert_watertight(&mesh, "quantised sphere");
        let min_area = 0.5 * (EDGE_T_EPS * grid.spacing).powi(2);
        assert_eq!(degenerate_triangles(&mesh, min_area), 0);
        let clamped = mesh.vertices.iter().any(|v| {
            let t = (*v - grid.origin) / grid.spacing;
            (t - t.round()).abs().max_element() < 1.01 * EDGE_T_EPS
        });
        assert!(clamped, "no vertex was clamped next to a node");
        for (v, n) in mesh.vertices.iter().zip(&mesh.normals) {
            assert!((n.length() - 1.0).abs() < 1e-4);
            assert!(n.dot(*v - CENTRE) > 0.0, "normal {n} at {v}");
        }
    }

    /// The output order is fixed by the scans, not by scheduling.
    #[test]
    fn output_is_identical_for_one_and_several_threads() {
        let grid = blob_grid(11, 48);
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool")
                .install(|| marching_cubes(&grid, 0.3).unwrap())
        };
        let serial = run(1);
        assert!(!serial.triangles.is_empty());
        assert_eq!(serial, run(4));
    }

    #[test]
    fn grids_without_cells_give_an_empty_mesh() {
        let mut flat = ScalarGrid::new(Vec3::ZERO, 1.0, [5, 5, 1]);
        flat.values[12] = 1.0;
        assert_eq!(marching_cubes(&flat, 0.5).unwrap(), Mesh::default());
        assert!(classify_cells(&flat, 0.5, &Spans::of(&flat, 0.5)).is_empty());
    }
}
