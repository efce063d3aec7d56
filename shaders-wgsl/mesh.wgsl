// mesh.wgsl: the liquid surface of paper §3.5 on the device (src/mesh/device.rs lists the
// stages): the fluid's bounds, the surface field phi of Eq. 12 at the nodes of a grid
// (src/mesh/surface_field.rs), and marching cubes over every node (src/mesh/marching_cubes.rs):
// classify, then (after two block scans of grid.wgsl) emit vertices and triangles at their
// scanned slots. One thread per particle or per node; no float atomics. The turbulence-aware
// surface of the vortex sub-particles sums phi over their splats instead (splat_field). The
// sparse path (src/mesh/device.rs lists its stages) marks the bricks of nodes the splats reach,
// compacts them, and runs the same field and marching cubes over their nodes only, a workgroup
// per brick and a thread per node; its tiled field (tiled_field, tiled_splat_field) gathers
// once per brick the splats that touch it into workgroup memory, over which each node sums.

@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> fluid_start: array<u32>;
@group(0) @binding(3) var<uniform> surface: SurfaceParams;
// The lowest corner's x, y, z, then the highest corner's, as ordered_bits.
@group(0) @binding(4) var<storage, read_write> bounds: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> phi_out: array<f32>;
@group(0) @binding(6) var<storage, read> phi: array<f32>;
// marching_tables() of src/mesh/device.rs.
@group(0) @binding(7) var<storage, read> tables: array<u32>;
// Per node: bits 0-2 its crossed +x, +y, +z edges, bits 8-15 the case of its cell.
@group(0) @binding(8) var<storage, read_write> classes_out: array<u32>;
@group(0) @binding(9) var<storage, read_write> vertex_counts: array<u32>;
@group(0) @binding(10) var<storage, read_write> triangle_counts: array<u32>;
@group(0) @binding(11) var<storage, read> classes: array<u32>;
@group(0) @binding(12) var<storage, read> vertex_offsets: array<u32>;
@group(0) @binding(13) var<storage, read> triangle_offsets: array<u32>;
@group(0) @binding(14) var<storage, read_write> vertices_out: array<f32>;
@group(0) @binding(15) var<storage, read_write> normals_out: array<f32>;
@group(0) @binding(16) var<storage, read_write> triangles_out: array<u32>;
@group(0) @binding(17) var<uniform> splat_params: SplatParams;
@group(0) @binding(18) var<storage, read> heads: array<SplatHead>;
// Per particle `slots` splats of subparticles.wgsl `subparticle_splats`: centre and support (w).
@group(0) @binding(19) var<storage, read> splats: array<vec4<f32>>;
// The sparse path's bricks, per brick in linear order (x fastest): 1 where some splat reaches.
@group(0) @binding(20) var<storage, read_write> brick_marks: array<atomic<u32>>;
// The exclusive scan of brick_marks, one past the last brick.
@group(0) @binding(21) var<storage, read> brick_offsets: array<u32>;
// Per brick its slot among the marked bricks, NO_BRICK where unmarked.
@group(0) @binding(22) var<storage, read_write> brick_slots_out: array<u32>;
@group(0) @binding(24) var<storage, read> brick_slots: array<u32>;
// Per slot its brick; entry surface.bricks.w holds the count of marked bricks.
@group(0) @binding(23) var<storage, read_write> brick_list_out: array<u32>;
@group(0) @binding(25) var<storage, read> brick_list: array<u32>;
// Per node of a marked brick (slot * BRICK_NODES + its index in the brick): its first vertex
// (bits 0-15) and first triangle (bits 16-31) counted from the brick's first.
@group(0) @binding(26) var<storage, read_write> node_offsets_out: array<u32>;
@group(0) @binding(29) var<storage, read> node_offsets: array<u32>;
// Per slot the brick's vertex and triangle counts, then (scanned) its first of each.
@group(0) @binding(27) var<storage, read_write> brick_vertex_totals: array<u32>;
@group(0) @binding(28) var<storage, read_write> brick_triangle_totals: array<u32>;
@group(0) @binding(30) var<storage, read> brick_vertex_offsets: array<u32>;
@group(0) @binding(31) var<storage, read> brick_triangle_offsets: array<u32>;

// Offsets into `tables` (TABLE_CORNERS, TABLE_EDGES, TABLE_TRIANGLES of src/mesh/device.rs).
const TABLE_CORNERS: u32 = 256u;
const TABLE_EDGES: u32 = 264u;
const TABLE_TRIANGLES: u32 = 276u;
// EDGE_T_EPS of src/mesh/marching_cubes.rs.
const EDGE_T_EPS: f32 = 1.0e-3;
// Nodes of a brick, the sparse path's workgroup.
const BRICK_NODES: u32 = SURFACE_BRICK * SURFACE_BRICK * SURFACE_BRICK;
// The slot of an unmarked brick.
const NO_BRICK: u32 = 0xffffffffu;

// ordered_bits of src/mesh/device.rs: u32 order is float order.
fn ordered_bits(x: f32) -> u32 {
    let bits = bitcast<u32>(x);
    if (bits >> 31u) == 1u {
        return ~bits;
    }
    return bits | 0x80000000u;
}

fn is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

var<workgroup> group_bounds: array<atomic<u32>, 6>;

