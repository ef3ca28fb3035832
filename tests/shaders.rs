//! Every WGSL file in shaders/ parses and validates with naga (the shader compiler wgpu uses), each with
//! the shared camera block prepended as the app does. Needs no GPU.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::path::Path;

fn validate(name: &str, source: &str) {
    let module = naga::front::wgsl::parse_str(source).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
}

#[test]
fn every_wgsl_file_validates_with_naga() {
    let common = std::fs::read_to_string("shaders/common.wgsl").unwrap();
    let mut checked = 0;
    for entry in std::fs::read_dir(Path::new("shaders")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|x| x != "wgsl") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let name = path.display().to_string();
        if path.file_name().unwrap().to_string_lossy().starts_with("dem") {
            // the GPU step's parts: validated as assembled, below
            continue;
        }
        if path.file_name().unwrap() == "common.wgsl" {
            validate(&name, &text);
        } else if text.contains("sphere_vertex(") && !text.contains("fn sphere_vertex") {
            // a variant of the impostors, assembled after them (src/app/render.rs shader_source)
            let spheres = std::fs::read_to_string("shaders/spheres.wgsl").unwrap();
            validate(&name, &format!("{common}\n{spheres}\n{text}"));
        } else if text.contains("camera.") {
            validate(&name, &format!("{common}\n{text}"));
        } else {
            validate(&name, &text);
        }
        checked += 1;
    }
    assert!(checked >= 3, "only {checked} shaders found");
}

/// The GPU step's WGSL as assembled for every contact law it builds (shaders/dem*.wgsl with the law's
/// parts, the container's and the meshes') parses and validates, and a frictionless kernel is smaller (its tangential code is not there).
#[cfg(feature = "gpu")]
#[test]
fn every_assembled_gpu_kernel_validates_with_naga() {
    let specs = vibrobowl::gpu::every_spec();
    // two normal laws, with or without the tangential part, the container's and the meshes' kernels, and
    // surface accounting with the history law
    assert_eq!(specs.len(), 20);
    for &spec in &specs {
        validate(&format!("{spec:?}"), &vibrobowl::gpu::assemble(spec));
    }
    let off = vibrobowl::gpu::assemble(specs[0]);
    let on = vibrobowl::gpu::assemble(vibrobowl::gpu::KernelSpec { tangential: true, ..specs[0] });
    assert!(off.len() < on.len());
}
