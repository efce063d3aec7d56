// The liquid surface of paper §3.5 on the device (src/mesh/device.rs lists the stages), as
// shaders-wgsl/mesh.wgsl computes it: the fluid's bounds, the surface field phi of Eq. 12 at the
// nodes of a grid (src/mesh/surface_field.rs), and marching cubes over every node
// (src/mesh/marching_cubes.rs): classify, two scans of the counts, emit vertices and
// triangles at their scanned slots. One thread per particle or per node; no float atomics.
// The sparse path (src/mesh/device.rs lists its stages) marks the bricks of nodes the splats
// reach, compacts them, and runs the same field and marching cubes over their nodes only, a
// block per brick and a thread per node.
#include "common.cuh"

// Offsets into `marching_tables()` of src/mesh/device.rs.
constexpr unsigned TABLE_CORNERS = 256;
constexpr unsigned TABLE_EDGES = 264;
constexpr unsigned TABLE_TRIANGLES = 276;
// EDGE_T_EPS of src/mesh/marching_cubes.rs.
constexpr float EDGE_T_EPS = 1.0e-3f;
// Nodes of a brick, the sparse path's block: whole warps.
constexpr unsigned BRICK_NODES = SURFACE_BRICK * SURFACE_BRICK * SURFACE_BRICK;
static_assert(BRICK_NODES % 32 == 0 && BRICK_NODES <= 1024, "a brick is a block of whole warps");
// The slot of an unmarked brick.
constexpr unsigned NO_BRICK = 0xffffffffu;

// ------------------------------------------------------------------------------ bounds

// ordered_bits of src/mesh/device.rs: u32 order is float order.
__device__ inline unsigned ordered_bits(float x) {
    unsigned bits = __float_as_uint(x);
    return (bits >> 31) ? ~bits : bits | 0x80000000u;
}

// The lowest (bounds[0..3]) and highest (bounds[3..6]) finite fluid position: reduced in each
// warp, then one atomic per warp and slot. Every thread of a warp takes part in the reduction.
extern "C" __global__ void fluid_bounds(FluidBoundsArgs args) {
    FLUID_BOUNDS_ARGS(args);
    unsigned i = thread_index();
    unsigned lo[3] = {0xffffffffu, 0xffffffffu, 0xffffffffu};
    unsigned hi[3] = {0u, 0u, 0u};
    if (i < n) {
        float3 p = xyz(pos[i]);
        if (is_finite(p)) {
            lo[0] = hi[0] = ordered_bits(p.x);
            lo[1] = hi[1] = ordered_bits(p.y);
            lo[2] = hi[2] = ordered_bits(p.z);
        }
    }
#pragma unroll
    for (int a = 0; a < 3; ++a) {
        lo[a] = __reduce_min_sync(0xffffffffu, lo[a]);
        hi[a] = __reduce_max_sync(0xffffffffu, hi[a]);
    }
    if ((threadIdx.x & 31) == 0) {
#pragma unroll
        for (int a = 0; a < 3; ++a) {
            atomicMin(&bounds[a], lo[a]);
            atomicMax(&bounds[a + 3], hi[a]);
        }
    }
}

// ------------------------------------------------------------------------------- field

__device__ inline uint3 node_coords(const SurfaceParams& s, unsigned n) {
    return make_uint3(n % s.dims.x, (n / s.dims.x) % s.dims.y, n / (s.dims.x * s.dims.y));
}

__device__ inline float3 node_position(const SurfaceParams& s, uint3 c) {
    return xyz(s.origin) + make_float3((float)c.x, (float)c.y, (float)c.z) * s.cell;
}

// A splat's kernel, weight * W(r, h) with r^2 = r2, written as src/mesh/surface_field.rs
// `CubicSpline` writes it.
__device__ inline float splat_kernel(float r2, float h, float weight) {
    float scale = weight * 8.0f / (PI_F * h * h * h);
    float q = sqrtf(r2) * (1.0f / h);
    float a = fmaxf(1.0f - q, 0.0f);
    float b = fmaxf(0.5f - q, 0.0f);
    return scale * (2.0f * a * a * a - 8.0f * b * b * b);
}

// Along one axis, the splats a node sums: choice 0 the particles themselves, 1 their images
// across the lower wall, 2 across the upper wall. mirrored() is the coordinate of the image
// (or of the node's own reflection, around which the particles with images near it lie).
__device__ inline float mirrored(unsigned choice, float x, float lo, float hi) {
    return choice == 1 ? 2.0f * lo - x : choice == 2 ? 2.0f * hi - x : x;
}

// Whether images of `choice` can reach a node at coordinate x: they lie beyond the wall.
__device__ inline bool images_reach(unsigned choice, float x, float lo, float hi, float support) {
    return choice == 1 ? x - lo < support : choice == 2 ? hi - x < support : true;
}

// Whether a particle at coordinate p has an image of `choice` (src/mesh/surface_field.rs
// `with_mirror_images`: inside the walls and within a support of that wall).
__device__ inline bool has_image(unsigned choice, float p, float lo, float hi, float support) {
    if (choice == 0) {
        return true;
    }
    bool inside = p >= lo && p <= hi;
    return inside && (choice == 1 ? p - lo < support : hi - p < support);
}

// mirrored and has_image on each axis, for the choices (choice.x, choice.y, choice.z).
__device__ inline float3 mirrored3(uint3 choice, float3 x, float3 lo, float3 hi) {
    return make_float3(mirrored(choice.x, x.x, lo.x, hi.x), mirrored(choice.y, x.y, lo.y, hi.y),
                       mirrored(choice.z, x.z, lo.z, hi.z));
}

