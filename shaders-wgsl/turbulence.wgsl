// turbulence.wgsl: particle wavelet turbulence (Fujisawa et al. §3.2-3.3), LANES threads per
// fluid particle (common.wgsl): the wavelet energy of Eq. 4-6 over the neighbours in sorted order, and the
// turbulence force of Eq. 8-9 from a periodic wavelet noise tile. The scalar functions mirror
// src/turbulence/{noise,curl,band,force}.rs line by line (those of wavelet.rs are in
// common.wgsl, which sph.wgsl's `forces_energy` shares); the CPU backend is the reference they
// are tested against (tests/parity_wgpu.rs).

@group(0) @binding(1) var<uniform> turbulence: TurbulenceParams;
// dt of the step the force is added in (x; yzw unused).
@group(0) @binding(2) var<uniform> force_step: StepLength;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> fluid_start: array<u32>;
@group(0) @binding(6) var<storage, read_write> energy_out: array<f32>;
@group(0) @binding(7) var<storage, read> energy: array<f32>;
// The n^3 coefficients of the noise tile, x fastest.
@group(0) @binding(8) var<storage, read> tile: array<f32>;
@group(0) @binding(9) var<storage, read_write> acc: array<vec4<f32>>;
// The synthesised velocity d_i of each particle (xyz).
@group(0) @binding(10) var<storage, read_write> synthesised: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read> b_pos: array<vec4<f32>>;
@group(0) @binding(12) var<storage, read> boundary_start: array<u32>;

// --------------------------------------------------------- src/turbulence/noise.rs

// Quadratic B-spline weights and derivatives of the nodes b, b + 1, b + 2 at offset t
// (`bspline_weights`).
struct Spline {
    nodes: vec3<i32>,
    w: vec3<f32>,
    dw: vec3<f32>,
}

// The three periodic nodes touching x (tile cells) along one axis of a tile of size n, their
// weights and derivatives (`bspline_nodes`, then `bspline_weights`).
fn bspline(x: f32, n: i32) -> Spline {
    let shifted = x - 0.5;
    let base = floor(shifted);
    let b = i32(base);
    let nodes = ((vec3<i32>(b) + vec3<i32>(0, 1, 2)) % n + vec3<i32>(n)) % n;
    let t = shifted - base;
    let s = 1.0 - t;
    return Spline(nodes, vec3<f32>(0.5 * s * s, 0.5 + t * s, 0.5 * t * t), vec3<f32>(-s, s - t, t));
}

// The analytic gradient dN/dp (per tile cell) of the noise of a tile of size n (`eval_tile_grad`).
fn eval_tile_grad(n: u32, p: vec3<f32>) -> vec3<f32> {
    let m = i32(n);
    let sx = bspline(p.x, m);
    let sy = bspline(p.y, m);
    let sz = bspline(p.z, m);
    var grad = vec3<f32>(0.0);
    for (var c = 0; c < 3; c++) {
        for (var b = 0; b < 3; b++) {
            let row = n * (u32(sy.nodes[b]) + n * u32(sz.nodes[c]));
            for (var a = 0; a < 3; a++) {
                let coefficient = tile[row + u32(sx.nodes[a])];
                grad += vec3<f32>(
                    sx.dw[a] * sy.w[b] * sz.w[c],
                    sx.w[a] * sy.dw[b] * sz.w[c],
                    sx.w[a] * sy.w[b] * sz.dw[c],
                ) * coefficient;
            }
        }
    }
    return grad;
}

// ---------------------------------------------------------- src/turbulence/curl.rs

// `CHANNEL_OFFSETS`: the potential's second and third channels, in tile sizes.
const CHANNEL_OFFSET_Y: vec3<f32> = vec3<f32>(0.5, 0.25, 0.75);
const CHANNEL_OFFSET_Z: vec3<f32> = vec3<f32>(0.25, 0.75, 0.5);

// w = curl psi from the analytic gradients of the three channels (`potential_tile`,
// `curl_tile`).
fn curl_tile(n: u32, p: vec3<f32>) -> vec3<f32> {
    let size = f32(n);
    let gx = eval_tile_grad(n, p);
    let gy = eval_tile_grad(n, p + size * CHANNEL_OFFSET_Y);
    let gz = eval_tile_grad(n, p + size * CHANNEL_OFFSET_Z);
    return vec3<f32>(gz.y - gy.z, gx.z - gz.x, gy.x - gx.y);
}

// ---------------------------------------------------------- src/turbulence/band.rs

// 2^(-5/6 (i - i_min)), the amplitude of octave i in Eq. 8 (`band_weight`).
fn band_weight(i: i32, i_min: i32) -> f32 {
    return exp2(-5.0 / 6.0 * f32(i - i_min));
}