// The lowest and highest finite fluid position: reduced in the workgroup, then one atomic per
// workgroup and slot.
@compute @workgroup_size(PARTICLE_WG)
fn fluid_bounds(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    if lid < 6u {
        atomicStore(&group_bounds[lid], select(0u, 0xffffffffu, lid < 3u));
    }
    workgroupBarrier();
    let i = linear_index(wid, nwg, lid, PARTICLE_WG);
    if i < params.n_fluid {
        let p = pos[i].xyz;
        if is_finite(p.x) && is_finite(p.y) && is_finite(p.z) {
            for (var a = 0u; a < 3u; a++) {
                atomicMin(&group_bounds[a], ordered_bits(p[a]));
                atomicMax(&group_bounds[a + 3u], ordered_bits(p[a]));
            }
        }
    }
    workgroupBarrier();
    if lid < 3u {
        atomicMin(&bounds[lid], atomicLoad(&group_bounds[lid]));
    } else if lid < 6u {
        atomicMax(&bounds[lid], atomicLoad(&group_bounds[lid]));
    }
}

fn node_coords(n: u32) -> vec3<u32> {
    let d = surface.dims;
    return vec3<u32>(n % d.x, (n / d.x) % d.y, n / (d.x * d.y));
}

fn node_position(c: vec3<u32>) -> vec3<f32> {
    return surface.origin.xyz + surface.cell * vec3<f32>(c);
}

// A splat's kernel, weight * W(r, h) with r^2 = r2, written as src/mesh/surface_field.rs
// `CubicSpline` writes it.
fn splat_kernel(r2: f32, h: f32, weight: f32) -> f32 {
    let scale = weight * 8.0 / (PI * h * h * h);
    let q = sqrt(r2) * (1.0 / h);
    let a = max(1.0 - q, 0.0);
    let b = max(0.5 - q, 0.0);
    return scale * (2.0 * a * a * a - 8.0 * b * b * b);
}

// Along one axis, the splats a node sums: choice 0 the particles themselves, 1 their images
// across the lower wall, 2 across the upper wall. mirrored() is the coordinate of the image
// (or of the node's own reflection, around which the particles with images near it lie).
fn mirrored(choice: u32, x: f32, lo: f32, hi: f32) -> f32 {
    if choice == 1u {
        return 2.0 * lo - x;
    } else if choice == 2u {
        return 2.0 * hi - x;
    }
    return x;
}

// Whether images of `choice` can reach a node at coordinate x: they lie beyond the wall.
fn images_reach(choice: u32, x: f32, lo: f32, hi: f32, support: f32) -> bool {
    if choice == 1u {
        return x - lo < support;
    } else if choice == 2u {
        return hi - x < support;
    }
    return true;
}

// Whether a particle at coordinate p has an image of `choice` (src/mesh/surface_field.rs
// `with_mirror_images`: inside the walls and within a support of that wall).
fn has_image(choice: u32, p: f32, lo: f32, hi: f32, support: f32) -> bool {
    if choice == 0u {
        return true;
    }
    let inside = p >= lo && p <= hi;
    if choice == 1u {
        return inside && p - lo < support;
    }
    return inside && hi - p < support;
}

// phi of Eq. 12 at node x: the splats of the particles, and with walls those of their
// mirror images, each gathered from the neighbour grid's cells around the node's reflection.
fn particle_field_at(x: vec3<f32>) -> f32 {
    let lo = surface.wall_min.xyz;
    let hi = surface.wall_max.xyz;
    let h = surface.support;
    let s2 = h * h;
    let choices = select(1u, 3u, surface.walls != 0u);
    var sum = 0.0;
    for (var cz = 0u; cz < choices; cz++) {
        if !images_reach(cz, x.z, lo.z, hi.z, h) {
            continue;
        }
        for (var cy = 0u; cy < choices; cy++) {
            if !images_reach(cy, x.y, lo.y, hi.y, h) {
                continue;
            }
            for (var cx = 0u; cx < choices; cx++) {
                if !images_reach(cx, x.x, lo.x, hi.x, h) {
                    continue;
                }
                let choice = vec3<u32>(cx, cy, cz);
                let around = mirrored3(choice, x, lo, hi);
                let cells = neighbour_block(around);
                for (var r = 0u; r < cell_rows(cells); r++) {
                    let row = row_keys(cells, r);
                    for (var j = fluid_start[row.x]; j < fluid_start[row.y]; j++) {
                        let p = pos[j].xyz;
                        if has_image3(choice, p, lo, hi, h) {
                            let d = x - mirrored3(choice, p, lo, hi);
                            let r2 = dot(d, d);
                            if r2 < s2 {
                                sum += splat_kernel(r2, h, surface.weight);
                            }
                        }
                    }
                }
            }
        }
    }
    return sum;
}

// phi of Eq. 12 at every node (particle_field_at).
@compute @workgroup_size(PARTICLE_WG)
fn surface_field(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let n = linear_index(wid, nwg, lid, PARTICLE_WG);
    if n >= surface.dims.w {
        return;
    }
    phi_out[n] = particle_field_at(node_position(node_coords(n)));
}

// The terms at node x of particle j's splats (subparticles.wgsl `subparticle_splats`), or of
// their mirror images of choices c.
fn particle_splats_at(x: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>, c: vec3<u32>, j: u32) -> f32 {
    let head = heads[j];
    let first = j * splat_params.slots;
    var sum = 0.0;
    for (var k = 0u; k < head.count.x + head.count.y; k++) {
        let q = splats[first + k];
        let h = q.w;
        if has_image3(c, q.xyz, lo, hi, h) {
            let d = x - mirrored3(c, q.xyz, lo, hi);
            let r2 = dot(d, d);
            if r2 < h * h {
                sum += splat_kernel(r2, h, select(head.weight.y, head.weight.x, k < head.count.x));
            }
        }
    }
    return sum;
}

