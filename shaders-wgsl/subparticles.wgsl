// subparticles.wgsl: the vortex sub-particles of Fujisawa et al. §3.4 (Eq. 10-11), one thread
// per fluid particle, as src/subparticles/advance.rs loops them; the scalar functions mirror
// src/subparticles/{cascade,level_energy,rotation}.rs line by line, and the CPU backend is the
// reference they are tested against (tests/parity_wgpu.rs). Also the gather that moves each
// particle's rows of sub-particle state with it when the fluid is sorted, and the splats of the
// turbulence-aware surface (§3.5, Eq. 13-14, src/subparticles/{surface,device}.rs).
//
// Particle i's pairs (L, j) sit at i * (2^L_max - 1) + 2^L - 1 + j, its level energies at
// i * L_max + L (src/subparticles/state.rs).

// Angle a pair turns about one axis (src/subparticles/rotation.rs `TURN_PER_AXIS`).
const TURN_PER_AXIS: f32 = 1.0;
// The grid spacing of the cells that seed a redraw (rotation.rs `REDRAW_CELL`).
const REDRAW_CELL: f32 = 0.015625;
const TAU: f32 = 6.28318530717958647692;

@group(0) @binding(1) var<uniform> sub: SubParticleParams;
// Per level L: x = r_{L+1}, y = (2^(-5/3))^L, z = dt of the step (src/subparticles/advance.rs
// `level_table`).
@group(0) @binding(2) var<uniform> level_table: array<vec4<f32>, MAX_LEVELS>;
// The particle wavelet energy e_0 (Eq. 4).
@group(0) @binding(3) var<storage, read> energy: array<f32>;
@group(0) @binding(4) var<storage, read_write> direction: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> axis: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> turned: array<f32>;
@group(0) @binding(7) var<storage, read_write> level_energy: array<f32>;
// The sort's order (grid.wgsl): sorted particle k is old particle order[k].
@group(0) @binding(8) var<storage, read> order: array<u32>;
@group(0) @binding(9) var<storage, read> src_direction: array<vec4<u32>>;
@group(0) @binding(10) var<storage, read> src_axis: array<vec4<u32>>;
@group(0) @binding(11) var<storage, read> src_turned: array<u32>;
@group(0) @binding(12) var<storage, read> src_energy: array<u32>;
@group(0) @binding(13) var<storage, read_write> dst_direction: array<vec4<u32>>;
@group(0) @binding(14) var<storage, read_write> dst_axis: array<vec4<u32>>;
@group(0) @binding(15) var<storage, read_write> dst_turned: array<u32>;
@group(0) @binding(16) var<storage, read_write> dst_energy: array<u32>;
// The fluid positions, sorted.
@group(0) @binding(17) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(18) var<uniform> splat_params: SplatParams;
@group(0) @binding(19) var<storage, read_write> heads: array<SplatHead>;
// Per particle `slots` splats: centre and support (w).
@group(0) @binding(20) var<storage, read_write> splats: array<vec4<f32>>;

// ------------------------------------------------------ src/subparticles/cascade.rs

// Eq. 10: |u_hat| = sqrt(2 e) (`pair_speed`).
fn pair_speed(e: f32) -> f32 {
    return sqrt(2.0 * max(e, 0.0));
}

// Eq. 11: omega = |u_hat| dt / r_{L+1} (`rotation_angle`).
fn rotation_angle(e: f32, child_radius: f32, dt: f32) -> f32 {
    return pair_speed(e) * dt / child_radius;
}

// ------------------------------------------------- src/subparticles/level_energy.rs

// The paper's model (`forward_scatter`).
fn forward_scatter(held: f32, cascade: f32) -> f32 {
    return max(held, cascade);
}

// gamma = 2 nu / r^2 (`viscous_rate`).
fn viscous_rate(nu: f32, r: f32) -> f32 {
    return 2.0 * nu / (r * r);
}

// Omega = sqrt(2 max(E, c)) / r (`exchange_rate`).
fn exchange_rate(held: f32, cascade: f32, r: f32) -> f32 {
    return pair_speed(max(held, cascade)) / r;
}

// The dissipative model over one step (`dissipative`).
fn dissipative(held: f32, cascade: f32, r: f32, nu: f32, dt: f32) -> f32 {
    let omega = exchange_rate(held, cascade, r);
    let rate = omega + viscous_rate(nu, r);
    if rate <= 0.0 {
        return held;
    }
    let settled = omega * cascade / rate;
    return settled + (held - settled) * exp(-rate * dt);
}

// ----------------------------------------------------- src/subparticles/rotation.rs

// glam's `normalize`: v times the reciprocal of its length.
fn unit(v: vec3<f32>) -> vec3<f32> {
    return v * (1.0 / sqrt(dot(v, v)));
}

// c cos(angle) + (a x c) sin(angle), renormalised (`rotate`).
fn rotate(c: vec3<f32>, a: vec3<f32>, angle: f32) -> vec3<f32> {
    return unit(c * cos(angle) + cross(a, c) * sin(angle));
}

