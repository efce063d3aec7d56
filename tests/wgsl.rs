//! Every WGSL file validated by naga, as it is loaded (`common.wgsl` in front of each stage
//! family of the wgpu backend; the render pipelines' file on its own), and the layouts of the
//! shaders' `SimParams`, `TurbulenceParams`, `SurfaceParams`, `SubParticleParams` and
//! `SplatParams` and the mesh tables' offsets checked against Rust's. No GPU needed.
#![cfg(feature = "wgpu")]

use std::mem::offset_of;
use std::path::PathBuf;
use wavesph::mesh::device::{
    SurfaceParams, SURFACE_PARAMS_SIZE, TABLE_CORNERS, TABLE_EDGES, TABLE_TRIANGLES,
};
use wavesph::params::{SimParams, TurbulenceParams, SIM_PARAMS_SIZE, TURBULENCE_PARAMS_SIZE};
use wavesph::subparticles::device::{SplatParams, SPLAT_PARAMS_SIZE};
use wavesph::subparticles::{SubParticleParams, SUB_PARTICLE_PARAMS_SIZE};
use wgpu::naga;

fn shader_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("shaders-wgsl")
}

/// Files loaded without `common.wgsl` in front: the render pipelines (src/render/pipeline.rs).
const STANDALONE: &[&str] = &["render.wgsl"];

fn common() -> String {
    std::fs::read_to_string(shader_dir().join("common.wgsl")).unwrap()
}