// phi of Eq. 12 at node x over the vortex sub-particles' splats of Eq. 14 (paper §3.5,
// src/subparticles/device.rs), and with walls over their mirror images, gathered as
// particle_field_at gathers the particles' own: from the particles of the cells within the
// splats' reach of the node's reflection, the splats of each particle within the reach of it.
fn splat_field_at(x: vec3<f32>) -> f32 {
    let lo = surface.wall_min.xyz;
    let hi = surface.wall_max.xyz;
    // Level 0's support, the largest.
    let h = splat_params.level[0].y;
    let reach2 = splat_params.reach * splat_params.reach;
    let choices = select(1u, 3u, surface.walls != 0u);
    var sum = 0.0;
    for (var cz = 0u; cz < choices; cz++) {
        if !images_reach(cz, x.z, lo.z, hi.z, h) {
            continue;
        }
        for (var cy = 0u; cy < choices; cy++) {
            if !images_reach(cy, x.y, lo.y, hi.y, h) {
                continue;
            }
            for (var cx = 0u; cx < choices; cx++) {
                if !images_reach(cx, x.x, lo.x, hi.x, h) {
                    continue;
                }
                let choice = vec3<u32>(cx, cy, cz);
                let around = mirrored3(choice, x, lo, hi);
                let cells = reach_block(around, splat_params.reach);
                for (var r = 0u; r < cell_rows(cells); r++) {
                    let row = row_keys(cells, r);
                    for (var j = fluid_start[row.x]; j < fluid_start[row.y]; j++) {
                        let d = around - pos[j].xyz;
                        if dot(d, d) < reach2 {
                            sum += particle_splats_at(x, lo, hi, choice, j);
                        }
                    }
                }
            }
        }
    }
    return sum;
}

// phi of Eq. 12 at every node over the sub-particles' splats (splat_field_at).
@compute @workgroup_size(PARTICLE_WG)
fn splat_field(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let n = linear_index(wid, nwg, lid, PARTICLE_WG);
    if n >= surface.dims.w {
        return;
    }
    phi_out[n] = splat_field_at(node_position(node_coords(n)));
}

// is_outside of src/mesh/marching_cubes.rs: strictly below the level.
fn is_outside(v: f32) -> bool {
    return v < surface.iso;
}

// The linear index step of each axis.
fn axis_stride(axis: u32) -> u32 {
    let d = surface.dims;
    return select(select(d.x * d.y, d.x, axis == 1u), 1u, axis == 0u);
}

// Bits 0-2 of a node offset (the tables' encoding) as a linear index step.
fn offset_stride(bits: u32) -> u32 {
    return (bits & 1u) + ((bits >> 1u) & 1u) * axis_stride(1u) + ((bits >> 2u) & 1u) * axis_stride(2u);
}

// Per node: which of its +x, +y, +z edges join an inside and an outside node, and the case of
// the cell it is the lowest corner of (0, no triangle, where it is on the grid's upper faces);
// their vertex and triangle counts for the scans.
@compute @workgroup_size(PARTICLE_WG)
fn classify(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let n = linear_index(wid, nwg, lid, PARTICLE_WG);
    if n >= surface.dims.w {
        return;
    }
    let c = node_coords(n);
    let d = surface.dims.xyz;
    let here = is_outside(phi[n]);
    var mask = 0u;
    for (var axis = 0u; axis < 3u; axis++) {
        if c[axis] + 1u < d[axis] && is_outside(phi[n + axis_stride(axis)]) != here {
            mask |= 1u << axis;
        }
    }
    var case_index = 0u;
    if all(c + vec3<u32>(1u) < d) {
        for (var corner = 0u; corner < 8u; corner++) {
            if is_outside(phi[n + offset_stride(tables[TABLE_CORNERS + corner])]) {
                case_index |= 1u << corner;
            }
        }
    }
    classes_out[n] = mask | (case_index << 8u);
    vertex_counts[n] = countOneBits(mask);
    triangle_counts[n] = tables[case_index];
}

// The field's gradient at node n of coordinates c by central differences, one-sided on the
// grid's faces (src/mesh/grid_field.rs `ScalarGrid::gradient`).
fn gradient(n: u32, c: vec3<u32>) -> vec3<f32> {
    let d = surface.dims.xyz;
    var g = vec3<f32>(0.0);
    for (var axis = 0u; axis < 3u; axis++) {
        let stride = axis_stride(axis);
        let lo = select(c[axis], c[axis] - 1u, c[axis] > 0u);
        let hi = min(c[axis] + 1u, d[axis] - 1u);
        if hi > lo {
            let base = n - c[axis] * stride;
            let rise = phi[base + hi * stride] - phi[base + lo * stride];
            g[axis] = rise / (f32(hi - lo) * surface.cell);
        }
    }
    return g;
}

// The vertex on the crossed edge from node c along `axis` (src/mesh/marching_cubes.rs
// `edge_vertex`), phi va and vb and the field's gradients ga and gb at its two ends, at `slot`.
fn write_edge_vertex(slot: u32, c: vec3<u32>, axis: u32, va: f32, vb: f32, ga: vec3<f32>, gb: vec3<f32>) {
    let t = clamp((surface.iso - va) / (vb - va), EDGE_T_EPS, 1.0 - EDGE_T_EPS);
    var unit = vec3<f32>(0.0);
    unit[axis] = 1.0;
    let position = node_position(c) + unit * (t * surface.cell);
    let g = -mix(ga, gb, t);
    let len = length(g);
    var normal = select(unit, -unit, is_outside(va));
    if len > 0.0 && len < 3.0e38 {
        normal = g * (1.0 / len);
    }
    for (var k = 0u; k < 3u; k++) {
        vertices_out[3u * slot + k] = position[k];
        normals_out[3u * slot + k] = normal[k];
    }
}

