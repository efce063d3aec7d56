//! Every WGSL file validated by naga, as it is loaded (the declarations of `wavesph::gpu` and
//! `common.wgsl` in front of each stage family of the wgpu backend; the render pipelines' file
//! on its own), the layout of every struct of `wavesph::gpu` checked against Rust's member by
//! member, and the mesh tables' offsets. No GPU needed.
#![cfg(feature = "wgpu")]

use std::path::PathBuf;
use wavesph::gpu::declare::wgsl_fields;
use wavesph::mesh::device::{TABLE_CORNERS, TABLE_EDGES, TABLE_TRIANGLES};
use wgpu::naga;

fn shader_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("shaders-wgsl")
}

/// Files loaded without `common.wgsl` in front: the render pipelines (src/render/pipeline.rs,
/// whose `shader_source` is what they compile).
const STANDALONE: &[&str] = &["render.wgsl"];

/// The generated declarations and `common.wgsl`, as every stage family starts.
fn common() -> String {
    let file = std::fs::read_to_string(shader_dir().join("common.wgsl")).unwrap();
    format!("{}\n{file}", wavesph::gpu::WGSL)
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
            validate(&name, &wavesph::render::pipeline::shader_source())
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

/// The declarations and `common.wgsl`, validated.
fn common_module() -> naga::Module {
    validate("common.wgsl", &common())
}

/// A stage family's file with `common.wgsl` in front, validated, as the wgpu backend loads it.
fn family_module(file: &str) -> naga::Module {
    let own = std::fs::read_to_string(shader_dir().join(file)).unwrap();
    validate(file, &format!("{}\n{own}", common()))
}

/// Every struct of `wavesph::gpu` has, as naga lays out its WGSL declaration, Rust's members
/// (those `wgsl_fields` writes) at Rust's offsets, and Rust's size.
#[test]
fn every_shared_struct_has_rusts_layout_in_wgsl() {
    let module = common_module();
    let layouts = wavesph::gpu::layouts();
    assert!(layouts.len() >= 6, "structs: {layouts:?}");
    for layout in layouts {
        let (wgsl, span) = struct_layout(&module, layout.name);
        let rust: Vec<(String, usize)> = wgsl_fields(&layout)
            .into_iter()
            .map(|f| (f.name, f.offset))
            .collect();
        assert_eq!(
            wgsl, rust,
            "{} members (name, offset): WGSL vs Rust",
            layout.name
        );
        assert_eq!(span, layout.size, "{}: size in WGSL vs Rust", layout.name);
    }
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
