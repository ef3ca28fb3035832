// Instanced sphere impostors: one screen-facing quad per sphere (six vertices, no vertex buffer), ray-cast
// against the exact sphere in view space in the fragment shader, which writes the true depth so spheres
// intersect correctly. One draw call for every sphere.

struct SphereIn {
    @location(0) centre: vec3<f32>,
    @location(1) radius: f32,
    @location(2) colour: vec4<f32>,
};

struct SphereOut {
    @builtin(position) clip: vec4<f32>,
    // the quad's point and the sphere's centre, view space
    @location(0) view_pos: vec3<f32>,
    @location(1) view_centre: vec3<f32>,
    @location(2) radius: f32,
    @location(3) colour: vec4<f32>,
};

@vertex
fn vs_sphere(@builtin(vertex_index) vertex: u32, s: SphereIn) -> SphereOut {
    return sphere_vertex(vertex, s);
}

// One corner of a sphere's quad (also used by shaders/spheres_device.wgsl).
fn sphere_vertex(vertex: u32, s: SphereIn) -> SphereOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let corner = corners[vertex];
    let centre = (camera.view * camera.carried * vec4<f32>(s.centre, 1.0)).xyz;
    // the quad sits in front of the sphere, and is a little larger than it so that the perspective
    // silhouette (wider than the radius off the axis) stays inside
    let p = centre + vec3<f32>(corner * s.radius * 1.5, s.radius);
    var out: SphereOut;
    out.clip = camera.proj * vec4<f32>(p, 1.0);
    out.view_pos = p;
    out.view_centre = centre;
    out.radius = s.radius;
    out.colour = s.colour;
    return out;
}

struct FragOut {
    @location(0) colour: vec4<f32>,
    @builtin(frag_depth) depth: f32,
};

@fragment
fn fs_sphere(v: SphereOut) -> FragOut {
    // ray from the eye (view-space origin) through this fragment
    let d = normalize(v.view_pos);
    let b = dot(d, v.view_centre);
    let c = dot(v.view_centre, v.view_centre) - v.radius * v.radius;
    let disc = b * b - c;
    if (disc < 0.0) {
        discard;
    }
    let hit = d * (b - sqrt(disc));
    let n = (hit - v.view_centre) / v.radius;
    let clip = camera.proj * vec4<f32>(hit, 1.0);
    // Lambert with a fixed ambient (0.45: the side away from the light keeps its colour on the dark
    // background), and a small specular highlight
    let l = camera.light.xyz;
    let diffuse = max(dot(n, l), 0.0);
    let h = normalize(l - d);
    let spec = pow(max(dot(n, h), 0.0), 32.0) * 0.25;
    var out: FragOut;
    out.colour = vec4<f32>(v.colour.rgb * (0.45 + 0.55 * diffuse) + vec3<f32>(spec), v.colour.a);
    out.depth = clip.z / clip.w;
    return out;
}