// The vertex of every crossed edge leaving a node, at the node's scanned slot, +x, +y, +z in
// order.
@compute @workgroup_size(PARTICLE_WG)
fn emit_vertices(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let n = linear_index(wid, nwg, lid, PARTICLE_WG);
    if n >= surface.dims.w {
        return;
    }
    let mask = classes[n] & 7u;
    if mask == 0u {
        return;
    }
    let c = node_coords(n);
    let va = phi[n];
    let ga = gradient(n, c);
    var slot = vertex_offsets[n];
    for (var axis = 0u; axis < 3u; axis++) {
        if (mask & (1u << axis)) == 0u {
            continue;
        }
        let b = n + axis_stride(axis);
        var next = c;
        next[axis] += 1u;
        write_edge_vertex(slot, c, axis, va, phi[b], ga, gradient(b, next));
        slot += 1u;
    }
}

// The triangles of every cell at the cell's scanned slot, in table order; each corner is the
// vertex its node emitted on that edge (src/mesh/marching_cubes.rs `VertexLookup`).
@compute @workgroup_size(PARTICLE_WG)
fn emit_triangles(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let n = linear_index(wid, nwg, lid, PARTICLE_WG);
    if n >= surface.dims.w {
        return;
    }
    let case_index = classes[n] >> 8u;
    let count = tables[case_index];
    let first = triangle_offsets[n];
    for (var e = 0u; e < 3u * count; e++) {
        let edge = tables[TABLE_EDGES + tables[TABLE_TRIANGLES + 16u * case_index + e]];
        let m = n + offset_stride(edge);
        let axis = edge >> 3u;
        let below = classes[m] & ((1u << axis) - 1u);
        triangles_out[3u * first + e] = vertex_offsets[m] + countOneBits(below);
    }
}

// ------------------------------------------------------------------ the sparse path (bricks)

// Every particle flags the bricks holding the nodes from one below the first node within its
// splats' reach to the last, clipped to the grid (SurfaceParams::brick_span of
// src/mesh/device.rs): phi is 0 in every other brick, and every cell or edge with a corner of
// phi > 0 has its lowest node in a flagged brick.
@compute @workgroup_size(PARTICLE_WG)
fn mark_bricks(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid, PARTICLE_WG);
    if i >= params.n_fluid {
        return;
    }
    let p = pos[i].xyz;
    if !(is_finite(p.x) && is_finite(p.y) && is_finite(p.z)) {
        return;
    }
    let origin = surface.origin.xyz;
    let top = vec3<f32>(surface.dims.xyz) - 1.0;
    let lo = floor((p - surface.reach - origin) / surface.cell) - 1.0;
    let hi = ceil((p + surface.reach - origin) / surface.cell);
    if any(hi < vec3<f32>(0.0)) || any(lo > top) {
        return;
    }
    let first = vec3<u32>(clamp(lo, vec3<f32>(0.0), top)) / SURFACE_BRICK;
    let last = vec3<u32>(clamp(hi, vec3<f32>(0.0), top)) / SURFACE_BRICK;
    let bd = surface.bricks;
    for (var z = first.z; z <= last.z; z++) {
        for (var y = first.y; y <= last.y; y++) {
            for (var x = first.x; x <= last.x; x++) {
                atomicStore(&brick_marks[x + bd.x * (y + bd.y * z)], 1u);
            }
        }
    }
}

// Per brick (and one past the last): its slot among the marked bricks from the scanned marks,
// the list of marked bricks by slot, and after them their count.
@compute @workgroup_size(PARTICLE_WG)
fn compact_bricks(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let b = linear_index(wid, nwg, lid, PARTICLE_WG);
    let bricks = surface.bricks.w;
    if b > bricks {
        return;
    }
    let slot = brick_offsets[b];
    if b == bricks {
        brick_list_out[bricks] = slot;
    } else if brick_offsets[b + 1u] > slot {
        brick_slots_out[b] = slot;
        brick_list_out[slot] = b;
    } else {
        brick_slots_out[b] = NO_BRICK;
    }
}

// The coordinates of node `lid` (x fastest) of brick b.
fn brick_node(b: u32, lid: u32) -> vec3<u32> {
    let bd = surface.bricks;
    let brick = vec3<u32>(b % bd.x, (b / bd.x) % bd.y, b / (bd.x * bd.y));
    let within = vec3<u32>(
        lid % SURFACE_BRICK,
        (lid / SURFACE_BRICK) % SURFACE_BRICK,
        lid / (SURFACE_BRICK * SURFACE_BRICK),
    );
    return brick * SURFACE_BRICK + within;
}

// Where node c's phi, class and offsets lie (slot * BRICK_NODES + its index in the brick), or
// NO_BRICK where its brick is unmarked.
fn stored_at(c: vec3<u32>) -> u32 {
    let b = c / SURFACE_BRICK;
    let bd = surface.bricks;
    let slot = brick_slots[b.x + bd.x * (b.y + bd.y * b.z)];
    if slot == NO_BRICK {
        return NO_BRICK;
    }
    let l = c % SURFACE_BRICK;
    return slot * BRICK_NODES + l.x + SURFACE_BRICK * (l.y + SURFACE_BRICK * l.z);
}

// The true phi at node c of the grid: 0 in an unmarked brick, which no splat reaches.
fn brick_phi(c: vec3<u32>) -> f32 {
    let at = stored_at(c);
    if at == NO_BRICK {
        return 0.0;
    }
    return phi[at];
}

// phi at the nodes of the marked bricks (0 past the grid's upper faces), a workgroup per brick
// striding over the marked bricks, whose count follows their list.
@compute @workgroup_size(BRICK_NODES)
fn brick_field(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let count = brick_list[surface.bricks.w];
    for (var s = wid.y * nwg.x + wid.x; s < count; s += nwg.x * nwg.y) {
        let c = brick_node(brick_list[s], lid);
        var value = 0.0;
        if all(c < surface.dims.xyz) {
            value = particle_field_at(node_position(c));
        }
        phi_out[s * BRICK_NODES + lid] = value;
    }
}

