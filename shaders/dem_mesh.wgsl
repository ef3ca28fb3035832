// Triangle-mesh walls on the device (src/geometry/mesh.rs TriangleMesh::contacts): the triangles listed in
// the sphere's cell of the mesh's grid (wall frame, cells inflated by the largest radius), each one's
// closest point classified as face, edge or vertex (Ericson, Real-Time Collision Detection, 5.1.5), and
// each shared feature counted once by the CPU engine's rule: every face contact; an edge contact only if no
// face contact lies on a triangle at that edge and the edge is not yet counted; a vertex contact only if no
// kept face or edge touches the vertex and it is not yet counted. Keys: face t, edge T + e, vertex
// T + E + v. Assembled into the step only for a scene with a mesh wall.
//
// A mesh's words (src/gpu/mesh.rs): a header at the wall's info.z: cells along x, y, z, triangles T,
// edges E, then where its vertices (3 f32 bits each, wall frame), triangles (vertex a, b, c, edge ab, bc,
// ca), edges (triangle 0, triangle 1 or EMPTY, vertex 0, vertex 1), cells' starts (one more than the
// cells), cells' triangle lists and each vertex's lowest-index triangle begin. The grid's origin and cell size are the wall's shape.

@group(0) @binding(16) var<storage, read> mesh: array<u32>;

// Candidates a sphere may have on one mesh before the rule keeps at most WALL_SLOTS (the CPU's cap).
const CANDIDATES: u32 = 2u * WALL_SLOTS;

fn mesh_vertex(h: u32, v: u32) -> vec3<f32> {
    let o = mesh[h + 5u] + 3u * v;
    return vec3<f32>(bitcast<f32>(mesh[o]), bitcast<f32>(mesh[o + 1u]), bitcast<f32>(mesh[o + 2u]));
}

fn mesh_triangle(h: u32, t: u32) -> vec3<u32> {
    let o = mesh[h + 6u] + 6u * t;
    return vec3<u32>(mesh[o], mesh[o + 1u], mesh[o + 2u]);
}

fn mesh_triangle_edge(h: u32, t: u32, k: u32) -> u32 {
    return mesh[mesh[h + 6u] + 6u * t + 3u + k];
}

// The triangle a contact's feature is accounted on (src/geometry/mesh.rs triangle_of_key): a face's own,
// an edge's or a vertex's lowest-index triangle.
fn mesh_triangle_of_key(h: u32, key: u32) -> u32 {
    let t = mesh[h + 3u];
    let e = mesh[h + 4u];
    if (key < t) {
        return key;
    }
    if (key < t + e) {
        let et = mesh_edge(h, key - t);
        return min(et.x, et.y);
    }
    return mesh[mesh[h + 10u] + key - t - e];
}

// (triangle 0, triangle 1 or EMPTY, vertex 0, vertex 1) of edge e
fn mesh_edge(h: u32, e: u32) -> vec4<u32> {
    let o = mesh[h + 7u] + 4u * e;
    return vec4<u32>(mesh[o], mesh[o + 1u], mesh[o + 2u], mesh[o + 3u]);
}

// Closest point of triangle abc to p and its feature: 0 face, 1 + k edge k (ab, bc, ca), 4 + k vertex k.
struct Closest {
    q: vec3<f32>,
    feature: u32,
};

fn closest_on_triangle(p: vec3<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>) -> Closest {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if (d1 <= 0.0 && d2 <= 0.0) {
        return Closest(a, 4u);
    }
    let bp = p - b;
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if (d3 >= 0.0 && d4 <= d3) {
        return Closest(b, 5u);
    }
    let vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
        return Closest(a + ab * (d1 / (d1 - d3)), 1u);
    }
    let cp = p - c;
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if (d6 >= 0.0 && d5 <= d6) {
        return Closest(c, 6u);
    }
    let vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
        return Closest(a + ac * (d2 / (d2 - d6)), 3u);
    }
    let va = d3 * d6 - d5 * d4;
    if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
        return Closest(b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))), 2u);
    }
    let denom = 1.0 / (va + vb + vc);
    return Closest(a + ab * (vb * denom) + ac * (vc * denom), 0u);
}

struct Candidate {
    t: u32,
    feature: u32,
    q: vec3<f32>,
    d: f32,
};

var<private> cand: array<Candidate, CANDIDATES>;
var<private> n_cand: u32;

fn face_on(t: u32) -> bool {
    for (var k = 0u; k < n_cand; k++) {
        if (cand[k].feature == 0u && cand[k].t == t) {
            return true;
        }
    }
    return false;
}

