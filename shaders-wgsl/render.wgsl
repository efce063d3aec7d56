// render.wgsl: the pipelines of `wavesph render` (src/render/pipeline.rs): lit triangles
// (the solids, opaque or faint, and the see-through liquid surface), the edges of tanks and
// planes, and the particle sprites, into one sRGB target with a depth buffer. It shares
// nothing with the compute families but the generated GPU structs (its uniforms among them) and
// is loaded without common.wgsl, after them and the declaration of RAMP_ENTRIES (the length of
// the colour table, src/render/colour.rs).

// The uniforms (`RenderUniforms`, src/gpu/structs.rs, declared before this file); the camera's
// matrices by columns.
@group(0) @binding(0) var<uniform> u: RenderUniforms;

fn matrix(columns: array<vec4<f32>, 4>) -> mat4x4<f32> {
    return mat4x4<f32>(columns[0], columns[1], columns[2], columns[3]);
}

// src/render/colour.rs's `jet_table`: the jet map's sRGB colours, packed RGBA8, four to a
// vec4, at RAMP_ENTRIES evenly spaced positions from 0 to 1.
@group(0) @binding(1) var<uniform> ramp: array<vec4<u32>, RAMP_ENTRIES / 4u>;

// The sRGB bytes of a colour, as the linear values the sRGB target encodes back to them.
fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    return select(pow((c + 0.055) / 1.055, vec3<f32>(2.4)), c / 12.92, c <= vec3<f32>(0.04045));
}

struct SurfaceOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) colour: vec4<f32>,
}

@vertex
fn surface_vertex(
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) colour: vec4<f32>,
) -> SurfaceOut {
    var out: SurfaceOut;
    out.clip = matrix(u.projection) * matrix(u.view) * vec4<f32>(position, 1.0);
    out.world = position;
    out.normal = normal;
    out.colour = vec4<f32>(srgb_to_linear(colour.rgb), colour.a);
    return out;
}

// The unit normal of a fragment turned towards the eye, so that either side of an open
// surface is lit as seen; a zero normal (a degenerate triangle) stays zero.
fn facing_normal(in: SurfaceOut) -> vec3<f32> {
    let length2 = dot(in.normal, in.normal);
    let n = in.normal * inverseSqrt(max(length2, 1e-30));
    return select(n, -n, dot(n, u.eye.xyz - in.world) < 0.0);
}

// Lambert plus ambient in the vertex colour, at the vertex's opacity.
@fragment
fn solid_fragment(in: SurfaceOut) -> @location(0) vec4<f32> {
    let lambert = max(dot(facing_normal(in), u.light.xyz), 0.0);
    let ambient = u.shading.x;
    return vec4<f32>(in.colour.rgb * (ambient + (1.0 - ambient) * lambert), in.colour.a);
}

// Water: lit by a low raking light, so that a slope of a few degrees towards it or away
// from it brightens or darkens the surface by a fifth (small ripples show), plus a
// highlight of the main light and Schlick's Fresnel term, which makes the surface more
// opaque and more the colour of the sky towards grazing angles.
@fragment
fn water_fragment(in: SurfaceOut) -> @location(0) vec4<f32> {
    let n = facing_normal(in);
    let v = normalize(u.eye.xyz - in.world);
    let ambient = u.shading.x;
    let raking = u.raking.w * max(dot(n, u.raking.xyz), 0.0);
    let l = u.light.xyz;
    let highlight = u.shading.z * pow(max(dot(n, normalize(l + v)), 0.0), u.shading.w);
    let fresnel = 0.02 + 0.98 * pow(1.0 - max(dot(n, v), 0.0), 5.0);
    let sky = vec3<f32>(0.75, 0.85, 1.0);
    let lit = in.colour.rgb * (ambient + (1.0 - ambient) * raking);
    let colour = mix(lit, sky, 0.5 * fresnel) + vec3<f32>(highlight);
    let alpha = min(mix(u.shading.y, 1.0, fresnel) + highlight, 1.0);
    return vec4<f32>(colour, alpha);
}

