// The vortex sub-particles of Fujisawa et al. §3.4 (Eq. 10-11), one thread per fluid particle,
// as src/subparticles/advance.rs loops them; the scalar functions mirror
// src/subparticles/{cascade,level_energy,rotation}.rs line by line. Also the scatter that moves
// each particle's rows of sub-particle state with it when the fluid is sorted, and the splats
// of the turbulence-aware surface (§3.5, Eq. 13-14, src/subparticles/{surface,device}.rs).
//
// Particle i's pairs (L, j) sit at i * (2^L_max - 1) + 2^L - 1 + j, its level energies at
// i * L_max + L (src/subparticles/state.rs).
#include "common.cuh"

// Angle a pair turns about one axis (src/subparticles/rotation.rs `TURN_PER_AXIS`).
constexpr float TURN_PER_AXIS = 1.0f;
// The grid spacing of the cells that seed a redraw (rotation.rs `REDRAW_CELL`).
constexpr float REDRAW_CELL = 1.0f / 64.0f;
constexpr float TAU_F = 6.28318530717958647692f;

__device__ inline float3 cross(float3 a, float3 b) {
    return make_float3(a.y * b.z - b.y * a.z, a.z * b.x - b.z * a.x, a.x * b.y - b.x * a.y);
}

// ------------------------------------------------------ src/subparticles/cascade.rs

// Eq. 10: |u_hat| = sqrt(2 e) (`pair_speed`).
__device__ inline float pair_speed(float e) { return sqrtf(2.0f * fmaxf(e, 0.0f)); }

// Eq. 11: omega = |u_hat| dt / r_{L+1} (`rotation_angle`).
__device__ inline float rotation_angle(float e, float child_radius, float dt) {
    return pair_speed(e) * dt / child_radius;
}

// ------------------------------------------------- src/subparticles/level_energy.rs

// The paper's model (`forward_scatter`).
__device__ inline float forward_scatter(float held, float cascade) { return fmaxf(held, cascade); }

// gamma = 2 nu / r^2 (`viscous_rate`).
__device__ inline float viscous_rate(float nu, float r) { return 2.0f * nu / (r * r); }

// Omega = sqrt(2 max(E, c)) / r (`exchange_rate`).
__device__ inline float exchange_rate(float held, float cascade, float r) {
    return pair_speed(fmaxf(held, cascade)) / r;
}

// The dissipative model over one step (`dissipative`).
__device__ inline float dissipative(float held, float cascade, float r, float nu, float dt) {
    float omega = exchange_rate(held, cascade, r);
    float rate = omega + viscous_rate(nu, r);
    if (rate <= 0.0f) {
        return held;
    }
    float settled = omega * cascade / rate;
    return settled + (held - settled) * expf(-rate * dt);
}

// ----------------------------------------------------- src/subparticles/rotation.rs

// glam's `normalize`: v times the reciprocal of its length.
__device__ inline float3 unit(float3 v) { return v * (1.0f / sqrtf(dot(v, v))); }

// c cos(angle) + (a x c) sin(angle), renormalised (`rotate`).
__device__ inline float3 rotate(float3 c, float3 a, float angle) {
    return unit(c * cosf(angle) + cross(a, c) * sinf(angle));
}

// a made perpendicular to c and unit (`perpendicular_part`).
__device__ inline float3 perpendicular_part(float3 a, float3 c) { return unit(a - c * dot(a, c)); }

// The unit vector perpendicular to c at angle theta in Duff et al.'s basis (`axis_at`,
// `orthonormal_pair`).
__device__ inline float3 axis_at(float3 c, float theta) {
    float sign = copysignf(1.0f, c.z);
    float a = -1.0f / (sign + c.z);
    float b = c.x * c.y * a;
    float3 u = make_float3(1.0f + sign * c.x * c.x * a, sign * b, -sign * c.x);
    float3 v = make_float3(b, sign + c.y * c.y * a, -c.y);
    return u * cosf(theta) + v * sinf(theta);
}

