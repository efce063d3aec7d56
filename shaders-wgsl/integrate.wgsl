// integrate.wgsl: the per-particle updates and the reduction of a step: the leapfrog kick and
// drift, kinematic bodies, and the extremes that stop a run on NaN and choose the next dt.

@group(0) @binding(1) var<uniform> leapfrog: Leapfrog;
@group(0) @binding(2) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> vel: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> acc: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> b_pos: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> b_vel: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> b_body: array<u32>;
@group(0) @binding(8) var<storage, read> b_local: array<vec4<f32>>;
// (centre, velocity) of body k + 1 at 2 k and 2 k + 1.
@group(0) @binding(9) var<storage, read> poses: array<vec4<f32>>;
// max speed bits, max acceleration bits, first non-finite index, fastest index, the count the
// reduction covers (NONE from the host: the count the last fluid sort kept, which the
// reduction writes there), three unused. Lengths are non-negative, and non-negative floats
// order as their bit patterns, so u32 atomics take their maximum exactly and in any order.
@group(0) @binding(10) var<storage, read_write> extremes: array<atomic<u32>, 8>;
// The synthesised velocity d of the turbulence's synthesis model (zero without it).
@group(0) @binding(11) var<storage, read> synthesised: array<vec4<f32>>;
// The fluid sort's cell starts: entry grid_dims.w is the count it kept.
@group(0) @binding(12) var<storage, read> fluid_start: array<u32>;
// Device-resident steps (src/backend/resident.rs): the rule of the next dt, the records of
// the batch's steps, and the next step's lengths as the stages' uniforms take them, copied
// there before each stage: row 0 a StepLength, rows 1 and 2 the Leapfrog of the kick-drift
// and of the kick.
@group(0) @binding(13) var<uniform> dt_rule: DtRule;
@group(0) @binding(14) var<storage, read_write> records: array<DeviceStep>;
@group(0) @binding(15) var<storage, read_write> device_dt: array<vec4<f32>, 3>;

const NONE: u32 = 0xffffffffu;
const EXPONENT: u32 = 0x7f800000u;

var<workgroup> wg_speed: atomic<u32>;
var<workgroup> wg_acc: atomic<u32>;
var<workgroup> wg_bad: atomic<u32>;

@compute @workgroup_size(PARTICLE_WG)
fn kick_drift(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid, PARTICLE_WG);
    if i >= params.n_fluid || (leapfrog.kept_only > 0.5 && i >= fluid_start[params.grid_dims.w]) {
        return;
    }
    let v = (vel[i].xyz + acc[i].xyz * leapfrog.kick) * leapfrog.keep;
    vel[i] = vec4<f32>(v, 0.0);
    pos[i] = vec4<f32>(pos[i].xyz + (v + synthesised[i].xyz) * leapfrog.drift, 0.0);
}

// Places moving bodies' particles at centre + local with the body's velocity; static
// geometry (body 0) stays.
@compute @workgroup_size(PARTICLE_WG)
fn move_bodies(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let b = linear_index(wid, nwg, lid, PARTICLE_WG);
    if b >= params.n_boundary {
        return;
    }
    let body = b_body[b];
    if body > 0u {
        let k = 2u * (body - 1u);
        b_pos[b] = vec4<f32>(poses[k].xyz + b_local[b].xyz, 0.0);
        b_vel[b] = vec4<f32>(poses[k + 1u].xyz, 0.0);
    }
}

// The particles the reduction covers: those the last fluid sort kept when the host does not
// know their count yet (extremes[4] = NONE), which the first thread records.
fn reduced_count(i: u32) -> u32 {
    var n = atomicLoad(&extremes[4]);
    if n == NONE {
        n = fluid_start[params.grid_dims.w];
        if i == 0u {
            atomicStore(&extremes[4], n);
        }
    }
    return min(n, params.n_fluid);
}

fn is_finite(v: vec3<f32>) -> bool {
    let bits = bitcast<vec3<u32>>(v) & vec3<u32>(EXPONENT);
    return all(bits != vec3<u32>(EXPONENT));
}

