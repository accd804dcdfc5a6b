//! Every `shaders/*.wgsl` parses and validates with naga (the version wgpu uses), without a GPU.

use std::path::Path;

use wgpu::naga;

#[test]
fn every_shader_parses_and_validates() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut checked = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("shaders/ exists") {
        let path = entry.expect("readable entry").path();
        if path.extension().is_none_or(|e| e != "wgsl") {
            continue;
        }
        let source = std::fs::read_to_string(&path).expect("readable shader");
        let module = naga::front::wgsl::parse_str(&source)
            .unwrap_or_else(|e| panic!("{}:\n{}", path.display(), e.emit_to_string(&source)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}:\n{}", path.display(), e.emit_to_string(&source)));
        checked.push(path);
    }
    assert!(
        checked.iter().any(|p| p.ends_with("face.wgsl")),
        "face.wgsl was not found among {checked:?}"
    );
}

#[test]
fn face_shader_has_the_entry_points_the_pipeline_names() {
    let module = naga::front::wgsl::parse_str(facefuse::render::FACE_WGSL).expect("parses");
    let entries: Vec<(&str, naga::ShaderStage)> =
        module.entry_points.iter().map(|e| (e.name.as_str(), e.stage)).collect();
    assert!(entries.contains(&("vs_main", naga::ShaderStage::Vertex)), "{entries:?}");
    assert!(entries.contains(&("fs_main", naga::ShaderStage::Fragment)), "{entries:?}");
    assert!(entries.contains(&("fs_background", naga::ShaderStage::Fragment)), "{entries:?}");
    // The pipelines set this constant (src/render/pipeline.rs).
    assert!(
        module.overrides.iter().any(|(_, o)| o.name.as_deref() == Some("ENCODE_SRGB")),
        "face.wgsl has no ENCODE_SRGB override"
    );
}
