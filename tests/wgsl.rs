//! Every WGSL file validated by naga, as the wgpu backend loads it (`common.wgsl` in front of
//! each stage family), and the layout of the shaders' `SimParams` checked against Rust's. No
//! GPU needed.
#![cfg(feature = "wgpu")]

use std::mem::offset_of;
use std::path::PathBuf;
use wavesph::params::{SimParams, SIM_PARAMS_SIZE};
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

#[test]
fn sim_params_layout_matches_rust() {
    let module = validate("common.wgsl", &common());
    let layout = module
        .types
        .iter()
        .find_map(|(_, ty)| match (&ty.name, &ty.inner) {
            (Some(name), naga::TypeInner::Struct { members, span }) if name == "SimParams" => {
                Some((members.clone(), *span))
            }
            _ => None,
        })
        .expect("common.wgsl declares struct SimParams");
    let (members, size) = layout;
    assert_eq!(size as usize, SIM_PARAMS_SIZE);
    assert_eq!(size as usize, std::mem::size_of::<SimParams>());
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
    let wgsl: Vec<(String, usize)> = members
        .iter()
        .map(|m| (m.name.clone().unwrap(), m.offset as usize))
        .collect();
    let rust: Vec<(String, usize)> = rust.iter().map(|&(n, o)| (n.to_string(), o)).collect();
    assert_eq!(wgsl, rust, "SimParams members (name, offset): WGSL vs Rust");
}