__device__ inline bool has_image3(uint3 choice, float3 q, float3 lo, float3 hi, float support) {
    return has_image(choice.x, q.x, lo.x, hi.x, support) &&
           has_image(choice.y, q.y, lo.y, hi.y, support) &&
           has_image(choice.z, q.z, lo.z, hi.z, support);
}

// phi of Eq. 12 at node x: the splats of the particles, and with walls those of their mirror
// images, each gathered from the neighbour grid's cells around the node's reflection.
__device__ inline float particle_field_at(const SimParams& p, const SurfaceParams& s,
                                          const float4* __restrict__ pos,
                                          const unsigned* __restrict__ start, float3 x) {
    float3 lo = xyz(s.wall_min);
    float3 hi = xyz(s.wall_max);
    float h = s.support;
    float s2 = h * h;
    unsigned choices = s.walls ? 3 : 1;
    float sum = 0.0f;
    for (unsigned cz = 0; cz < choices; ++cz) {
        if (!images_reach(cz, x.z, lo.z, hi.z, h)) {
            continue;
        }
        for (unsigned cy = 0; cy < choices; ++cy) {
            if (!images_reach(cy, x.y, lo.y, hi.y, h)) {
                continue;
            }
            for (unsigned cx = 0; cx < choices; ++cx) {
                if (!images_reach(cx, x.x, lo.x, hi.x, h)) {
                    continue;
                }
                uint3 choice = make_uint3(cx, cy, cz);
                float3 around = mirrored3(choice, x, lo, hi);
                int3 c = cell_coords(p, around);
                int x0 = max(c.x - 1, 0);
                int x1 = min(c.x + 1, (int)p.grid_dims.x - 1);
                int y1 = min(c.y + 1, (int)p.grid_dims.y - 1);
                int z1 = min(c.z + 1, (int)p.grid_dims.z - 1);
                for (int z = max(c.z - 1, 0); z <= z1; ++z) {
                    for (int y = max(c.y - 1, 0); y <= y1; ++y) {
                        unsigned a = start[cell_key(p, x0, y, z)];
                        unsigned b = start[cell_key(p, x1, y, z) + 1];
                        for (unsigned j = a; j < b; ++j) {
                            float3 q = xyz(pos[j]);
                            if (has_image3(choice, q, lo, hi, h)) {
                                float3 d = x - mirrored3(choice, q, lo, hi);
                                float r2 = dot(d, d);
                                if (r2 < s2) {
                                    sum += splat_kernel(r2, h, s.weight);
                                }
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
extern "C" __global__ void surface_field(SurfaceFieldArgs args) {
    SURFACE_FIELD_ARGS(args);
    unsigned n = thread_index();
    if (n >= s.dims.w) {
        return;
    }
    phi[n] = particle_field_at(p, s, pos, start, node_position(s, node_coords(s, n)));
}

// The terms at node x of the splats of one particle (subparticles.cu `subparticle_splats`:
// `count` splats of `head`'s weights from `own`), or of their mirror images of `choice`.
__device__ inline float particle_splats_at(float3 x, float3 lo, float3 hi, uint3 choice,
                                           SplatHead head, const float4* __restrict__ own) {
    float sum = 0.0f;
    unsigned count = head.count[0] + head.count[1];
    for (unsigned k = 0; k < count; ++k) {
        float4 q = own[k];
        float h = q.w;
        float3 at = xyz(q);
        if (has_image3(choice, at, lo, hi, h)) {
            float3 d = x - mirrored3(choice, at, lo, hi);
            float r2 = dot(d, d);
            if (r2 < h * h) {
                sum += splat_kernel(r2, h, k < head.count[0] ? head.weight[0] : head.weight[1]);
            }
        }
    }
    return sum;
}

// phi of Eq. 12 at node x over the vortex sub-particles' splats of Eq. 14 (paper §3.5,
// src/subparticles/device.rs), and with walls over their mirror images, gathered as
// particle_field_at gathers the particles' own: from the particles of the cells within t.reach
// of the node's reflection along each axis, the splats of each particle within t.reach of it.
__device__ inline float splat_field_at(const SimParams& p, const SurfaceParams& s,
                                       const SplatParams& t, const float4* __restrict__ pos,
                                       const unsigned* __restrict__ start,
                                       const SplatHead* __restrict__ heads,
                                       const float4* __restrict__ splats, float3 x) {
    float3 lo = xyz(s.wall_min);
    float3 hi = xyz(s.wall_max);
    // Level 0's support, the largest.
    float h = t.level[0].y;
    float3 reach = make_float3(t.reach, t.reach, t.reach);
    float reach2 = t.reach * t.reach;
    unsigned choices = s.walls ? 3 : 1;
    float sum = 0.0f;
    for (unsigned cz = 0; cz < choices; ++cz) {
        if (!images_reach(cz, x.z, lo.z, hi.z, h)) {
            continue;
        }
        for (unsigned cy = 0; cy < choices; ++cy) {
            if (!images_reach(cy, x.y, lo.y, hi.y, h)) {
                continue;
            }
            for (unsigned cx = 0; cx < choices; ++cx) {
                if (!images_reach(cx, x.x, lo.x, hi.x, h)) {
                    continue;
                }
                uint3 choice = make_uint3(cx, cy, cz);
                float3 around = mirrored3(choice, x, lo, hi);
                int3 c0 = cell_coords(p, around - reach);
                int3 c1 = cell_coords(p, around + reach);
                for (int z = c0.z; z <= c1.z; ++z) {
                    for (int y = c0.y; y <= c1.y; ++y) {
                        unsigned a = start[cell_key(p, c0.x, y, z)];
                        unsigned b = start[cell_key(p, c1.x, y, z) + 1];
                        for (unsigned j = a; j < b; ++j) {
                            float3 d = around - xyz(pos[j]);
                            if (dot(d, d) < reach2) {
                                sum += particle_splats_at(x, lo, hi, choice, heads[j],
                                                          splats + j * t.slots);
                            }
                        }
                    }
                }
            }
        }
    }
    return sum;
}

// phi of Eq. 12 at every node over the sub-particles' splats (splat_field_at).
extern "C" __global__ void splat_field(SplatFieldArgs args) {
    SPLAT_FIELD_ARGS(args);
    unsigned n = thread_index();
    if (n >= s.dims.w) {
        return;
    }
    phi[n] = splat_field_at(p, s, t, pos, start, heads, splats, node_position(s, node_coords(s, n)));
}

// ---------------------------------------------------------------------------- classify

// is_outside of src/mesh/marching_cubes.rs: strictly below the level.
__device__ inline bool is_outside(const SurfaceParams& s, float v) { return v < s.iso; }

__device__ inline unsigned component(uint3 v, unsigned axis) {
    return axis == 0 ? v.x : axis == 1 ? v.y : v.z;
}

// The linear index step of each axis.
__device__ inline unsigned axis_stride(const SurfaceParams& s, unsigned axis) {
    return axis == 0 ? 1u : axis == 1 ? s.dims.x : s.dims.x * s.dims.y;
}

// Bits 0-2 of a node offset (the tables' encoding) as a linear index step.
__device__ inline unsigned offset_stride(const SurfaceParams& s, unsigned bits) {
    return (bits & 1u) + ((bits >> 1) & 1u) * s.dims.x + ((bits >> 2) & 1u) * s.dims.x * s.dims.y;
}

// Per node: bits 0-2 its +x, +y, +z edges that join an inside and an outside node, bits 8-15
// the case of the cell it is the lowest corner of (0, no triangle, on the grid's upper faces);
// their vertex and triangle counts for the scans of scan.cu.
extern "C" __global__ void classify(ClassifyArgs args) {
    CLASSIFY_ARGS(args);
    unsigned n = thread_index();
    unsigned nodes = s.dims.w;
    if (n >= nodes) {
        return;
    }
    uint3 c = node_coords(s, n);
    uint3 d = make_uint3(s.dims.x, s.dims.y, s.dims.z);
    bool here = is_outside(s, phi[n]);
    unsigned mask = 0;
    for (unsigned axis = 0; axis < 3; ++axis) {
        if (component(c, axis) + 1 < component(d, axis) &&
            is_outside(s, phi[n + axis_stride(s, axis)]) != here) {
            mask |= 1u << axis;
        }
    }
    unsigned case_index = 0;
    if (c.x + 1 < d.x && c.y + 1 < d.y && c.z + 1 < d.z) {
        for (unsigned corner = 0; corner < 8; ++corner) {
            if (is_outside(s, phi[n + offset_stride(s, tables[TABLE_CORNERS + corner])])) {
                case_index |= 1u << corner;
            }
        }
    }
    classes[n] = mask | (case_index << 8);
    vertex_counts[n] = __popc(mask);
    triangle_counts[n] = tables[case_index];
}

// -------------------------------------------------------------------------------- emit

// The field's gradient at node n of coordinates c by central differences, one-sided on the
// grid's faces (src/mesh/grid_field.rs `ScalarGrid::gradient`).
__device__ inline float3 gradient(const SurfaceParams& s, const float* __restrict__ phi, unsigned n,
                                  uint3 c) {
    float g[3] = {0.0f, 0.0f, 0.0f};
    uint3 d = make_uint3(s.dims.x, s.dims.y, s.dims.z);
    for (unsigned axis = 0; axis < 3; ++axis) {
        unsigned stride = axis_stride(s, axis);
        unsigned at = component(c, axis);
        unsigned lo = at > 0 ? at - 1 : at;
        unsigned hi = min(at + 1, component(d, axis) - 1);
        if (hi > lo) {
            unsigned base = n - at * stride;
            float rise = phi[base + hi * stride] - phi[base + lo * stride];
            g[axis] = rise / ((float)(hi - lo) * s.cell);
        }
    }
    return make_float3(g[0], g[1], g[2]);
}

// The vertex on the crossed edge from node c along `axis` (src/mesh/marching_cubes.rs
// `edge_vertex`), phi va and vb and the field's gradients ga and gb at its two ends, at `slot`
// as 3 floats each.
__device__ inline void write_edge_vertex(const SurfaceParams& s, float* __restrict__ vertices,
                                         float* __restrict__ normals, unsigned slot, uint3 c,
                                         unsigned axis, float va, float vb, float3 ga, float3 gb) {
    float t = fminf(fmaxf((s.iso - va) / (vb - va), EDGE_T_EPS), 1.0f - EDGE_T_EPS);
    float3 unit = make_float3(axis == 0, axis == 1, axis == 2);
    float3 position = node_position(s, c) + unit * (t * s.cell);
    // glam's lerp: a (1 - t) + b t.
    float3 g = (ga * (1.0f - t) + gb * t) * -1.0f;
    float len = length(g);
    float3 normal = is_outside(s, va) ? unit * -1.0f : unit;
    if (len > 0.0f && isfinite(len)) {
        normal = g * (1.0f / len);
    }
    float* v = vertices + 3 * slot;
    float* m = normals + 3 * slot;
    v[0] = position.x;
    v[1] = position.y;
    v[2] = position.z;
    m[0] = normal.x;
    m[1] = normal.y;
    m[2] = normal.z;
}

// The vertex of every crossed edge leaving a node, at the node's scanned slot, +x, +y, +z in
// order.
extern "C" __global__ void emit_vertices(EmitVerticesArgs args) {
    EMIT_VERTICES_ARGS(args);
    unsigned n = thread_index();
    if (n >= s.dims.w) {
        return;
    }
    unsigned mask = classes[n] & 7u;
    if (mask == 0) {
        return;
    }
    uint3 c = node_coords(s, n);
    float va = phi[n];
    float3 ga = gradient(s, phi, n, c);
    unsigned slot = vertex_offsets[n];
    for (unsigned axis = 0; axis < 3; ++axis) {
        if ((mask & (1u << axis)) == 0) {
            continue;
        }
        unsigned b = n + axis_stride(s, axis);
        uint3 next = make_uint3(c.x + (axis == 0), c.y + (axis == 1), c.z + (axis == 2));
        write_edge_vertex(s, vertices, normals, slot, c, axis, va, phi[b], ga,
                          gradient(s, phi, b, next));
        ++slot;
    }
}

// The triangles of every cell at the cell's scanned slot, in table order; each corner is the
// vertex its node emitted on that edge (src/mesh/marching_cubes.rs `VertexLookup`).
extern "C" __global__ void emit_triangles(EmitTrianglesArgs args) {
    EMIT_TRIANGLES_ARGS(args);
    unsigned n = thread_index();
    if (n >= s.dims.w) {
        return;
    }
    unsigned case_index = classes[n] >> 8;
    unsigned count = tables[case_index];
    unsigned* out = triangles + 3 * triangle_offsets[n];
    for (unsigned e = 0; e < 3 * count; ++e) {
        unsigned edge = tables[TABLE_EDGES + tables[TABLE_TRIANGLES + 16 * case_index + e]];
        unsigned m = n + offset_stride(s, edge);
        unsigned axis = edge >> 3;
        out[e] = vertex_offsets[m] + __popc(classes[m] & ((1u << axis) - 1u));
    }
}

// ---------------------------------------------------------- the sparse path (bricks)

// Every particle flags the bricks holding the nodes from one below the first node within its
// splats' reach to the last, clipped to the grid (SurfaceParams::brick_span of
// src/mesh/device.rs): phi is 0 in every other brick, and every cell or edge with a corner of
// phi > 0 has its lowest node in a flagged brick. Flags of one value race harmlessly.
extern "C" __global__ void mark_bricks(MarkBricksArgs args) {
    MARK_BRICKS_ARGS(args);
    unsigned i = thread_index();
    if (i >= n) {
        return;
    }
    float3 q = xyz(pos[i]);
    if (!is_finite(q)) {
        return;
    }
    float centre[3] = {q.x, q.y, q.z};
    float origin[3] = {s.origin.x, s.origin.y, s.origin.z};
    float top[3] = {s.dims.x - 1.0f, s.dims.y - 1.0f, s.dims.z - 1.0f};
    unsigned first[3], last[3];
    for (int a = 0; a < 3; ++a) {
        float lo = floorf((centre[a] - s.reach - origin[a]) / s.cell) - 1.0f;
        float hi = ceilf((centre[a] + s.reach - origin[a]) / s.cell);
        if (hi < 0.0f || lo > top[a]) {
            return;
        }
        first[a] = (unsigned)fminf(fmaxf(lo, 0.0f), top[a]) / SURFACE_BRICK;
        last[a] = (unsigned)fminf(fmaxf(hi, 0.0f), top[a]) / SURFACE_BRICK;
    }
    for (unsigned z = first[2]; z <= last[2]; ++z) {
        for (unsigned y = first[1]; y <= last[1]; ++y) {
            for (unsigned x = first[0]; x <= last[0]; ++x) {
                marks[x + s.bricks.x * (y + s.bricks.y * z)] = 1u;
            }
        }
    }
}

// Per brick (and one past the last): its slot among the marked bricks from the scanned marks,
// the list of marked bricks by slot, and after them their count.
extern "C" __global__ void compact_bricks(CompactBricksArgs args) {
    COMPACT_BRICKS_ARGS(args);
    unsigned b = thread_index();
    unsigned bricks = s.bricks.w;
    if (b > bricks) {
        return;
    }
    unsigned slot = offsets[b];
    if (b == bricks) {
        list[bricks] = slot;
    } else if (offsets[b + 1] > slot) {
        slots[b] = slot;
        list[slot] = b;
    } else {
        slots[b] = NO_BRICK;
    }
}

// The coordinates of node l (x fastest) of brick b.
__device__ inline uint3 brick_node(const SurfaceParams& s, unsigned b, unsigned l) {
    unsigned bx = s.bricks.x, by = s.bricks.y;
    return make_uint3((b % bx) * SURFACE_BRICK + l % SURFACE_BRICK,
                      ((b / bx) % by) * SURFACE_BRICK + (l / SURFACE_BRICK) % SURFACE_BRICK,
                      (b / (bx * by)) * SURFACE_BRICK + l / (SURFACE_BRICK * SURFACE_BRICK));
}

__device__ inline bool in_grid(const SurfaceParams& s, uint3 c) {
    return c.x < s.dims.x && c.y < s.dims.y && c.z < s.dims.z;
}

// Where node c's phi, class and offsets lie (slot * BRICK_NODES + its index in the brick), or
// NO_BRICK where its brick is unmarked.
__device__ inline unsigned stored_at(const SurfaceParams& s, const unsigned* __restrict__ slots,
                                     uint3 c) {
    unsigned brick = c.x / SURFACE_BRICK +
                     s.bricks.x * (c.y / SURFACE_BRICK + s.bricks.y * (c.z / SURFACE_BRICK));
    unsigned slot = slots[brick];
    if (slot == NO_BRICK) {
        return NO_BRICK;
    }
    return slot * BRICK_NODES + c.x % SURFACE_BRICK +
           SURFACE_BRICK * (c.y % SURFACE_BRICK + SURFACE_BRICK * (c.z % SURFACE_BRICK));
}

// The true phi at node c of the grid: 0 in an unmarked brick, which no splat reaches.
__device__ inline float brick_phi(const SurfaceParams& s, const unsigned* __restrict__ slots,
                                  const float* __restrict__ phi, uint3 c) {
    unsigned at = stored_at(s, slots, c);
    return at == NO_BRICK ? 0.0f : phi[at];
}

__device__ inline uint3 step(uint3 c, unsigned axis) {
    return make_uint3(c.x + (axis == 0), c.y + (axis == 1), c.z + (axis == 2));
}

// phi at the nodes of the marked bricks (0 past the grid's upper faces), a block per brick
// striding over the marked bricks, whose count follows their list.
extern "C" __global__ void brick_field(BrickFieldArgs args) {
    BRICK_FIELD_ARGS(args);
    unsigned count = list[s.bricks.w];
    for (unsigned slot = blockIdx.x; slot < count; slot += gridDim.x) {
        uint3 c = brick_node(s, list[slot], threadIdx.x);
        phi[slot * BRICK_NODES + threadIdx.x] =
            in_grid(s, c) ? particle_field_at(p, s, pos, start, node_position(s, c)) : 0.0f;
    }
}

// As brick_field, over the sub-particles' splats.
extern "C" __global__ void brick_splat_field(BrickSplatFieldArgs args) {
    BRICK_SPLAT_FIELD_ARGS(args);
    unsigned count = list[s.bricks.w];
    for (unsigned slot = blockIdx.x; slot < count; slot += gridDim.x) {
        uint3 c = brick_node(s, list[slot], threadIdx.x);
        phi[slot * BRICK_NODES + threadIdx.x] =
            in_grid(s, c) ? splat_field_at(p, s, t, pos, start, heads, splats, node_position(s, c))
                          : 0.0f;
    }
}

// The inclusive scan of v over the block's BRICK_NODES threads: in each warp by shuffles, then
// the totals of the warps before it from `sums` (a word per warp).
__device__ inline unsigned brick_inclusive_scan(unsigned v, unsigned* sums) {
    unsigned lane = threadIdx.x & 31, warp = threadIdx.x >> 5;
#pragma unroll
    for (unsigned offset = 1; offset < 32; offset <<= 1) {
        unsigned left = __shfl_up_sync(0xffffffffu, v, offset);
        if (lane >= offset) {
            v += left;
        }
    }
    // The previous brick's scan has read `sums`.
    __syncthreads();
    if (lane == 31) {
        sums[warp] = v;
    }
    __syncthreads();
    for (unsigned w = 0; w < warp; ++w) {
        v += sums[w];
    }
    return v;
}

// classify over the nodes of the marked bricks: each node's crossed edges and its cell's case
// from the true phi of every corner, also those in the neighbouring bricks, then its first
// vertex (bits 0-15) and triangle (bits 16-31) within the brick and the brick's totals.
extern "C" __global__ void classify_bricks(ClassifyBricksArgs args) {
    CLASSIFY_BRICKS_ARGS(args);
    __shared__ unsigned sums[BRICK_NODES / 32];
    unsigned count = list[s.bricks.w];
    uint3 d = make_uint3(s.dims.x, s.dims.y, s.dims.z);
    for (unsigned slot = blockIdx.x; slot < count; slot += gridDim.x) {
        uint3 c = brick_node(s, list[slot], threadIdx.x);
        unsigned at = slot * BRICK_NODES + threadIdx.x;
        unsigned node_class = 0;
        if (in_grid(s, c)) {
            bool here = is_outside(s, phi[at]);
            unsigned mask = 0;
            for (unsigned axis = 0; axis < 3; ++axis) {
                uint3 next = step(c, axis);
                if (component(next, axis) < component(d, axis) &&
                    is_outside(s, brick_phi(s, slots, phi, next)) != here) {
                    mask |= 1u << axis;
                }
            }
            unsigned case_index = 0;
            if (c.x + 1 < d.x && c.y + 1 < d.y && c.z + 1 < d.z) {
                for (unsigned corner = 0; corner < 8; ++corner) {
                    unsigned o = tables[TABLE_CORNERS + corner];
                    uint3 at_corner = make_uint3(c.x + (o & 1u), c.y + ((o >> 1) & 1u),
                                                 c.z + ((o >> 2) & 1u));
                    if (is_outside(s, brick_phi(s, slots, phi, at_corner))) {
                        case_index |= 1u << corner;
                    }
                }
            }
            node_class = mask | (case_index << 8);
        }
        classes[at] = node_class;
        unsigned counts = __popc(node_class & 7u) | (tables[node_class >> 8] << 16);
        unsigned scanned = brick_inclusive_scan(counts, sums);
        node_offsets[at] = scanned - counts;
        if (threadIdx.x == BRICK_NODES - 1) {
            vertex_totals[slot] = scanned & 0xffffu;
            triangle_totals[slot] = scanned >> 16;
        }
    }
}

// The field's gradient at node c as `gradient` takes it, from the true phi of its neighbours.
__device__ inline float3 brick_gradient(const SurfaceParams& s, const unsigned* __restrict__ slots,
                                        const float* __restrict__ phi, uint3 c) {
    float g[3] = {0.0f, 0.0f, 0.0f};
    uint3 d = make_uint3(s.dims.x, s.dims.y, s.dims.z);
    for (unsigned axis = 0; axis < 3; ++axis) {
        unsigned at = component(c, axis);
        unsigned lo = at > 0 ? at - 1 : at;
        unsigned hi = min(at + 1, component(d, axis) - 1);
        if (hi > lo) {
            uint3 below = make_uint3(axis == 0 ? lo : c.x, axis == 1 ? lo : c.y, axis == 2 ? lo : c.z);
            uint3 above = make_uint3(axis == 0 ? hi : c.x, axis == 1 ? hi : c.y, axis == 2 ? hi : c.z);
            float rise = brick_phi(s, slots, phi, above) - brick_phi(s, slots, phi, below);
            g[axis] = rise / ((float)(hi - lo) * s.cell);
        }
    }
    return make_float3(g[0], g[1], g[2]);
}

// emit_vertices and emit_triangles over the nodes of the marked bricks: a node's vertices and
// its cell's triangles at the brick's first (scanned) plus the node's offset within it; a
// triangle's corner is the vertex of the node that owns its edge, which lies in a marked brick
// (one end of a crossed edge has phi > 0).
extern "C" __global__ void emit_bricks(EmitBricksArgs args) {
    EMIT_BRICKS_ARGS(args);
    unsigned count = list[s.bricks.w];
    for (unsigned slot = blockIdx.x; slot < count; slot += gridDim.x) {
        unsigned at = slot * BRICK_NODES + threadIdx.x;
        unsigned node_class = classes[at];
        if (node_class == 0) {
            continue;
        }
        uint3 c = brick_node(s, list[slot], threadIdx.x);
        unsigned within = node_offsets[at];
        unsigned mask = node_class & 7u;
        if (mask != 0) {
            float va = phi[at];
            float3 ga = brick_gradient(s, slots, phi, c);
            unsigned first = vertex_offsets[slot] + (within & 0xffffu);
            for (unsigned axis = 0; axis < 3; ++axis) {
                if ((mask & (1u << axis)) == 0) {
                    continue;
                }
                uint3 next = step(c, axis);
                write_edge_vertex(s, vertices, normals, first, c, axis, va,
                                  brick_phi(s, slots, phi, next), ga,
                                  brick_gradient(s, slots, phi, next));
                ++first;
            }
        }
        unsigned case_index = node_class >> 8;
        unsigned* out = triangles + 3 * (triangle_offsets[slot] + (within >> 16));
        for (unsigned e = 0; e < 3 * tables[case_index]; ++e) {
            unsigned edge = tables[TABLE_EDGES + tables[TABLE_TRIANGLES + 16 * case_index + e]];
            unsigned m = stored_at(s, slots,
                                   make_uint3(c.x + (edge & 1u), c.y + ((edge >> 1) & 1u),
                                              c.z + ((edge >> 2) & 1u)));
            unsigned below = classes[m] & ((1u << (edge >> 3)) - 1u);
            out[e] = vertex_offsets[m / BRICK_NODES] + (node_offsets[m] & 0xffffu) + __popc(below);
        }
    }
}

// ------------------------------------------------- the sparse path's shared gather (tiles)

// Blocks of tiled_field and tiled_splat_field an SM keeps resident by their launch bound: their
// registers held to 85 without spills (at 16 blocks, 64 registers, they spill), so 768 threads an
// SM.
constexpr unsigned TILED_BLOCKS = 12;
// TILE_SPLATS, LAST_OF_PARTICLE and TILE_MARGIN: src/gpu/structs.rs (shared with mesh.wgsl).

// What a block of tiled_field holds in shared memory: the splats of the tile (their centres,
// supports, weights and owners), the positions of the chunk's candidate particles, and per row
// of cells of the walk its end in the walk's flat order and its first particle less its start
// there.
struct TileMemory {
    float4 at[TILE_SPLATS];
    float weight[TILE_SPLATS];
    unsigned owner[TILE_SPLATS];
    float4 candidate[BRICK_NODES];
    unsigned row_end[BRICK_NODES];
    unsigned row_shift[BRICK_NODES];
    unsigned sums[BRICK_NODES / 32];
};

// The sum of every thread's v of the block's last brick_inclusive_scan (its warps' totals).
__device__ inline unsigned scanned_total(const unsigned* sums) {
    unsigned total = 0;
#pragma unroll
    for (unsigned w = 0; w < BRICK_NODES / 32; ++w) {
        total += sums[w];
    }
    return total;
}

// The squared distance from x to the box [lo, hi].
__device__ inline float box_distance2(float3 lo, float3 hi, float3 x) {
    float3 d = make_float3(fmaxf(fmaxf(lo.x - x.x, x.x - hi.x), 0.0f),
                           fmaxf(fmaxf(lo.y - x.y, x.y - hi.y), 0.0f),
                           fmaxf(fmaxf(lo.z - x.z, x.z - hi.z), 0.0f));
    return dot(d, d);
}

// Whether a splat or particle at x within r of the box [lo, hi] (widened by TILE_MARGIN).
__device__ inline bool touches_box(float3 lo, float3 hi, float3 x, float r) {
    float wide = r * (1.0f + TILE_MARGIN);
    return box_distance2(lo, hi, x) < wide * wide;
}

// Whether a node at x takes the mirror choice: the images of each axis's choice reach it
// (particle_field_at's and splat_field_at's images_reach tests).
__device__ inline bool takes_choice(uint3 choice, float3 x, float3 lo, float3 hi, float h) {
    return images_reach(choice.z, x.z, lo.z, hi.z, h) && images_reach(choice.y, x.y, lo.y, hi.y, h) &&
           images_reach(choice.x, x.x, lo.x, hi.x, h);
}

// Whether some node of the brick from box_lo to box_hi takes the mirror choice: images_reach
// holds more the nearer a node lies to its wall, so the brick's node nearest each wall decides
// (its highest node may lie past the grid: that only walks a choice no node takes).
__device__ inline bool brick_takes_choice(uint3 choice, float3 box_lo, float3 box_hi, float3 lo,
                                          float3 hi, float h) {
    float3 near = make_float3(choice.x == 2 ? box_hi.x : box_lo.x, choice.y == 2 ? box_hi.y : box_lo.y,
                              choice.z == 2 ? box_hi.z : box_lo.z);
    return takes_choice(choice, near, lo, hi, h);
}

// phi of Eq. 12 at the nodes of the marked bricks with the gather shared by a brick's nodes
// (the sparse path's tiled field, WAVESPH_SURFACE_BRICKS=tiled): per brick and mirror choice,
// the block walks once the cells within the splats' reach of the brick's box (around its
// reflection), in chunks of a particle per thread, keeps in shared memory the splats (of the
// particles, or of their sub-particles where SPLATS) whose support touches the box, and every
// node sums those. A node takes exactly the terms of its own gather (particle_field_at,
// splat_field_at: the same particle and splat tests, each particle's splats summed apart) in
// the same order, the walk's order of cells and particles, so phi is the per-node field's.
template <bool SPLATS>
__device__ inline void gather_tiled(const SimParams& p, const SurfaceParams& s, const SplatParams& t,
                                   const float4* __restrict__ pos, const unsigned* __restrict__ start,
                                   const SplatHead* __restrict__ heads,
                                   const float4* __restrict__ splats,
                                   const unsigned* __restrict__ list, float* __restrict__ phi) {
    __shared__ TileMemory m;
    float3 lo = xyz(s.wall_min);
    float3 hi = xyz(s.wall_max);
    // The support images_reach tests (level 0's, the largest, for sub-particles) and the
    // reach of a particle's splats from its centre.
    float h = SPLATS ? t.level[0].y : s.support;
    float reach = SPLATS ? t.reach : s.support;
    float reach2 = reach * reach;
    unsigned choices = s.walls ? 3 : 1;
    unsigned count = list[s.bricks.w];
    for (unsigned slot = blockIdx.x; slot < count; slot += gridDim.x) {
        unsigned brick = list[slot];
        uint3 c = brick_node(s, brick, threadIdx.x);
        float3 x = node_position(s, c);
        bool in = in_grid(s, c);
        float3 box_lo = node_position(s, brick_node(s, brick, 0));
        float3 box_hi = node_position(s, brick_node(s, brick, BRICK_NODES - 1));
        float sum = 0.0f;
        for (unsigned cz = 0; cz < choices; ++cz) {
            for (unsigned cy = 0; cy < choices; ++cy) {
                for (unsigned cx = 0; cx < choices; ++cx) {
                    uint3 choice = make_uint3(cx, cy, cz);
                    bool mine = in && takes_choice(choice, x, lo, hi, h);
                    if (!brick_takes_choice(choice, box_lo, box_hi, lo, hi, h)) {
                        continue;
                    }
                    float3 around = mirrored3(choice, x, lo, hi);
                    float3 e0 = mirrored3(choice, box_lo, lo, hi);
                    float3 e1 = mirrored3(choice, box_hi, lo, hi);
                    float3 around_lo = make_float3(fminf(e0.x, e1.x), fminf(e0.y, e1.y), fminf(e0.z, e1.z));
                    float3 around_hi = make_float3(fmaxf(e0.x, e1.x), fmaxf(e0.y, e1.y), fmaxf(e0.z, e1.z));
                    float3 r3 = make_float3(reach, reach, reach);
                    int3 c0 = cell_coords(p, around_lo - r3);
                    int3 c1 = cell_coords(p, around_hi + r3);
                    unsigned ny = (unsigned)(c1.y - c0.y + 1);
                    unsigned rows = ny * (unsigned)(c1.z - c0.z + 1);
                    // The node's sum over the splats of the particle it is at.
                    float partial = 0.0f;
                    for (unsigned first_row = 0; first_row < rows; first_row += BRICK_NODES) {
                        unsigned r = first_row + threadIdx.x;
                        unsigned a = 0, len = 0;
                        if (r < rows) {
                            int y = c0.y + (int)(r % ny), z = c0.z + (int)(r / ny);
                            a = start[cell_key(p, c0.x, y, z)];
                            len = start[cell_key(p, c1.x, y, z) + 1] - a;
                        }
                        unsigned end = brick_inclusive_scan(len, m.sums);
                        unsigned total = scanned_total(m.sums);
                        m.row_end[threadIdx.x] = end;
                        m.row_shift[threadIdx.x] = a - (end - len);
                        __syncthreads();
                        for (unsigned base = 0; base < total; base += BRICK_NODES) {
                            unsigned f = base + threadIdx.x;
                            unsigned long long pass = 0;
                            unsigned j = 0;
                            float3 q = make_float3(0.0f, 0.0f, 0.0f);
                            SplatHead head = {};
                            if (f < total) {
                                // The row holding f: the first whose end lies past it.
                                unsigned row = 0;
                                for (unsigned half = BRICK_NODES / 2; half > 0; half >>= 1) {
                                    if (m.row_end[row + half - 1] <= f) {
                                        row += half;
                                    }
                                }
                                j = f + m.row_shift[row];
                                q = xyz(pos[j]);
                                if (SPLATS) {
                                    if (touches_box(around_lo, around_hi, q, reach)) {
                                        head = heads[j];
                                        unsigned n = head.count[0] + head.count[1];
                                        for (unsigned k = 0; k < n; ++k) {
                                            float4 sp = splats[j * t.slots + k];
                                            float3 at = xyz(sp);
                                            if (has_image3(choice, at, lo, hi, sp.w) &&
                                                touches_box(box_lo, box_hi, mirrored3(choice, at, lo, hi), sp.w)) {
                                                pass |= 1ull << k;
                                            }
                                        }
                                    }
                                } else if (has_image3(choice, q, lo, hi, s.support) &&
                                           touches_box(box_lo, box_hi, mirrored3(choice, q, lo, hi), s.support)) {
                                    pass = 1;
                                }
                            }
                            unsigned mine_count = __popcll(pass);
                            unsigned last = brick_inclusive_scan(mine_count, m.sums);
                            unsigned kept = scanned_total(m.sums);
                            m.candidate[threadIdx.x] = with_w0(q);
                            for (unsigned window = 0; window < kept; window += TILE_SPLATS) {
                                unsigned e = last - mine_count;
                                for (unsigned long long left = pass; left != 0; ++e) {
                                    unsigned k = __ffsll(left) - 1;
                                    left &= left - 1;
                                    if (e < window || e >= window + TILE_SPLATS) {
                                        continue;
                                    }
                                    unsigned at = e - window;
                                    if (SPLATS) {
                                        float4 sp = splats[j * t.slots + k];
                                        float3 image = mirrored3(choice, xyz(sp), lo, hi);
                                        m.at[at] = make_float4(image.x, image.y, image.z, sp.w);
                                        m.weight[at] = k < head.count[0] ? head.weight[0] : head.weight[1];
                                    } else {
                                        float3 image = mirrored3(choice, q, lo, hi);
                                        m.at[at] = make_float4(image.x, image.y, image.z, s.support);
                                        m.weight[at] = s.weight;
                                    }
                                    m.owner[at] = threadIdx.x | (left == 0 ? LAST_OF_PARTICLE : 0u);
                                }
                                __syncthreads();
                                if (mine) {
                                    unsigned held = min(kept - window, TILE_SPLATS);
                                    for (unsigned e = 0; e < held; ++e) {
                                        float4 splat = m.at[e];
                                        unsigned owner = m.owner[e];
                                        // The node's own test of the particle (splat_field_at).
                                        float3 o = around - xyz(m.candidate[owner & ~LAST_OF_PARTICLE]);
                                        if (!SPLATS || dot(o, o) < reach2) {
                                            float3 d = x - xyz(splat);
                                            float r2 = dot(d, d);
                                            // A particle's own splat adds to the sum as
                                            // particle_field_at adds it; sub-particles' to
                                            // their particle's sum first, as particle_splats_at
                                            // sums them (the same roundings, fused or not).
                                            if (r2 < splat.w * splat.w) {
                                                float term = splat_kernel(r2, splat.w, m.weight[e]);
                                                if (SPLATS) {
                                                    partial += term;
                                                } else {
                                                    sum += term;
                                                }
                                            }
                                        }
                                        if (SPLATS && (owner & LAST_OF_PARTICLE)) {
                                            sum += partial;
                                            partial = 0.0f;
                                        }
                                    }
                                }
                                __syncthreads();
                            }
                        }
                    }
                }
            }
        }
        phi[slot * BRICK_NODES + threadIdx.x] = in ? sum : 0.0f;
    }
}

// phi of Eq. 12 at the nodes of the marked bricks over the particles, gathered per brick
// (gather_tiled).
extern "C" __global__ void __launch_bounds__(BRICK_NODES, TILED_BLOCKS) tiled_field(TiledFieldArgs args) {
    TILED_FIELD_ARGS(args);
    gather_tiled<false>(p, s, SplatParams{}, pos, start, nullptr, nullptr, list, phi);
}

// As tiled_field, over the sub-particles' splats.
extern "C" __global__ void __launch_bounds__(BRICK_NODES, TILED_BLOCKS) tiled_splat_field(TiledSplatFieldArgs args) {
    TILED_SPLAT_FIELD_ARGS(args);
    gather_tiled<true>(p, s, t, pos, start, heads, splats, list, phi);
}
