// Time integration: the leapfrog update of the fluid and the kinematic bodies' placement.
#include "common.cuh"

// v = (v + a kick) keep, then x += (v + d) drift, d the synthesised velocity of the
// turbulence's synthesis model (zero without it). In a batch of device-resident steps the kick
// and the drift come from the device's dt as src/backend/resident.rs `LeapfrogHalf::times`
// computes them (exact products), and the particles past the count the last sort kept, removed
// but not yet committed, stay where they are.
extern "C" __global__ void kick_drift(KickDriftArgs args) {
    KICK_DRIFT_ARGS(args);
    unsigned i = thread_index();
    if (i >= n || (kept != nullptr && i >= *kept)) {
        return;
    }
    if (dt_device != nullptr) {
        float dt = *dt_device;
        kick = 0.5f * dt;
        drift = drifts ? dt : 0.0f;
    }
    float3 v = (xyz(vel[i]) + xyz(acc[i]) * kick) * keep;
    vel[i] = with_w0(v);
    pos[i] = with_w0(xyz(pos[i]) + (v + xyz(synthesised[i])) * drift);
}

// Places the particles of bodies first + 1 ..= first + count at centre + local with the
// body's velocity; other particles keep theirs.
extern "C" __global__ void move_bodies(MoveBodiesArgs args) {
    MOVE_BODIES_ARGS(args);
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
