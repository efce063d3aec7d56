//! Every WGSL file validated by naga, as the wgpu backend loads it (`common.wgsl` in front of
//! each stage family), and the layouts of the shaders' `SimParams` and `TurbulenceParams`
//! checked against Rust's. No GPU needed.
#![cfg(feature = "wgpu")]

use std::mem::offset_of;
use std::path::PathBuf;
use wavesph::params::{SimParams, TurbulenceParams, SIM_PARAMS_SIZE, TURBULENCE_PARAMS_SIZE};
use wgpu::naga;

fn shader_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("shaders-wgsl")
}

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
        let source = format!("{common}\n{}", std::fs::read_to_string(&path).unwrap());
        let module = validate(&name, &source);
        assert!(!module.entry_points.is_empty(), "{name} has no entry point");
    }
}

/// The members (name, offset) and size of the struct `name` that `common.wgsl` declares, as
/// naga lays it out.
fn wgsl_layout(name: &str) -> (Vec<(String, usize)>, usize) {
    let module = validate("common.wgsl", &common());
    let (members, size) = module
        .types
        .iter()
        .find_map(|(_, ty)| match (&ty.name, &ty.inner) {
            (Some(n), naga::TypeInner::Struct { members, span }) if n == name => {
                Some((members.clone(), *span))
            }
            _ => None,
        })
        .unwrap_or_else(|| panic!("common.wgsl declares no struct {name}"));
    let members = members
        .iter()
        .map(|m| (m.name.clone().unwrap(), m.offset as usize))
        .collect();
    (members, size as usize)
}

fn named(members: &[(&str, usize)]) -> Vec<(String, usize)> {
    members.iter().map(|&(n, o)| (n.to_string(), o)).collect()
}

#[test]
fn sim_params_layout_matches_rust() {
    let (wgsl, size) = wgsl_layout("SimParams");
    assert_eq!(size, SIM_PARAMS_SIZE);
    assert_eq!(size, std::mem::size_of::<SimParams>());
    let rust = named(&[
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
    ]);
    assert_eq!(wgsl, rust, "SimParams members (name, offset): WGSL vs Rust");
}

/// WGSL spells the [u32; 3] padding as three scalars `pad0..pad2` (arrays in a uniform need
/// a 16-byte stride).
#[test]
fn turbulence_params_layout_matches_rust() {
    let (wgsl, size) = wgsl_layout("TurbulenceParams");
    assert_eq!(size, TURBULENCE_PARAMS_SIZE);
    assert_eq!(size, std::mem::size_of::<TurbulenceParams>());
    let pad = offset_of!(TurbulenceParams, pad);
    let rust = named(&[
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
    ]);
    assert_eq!(
        wgsl, rust,
        "TurbulenceParams members (name, offset): WGSL vs Rust"
    );
}
