// The neighbour grid's counting sort (src/sph/grid.rs): cell keys and counts in one pass,
// an exclusive prefix sum over the cells in one block, then a scatter that reorders every
// field. The rank within a cell comes from an atomic counter, so the order inside a cell
// depends on scheduling; the cell ranges, and so the neighbour sets, do not.
#include "common.cuh"

// Key of each particle, its rank among the particles of its cell, and the cell counts
// (which must be zero before; prefix_sum leaves them zero again).
extern "C" __global__ void cell_count(SimParams p, unsigned n, const float4* __restrict__ pos,
                                      unsigned* __restrict__ counts, unsigned* __restrict__ key,
                                      unsigned* __restrict__ rank) {
    unsigned i = thread_index();
    if (i >= n) {
        return;
    }
    int3 c = cell_coords(p, xyz(pos[i]));
    unsigned k = cell_key(p, c.x, c.y, c.z);
    key[i] = k;
    rank[i] = atomicAdd(&counts[k], 1u);
}

constexpr unsigned SCAN_THREADS = 1024;
constexpr unsigned SCAN_ITEMS = 8;
constexpr unsigned SCAN_TILE = SCAN_THREADS * SCAN_ITEMS;

// Shared-memory slot of tile element i, padded by one word every 32 so that a thread's
// consecutive items fall in distinct banks across the warp.
__host__ __device__ constexpr unsigned padded(unsigned i) { return i + (i >> 5); }

// start[c] = sum of counts[0..c] for c in 0..=cells, one block of SCAN_THREADS walking the
// cells in tiles: coalesced loads, a serial scan of SCAN_ITEMS per thread, a warp-shuffle
// scan of the thread totals, coalesced stores. Zeroes the counts for the next sort.
extern "C" __global__ void __launch_bounds__(SCAN_THREADS)
    prefix_sum(unsigned cells, unsigned* __restrict__ counts, unsigned* __restrict__ start) {
    __shared__ unsigned tile[padded(SCAN_TILE)];
    __shared__ unsigned warp_total[SCAN_THREADS / 32];
    unsigned t = threadIdx.x;
    unsigned lane = t & 31;
    unsigned warp = t >> 5;
    unsigned carry = 0;
    for (unsigned base = 0; base < cells; base += SCAN_TILE) {
#pragma unroll
        for (unsigned k = 0; k < SCAN_ITEMS; ++k) {
            unsigned c = base + k * SCAN_THREADS + t;
            unsigned v = 0;
            if (c < cells) {
                v = counts[c];
                counts[c] = 0;
            }
            tile[padded(k * SCAN_THREADS + t)] = v;
        }
        __syncthreads();
        unsigned run[SCAN_ITEMS];
        unsigned sum = 0;
#pragma unroll
        for (unsigned k = 0; k < SCAN_ITEMS; ++k) {
            run[k] = sum;
            sum += tile[padded(t * SCAN_ITEMS + k)];
        }
        unsigned inclusive = sum;
        for (unsigned d = 1; d < 32; d <<= 1) {
            unsigned other = __shfl_up_sync(0xffffffffu, inclusive, d);
            if (lane >= d) {
                inclusive += other;
            }
        }
        if (lane == 31) {
            warp_total[warp] = inclusive;
        }
        __syncthreads();
        if (warp == 0) {
            unsigned w = warp_total[lane];
            for (unsigned d = 1; d < 32; d <<= 1) {
                unsigned other = __shfl_up_sync(0xffffffffu, w, d);
                if (lane >= d) {
                    w += other;
                }
            }
            warp_total[lane] = w;
        }
        __syncthreads();
        unsigned exclusive = carry + inclusive - sum + (warp > 0 ? warp_total[warp - 1] : 0);
#pragma unroll
        for (unsigned k = 0; k < SCAN_ITEMS; ++k) {
            tile[padded(t * SCAN_ITEMS + k)] = exclusive + run[k];
        }
        carry += warp_total[SCAN_THREADS / 32 - 1];
        __syncthreads();
#pragma unroll
        for (unsigned k = 0; k < SCAN_ITEMS; ++k) {
            unsigned c = base + k * SCAN_THREADS + t;
            if (c < cells) {
                start[c] = tile[padded(k * SCAN_THREADS + t)];
            }
        }
        __syncthreads();
    }
    if (t == 0) {
        start[cells] = carry;
    }
}

// Moves fluid particle i to start[key] + rank, every field with it.
extern "C" __global__ void reorder_fluid(unsigned n, const unsigned* __restrict__ key,
                                         const unsigned* __restrict__ rank,
                                         const unsigned* __restrict__ start,
                                         const float4* __restrict__ pos, const float4* __restrict__ vel,
                                         const float4* __restrict__ acc,
                                         const float* __restrict__ density,
                                         const float* __restrict__ pressure,
                                         const float* __restrict__ energy,
                                         const float4* __restrict__ carried,
                                         float4* __restrict__ pos_out, float4* __restrict__ vel_out,
                                         float4* __restrict__ acc_out,
                                         float* __restrict__ density_out,
                                         float* __restrict__ pressure_out,
                                         float* __restrict__ energy_out,
                                         float4* __restrict__ carried_out) {
    unsigned i = thread_index();
    if (i >= n) {
        return;
    }
    unsigned to = start[key[i]] + rank[i];
    pos_out[to] = pos[i];
    vel_out[to] = vel[i];
    acc_out[to] = acc[i];
    density_out[to] = density[i];
    pressure_out[to] = pressure[i];
    energy_out[to] = energy[i];
    carried_out[to] = carried[i];
}

// Moves boundary particle i to start[key] + rank, every field with it.
extern "C" __global__ void reorder_boundary(unsigned n, const unsigned* __restrict__ key,
                                            const unsigned* __restrict__ rank,
                                            const unsigned* __restrict__ start,
                                            const float4* __restrict__ pos,
                                            const float4* __restrict__ vel,
                                            const float* __restrict__ psi,
                                            const unsigned* __restrict__ body,
                                            const float4* __restrict__ local,
                                            float4* __restrict__ pos_out, float4* __restrict__ vel_out,
                                            float* __restrict__ psi_out, unsigned* __restrict__ body_out,
                                            float4* __restrict__ local_out) {
    unsigned i = thread_index();
    if (i >= n) {
        return;
    }
    unsigned to = start[key[i]] + rank[i];
    pos_out[to] = pos[i];
    vel_out[to] = vel[i];
    psi_out[to] = psi[i];
    body_out[to] = body[i];
    local_out[to] = local[i];
}