// Bits of a length for the maximum: NaN (bits above infinity's) never wins, as f32::max
// ignores it on the CPU.
fn length_bits(v: vec3<f32>) -> u32 {
    let bits = bitcast<u32>(length(v));
    return select(0u, bits, bits <= EXPONENT);
}

// Maxima of speed and acceleration and the first non-finite particle: within the workgroup
// first, so that each workgroup touches the global atomics once.
@compute @workgroup_size(PARTICLE_WG)
fn reduce_extremes(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    if lid == 0u {
        atomicStore(&wg_speed, 0u);
        atomicStore(&wg_acc, 0u);
        atomicStore(&wg_bad, NONE);
    }
    workgroupBarrier();
    let i = linear_index(wid, nwg, lid, PARTICLE_WG);
    if i < reduced_count(i) {
        let x = pos[i].xyz;
        let v = vel[i].xyz;
        let a = acc[i].xyz;
        atomicMax(&wg_speed, length_bits(v));
        atomicMax(&wg_acc, length_bits(a));
        if !(is_finite(x) && is_finite(v) && is_finite(a)) {
            atomicMin(&wg_bad, i);
        }
    }
    workgroupBarrier();
    if lid == 0u {
        atomicMax(&extremes[0], atomicLoad(&wg_speed));
        atomicMax(&extremes[1], atomicLoad(&wg_acc));
        atomicMin(&extremes[2], atomicLoad(&wg_bad));
    }
}

// The lowest index among the particles at the maximum speed, as the CPU reduction breaks ties.
@compute @workgroup_size(PARTICLE_WG)
fn find_fastest(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid, PARTICLE_WG);
    if i >= min(atomicLoad(&extremes[4]), params.n_fluid) {
        return;
    }
    if length_bits(vel[i].xyz) == atomicLoad(&extremes[0]) {
        atomicMin(&extremes[3], i);
    }
}

// The next dt from a step's extremes: src/timestep.rs `DtRule::next_dt`, the same operations
// in the same order.
fn next_dt(max_speed: f32, max_acceleration: f32) -> f32 {
    let cfl = dt_rule.cfl_h / (dt_rule.sound_speed + max_speed);
    let force = 0.25 * sqrt(dt_rule.h / max(max_acceleration, 1e-6));
    return min(min(min(cfl, force), dt_rule.viscous), dt_rule.max_dt);
}

// Ends a device-resident step, after reduce_extremes and find_fastest: appends its record
// (extremes[5] counts them), writes the next step's lengths, and resets the extremes for the
// next step's reduction.
@compute @workgroup_size(1)
fn record_step() {
    let k = atomicLoad(&extremes[5]);
    let bad = atomicLoad(&extremes[2]);
    let fastest = atomicLoad(&extremes[3]);
    let n = params.n_fluid;
    var r: DeviceStep;
    r.dt = device_dt[0].x;
    r.max_speed = bitcast<f32>(atomicLoad(&extremes[0]));
    r.max_acceleration = bitcast<f32>(atomicLoad(&extremes[1]));
    r.first_non_finite = bad;
    r.fastest = fastest;
    r.kept = min(atomicLoad(&extremes[4]), n);
    r.next_dt = next_dt(r.max_speed, r.max_acceleration);
    r.pad = 0u;
    r.non_finite_position = vec4<f32>(0.0);
    r.fastest_position = vec4<f32>(0.0);
    if bad < n {
        r.non_finite_position = pos[bad];
    }
    if fastest < n {
        r.fastest_position = pos[fastest];
    }
    records[k] = r;
    let dt = r.next_dt;
    device_dt[0] = vec4<f32>(dt, 0.0, 0.0, 0.0);
    device_dt[1] = vec4<f32>(0.5 * dt, dt, 1.0, 1.0);
    device_dt[2] = vec4<f32>(0.5 * dt, 0.0, 1.0, 1.0);
    atomicStore(&extremes[0], 0u);
    atomicStore(&extremes[1], 0u);
    atomicStore(&extremes[2], NONE);
    atomicStore(&extremes[3], NONE);
    atomicStore(&extremes[4], select(n, NONE, params.remove_outside != 0u));
    atomicStore(&extremes[5], k + 1u);
}
