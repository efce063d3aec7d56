// Time integration: the leapfrog update of the fluid and the kinematic bodies' placement.
#include "common.cuh"

// v = (v + a kick) keep, then x += (v + d) drift, d the synthesised velocity of the
// turbulence's synthesis model (zero without it).
extern "C" __global__ void kick_drift(unsigned n, float4* __restrict__ pos, float4* __restrict__ vel,
                                      const float4* __restrict__ acc,
                                      const float4* __restrict__ synthesised, float kick,
                                      float drift, float keep) {
    unsigned i = thread_index();
    if (i >= n) {
        return;
    }
    float3 v = (xyz(vel[i]) + xyz(acc[i]) * kick) * keep;
    vel[i] = with_w0(v);
    pos[i] = with_w0(xyz(pos[i]) + (v + xyz(synthesised[i])) * drift);
}

// The poses of up to BODY_POSES moving bodies, passed by value with the launch.
constexpr unsigned BODY_POSES = 32;
struct BodyPoses {
    float4 centre[BODY_POSES];
    float4 velocity[BODY_POSES];
};
static_assert(sizeof(BodyPoses) == 1024, "BodyPoses of src/backend/cuda.rs");

// Places the particles of bodies first + 1 ..= first + count at centre + local with the
// body's velocity; other particles keep theirs.
extern "C" __global__ void move_bodies(unsigned n_boundary, float4* __restrict__ b_pos,
                                       float4* __restrict__ b_vel, const unsigned* __restrict__ b_body,
                                       const float4* __restrict__ b_local, unsigned first,
                                       unsigned count, BodyPoses poses) {
    unsigned b = thread_index();
    if (b >= n_boundary) {
        return;
    }
    unsigned body = b_body[b];
    if (body <= first || body > first + count) {
        return;
    }
    unsigned k = body - 1 - first;
    b_pos[b] = with_w0(xyz(poses.centre[k]) + xyz(b_local[b]));
    b_vel[b] = poses.velocity[k];
}