// As brick_field, over the sub-particles' splats.
@compute @workgroup_size(BRICK_NODES)
fn brick_splat_field(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let count = brick_list[surface.bricks.w];
    for (var s = wid.y * nwg.x + wid.x; s < count; s += nwg.x * nwg.y) {
        let c = brick_node(brick_list[s], lid);
        var value = 0.0;
        if all(c < surface.dims.xyz) {
            value = splat_field_at(node_position(c));
        }
        phi_out[s * BRICK_NODES + lid] = value;
    }
}

// The vertex and triangle counts (bits 0-15, 16-31) of the brick's nodes, scanned.
var<workgroup> brick_counts: array<u32, BRICK_NODES>;

// classify over the nodes of the marked bricks: each node's crossed edges and its cell's case
// from the true phi of every corner, also those in the neighbouring bricks, then its first
// vertex and triangle within the brick (a workgroup scan) and the brick's totals.
@compute @workgroup_size(BRICK_NODES)
fn classify_bricks(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let count = brick_list[surface.bricks.w];
    let d = surface.dims.xyz;
    for (var s = wid.y * nwg.x + wid.x; s < count; s += nwg.x * nwg.y) {
        let c = brick_node(brick_list[s], lid);
        let at = s * BRICK_NODES + lid;
        var node_class = 0u;
        if all(c < d) {
            let here = is_outside(phi[at]);
            var mask = 0u;
            for (var axis = 0u; axis < 3u; axis++) {
                var next = c;
                next[axis] += 1u;
                if next[axis] < d[axis] && is_outside(brick_phi(next)) != here {
                    mask |= 1u << axis;
                }
            }
            var case_index = 0u;
            if all(c + vec3<u32>(1u) < d) {
                for (var corner = 0u; corner < 8u; corner++) {
                    let o = tables[TABLE_CORNERS + corner];
                    let at_corner = c + vec3<u32>(o & 1u, (o >> 1u) & 1u, (o >> 2u) & 1u);
                    if is_outside(brick_phi(at_corner)) {
                        case_index |= 1u << corner;
                    }
                }
            }
            node_class = mask | (case_index << 8u);
        }
        classes_out[at] = node_class;
        let counts = countOneBits(node_class & 7u) | (tables[node_class >> 8u] << 16u);
        brick_counts[lid] = counts;
        workgroupBarrier();
        // Hillis-Steele inclusive scan of the nodes' counts.
        for (var offset = 1u; offset < BRICK_NODES; offset <<= 1u) {
            var left = 0u;
            if lid >= offset {
                left = brick_counts[lid - offset];
            }
            workgroupBarrier();
            brick_counts[lid] += left;
            workgroupBarrier();
        }
        node_offsets_out[at] = brick_counts[lid] - counts;
        if lid == BRICK_NODES - 1u {
            brick_vertex_totals[s] = brick_counts[lid] & 0xffffu;
            brick_triangle_totals[s] = brick_counts[lid] >> 16u;
        }
        workgroupBarrier();
    }
}

// The field's gradient at node c as `gradient` takes it, from the true phi of its neighbours.
fn brick_gradient(c: vec3<u32>) -> vec3<f32> {
    let d = surface.dims.xyz;
    var g = vec3<f32>(0.0);
    for (var axis = 0u; axis < 3u; axis++) {
        let lo = select(c[axis], c[axis] - 1u, c[axis] > 0u);
        let hi = min(c[axis] + 1u, d[axis] - 1u);
        if hi > lo {
            var below = c;
            below[axis] = lo;
            var above = c;
            above[axis] = hi;
            g[axis] = (brick_phi(above) - brick_phi(below)) / (f32(hi - lo) * surface.cell);
        }
    }
    return g;
}

// emit_vertices and emit_triangles over the nodes of the marked bricks: a node's vertices
// and its cell's triangles at the brick's first (scanned) plus the node's offset within it; a
// triangle's corner is the vertex of the node that owns its edge, which lies in a marked
// brick (one end of a crossed edge has phi > 0).
@compute @workgroup_size(BRICK_NODES)
fn emit_bricks(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let count = brick_list[surface.bricks.w];
    for (var s = wid.y * nwg.x + wid.x; s < count; s += nwg.x * nwg.y) {
        let at = s * BRICK_NODES + lid;
        let node_class = classes[at];
        if node_class == 0u {
            continue;
        }
        let c = brick_node(brick_list[s], lid);
        let within = node_offsets[at];
        let mask = node_class & 7u;
        if mask != 0u {
            let va = phi[at];
            let ga = brick_gradient(c);
            var slot = brick_vertex_offsets[s] + (within & 0xffffu);
            for (var axis = 0u; axis < 3u; axis++) {
                if (mask & (1u << axis)) == 0u {
                    continue;
                }
                var next = c;
                next[axis] += 1u;
                write_edge_vertex(slot, c, axis, va, brick_phi(next), ga, brick_gradient(next));
                slot += 1u;
            }
        }
        let case_index = node_class >> 8u;
        let first = brick_triangle_offsets[s] + (within >> 16u);
        for (var e = 0u; e < 3u * tables[case_index]; e++) {
            let edge = tables[TABLE_EDGES + tables[TABLE_TRIANGLES + 16u * case_index + e]];
            let m = stored_at(c + vec3<u32>(edge & 1u, (edge >> 1u) & 1u, (edge >> 2u) & 1u));
            let below = classes[m] & ((1u << (edge >> 3u)) - 1u);
            let owned = brick_vertex_offsets[m / BRICK_NODES] + (node_offsets[m] & 0xffffu);
            triangles_out[3u * first + e] = owned + countOneBits(below);
        }
    }
}

