// The spheres drawn straight from the GPU engine's buffer (src/gpu: shaders/dem.wgsl's Particle, 64 bytes
// each), with no copy to the CPU and back: the same impostors as shaders/spheres.wgsl (assembled after it
// and shaders/common.wgsl), coloured here by speed or height through a table of the app's colour map.

struct Media {
    hi: vec4<f32>,
    lo: vec4<f32>,
    vel: vec4<f32>,
    omega: vec4<f32>,
};

struct Colouring {
    // the value at the map's start, 1 / the range, the quantity (0 speed, 1 height), 0
    range: vec4<f32>,
    // the colour map at 16 even steps (linear RGB)
    table: array<vec4<f32>, 16>,
};

@group(1) @binding(0) var<storage, read> media: array<Media>;
@group(1) @binding(1) var<uniform> colouring: Colouring;

@vertex
fn vs_sphere_device(@builtin(vertex_index) vertex: u32, @builtin(instance_index) k: u32) -> SphereOut {
    let m = media[k];
    var value = length(m.vel.xyz);
    if (colouring.range.z > 0.5) {
        value = m.hi.z + m.lo.z;
    }
    let t = clamp((value - colouring.range.x) * colouring.range.y, 0.0, 1.0) * 15.0;
    let i = min(u32(t), 14u);
    let c = mix(colouring.table[i], colouring.table[i + 1u], t - f32(i));
    return sphere_vertex(vertex, SphereIn(m.hi.xyz + m.lo.xyz, m.hi.w, vec4<f32>(c.rgb, 1.0)));
}
