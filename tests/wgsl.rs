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
    let common = common();
    validate("common.wgsl", &common);
    let mut families: Vec<PathBuf> = std::fs::read_dir(shader_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "wgsl") && !p.ends_with("common.wgsl"))
        .collect();
    families.sort();
    assert!(families.len() >= 3, "stage families found: {families:?}");
    for path in families {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let own = std::fs::read_to_string(&path).unwrap();
        let source = if STANDALONE.contains(&name.as_str()) {
            own
        } else {
            format!("{common}\n{own}")
        };
        let module = validate(&name, &source);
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

fn named(rust: &[(&str, usize)]) -> Vec<(String, usize)> {
    rust.iter().map(|&(n, o)| (n.to_string(), o)).collect()
}

#[test]
fn sim_params_layout_matches_rust() {
    let module = validate("common.wgsl", &common());
    let (wgsl, size) = struct_layout(&module, "SimParams");
    assert_eq!(size, SIM_PARAMS_SIZE);
    assert_eq!(size, std::mem::size_of::<SimParams>());
    let rust = [
        ("grid_origin", offset_of!(SimParams, grid_origin)),
        ("grid_dims", offset_of!(SimParams, grid_dims)),
        ("gravity", offset_of!(SimParams, gravity)),
        ("domain_min", offset_of!(SimParams, domain_min)),
        ("domain_max", offset_of!(SimParams, domain_max)),
        ("h", offset_of!(SimParams, h)),
        ("mass", offset_of!(SimParams, mass)),
        ("rest_density", offset_of!(SimParams, rest_density)),
        ("stiffness", offset_of!(SimParams, stiffness)),
        ("gamma", offset_of!(SimParams, gamma)),
        ("sound_speed", offset_of!(SimParams, sound_speed)),
        ("viscosity", offset_of!(SimParams, viscosity)),
        (
            "boundary_viscosity",
            offset_of!(SimParams, boundary_viscosity),
        ),
        ("n_fluid", offset_of!(SimParams, n_fluid)),
        ("n_boundary", offset_of!(SimParams, n_boundary)),
        ("pad", offset_of!(SimParams, pad)),
    ];
    assert_eq!(
        wgsl,
        named(&rust),
        "SimParams members (name, offset): WGSL vs Rust"
    );
}

fn mesh_module() -> naga::Module {
    let source = format!(
        "{}\n{}",
        common(),
        std::fs::read_to_string(shader_dir().join("mesh.wgsl")).unwrap()
    );
    validate("mesh.wgsl", &source)
}

/// mesh.wgsl's `SurfaceParams` is Rust's, its Rust `pad: [u32; 3]` as three u32s.
#[test]
fn surface_params_layout_matches_rust() {
    let (wgsl, size) = struct_layout(&mesh_module(), "SurfaceParams");
    assert_eq!(size, SURFACE_PARAMS_SIZE);
    assert_eq!(size, std::mem::size_of::<SurfaceParams>());
    let pad = offset_of!(SurfaceParams, pad);
    let rust = [
        ("origin", offset_of!(SurfaceParams, origin)),
        ("dims", offset_of!(SurfaceParams, dims)),
        ("wall_min", offset_of!(SurfaceParams, wall_min)),
        ("wall_max", offset_of!(SurfaceParams, wall_max)),
        ("cell", offset_of!(SurfaceParams, cell)),
        ("support", offset_of!(SurfaceParams, support)),
        ("weight", offset_of!(SurfaceParams, weight)),
        ("iso", offset_of!(SurfaceParams, iso)),
        ("walls", offset_of!(SurfaceParams, walls)),
        ("pad0", pad),
        ("pad1", pad + 4),
        ("pad2", pad + 8),
    ];
    assert_eq!(
        wgsl,
        named(&rust),
        "SurfaceParams members (name, offset): WGSL vs Rust"
    );
}

/// mesh.wgsl reads `marching_tables()` at the offsets Rust writes them.
#[test]
fn mesh_table_offsets_match_rust() {
    let module = mesh_module();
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

/// common.wgsl's `TurbulenceParams` is Rust's, its Rust `pad: [u32; 3]` as three u32s
/// `pad0..pad2` (arrays in a uniform need a 16-byte stride).
#[test]
fn turbulence_params_layout_matches_rust() {
    let module = validate("common.wgsl", &common());
    let (wgsl, size) = struct_layout(&module, "TurbulenceParams");
    assert_eq!(size, TURBULENCE_PARAMS_SIZE);
    assert_eq!(size, std::mem::size_of::<TurbulenceParams>());
    let pad = offset_of!(TurbulenceParams, pad);
    let rust = [
        ("amplitude", offset_of!(TurbulenceParams, amplitude)),
        ("scale", offset_of!(TurbulenceParams, scale)),
        ("norm", offset_of!(TurbulenceParams, norm)),
        ("base_cell", offset_of!(TurbulenceParams, base_cell)),
        ("i_min", offset_of!(TurbulenceParams, i_min)),
        ("i_max", offset_of!(TurbulenceParams, i_max)),
        ("tile_size", offset_of!(TurbulenceParams, tile_size)),
        ("seed", offset_of!(TurbulenceParams, seed)),
        ("model", offset_of!(TurbulenceParams, model)),
        ("pad0", pad),
        ("pad1", pad + 4),
        ("pad2", pad + 8),
    ];
    assert_eq!(
        wgsl,
        named(&rust),
        "TurbulenceParams members (name, offset): WGSL vs Rust"
    );
}

/// subparticles.wgsl's `SubParticleParams` is Rust's.
#[test]
fn sub_particle_params_layout_matches_rust() {
    let source = format!(
        "{}\n{}",
        common(),
        std::fs::read_to_string(shader_dir().join("subparticles.wgsl")).unwrap()
    );
    let module = validate("subparticles.wgsl", &source);
    let (wgsl, size) = struct_layout(&module, "SubParticleParams");
    assert_eq!(size, SUB_PARTICLE_PARAMS_SIZE);
    assert_eq!(size, std::mem::size_of::<SubParticleParams>());
    let rust = [
        ("levels", offset_of!(SubParticleParams, levels)),
        ("model", offset_of!(SubParticleParams, model)),
        ("seed", offset_of!(SubParticleParams, seed)),
        ("e_cri", offset_of!(SubParticleParams, e_cri)),
        ("r0", offset_of!(SubParticleParams, r0)),
        ("support", offset_of!(SubParticleParams, support)),
        ("volume", offset_of!(SubParticleParams, volume)),
        ("viscosity", offset_of!(SubParticleParams, viscosity)),
    ];
    assert_eq!(
        wgsl,
        named(&rust),
        "SubParticleParams members (name, offset): WGSL vs Rust"
    );
}

/// common.wgsl's `SplatParams` is Rust's, its Rust `pad: [u32; 3]` as three u32s.
#[test]
fn splat_params_layout_matches_rust() {
    let module = validate("common.wgsl", &common());
    let (wgsl, size) = struct_layout(&module, "SplatParams");
    assert_eq!(size, SPLAT_PARAMS_SIZE);
    assert_eq!(size, std::mem::size_of::<SplatParams>());
    let pad = offset_of!(SplatParams, pad);
    let rust = [
        ("level", offset_of!(SplatParams, level)),
        ("levels", offset_of!(SplatParams, levels)),
        ("e_cri", offset_of!(SplatParams, e_cri)),
        ("volume", offset_of!(SplatParams, volume)),
        ("reach", offset_of!(SplatParams, reach)),
        ("slots", offset_of!(SplatParams, slots)),
        ("pad0", pad),
        ("pad1", pad + 4),
        ("pad2", pad + 8),
    ];
    assert_eq!(
        wgsl,
        named(&rust),
        "SplatParams members (name, offset): WGSL vs Rust"
    );
}
