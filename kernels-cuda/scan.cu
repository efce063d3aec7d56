// The exclusive prefix sum of the neighbour grid's cell counts and of the surface's vertex and
// triangle counts: one launch, one pass over the data, by decoupled look-back (Merrill and
// Garland 2016, "Single-pass Parallel Prefix Scan with Decoupled Look-back", NVIDIA NVR-2016-002).
//
// Each block takes the next tile from a ticket counter, so a tile waits only on tiles whose
// blocks already run; it scans its tile in shared memory, publishes its total, then walks back
// over its predecessors' published words, adding aggregates until it meets an inclusive prefix,
// and publishes its own inclusive prefix. A status word holds the launch's epoch in its high
// half, so the words of an earlier launch read as not yet published and no reset is needed.
#include "common.cuh"

// SCAN_THREADS and SCAN_ITEMS: src/backend/cuda/args.rs.
constexpr unsigned SCAN_TILE = SCAN_THREADS * SCAN_ITEMS;

// The flags of a status word's low half, above its 30-bit value.
constexpr unsigned long long STATUS_AGGREGATE = 1ull << 30;
constexpr unsigned long long STATUS_INCLUSIVE = 2ull << 30;
constexpr unsigned long long STATUS_VALUE = (1ull << 30) - 1;

// Shared-memory slot of tile element i, padded by one word every 32 so that a thread's
// consecutive items fall in distinct banks across the warp.
__device__ constexpr unsigned padded(unsigned i) { return i + (i >> 5); }

__device__ inline void publish(unsigned long long* status, unsigned tile, unsigned epoch,
                               unsigned long long flag, unsigned value) {
    atomicExch(&status[tile], ((unsigned long long)epoch << 32) | flag | value);
}

// The sum of every tile before `tile`, from the predecessors' status words.
__device__ inline unsigned look_back(const unsigned long long* status, unsigned tile,
                                     unsigned epoch) {
    unsigned sum = 0;
    for (unsigned j = tile; j-- > 0;) {
        unsigned long long word;
        do {
            word = *(const volatile unsigned long long*)&status[j];
        } while ((unsigned)(word >> 32) != epoch);
        sum += (unsigned)(word & STATUS_VALUE);
        if (word & STATUS_INCLUSIVE) {
            break;
        }
    }
    return sum;
}

// out[i] = sum of in[0..i] for i in 0..=n (out[n] the total, below 2^30); in and out may be
// the same buffer; `clear` zeroes in[0..n] as it is read (the grid's counts, for the next
// sort). `status` holds one word per tile (gridDim.x = n / SCAN_TILE rounded up), zero or of
// an earlier epoch; `ticket` is zero and is left zero.
extern "C" __global__ void __launch_bounds__(SCAN_THREADS) exclusive_scan(ExclusiveScanArgs args) {
    EXCLUSIVE_SCAN_ARGS(args);
    __shared__ unsigned tile[padded(SCAN_TILE)];
    __shared__ unsigned warp_total[SCAN_THREADS / 32];
    __shared__ unsigned tile_index;
    __shared__ unsigned tile_prefix;
    unsigned t = threadIdx.x;
    unsigned lane = t & 31;
    unsigned warp = t >> 5;
    if (t == 0) {
        unsigned taken = atomicAdd(ticket, 1u);
        if (taken == gridDim.x - 1) {
            *ticket = 0;
        }
        tile_index = taken;
    }
    __syncthreads();
    unsigned base = tile_index * SCAN_TILE;
#pragma unroll
    for (unsigned k = 0; k < SCAN_ITEMS; ++k) {
        unsigned i = base + k * SCAN_THREADS + t;
        unsigned v = 0;
        if (i < n) {
            v = in[i];
            if (clear) {
                in[i] = 0;
            }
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
        unsigned w = lane < SCAN_THREADS / 32 ? warp_total[lane] : 0;
        for (unsigned d = 1; d < 32; d <<= 1) {
            unsigned other = __shfl_up_sync(0xffffffffu, w, d);
            if (lane >= d) {
                w += other;
            }
        }
        if (lane < SCAN_THREADS / 32) {
            warp_total[lane] = w;
        }
    }
    __syncthreads();
    if (t == 0) {
        unsigned aggregate = warp_total[SCAN_THREADS / 32 - 1];
        unsigned prefix = 0;
        if (tile_index == 0) {
            publish(status, 0, epoch, STATUS_INCLUSIVE, aggregate);
        } else {
            publish(status, tile_index, epoch, STATUS_AGGREGATE, aggregate);
            prefix = look_back(status, tile_index, epoch);
            publish(status, tile_index, epoch, STATUS_INCLUSIVE, prefix + aggregate);
        }
        if (tile_index == gridDim.x - 1) {
            out[n] = prefix + aggregate;
        }
        tile_prefix = prefix;
    }
    __syncthreads();
    unsigned exclusive = tile_prefix + inclusive - sum + (warp > 0 ? warp_total[warp - 1] : 0);
#pragma unroll
    for (unsigned k = 0; k < SCAN_ITEMS; ++k) {
        tile[padded(t * SCAN_ITEMS + k)] = exclusive + run[k];
    }
    __syncthreads();
#pragma unroll
    for (unsigned k = 0; k < SCAN_ITEMS; ++k) {
        unsigned i = base + k * SCAN_THREADS + t;
        if (i < n) {
            out[i] = tile[padded(k * SCAN_THREADS + t)];
        }
    }
}