/// Parses and validates `source` with no optional capability, so that any adapter can run it.
fn validate(name: &str, source: &str) -> naga::Module {
    let module = naga::front::wgsl::parse_str(source)
        .unwrap_or_else(|e| panic!("{name}:\n{}", e.emit_to_string_with_path(source, name)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{name}:\n{}", e.emit_to_string_with_path(source, name)));
    module
}

#[test]
fn every_shader_validates() {
    common_module();
    let mut families: Vec<PathBuf> = std::fs::read_dir(shader_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "wgsl") && !p.ends_with("common.wgsl"))
        .collect();
    families.sort();
    assert!(families.len() >= 3, "stage families found: {families:?}");
    for path in families {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let module = if STANDALONE.contains(&name.as_str()) {
            validate(&name, &std::fs::read_to_string(&path).unwrap())
        } else {
            family_module(&name)
        };
        assert!(!module.entry_points.is_empty(), "{name} has no entry point");
    }
}

/// The members (name, offset) and the size of struct `name` as naga lays it out.
fn struct_layout(module: &naga::Module, name: &str) -> (Vec<(String, usize)>, usize) {
    module
        .types
        .iter()
        .find_map(|(_, ty)| match (&ty.name, &ty.inner) {
            (Some(n), naga::TypeInner::Struct { members, span }) if n == name => Some((
                members
                    .iter()
                    .map(|m| (m.name.clone().unwrap(), m.offset as usize))
                    .collect(),
                *span as usize,
            )),
            _ => None,
        })
        .unwrap_or_else(|| panic!("the shader declares no struct {name}"))
}

/// (name, offset) of the listed members of Rust struct `$t`, in order.
macro_rules! members {
    ($t:ty: $($member:ident),* $(,)?) => {
        vec![$((stringify!($member).to_string(), offset_of!($t, $member))),*]
    };
}

/// `members` followed by Rust's `pad: [u32; 3]` at `pad` as the shader's three u32s
/// `pad0..pad2` (arrays in a uniform need a 16-byte stride).
fn with_pad3(mut members: Vec<(String, usize)>, pad: usize) -> Vec<(String, usize)> {
    members.extend((0..3).map(|k| (format!("pad{k}"), pad + 4 * k)));
    members
}

/// Struct `name` of `module` has Rust's members at Rust's offsets and the size both sides
/// assert (`size`, the constant the kernels' static_asserts name, and `T`'s).
fn assert_layout<T>(module: &naga::Module, name: &str, size: usize, rust: Vec<(String, usize)>) {
    let (wgsl, span) = struct_layout(module, name);
    assert_eq!(span, size, "{name}: size in WGSL vs the Rust constant");
    assert_eq!(
        span,
        std::mem::size_of::<T>(),
        "{name}: size in WGSL vs Rust"
    );
    assert_eq!(wgsl, rust, "{name} members (name, offset): WGSL vs Rust");
}

/// `common.wgsl` alone, validated.
fn common_module() -> naga::Module {
    validate("common.wgsl", &common())
}

/// A stage family's file with `common.wgsl` in front, validated, as the wgpu backend loads it.
fn family_module(file: &str) -> naga::Module {
    let own = std::fs::read_to_string(shader_dir().join(file)).unwrap();
    validate(file, &format!("{}\n{own}", common()))
}

#[test]
fn sim_params_layout_matches_rust() {
    let rust = members!(SimParams: grid_origin, grid_dims, gravity, domain_min, domain_max, h,
        mass, rest_density, stiffness, gamma, sound_speed, viscosity, boundary_viscosity,
        n_fluid, n_boundary, pad, kinematic_viscosity, density_diffusion, continuity, pad2);
    let module = common_module();
    assert_layout::<SimParams>(&module, "SimParams", SIM_PARAMS_SIZE, rust);
}

/// mesh.wgsl's `SurfaceParams` is Rust's.
#[test]
fn surface_params_layout_matches_rust() {
    let rust = members!(SurfaceParams: origin, dims, wall_min, wall_max, cell, support, weight,
        iso, walls);
    let rust = with_pad3(rust, offset_of!(SurfaceParams, pad));
    assert_layout::<SurfaceParams>(
        &family_module("mesh.wgsl"),
        "SurfaceParams",
        SURFACE_PARAMS_SIZE,
        rust,
    );
}

/// mesh.wgsl reads `marching_tables()` at the offsets Rust writes them.
#[test]
fn mesh_table_offsets_match_rust() {
    let module = family_module("mesh.wgsl");
    let constant = |name: &str| {
        module
            .constants
            .iter()
            .find_map(|(_, c)| match module.global_expressions[c.init] {
                naga::Expression::Literal(naga::Literal::U32(v))
                    if c.name.as_deref() == Some(name) =>
                {
                    Some(v as usize)
                }
                _ => None,
            })
            .unwrap_or_else(|| panic!("mesh.wgsl declares no u32 constant {name}"))
    };
    assert_eq!(constant("TABLE_CORNERS"), TABLE_CORNERS);
    assert_eq!(constant("TABLE_EDGES"), TABLE_EDGES);
    assert_eq!(constant("TABLE_TRIANGLES"), TABLE_TRIANGLES);
}

/// common.wgsl's `TurbulenceParams` is Rust's.
#[test]
fn turbulence_params_layout_matches_rust() {
    let rust = members!(TurbulenceParams: amplitude, scale, norm, base_cell, i_min, i_max,
        tile_size, seed, model);
    let rust = with_pad3(rust, offset_of!(TurbulenceParams, pad));
    let module = common_module();
    assert_layout::<TurbulenceParams>(&module, "TurbulenceParams", TURBULENCE_PARAMS_SIZE, rust);
}

/// subparticles.wgsl's `SubParticleParams` is Rust's.
#[test]
fn sub_particle_params_layout_matches_rust() {
    let rust = members!(SubParticleParams: levels, model, seed, e_cri, r0, support, volume,
        viscosity);
    assert_layout::<SubParticleParams>(
        &family_module("subparticles.wgsl"),
        "SubParticleParams",
        SUB_PARTICLE_PARAMS_SIZE,
        rust,
    );
}

/// common.wgsl's `SplatParams` is Rust's.
#[test]
fn splat_params_layout_matches_rust() {
    let rust = members!(SplatParams: level, levels, e_cri, volume, reach, slots);
    let rust = with_pad3(rust, offset_of!(SplatParams, pad));
    let module = common_module();
    assert_layout::<SplatParams>(&module, "SplatParams", SPLAT_PARAMS_SIZE, rust);
}
