// render.wgsl: the two pipelines of `wavesph render` (src/render/pipeline.rs), the surface
// mesh and the particle sprites, into one sRGB target with a depth buffer. Standalone: it
// shares nothing with the compute families and is loaded without common.wgsl.

// `Uniforms` of src/render/pipeline.rs, 176 bytes.
struct Uniforms {
    view: mat4x4<f32>,
    projection: mat4x4<f32>,
    // Unit direction towards the light, world space.
    light: vec4<f32>,
    // The mesh's colour (linear RGB) and, in w, the ambient light.
    surface: vec4<f32>,
    // x: the sprites' radius (m).
    sprite: vec4<f32>,
}

@group(0) @binding(0) var<uniform> u: Uniforms;

struct MeshOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
}

@vertex
fn mesh_vertex(@location(0) position: vec3<f32>, @location(1) normal: vec3<f32>) -> MeshOut {
    var out: MeshOut;
    out.clip = u.projection * u.view * vec4<f32>(position, 1.0);
    out.normal = normal;
    return out;
}

// Lambert plus ambient. A back face (the inside of an open surface) is lit as seen from its
// side; a zero normal (a degenerate triangle) gets the ambient light only.
@fragment
fn mesh_fragment(in: MeshOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let length2 = dot(in.normal, in.normal);
    var n = in.normal * inverseSqrt(max(length2, 1e-30));
    if !front {
        n = -n;
    }
    let lambert = max(dot(n, u.light.xyz), 0.0);
    let ambient = u.surface.w;
    return vec4<f32>(u.surface.rgb * (ambient + (1.0 - ambient) * lambert), 1.0);
}

struct SpriteOut {
    @builtin(position) clip: vec4<f32>,
    // Position in the sprite's square, -1 to 1 on both axes.
    @location(0) corner: vec2<f32>,
    @location(1) colour: vec3<f32>,
}

// The sRGB bytes of the colour map, as the linear values the sRGB target encodes back to them.
fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    return select(pow((c + 0.055) / 1.055, vec3<f32>(2.4)), c / 12.92, c <= vec3<f32>(0.04045));
}

// One instance per particle, two triangles facing the camera, `u.sprite.x` metres across
// each way from the centre: sprites shrink with distance as the particles would.
@vertex
fn sprite_vertex(
    @builtin(vertex_index) k: u32,
    @location(0) centre: vec3<f32>,
    @location(1) colour: vec4<f32>,
) -> SpriteOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let corner = corners[k];
    let at = u.view * vec4<f32>(centre, 1.0) + vec4<f32>(corner * u.sprite.x, 0.0, 0.0);
    var out: SpriteOut;
    out.clip = u.projection * at;
    out.corner = corner;
    out.colour = srgb_to_linear(colour.rgb);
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
