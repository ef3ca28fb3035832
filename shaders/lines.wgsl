// Instanced thick line segments (contact-force network, bowl wireframe, grid, axes): each segment is a
// screen-space quad of its width in pixels, six vertices, no vertex buffer. One draw call for all.

struct LineIn {
    @location(0) a: vec3<f32>,
    // width in pixels
    @location(1) width: f32,
    @location(2) b: vec3<f32>,
    // 1: carried by the container (drawn with the magnified pose), 0: fixed in the world
    @location(3) carried: f32,
    @location(4) colour: vec4<f32>,
};

struct LineOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) colour: vec4<f32>,
};

@vertex
fn vs_line(@builtin(vertex_index) vertex: u32, l: LineIn) -> LineOut {
    // (which end, which side) of each of the two triangles
    var ends = array<vec2<f32>, 6>(
        vec2<f32>(0.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(0.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(0.0, 1.0),
    );
    let e = ends[vertex];
    var model = mat4x4<f32>(
        vec4<f32>(1.0, 0.0, 0.0, 0.0), vec4<f32>(0.0, 1.0, 0.0, 0.0),
        vec4<f32>(0.0, 0.0, 1.0, 0.0), vec4<f32>(0.0, 0.0, 0.0, 1.0),
    );
    if (l.carried > 0.5) {
        model = camera.carried;
    }
    let ca = camera.proj * camera.view * model * vec4<f32>(l.a, 1.0);
    let cb = camera.proj * camera.view * model * vec4<f32>(l.b, 1.0);
    // direction on screen, in pixels (ends behind the eye are pulled to the near plane's side by w)
    let wa = max(ca.w, 1e-4);
    let wb = max(cb.w, 1e-4);
    let sa = ca.xy / wa * camera.viewport.xy;
    let sb = cb.xy / wb * camera.viewport.xy;
    var dir = sb - sa;
    if (dot(dir, dir) < 1e-8) {
        dir = vec2<f32>(1.0, 0.0);
    }
    let perp = normalize(vec2<f32>(-dir.y, dir.x));
    let c = mix(ca, cb, e.x);
    // half the width each side; pixels -> clip units (NDC spans 2 over the viewport)
    let offset = perp * e.y * l.width / camera.viewport.xy;
    var out: LineOut;
    out.clip = vec4<f32>(c.xy + offset * c.w, c.z, c.w);
    out.colour = l.colour;
    return out;
}

@fragment
fn fs_line(v: LineOut) -> @location(0) vec4<f32> {
    return v.colour;
}
