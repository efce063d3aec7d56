// The fluid state's extremes (src/backend/mod.rs `Extremes`) in one launch: each block
// reduces its particles with warp shuffles and folds them into a global accumulator with
// atomics; the last block to finish writes the result and resets the accumulator, so the
// host downloads one small struct and nothing has to be cleared between steps.
#include "common.cuh"

// ExtremesAccumulator, ExtremesResult and EXTREMES_THREADS: src/backend/cuda/args.rs.
constexpr unsigned long long FASTEST_NONE = 0xffffffffull;  // speed 0 at index 0
constexpr unsigned NONE = 0xffffffffu;

// Non-negative floats order as their bits; NaN speeds and accelerations are skipped, as
// the CPU's comparisons skip them.
extern "C" __global__ void __launch_bounds__(EXTREMES_THREADS) extremes(ExtremesArgs args) {
    EXTREMES_ARGS(args);
    unsigned long long fastest = FASTEST_NONE;
    unsigned max_acc = 0;
    unsigned first_bad = NONE;
    for (unsigned i = thread_index(); i < n; i += gridDim.x * blockDim.x) {
        float3 v = xyz(vel[i]);
        float3 a = xyz(acc[i]);
        float speed = length(v);
        float accel = length(a);
        if (!isnan(speed)) {
            unsigned long long packed =
                ((unsigned long long)__float_as_uint(speed) << 32) | (unsigned long long)(~i);
            fastest = max(fastest, packed);
        }
        if (!isnan(accel)) {
            max_acc = max(max_acc, __float_as_uint(accel));
        }
        if (first_bad == NONE && !(is_finite(xyz(pos[i])) && is_finite(v) && is_finite(a))) {
            first_bad = i;
        }
    }
    for (unsigned d = 16; d > 0; d >>= 1) {
        fastest = max(fastest, __shfl_xor_sync(0xffffffffu, fastest, d));
        max_acc = max(max_acc, __shfl_xor_sync(0xffffffffu, max_acc, d));
        first_bad = min(first_bad, __shfl_xor_sync(0xffffffffu, first_bad, d));
    }
    if ((threadIdx.x & 31) == 0) {
        atomicMax(&total->fastest, fastest);
        atomicMax(&total->max_acceleration, max_acc);
        atomicMin(&total->first_non_finite, first_bad);
        __threadfence();
    }
    __syncthreads();
    if (threadIdx.x != 0) {
        return;
    }
    __threadfence();
    if (atomicAdd(&total->blocks_done, 1u) != gridDim.x - 1) {
        return;
    }
    __threadfence();
    unsigned long long f = atomicExch(&total->fastest, FASTEST_NONE);
    result->max_speed = __uint_as_float((unsigned)(f >> 32));
    result->fastest = ~(unsigned)f;
    result->max_acceleration = __uint_as_float(atomicExch(&total->max_acceleration, 0u));
    result->first_non_finite = atomicExch(&total->first_non_finite, NONE);
    total->blocks_done = 0;
}