// ------------------------------------------------- the sparse path's shared gather (tiles)
// gather_tiled of kernels-cuda/mesh.cu step for step, its block scans those of a workgroup
// (brick_scan). tiled_field and tiled_splat_field each
// write its loop: a pipeline's bind group layout follows every global its entry point's calls
// name, so one function with a constant bool would have tiled_field bind the splats' buffers;
// what does not touch them is shared below.

// Threads of a run of brick_scan (a row of the brick's nodes), and the runs of a brick.
const SCAN_RUN: u32 = SURFACE_BRICK;
const SCAN_RUNS: u32 = BRICK_NODES / SCAN_RUN;

// What a workgroup of tiled_field holds (TileMemory of kernels-cuda/mesh.cu): the splats of
// the tile (their image centres and supports, weights and owners), the positions of the
// chunk's candidate particles, and per row of cells of the walk its end in the walk's flat
// order and its first particle less its start there.
var<workgroup> tile_at: array<vec4<f32>, TILE_SPLATS>;
var<workgroup> tile_weight: array<f32, TILE_SPLATS>;
var<workgroup> tile_owner: array<u32, TILE_SPLATS>;
var<workgroup> tile_candidate: array<vec4<f32>, BRICK_NODES>;
var<workgroup> tile_row_end: array<u32, BRICK_NODES>;
var<workgroup> tile_row_shift: array<u32, BRICK_NODES>;
// brick_scan's values and its runs' totals.
var<workgroup> scan_values: array<u32, BRICK_NODES>;
var<workgroup> scan_runs: array<u32, SCAN_RUNS>;

// The inclusive scan of v over the workgroup's BRICK_NODES threads into *inclusive, and the
// workgroup's total, the same in every thread: each run of SCAN_RUN threads summed from
// scan_values, then the runs' totals before it from one workgroupUniformLoad. A scan's writes
// come after every read of the scan before it: those of scan_values before its load's
// barrier, those of scan_runs in the load.
fn brick_scan(lid: u32, v: u32, inclusive: ptr<function, u32>) -> u32 {
    scan_values[lid] = v;
    workgroupBarrier();
    let run = lid / SCAN_RUN;
    var sum = 0u;
    for (var k = run * SCAN_RUN; k <= lid; k++) {
        sum += scan_values[k];
    }
    if lid % SCAN_RUN == SCAN_RUN - 1u {
        scan_runs[run] = sum;
    }
    let runs = workgroupUniformLoad(&scan_runs);
    var total = 0u;
    for (var r = 0u; r < SCAN_RUNS; r++) {
        if r < run {
            sum += runs[r];
        }
        total += runs[r];
    }
    *inclusive = sum;
    return total;
}

// A particle's splats that pass the box tests, bit k for splat k, in two words (WGSL has no
// 64-bit integer; splat_slots(MAX_LEVELS) = 48 fit).
fn with_splat(bits: vec2<u32>, k: u32) -> vec2<u32> {
    if k < 32u {
        return bits | vec2<u32>(1u << k, 0u);
    }
    return bits | vec2<u32>(0u, 1u << (k - 32u));
}

// The lowest splat of a non-empty set.
fn first_splat(bits: vec2<u32>) -> u32 {
    if bits.x != 0u {
        return firstTrailingBit(bits.x);
    }
    return 32u + firstTrailingBit(bits.y);
}

// The set less its lowest splat.
fn without_first(bits: vec2<u32>) -> vec2<u32> {
    if bits.x != 0u {
        return vec2<u32>(bits.x & (bits.x - 1u), bits.y);
    }
    return vec2<u32>(0u, bits.y & (bits.y - 1u));
}

fn splat_count(bits: vec2<u32>) -> u32 {
    return countOneBits(bits.x) + countOneBits(bits.y);
}

// The squared distance from x to the box [lo, hi].
fn box_distance2(lo: vec3<f32>, hi: vec3<f32>, x: vec3<f32>) -> f32 {
    let d = max(max(lo - x, x - hi), vec3<f32>(0.0));
    return dot(d, d);
}

// Whether a splat or particle at x within r of the box [lo, hi] (widened by TILE_MARGIN).
fn touches_box(lo: vec3<f32>, hi: vec3<f32>, x: vec3<f32>, r: f32) -> bool {
    let wide = r * (1.0 + TILE_MARGIN);
    return box_distance2(lo, hi, x) < wide * wide;
}

fn mirrored3(choice: vec3<u32>, x: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(
        mirrored(choice.x, x.x, lo.x, hi.x),
        mirrored(choice.y, x.y, lo.y, hi.y),
        mirrored(choice.z, x.z, lo.z, hi.z),
    );
}

fn has_image3(choice: vec3<u32>, q: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>, support: f32) -> bool {
    return has_image(choice.x, q.x, lo.x, hi.x, support) && has_image(choice.y, q.y, lo.y, hi.y, support)
        && has_image(choice.z, q.z, lo.z, hi.z, support);
}

// Whether a node at x inside the grid takes the images of `choice` (images_reach on each axis
// for the support h).
fn takes_choice(inside: bool, choice: vec3<u32>, x: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>, h: f32) -> bool {
    return inside && images_reach(choice.z, x.z, lo.z, hi.z, h) && images_reach(choice.y, x.y, lo.y, hi.y, h)
        && images_reach(choice.x, x.x, lo.x, hi.x, h);
}