// a made perpendicular to c and unit (`perpendicular_part`).
fn perpendicular_part(a: vec3<f32>, c: vec3<f32>) -> vec3<f32> {
    return unit(a - dot(a, c) * c);
}

// Duff et al.'s basis perpendicular to c (`orthonormal_pair`), u and v.
fn orthonormal_u(c: vec3<f32>, sign: f32, a: f32, b: f32) -> vec3<f32> {
    return vec3<f32>(1.0 + sign * c.x * c.x * a, sign * b, -sign * c.x);
}

fn orthonormal_v(c: vec3<f32>, sign: f32, a: f32, b: f32) -> vec3<f32> {
    return vec3<f32>(b, sign + c.y * c.y * a, -c.y);
}

// The unit vector perpendicular to c at angle theta (`axis_at`).
fn axis_at(c: vec3<f32>, theta: f32) -> vec3<f32> {
    // 1 with the sign bit of c.z (Rust's copysign), also for -0.
    let sign = select(1.0, -1.0, (bitcast<u32>(c.z) & 0x80000000u) != 0u);
    let a = -1.0 / (sign + c.z);
    let b = c.x * c.y * a;
    return orthonormal_u(c, sign, a, b) * cos(theta) + orthonormal_v(c, sign, a, b) * sin(theta);
}

// PCG-RXS-M-XS (Jarzynski & Olano 2020) (`pcg_hash`).
fn pcg_hash(x: u32) -> u32 {
    let state = x * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// Top 24 bits times 2^-24 (`unit_float`).
fn unit_float(bits: u32) -> f32 {
    return f32(bits >> 8u) * (1.0 / 16777216.0);
}

// The cell of a component of c on the grid of REDRAW_CELL (`redraw_words`).
fn redraw_cell(x: f32) -> u32 {
    return bitcast<u32>(i32(floor(x / REDRAW_CELL)));
}

// The seed's hash chained over the cell of c and the pair (`redrawn_axis`, `hash_words`).
fn redrawn_axis(c: vec3<f32>, seed: u32, pair: u32) -> vec3<f32> {
    var h = pcg_hash(seed);
    h = pcg_hash(h ^ redraw_cell(c.x));
    h = pcg_hash(h ^ redraw_cell(c.y));
    h = pcg_hash(h ^ redraw_cell(c.z));
    h = pcg_hash(h ^ pair);
    return axis_at(c, TAU * unit_float(h));
}

// ------------------------------------------------------ src/subparticles/advance.rs

// One step of particle i's levels and pairs (`advance`).
@compute @workgroup_size(PARTICLE_WG)
fn advance_subparticles(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid, PARTICLE_WG);
    if i >= params.n_fluid {
        return;
    }
    let pairs = (1u << sub.levels) - 1u;
    let e0 = energy[i];
    for (var level = 0u; level < sub.levels; level++) {
        let r = level_table[level].x;
        let dt = level_table[level].z;
        let cascade = e0 * level_table[level].y;
        let e = i * sub.levels + level;
        var held = level_energy[e];
        if sub.model == 0u {
            held = forward_scatter(held, cascade);
        } else {
            held = dissipative(held, cascade, r, sub.viscosity, dt);
        }
        level_energy[e] = held;
        let angle = rotation_angle(held, r, dt);
        if angle == 0.0 {
            continue;
        }
        for (var j = 0u; j < (1u << level); j++) {
            let pair = (1u << level) - 1u + j;
            let k = i * pairs + pair;
            let c = rotate(direction[k].xyz, axis[k].xyz, angle);
            direction[k] = vec4<f32>(c, 0.0);
            var t = turned[k] + angle;
            if t >= TURN_PER_AXIS {
                t = t % TURN_PER_AXIS;
                axis[k] = vec4<f32>(redrawn_axis(c, sub.seed, pair), 0.0);
            } else {
                axis[k] = vec4<f32>(perpendicular_part(axis[k].xyz, c), 0.0);
            }
            turned[k] = t;
        }
    }
}

// Whether reorder_subparticles runs one thread per row rather than per particle
// (src/backend/switches.rs `SUBPARTICLE_ROWS_VAR`).
override PER_ROW: bool = false;

// dst rows of sorted particle k = src rows of old particle order[k], as raw bits
// (src/subparticles/state.rs `permute`). One thread per particle walks its rows; with PER_ROW,
// thread e writes row e of the pairs and of the level energies (a particle has no more levels
// than pairs), so that consecutive threads write consecutive rows.
@compute @workgroup_size(PARTICLE_WG)
fn reorder_subparticles(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let pairs = (1u << sub.levels) - 1u;
    if PER_ROW {
        let e = linear_index(wid, nwg, lid, PARTICLE_WG);
        if e < params.n_fluid * pairs {
            let k = e / pairs;
            let src = order[k] * pairs + (e - k * pairs);
            dst_direction[e] = src_direction[src];
            dst_axis[e] = src_axis[src];
            dst_turned[e] = src_turned[src];
        }
        if e < params.n_fluid * sub.levels {
            let k = e / sub.levels;
            dst_energy[e] = src_energy[order[k] * sub.levels + (e - k * sub.levels)];
        }
        return;
    }
    let k = linear_index(wid, nwg, lid, PARTICLE_WG);
    if k >= params.n_fluid {
        return;
    }
    let i = order[k];
    for (var p = 0u; p < pairs; p++) {
        dst_direction[k * pairs + p] = src_direction[i * pairs + p];
        dst_axis[k * pairs + p] = src_axis[i * pairs + p];
        dst_turned[k * pairs + p] = src_turned[i * pairs + p];
    }
    for (var l = 0u; l < sub.levels; l++) {
        dst_energy[k * sub.levels + l] = src_energy[i * sub.levels + l];
    }
}