// y(x) = sum_{i = i_min}^{i_max} w(2^i x / base_cell) band_weight(i, i_min) (Eq. 8,
// `turbulence_field_tile`), in every lane of thread `lid`'s particle: lane k sums the octaves
// i_min + k, i_min + k + LANES, ..., and the lanes add their sums (a thread past the last
// particle none).
fn turbulence_field_tile(x: vec3<f32>, at: Lane, lid: u32) -> vec3<f32> {
    let q = x / turbulence.base_cell;
    var y = vec3<f32>(0.0);
    let last = select(turbulence.i_min - 1, turbulence.i_max, at.inside);
    for (var i = turbulence.i_min + i32(at.lane); i <= last; i += i32(LANES)) {
        y += curl_tile(turbulence.tile_size, q * ldexp(1.0, i)) * band_weight(i, turbulence.i_min);
    }
    return lane_sum(lid, vec4<f32>(y, 0.0)).xyz;
}

// --------------------------------------------------------- src/turbulence/force.rs

// A e_i y(x_i) / dt, the paper's acceleration of Eq. 9 (`acceleration`).
fn paper_acceleration(amplitude: f32, dt: f32, e: f32, y: vec3<f32>) -> vec3<f32> {
    return y * (amplitude * e / dt);
}

// Bridson et al. 2007's ramp 15/8 r - 10/8 r^3 + 3/8 r^5 of r clamped to [0, 1] (`wall_ramp`).
fn wall_ramp(r_in: f32) -> f32 {
    let r = clamp(r_in, 0.0, 1.0);
    let r2 = r * r;
    return r * (15.0 - r2 * (10.0 - 3.0 * r2)) / 8.0;
}

// The distance from x to the nearest boundary particle, h if none is nearer (the CPU's search
// over the boundary neighbours), in every lane of thread `lid`'s particle.
fn nearest_wall(x: vec3<f32>, at: Lane, lid: u32) -> f32 {
    let h2 = params.h * params.h;
    var nearest = h2;
    let cells = lane_block(at, x);
    var next = at.lane;
    for (var r = 0u; r < cell_rows(cells); r++) {
        let row = row_keys(cells, r);
        let end = boundary_start[row.y];
        var b = boundary_start[row.x] + next;
        for (; b < end; b += LANES) {
            let d = x - b_pos[b].xyz;
            nearest = min(nearest, dot(d, d));
        }
        next = b - end;
    }
    return sqrt(lane_min(lid, nearest));
}

// A |u_hat_i| y(x_i) with |u_hat_i| = sqrt(2 e_i) (`synthesised_velocity`).
fn synthesised_velocity(amplitude: f32, e: f32, y: vec3<f32>) -> vec3<f32> {
    return y * (amplitude * sqrt(2.0 * max(e, 0.0)));
}

// ---------------------------------------------------------------------- kernels

// e_i = 1/2 |u_hat_i|^2 (Eq. 4, 6) of the SPH velocity over the fluid neighbours
// (src/backend/cpu.rs `wavelet_energy`).
@compute @workgroup_size(PARTICLE_WG)
fn wavelet_energy(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let at = lane_of(wid, nwg, lid, params.n_fluid);
    let i = at.item;
    let h2 = params.h * params.h;
    let inv_scale = 1.0 / turbulence.scale;
    let x_i = pos[i].xyz;
    let u_i = vel[i].xyz;
    let cells = lane_block(at, x_i);
    var sum = WaveletSum(vec3<f32>(0.0), 0.0);
    var next = at.lane;
    for (var r = 0u; r < cell_rows(cells); r++) {
        let row = row_keys(cells, r);
        let end = fluid_start[row.y];
        var j = fluid_start[row.x] + next;
        for (; j < end; j += LANES) {
            let d = x_i - pos[j].xyz;
            let r2 = dot(d, d);
            if r2 < h2 {
                wavelet_add(&sum, vel[j].xyz - u_i, sqrt(r2), inv_scale);
            }
        }
        next = j - end;
    }
    let total = lane_sum(lid, vec4<f32>(sum.weighted, sum.total));
    if at.writes {
        energy_out[i] = wavelet_energy_of(WaveletSum(total.xyz, total.w), turbulence.norm);
    }
}

// a_i += A e_i y(x_i) / dt (model 0, the paper's), or, in the synthesis model, the synthesised
// velocity d_i = A |u_hat_i| y(x_i) that kick_drift moves the particle with
// (src/backend/cpu.rs `turbulence_force`).
@compute @workgroup_size(PARTICLE_WG)
fn turbulence_force(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let at = lane_of(wid, nwg, lid, params.n_fluid);
    let i = at.item;
    let e = energy[i];
    let y = turbulence_field_tile(pos[i].xyz, at, lid);
    if turbulence.model == 0u {
        if at.writes {
            let a = acc[i].xyz + paper_acceleration(turbulence.amplitude, force_step.dt, e, y);
            acc[i] = vec4<f32>(a, 0.0);
        }
    } else {
        let ramp = wall_ramp(nearest_wall(pos[i].xyz, at, lid) / params.h);
        if at.writes {
            synthesised[i] = vec4<f32>(synthesised_velocity(turbulence.amplitude, e, y) * ramp, 0.0);
        }
    }
}