// PCG-RXS-M-XS (Jarzynski & Olano 2020) (`pcg_hash`).
__device__ inline unsigned pcg_hash(unsigned x) {
    unsigned state = x * 747796405u + 2891336453u;
    unsigned word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// Top 24 bits times 2^-24 (`unit_float`).
__device__ inline float unit_float(unsigned bits) { return (float)(bits >> 8u) * (1.0f / 16777216.0f); }

// The cell of a component of c on the grid of REDRAW_CELL (`redraw_words`).
__device__ inline unsigned redraw_cell(float x) { return (unsigned)(int)floorf(x / REDRAW_CELL); }

// The seed's hash chained over the cell of c and the pair (`redrawn_axis`, `hash_words`).
__device__ inline float3 redrawn_axis(float3 c, unsigned seed, unsigned pair) {
    unsigned h = pcg_hash(seed);
    h = pcg_hash(h ^ redraw_cell(c.x));
    h = pcg_hash(h ^ redraw_cell(c.y));
    h = pcg_hash(h ^ redraw_cell(c.z));
    h = pcg_hash(h ^ pair);
    return axis_at(c, TAU_F * unit_float(h));
}

// ------------------------------------------------------ src/subparticles/advance.rs

// One step of particle i's levels and pairs (`advance`).
extern "C" __global__ void advance_subparticles(AdvanceSubparticlesArgs args) {
    ADVANCE_SUBPARTICLES_ARGS(args);
    unsigned i = thread_index();
    if (i >= n) {
        return;
    }
    unsigned pairs = (1u << sp.levels) - 1u;
    float e0 = energy[i];
    for (unsigned level = 0; level < sp.levels; level++) {
        float r = table.level[level].x;
        float dt = step_length(table.level[level].z, dt_device);
        float cascade = e0 * table.level[level].y;
        unsigned e = i * sp.levels + level;
        float held = level_energy[e];
        held = sp.model == 0 ? forward_scatter(held, cascade)
                             : dissipative(held, cascade, r, sp.viscosity, dt);
        level_energy[e] = held;
        float angle = rotation_angle(held, r, dt);
        if (angle == 0.0f) {
            continue;
        }
        for (unsigned j = 0; j < (1u << level); j++) {
            unsigned pair = (1u << level) - 1u + j;
            unsigned k = i * pairs + pair;
            float3 c = rotate(xyz(direction[k]), xyz(axis[k]), angle);
            direction[k] = with_w0(c);
            float t = turned[k] + angle;
            if (t >= TURN_PER_AXIS) {
                t = fmodf(t, TURN_PER_AXIS);
                axis[k] = with_w0(redrawn_axis(c, sp.seed, pair));
            } else {
                axis[k] = with_w0(perpendicular_part(xyz(axis[k]), c));
            }
            turned[k] = t;
        }
    }
}

// Moves fluid particle i's rows to those of its sorted place start[key] + rank, as
// `reorder_fluid` of grid.cu moves the particle (src/subparticles/state.rs `permute`). One
// thread per particle walks its rows; with per_row, thread e moves row e of the pairs and of
// the level energies (a particle has no more levels than pairs), so that a warp reads
// consecutive rows.
extern "C" __global__ void reorder_subparticles(ReorderSubparticlesArgs args) {
    REORDER_SUBPARTICLES_ARGS(args);
    unsigned pairs = (1u << levels) - 1u;
    if (per_row) {
        unsigned e = thread_index();
        if (e < n * pairs) {
            unsigned i = e / pairs;
            unsigned row = (start[key[i]] + rank[i]) * pairs + (e - i * pairs);
            direction_out[row] = direction[e];
            axis_out[row] = axis[e];
            turned_out[row] = turned[e];
        }
        if (e < n * levels) {
            unsigned i = e / levels;
            level_energy_out[(start[key[i]] + rank[i]) * levels + (e - i * levels)] =
                level_energy[e];
        }
        return;
    }
    unsigned i = thread_index();
    if (i >= n) {
        return;
    }
    unsigned to = start[key[i]] + rank[i];
    for (unsigned p = 0; p < pairs; p++) {
        direction_out[to * pairs + p] = direction[i * pairs + p];
        axis_out[to * pairs + p] = axis[i * pairs + p];
        turned_out[to * pairs + p] = turned[i * pairs + p];
    }
    for (unsigned l = 0; l < levels; l++) {
        level_energy_out[to * levels + l] = level_energy[i * levels + l];
    }
}

// ------------------------------------------------------ src/subparticles/surface.rs

// 2^(-5/3), the energy of a level over that of the level above (src/subparticles/cascade.rs
// `LEVEL_ENERGY_RATIO`).
constexpr float LEVEL_ENERGY_RATIO = 0.31498026f;

// The energy level l of `top` levels holds for Eq. 13, level `top` one cascade step below the
// last (`surface_level`'s `at`).
__device__ inline float held_at(const float* energies, unsigned top, unsigned l) {
    return l < top ? fmaxf(energies[l], 0.0f) : fmaxf(energies[top - 1], 0.0f) * LEVEL_ENERGY_RATIO;
}

// Eq. 13: the surface level L_i of a particle whose `top` levels hold `energies`
// (`surface_level`).
__device__ inline float surface_level(const float* energies, unsigned top, float e_cri) {
    float e0 = held_at(energies, top, 0);
    if (e0 <= e_cri) {
        return logf(e0 / e_cri) / logf(1.0f / LEVEL_ENERGY_RATIO);
    }
    for (unsigned l = 0; l < top; ++l) {
        float a = held_at(energies, top, l);
        float b = held_at(energies, top, l + 1);
        if (b < e_cri) {
            float t = b > 0.0f ? logf(a / e_cri) / logf(a / b) : 0.0f;
            return (float)l + t;
        }
    }
    return (float)top;
}

// Eq. 14: the two levels at surface level `level` of `levels` and their weights
// (`level_weights`).
struct LevelWeights {
    unsigned level[2];
    float weight[2];
};

__device__ inline LevelWeights level_weights(float level, unsigned levels) {
    if (level <= 0.0f) {
        return {{0u, 1u}, {1.0f, 0.0f}};
    }
    if (level >= (float)levels) {
        return {{levels, levels}, {1.0f, 0.0f}};
    }
    float down = floorf(level);
    float t = level - down;
    unsigned d = (unsigned)down;
    return {{d, d + 1u}, {1.0f - t, t}};
}

// The centre of sub-particle j of level l below the particle at x whose pairs point along
// `dirs` (src/subparticles/hierarchy.rs `Hierarchy::for_each_centre`): down the path from the
// particle, each child r_{k+1} from its parent along +c^{k,j} (the first child) or -c^{k,j}.
__device__ inline float3 sub_particle_centre(const SplatParams& t, const float4* __restrict__ dirs,
                                             float3 x, unsigned l, unsigned j) {
    for (unsigned k = 0; k < l; ++k) {
        float3 offset = xyz(dirs[(1u << k) - 1u + (j >> (l - k))]) * t.level[k + 1].x;
        x = ((j >> (l - k - 1u)) & 1u) ? x - offset : x + offset;
    }
    return x;
}

// Eq. 13-14 for fluid particle i (`splats`): its surface level, then the splats of its one or
// two levels of positive weight in its slots i * slots ..: centre and support (w) of each
// sub-particle, level by level in the hierarchy's order, with their counts and weights
// V w / 2^L in its head.
extern "C" __global__ void subparticle_splats(SubparticleSplatsArgs args) {
    SUBPARTICLE_SPLATS_ARGS(args);
    unsigned i = thread_index();
    if (i >= n) {
        return;
    }
    float level = surface_level(level_energy + i * t.levels, t.levels, t.e_cri);
    LevelWeights lw = level_weights(level, t.levels);
    const float4* dirs = direction + i * ((1u << t.levels) - 1u);
    float4* out = splats + i * t.slots;
    float3 x = xyz(pos[i]);
    SplatHead head;
    for (unsigned a = 0; a < 2; ++a) {
        unsigned l = lw.level[a];
        float w = lw.weight[a];
        head.count[a] = w <= 0.0f ? 0u : 1u << l;
        head.weight[a] = w * t.volume / t.level[l].z;
        for (unsigned j = 0; j < head.count[a]; ++j) {
            float3 c = sub_particle_centre(t, dirs, x, l, j);
            *out++ = make_float4(c.x, c.y, c.z, t.level[l].y);
        }
    }
    heads[i] = head;
}