// ------------------------------------------------------ src/subparticles/surface.rs

// 2^(-5/3), the energy of a level over that of the level above (src/subparticles/cascade.rs
// `LEVEL_ENERGY_RATIO`).
const LEVEL_ENERGY_RATIO: f32 = 0.31498026;

// The energy level l of particle i holds for Eq. 13, level L_max one cascade step below the
// last (`surface_level`'s `at`).
fn held_at(i: u32, l: u32) -> f32 {
    let top = splat_params.levels;
    if l < top {
        return max(level_energy[i * top + l], 0.0);
    }
    return max(level_energy[i * top + top - 1u], 0.0) * LEVEL_ENERGY_RATIO;
}

// Eq. 13: the surface level L_i of particle i (`surface_level`). The CPU's log of a level
// without energy is -inf; WGSL leaves log(0) undefined, so such a particle gets -1 here, below
// zero alike.
fn surface_level(i: u32) -> f32 {
    let top = splat_params.levels;
    let e_cri = splat_params.e_cri;
    let e0 = held_at(i, 0u);
    if e0 <= 0.0 {
        return -1.0;
    }
    if e0 <= e_cri {
        return log(e0 / e_cri) / log(1.0 / LEVEL_ENERGY_RATIO);
    }
    for (var l = 0u; l < top; l++) {
        let a = held_at(i, l);
        let b = held_at(i, l + 1u);
        if b < e_cri {
            var t = 0.0;
            if b > 0.0 {
                t = log(a / e_cri) / log(a / b);
            }
            return f32(l) + t;
        }
    }
    return f32(top);
}

// Eq. 14: the two levels at a surface level and their weights (`level_weights`).
struct LevelWeights {
    level: vec2<u32>,
    weight: vec2<f32>,
}

fn level_weights(level: f32, levels: u32) -> LevelWeights {
    if level <= 0.0 {
        return LevelWeights(vec2<u32>(0u, 1u), vec2<f32>(1.0, 0.0));
    }
    if level >= f32(levels) {
        return LevelWeights(vec2<u32>(levels), vec2<f32>(1.0, 0.0));
    }
    let down = floor(level);
    let t = level - down;
    let d = u32(down);
    return LevelWeights(vec2<u32>(d, d + 1u), vec2<f32>(1.0 - t, t));
}

// The centre of sub-particle j of level l below particle i at x (src/subparticles/hierarchy.rs
// `Hierarchy::for_each_centre`): down the path from the particle, each child r_{k+1} from its
// parent along +c^{k,j} (the first child) or -c^{k,j}.
fn sub_particle_centre(i: u32, x: vec3<f32>, l: u32, j: u32) -> vec3<f32> {
    let first = i * ((1u << splat_params.levels) - 1u);
    var c = x;
    for (var k = 0u; k < l; k++) {
        let offset = direction[first + (1u << k) - 1u + (j >> (l - k))].xyz * splat_params.level[k + 1u].x;
        if ((j >> (l - k - 1u)) & 1u) == 1u {
            c = c - offset;
        } else {
            c = c + offset;
        }
    }
    return c;
}

// Eq. 13-14 for fluid particle i (`splats`): its surface level, then the splats of its one or
// two levels of positive weight in its slots i * slots ..: centre and support of each
// sub-particle, level by level in the hierarchy's order, with their counts and weights
// V w / 2^L in its head.
@compute @workgroup_size(PARTICLE_WG)
fn subparticle_splats(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid, PARTICLE_WG);
    if i >= params.n_fluid {
        return;
    }
    let lw = level_weights(surface_level(i), splat_params.levels);
    let x = pos[i].xyz;
    var head: SplatHead;
    var slot = i * splat_params.slots;
    for (var a = 0u; a < 2u; a++) {
        let l = lw.level[a];
        let w = lw.weight[a];
        let row = splat_params.level[l];
        var count = 0u;
        if !(w <= 0.0) {
            count = 1u << l;
        }
        head.count[a] = count;
        head.weight[a] = w * splat_params.volume / row.z;
        for (var j = 0u; j < count; j++) {
            splats[slot] = vec4<f32>(sub_particle_centre(i, x, l, j), row.y);
            slot++;
        }
    }
    heads[i] = head;
}
