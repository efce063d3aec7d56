// Particle wavelet turbulence (Fujisawa et al. §3.2-3.3): the wavelet energy of Eq. 4-6 and the
// turbulence force of Eq. 8-9, `lanes` threads per fluid particle (common.cuh's LaneGroup; one
// lane loops as src/backend/cpu.rs does).
#include "turbulence.cuh"

// e_i = 1/2 |u_hat_i|^2 (Eq. 4, 6) of the SPH velocity over the fluid neighbours.
extern "C" __global__ void wavelet_energy(WaveletEnergyArgs args) {
    WAVELET_ENERGY_ARGS(args);
    LaneGroup g = lane_group(lanes);
    unsigned i = g.item;
    if (i >= n) {
        return;
    }
    float inv_scale = 1.0f / t.scale;
    float3 x_i = xyz(pos[i]);
    float3 u_i = xyz(vel[i]);
    WaveletSum sum;
    for_each_neighbour(p, fluid_start, pos, x_i, g, [&](unsigned j, float3, float r) {
        sum.add(xyz(vel[j]) - u_i, r, inv_scale);
    });
    sum.weighted = lane_sum(g, sum.weighted);
    sum.total = lane_sum(g, sum.total);
    if (g.lane == 0u) {
        energy[i] = sum.energy(t.norm);
    }
}

// a_i += A e_i y(x_i) / dt (model 0, the paper's), or, in the synthesis model (any other),
// the synthesised velocity d_i = A |u_hat_i| y(x_i) that kick_drift moves the particle with.
// The synthesised velocity fades out over one support towards the nearest boundary particle.
extern "C" __global__ void turbulence_force(TurbulenceForceArgs args) {
    TURBULENCE_FORCE_ARGS(args);
    LaneGroup g = lane_group(lanes);
    unsigned i = g.item;
    if (i >= n) {
        return;
    }
    float e = energy[i];
    float3 y = turbulence_field_tile(tile, t, xyz(pos[i]), g);
    if (t.model == 0) {
        if (g.lane == 0u) {
            float step = step_length(dt, dt_device);
            acc[i] = with_w0(xyz(acc[i]) + paper_acceleration(t.amplitude, step, e, y));
        }
    } else {
        float wall = p.h;
        for_each_neighbour(p, boundary_start, b_pos, xyz(pos[i]), g,
                           [&](unsigned, float3, float r) { wall = fminf(wall, r); });
        float ramp = wall_ramp(lane_min(g, wall) / p.h);
        if (g.lane == 0u) {
            synthesised[i] = with_w0(synthesised_velocity(t.amplitude, e, y) * ramp);
        }
    }
}