struct LineOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) colour: vec3<f32>,
}

// An edge, pulled a hair towards the camera so that it wins against the faces it bounds.
@vertex
fn line_vertex(@location(0) position: vec3<f32>, @location(1) colour: vec4<f32>) -> LineOut {
    var out: LineOut;
    out.clip = matrix(u.projection) * matrix(u.view) * vec4<f32>(position, 1.0);
    out.clip.z = out.clip.z - 2e-4 * out.clip.w;
    out.colour = srgb_to_linear(colour.rgb);
    return out;
}

@fragment
fn line_fragment(in: LineOut) -> @location(0) vec4<f32> {
    return vec4<f32>(in.colour, 1.0);
}

struct SpriteOut {
    @builtin(position) clip: vec4<f32>,
    // Position in the sprite's square, -1 to 1 on both axes.
    @location(0) corner: vec2<f32>,
    @location(1) colour: vec3<f32>,
}

// One instance per particle, two triangles facing the camera, `u.sprite.x` metres across
// each way from the centre: sprites shrink with distance as the particles would.
@vertex
fn sprite_vertex(
    @builtin(vertex_index) k: u32,
    @location(0) centre: vec3<f32>,
    @location(1) colour: vec4<f32>,
) -> SpriteOut {
    return sprite(k, centre, colour.rgb);
}

// A particle of the simulation's buffers (the wgpu backend's), in the colour of its value
// of a scalar field.
@vertex
fn device_scalar_vertex(
    @builtin(vertex_index) k: u32,
    @location(0) centre: vec4<f32>,
    @location(1) value: f32,
) -> SpriteOut {
    return sprite(k, centre.xyz, ramp_colour(value));
}

// As device_scalar_vertex, coloured by the length of a vector (the velocity: the speed).
@vertex
fn device_vector_vertex(
    @builtin(vertex_index) k: u32,
    @location(0) centre: vec4<f32>,
    @location(1) value: vec4<f32>,
) -> SpriteOut {
    return sprite(k, centre.xyz, ramp_colour(length(value.xyz)));
}

// The sRGB colour of `value` on the map, as src/render/field.rs's `Scale::position` places
// it and `jet` colours it: 0 at u.scale.x, 1 at u.scale.y, linearly or in equal ratios
// (where a value not above 0 is at 0), clamped to the ends.
fn ramp_colour(value: f32) -> vec3<f32> {
    let lo = u.scale.x;
    let hi = u.scale.y;
    let ratio = select(log(value / lo) / log(hi / lo), 0.0, value <= 0.0);
    let t = select((value - lo) / (hi - lo), ratio, u.scale.z != 0.0);
    let k = u32(round(clamp(t, 0.0, 1.0) * f32(RAMP_ENTRIES - 1u)));
    return unpack4x8unorm(ramp[k / 4u][k % 4u]).rgb;
}

// The sprite's corner `k` of the particle at `centre`, in sRGB `colour`.
fn sprite(k: u32, centre: vec3<f32>, colour: vec3<f32>) -> SpriteOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let corner = corners[k];
    let at = matrix(u.view) * vec4<f32>(centre, 1.0) + vec4<f32>(corner * u.sprite.x, 0.0, 0.0);
    var out: SpriteOut;
    out.clip = matrix(u.projection) * at;
    out.corner = corner;
    out.colour = srgb_to_linear(colour);
    return out;
}

// A disc shaded as a sphere lit from the camera: the full colour at the centre, darker
// towards the rim, so that touching particles stay apart.
@fragment
fn sprite_fragment(in: SpriteOut) -> @location(0) vec4<f32> {
    let r2 = dot(in.corner, in.corner);
    if r2 > 1.0 {
        discard;
    }
    let facing = sqrt(1.0 - r2);
    return vec4<f32>(in.colour * (0.5 + 0.5 * facing), 1.0);
}