// A kept contact into hits (a sphere's contacts past WALL_SLOTS are counted in found.y, as the CPU's).
fn emit(h: u32, c: Candidate, key: u32, p: vec3<f32>, r: f32, hits: ptr<function, array<WallHit, WALL_SLOTS>>, found: ptr<function, vec2<u32>>) {
    if ((*found).x >= WALL_SLOTS) {
        (*found).y += 1u;
        return;
    }
    var n: vec3<f32>;
    if (c.d > 1e-6 * r) {
        n = (p - c.q) * (1.0 / c.d);
    } else {
        let v = mesh_triangle(h, c.t);
        let a = mesh_vertex(h, v.x);
        n = normalize(cross(mesh_vertex(h, v.y) - a, mesh_vertex(h, v.z) - a));
    }
    (*hits)[(*found).x] = WallHit(n, c.d, c.q, key);
    (*found).x += 1u;
}

// The contacts of a sphere at `p` (wall frame) of radius r with mesh wall wl: (kept, dropped).
fn mesh_contacts(wl: Wall, p: vec3<f32>, r: f32, hits: ptr<function, array<WallHit, WALL_SLOTS>>) -> vec2<u32> {
    var found = vec2<u32>(0u);
    let h = wl.info.z;
    let dims = vec3<u32>(mesh[h], mesh[h + 1u], mesh[h + 2u]);
    let rel = (p - wl.shape.xyz) / wl.shape.w;
    if (any(rel < vec3<f32>(0.0)) || any(rel >= vec3<f32>(dims))) {
        return found;
    }
    let cc = vec3<u32>(rel);
    let cell = cc.x + dims.x * (cc.y + dims.y * cc.z);
    let starts = mesh[h + 8u];
    let list = mesh[h + 9u];
    n_cand = 0u;
    for (var k = mesh[starts + cell]; k < mesh[starts + cell + 1u]; k++) {
        let t = mesh[list + k];
        let v = mesh_triangle(h, t);
        let a = mesh_vertex(h, v.x);
        let b = mesh_vertex(h, v.y);
        let c = mesh_vertex(h, v.z);
        // farther from the triangle's plane than r: out of reach
        let pn = normalize(cross(b - a, c - a));
        if (abs(dot(pn, p - a)) >= r) {
            continue;
        }
        let cl = closest_on_triangle(p, a, b, c);
        let d2 = dot(p - cl.q, p - cl.q);
        if (d2 < r * r && n_cand < CANDIDATES) {
            cand[n_cand] = Candidate(t, cl.feature, cl.q, sqrt(d2));
            n_cand += 1u;
        }
    }
    let tcount = mesh[h + 3u];
    let ecount = mesh[h + 4u];
    for (var k = 0u; k < n_cand; k++) {
        if (cand[k].feature == 0u) {
            emit(h, cand[k], cand[k].t, p, r, hits, &found);
        }
    }
    // the edges kept, then the vertices kept (for the rule), at most CANDIDATES each
    var edges: array<u32, CANDIDATES>;
    var n_edges = 0u;
    for (var k = 0u; k < n_cand; k++) {
        let f = cand[k].feature;
        if (f < 1u || f > 3u) {
            continue;
        }
        let e = mesh_triangle_edge(h, cand[k].t, f - 1u);
        let et = mesh_edge(h, e);
        if (face_on(et.x) || (et.y != EMPTY && face_on(et.y))) {
            continue;
        }
        var seen = false;
        for (var m = 0u; m < n_edges; m++) {
            seen = seen || edges[m] == e;
        }
        if (seen) {
            continue;
        }
        edges[n_edges] = e;
        n_edges += 1u;
        emit(h, cand[k], tcount + e, p, r, hits, &found);
    }
    var verts: array<u32, CANDIDATES>;
    var n_verts = 0u;
    for (var k = 0u; k < n_cand; k++) {
        let f = cand[k].feature;
        if (f < 4u) {
            continue;
        }
        let v = mesh_triangle(h, cand[k].t)[f - 4u];
        var touched = false;
        for (var m = 0u; m < n_cand; m++) {
            touched = touched || (cand[m].feature == 0u && any(mesh_triangle(h, cand[m].t) == vec3<u32>(v)));
        }
        for (var m = 0u; m < n_edges; m++) {
            let ev = mesh_edge(h, edges[m]);
            touched = touched || ev.z == v || ev.w == v;
        }
        for (var m = 0u; m < n_verts; m++) {
            touched = touched || verts[m] == v;
        }
        if (touched) {
            continue;
        }
        verts[n_verts] = v;
        n_verts += 1u;
        emit(h, cand[k], tcount + ecount + v, p, r, hits, &found);
    }
    return found;
}
