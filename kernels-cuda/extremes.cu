// The fluid state's extremes (src/backend/mod.rs `Extremes`) in one launch: each block
// reduces its particles with warp shuffles and folds them into a global accumulator with
// atomics; the last block to finish writes the result and resets the accumulator, so the
// host downloads one small struct and nothing has to be cleared between steps. In a batch of
// device-resident steps (src/backend/resident.rs) the host downloads nothing: record_step
// appends the result to the batch's records and chooses the next dt.
#include "common.cuh"

// ExtremesAccumulator, ExtremesResult and EXTREMES_THREADS: src/backend/cuda/args.rs.
constexpr unsigned long long FASTEST_NONE = 0xffffffffull;  // speed 0 at index 0
constexpr unsigned NONE = 0xffffffffu;

// Non-negative floats order as their bits; NaN speeds and accelerations are skipped, as
// the CPU's comparisons skip them.
extern "C" __global__ void __launch_bounds__(EXTREMES_THREADS) extremes(ExtremesArgs args) {
    EXTREMES_ARGS(args);
    if (kept != nullptr) {
        n = min(*kept, n);
    }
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

// The next dt from a step's extremes: src/timestep.rs `DtRule::next_dt`, the same operations
// in the same order (IEEE division and sqrtf: no fast-math).
__device__ inline float next_dt(const DtRule& rule, float max_speed, float max_acceleration) {
    float cfl = rule.cfl_h / (rule.sound_speed + max_speed);
    float force = 0.25f * sqrtf(rule.h / fmaxf(max_acceleration, 1e-6f));
    return fminf(fminf(fminf(cfl, force), rule.viscous), rule.max_dt);
}

// Ends a device-resident step, after extremes (which has reset its accumulator for the next
// step): its record at records[step], with the positions of the first non-finite and the
// fastest particle among those the reduction covered, and the next step's length where the
// stages read it. One thread.
extern "C" __global__ void record_step(RecordStepArgs args) {
    RECORD_STEP_ARGS(args);
    if (thread_index() != 0) {
        return;
    }
    unsigned count = kept != nullptr ? min(*kept, n) : n;
    ExtremesResult e = *result;
    DeviceStep r;
    r.dt = *dt_device;
    r.max_speed = e.max_speed;
    r.max_acceleration = e.max_acceleration;
    r.first_non_finite = e.first_non_finite;
    r.fastest = count > 0 ? e.fastest : NONE;
    r.kept = count;
    r.next_dt = next_dt(rule, e.max_speed, e.max_acceleration);
    r.pad = 0;
    float4 none = make_float4(0.0f, 0.0f, 0.0f, 0.0f);
    r.non_finite_position = e.first_non_finite < count ? pos[e.first_non_finite] : none;
    r.fastest_position = r.fastest < count ? pos[r.fastest] : none;
    records[step] = r;
    *dt_device = r.next_dt;
}
