// Shared by spheres.wgsl and lines.wgsl (prepended to each by the app; validated alone and joined by
// tests/shaders.rs). Coordinates are the simulation's, z up, in metres.

struct Camera {
    // view-space (right-handed, camera looks down -z) from world
    view: mat4x4<f32>,
    // clip from view (wgpu depth 0..1)
    proj: mat4x4<f32>,
    // the drawn pose of what the container carries, from its simulated pose: magnifies the container's
    // displacement so its motion can be seen (identity when the magnification is 1)
    carried: mat4x4<f32>,
    // unit direction towards the light, view space (w unused)
    light: vec4<f32>,
    // viewport width and height in pixels (zw unused)
    viewport: vec4<f32>,
};

@group(0) @binding(0) var<uniform> camera: Camera;