// Whether some node of the brick from box_lo to box_hi takes the mirror choice: images_reach
// holds more the nearer a node lies to its wall, so the brick's node nearest each wall decides
// (its highest node may lie past the grid: that only walks a choice no node takes).
fn brick_takes_choice(choice: vec3<u32>, box_lo: vec3<f32>, box_hi: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>, h: f32) -> bool {
    return takes_choice(true, choice, select(box_lo, box_hi, choice == vec3<u32>(2u)), lo, hi, h);
}

// The box of the brick's nodes from box_lo to box_hi reflected by `choice`.
struct TileBox {
    lo: vec3<f32>,
    hi: vec3<f32>,
}

fn reflected_box(choice: vec3<u32>, box_lo: vec3<f32>, box_hi: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>) -> TileBox {
    let e0 = mirrored3(choice, box_lo, lo, hi);
    let e1 = mirrored3(choice, box_hi, lo, hi);
    return TileBox(min(e0, e1), max(e0, e1));
}


// Rows first_row .. first_row + BRICK_NODES - 1 of the walk's cells, a row per thread: per
// row its end in the walk's flat order and its first particle less its start there, into
// tile_row_end and tile_row_shift; returns the rows' particles, the same in every thread.
fn tile_rows(lid: u32, cells: CellBlock, first_row: u32) -> u32 {
    let r = first_row + lid;
    var a = 0u;
    var len = 0u;
    if r < cell_rows(cells) {
        let keys = row_keys(cells, r);
        a = fluid_start[keys.x];
        len = fluid_start[keys.y] - a;
    }
    var end = 0u;
    let total = brick_scan(lid, len, &end);
    tile_row_end[lid] = end;
    tile_row_shift[lid] = a - (end - len);
    workgroupBarrier();
    return total;
}

// The particle at f of the walk's flat order, in the row holding f: the first whose end lies
// past it.
fn tile_particle(f: u32) -> u32 {
    var row = 0u;
    for (var half = BRICK_NODES / 2u; half > 0u; half >>= 1u) {
        if tile_row_end[row + half - 1u] <= f {
            row += half;
        }
    }
    return f + tile_row_shift[row];
}

// A node's terms at x over the `held` splats of the tile, particles' own splats, each added to
// *sum as particle_field_at adds it.
fn sum_tile_plain(held: u32, x: vec3<f32>, sum: ptr<function, f32>) {
    for (var e = 0u; e < held; e++) {
        let splat = tile_at[e];
        let d = x - splat.xyz;
        let r2 = dot(d, d);
        if r2 < splat.w * splat.w {
            *sum += splat_kernel(r2, splat.w, tile_weight[e]);
        }
    }
}

// A node's terms at x over the `held` sub-particle splats of the tile, with exactly its own
// gather's tests (splat_field_at): the particle's reach test against its owner's position from
// `around`, the node's reflection, then each splat's; a particle's splats summed into *partial
// as particle_splats_at sums them, added to *sum at the particle's last entry.
fn sum_tile_splats(
    held: u32,
    x: vec3<f32>,
    around: vec3<f32>,
    reach2: f32,
    partial: ptr<function, f32>,
    sum: ptr<function, f32>,
) {
    for (var e = 0u; e < held; e++) {
        let splat = tile_at[e];
        let owner = tile_owner[e];
        let o = around - tile_candidate[owner & ~LAST_OF_PARTICLE].xyz;
        if dot(o, o) < reach2 {
            let d = x - splat.xyz;
            let r2 = dot(d, d);
            if r2 < splat.w * splat.w {
                *partial += splat_kernel(r2, splat.w, tile_weight[e]);
            }
        }
        if (owner & LAST_OF_PARTICLE) != 0u {
            *sum += *partial;
            *partial = 0.0;
        }
    }
}

// phi of Eq. 12 at the nodes of the marked bricks with the gather shared by a brick's nodes
// (the sparse path's tiled field, WAVESPH_SURFACE_BRICKS=tiled): per brick and mirror choice,
// the workgroup walks once the cells within the splats' reach of the brick's box (around its
// reflection), in chunks of a particle per thread, keeps in workgroup memory the particles
// whose support touches the box, and every node sums those. A node takes exactly the terms
// of its own gather (particle_field_at: the same particle tests) in the same order, the
// walk's order of cells and particles, so phi is the per-node field's.
@compute @workgroup_size(BRICK_NODES)
fn tiled_field(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let lo = surface.wall_min.xyz;
    let hi = surface.wall_max.xyz;
    let h = surface.support;
    let choices = select(1u, 3u, surface.walls != 0u);
    let count = brick_list[surface.bricks.w];
    for (var s = wid.y * nwg.x + wid.x; s < count; s += nwg.x * nwg.y) {
        let brick = brick_list[s];
        let c = brick_node(brick, lid);
        let x = node_position(c);
        let inside = all(c < surface.dims.xyz);
        let box_lo = node_position(brick_node(brick, 0u));
        let box_hi = node_position(brick_node(brick, BRICK_NODES - 1u));
        var sum = 0.0;
        for (var cz = 0u; cz < choices; cz++) {
            for (var cy = 0u; cy < choices; cy++) {
                for (var cx = 0u; cx < choices; cx++) {
                    let choice = vec3<u32>(cx, cy, cz);
                    let mine = takes_choice(inside, choice, x, lo, hi, h);
                    if !brick_takes_choice(choice, box_lo, box_hi, lo, hi, h) {
                        continue;
                    }
                    let reflected = reflected_box(choice, box_lo, box_hi, lo, hi);
                    let cells = box_reach_block(reflected.lo, reflected.hi, h);
                    let rows = cell_rows(cells);
                    for (var first_row = 0u; first_row < rows; first_row += BRICK_NODES) {
                        let total = tile_rows(lid, cells, first_row);
                        for (var base = 0u; base < total; base += BRICK_NODES) {
                            let f = base + lid;
                            var passing = vec2<u32>(0u);
                            var q = vec3<f32>(0.0);
                            if f < total {
                                q = pos[tile_particle(f)].xyz;
                                if has_image3(choice, q, lo, hi, h)
                                    && touches_box(box_lo, box_hi, mirrored3(choice, q, lo, hi), h) {
                                    passing = vec2<u32>(1u, 0u);
                                }
                            }
                            let mine_count = splat_count(passing);
                            var last = 0u;
                            let kept = brick_scan(lid, mine_count, &last);
                            for (var window = 0u; window < kept; window += TILE_SPLATS) {
                                let e = last - mine_count;
                                if mine_count != 0u && e >= window && e < window + TILE_SPLATS {
                                    let at = e - window;
                                    tile_at[at] = vec4<f32>(mirrored3(choice, q, lo, hi), h);
                                    tile_weight[at] = surface.weight;
                                    tile_owner[at] = lid | LAST_OF_PARTICLE;
                                }
                                workgroupBarrier();
                                if mine {
                                    sum_tile_plain(min(kept - window, TILE_SPLATS), x, &sum);
                                }
                                workgroupBarrier();
                            }
                        }
                    }
                }
            }
        }
        phi_out[s * BRICK_NODES + lid] = select(0.0, sum, inside);
    }
}

// As tiled_field, over the sub-particles' splats: a candidate particle within their reach of
// the box keeps those of its splats that have an image of the choice touching the box, and a
// node sums them with splat_field_at's tests (the particle's reach from the node's
// reflection, each splat's support), each particle's splats summed apart.
@compute @workgroup_size(BRICK_NODES)
fn tiled_splat_field(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let lo = surface.wall_min.xyz;
    let hi = surface.wall_max.xyz;
    // The support images_reach tests (level 0's, the largest) and the reach of a particle's
    // splats from its centre.
    let h = splat_params.level[0].y;
    let reach = splat_params.reach;
    let reach2 = reach * reach;
    let choices = select(1u, 3u, surface.walls != 0u);
    let count = brick_list[surface.bricks.w];
    for (var s = wid.y * nwg.x + wid.x; s < count; s += nwg.x * nwg.y) {
        let brick = brick_list[s];
        let c = brick_node(brick, lid);
        let x = node_position(c);
        let inside = all(c < surface.dims.xyz);
        let box_lo = node_position(brick_node(brick, 0u));
        let box_hi = node_position(brick_node(brick, BRICK_NODES - 1u));
        var sum = 0.0;
        for (var cz = 0u; cz < choices; cz++) {
            for (var cy = 0u; cy < choices; cy++) {
                for (var cx = 0u; cx < choices; cx++) {
                    let choice = vec3<u32>(cx, cy, cz);
                    let mine = takes_choice(inside, choice, x, lo, hi, h);
                    if !brick_takes_choice(choice, box_lo, box_hi, lo, hi, h) {
                        continue;
                    }
                    let around = mirrored3(choice, x, lo, hi);
                    let reflected = reflected_box(choice, box_lo, box_hi, lo, hi);
                    let cells = box_reach_block(reflected.lo, reflected.hi, reach);
                    let rows = cell_rows(cells);
                    // The node's sum over the splats of the particle it is at.
                    var partial = 0.0;
                    for (var first_row = 0u; first_row < rows; first_row += BRICK_NODES) {
                        let total = tile_rows(lid, cells, first_row);
                        for (var base = 0u; base < total; base += BRICK_NODES) {
                            let f = base + lid;
                            var passing = vec2<u32>(0u);
                            var j = 0u;
                            var q = vec3<f32>(0.0);
                            var head = SplatHead();
                            if f < total {
                                j = tile_particle(f);
                                q = pos[j].xyz;
                                if touches_box(reflected.lo, reflected.hi, q, reach) {
                                    head = heads[j];
                                    for (var k = 0u; k < head.count.x + head.count.y; k++) {
                                        let sp = splats[j * splat_params.slots + k];
                                        if has_image3(choice, sp.xyz, lo, hi, sp.w)
                                            && touches_box(box_lo, box_hi, mirrored3(choice, sp.xyz, lo, hi), sp.w) {
                                            passing = with_splat(passing, k);
                                        }
                                    }
                                }
                            }
                            let mine_count = splat_count(passing);
                            var last = 0u;
                            let kept = brick_scan(lid, mine_count, &last);
                            tile_candidate[lid] = vec4<f32>(q, 0.0);
                            for (var window = 0u; window < kept; window += TILE_SPLATS) {
                                var e = last - mine_count;
                                for (var left = passing; any(left != vec2<u32>(0u)); e++) {
                                    let k = first_splat(left);
                                    left = without_first(left);
                                    if e < window || e >= window + TILE_SPLATS {
                                        continue;
                                    }
                                    let at = e - window;
                                    let sp = splats[j * splat_params.slots + k];
                                    tile_at[at] = vec4<f32>(mirrored3(choice, sp.xyz, lo, hi), sp.w);
                                    tile_weight[at] = select(head.weight.y, head.weight.x, k < head.count.x);
                                    let last_of_particle = all(left == vec2<u32>(0u));
                                    tile_owner[at] = lid | select(0u, LAST_OF_PARTICLE, last_of_particle);
                                }
                                workgroupBarrier();
                                if mine {
                                    sum_tile_splats(min(kept - window, TILE_SPLATS), x, around, reach2, &partial, &sum);
                                }
                                workgroupBarrier();
                            }
                        }
                    }
                }
            }
        }
        phi_out[s * BRICK_NODES + lid] = select(0.0, sum, inside);
    }
}
