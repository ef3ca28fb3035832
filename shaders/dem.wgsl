// The DEM step on the GPU (see src/gpu/mod.rs): integration, cell binning, contact forces with per-contact
// tangential history, and the walls' reaction summed onto the container.
//
// This file is assembled, not used as it stands: `src/gpu/shader.rs` prepends the contact law's parts
// (shaders/dem_normal_*.wgsl, shaders/dem_tangential_*.wgsl) and the constants K (history slots per
// sphere) and CROWD (the most spheres a cell may hold before the step reports it), and keeps the lines between `//#if tangential` and `//#endif` only when the
// law has a tangential part: a frictionless scene's kernel has no history code at all.
//
// Precision: single precision throughout, but positions are kept as two floats, hi + lo: hi on a grid of
// GRID = 2^-20 m (about 1 um; every multiple of it below 16 m is an f32), lo the rest (under half a grid
// step, to f32's relative precision, ~3e-14 m). A drift adds to lo, and whole grid steps move to hi by a
// rounding (floor), never by an error-free sum such as TwoSum, whose error term came out zero on
// lavapipe (a shader compiler may simplify (a + b) - a to b; WGSL cannot forbid it). So a
// slow drift of 1e-8 m a step is not lost against a coordinate of 0.3 m (one f32 ulp there is 3e-8 m),
// and the vector between two centres is (hi_i - hi_j) + (lo_i - lo_j), the first difference exact. Wall
// translations are split the same way.

struct Params {
    // grid origin (xyz) and 1 / cell size (w)
    grid_origin: vec4<f32>,
    // cells along x, y, z, and the number of spheres
    grid_dims: vec4<u32>,
    // gravity (xyz) [m/s^2] and dt (w) [s]
    gravity: vec4<f32>,
    // walls, materials, attractive normal force (1) or clamped at 0 (0), cells in all
    counts: vec4<u32>,
    // 1 when this step's contacts go into the surface accounts (x)
    flags: vec4<u32>,
};

struct Wall {
    // columns of the rotation wall frame -> world
    c0: vec4<f32>,
    c1: vec4<f32>,
    c2: vec4<f32>,
    // translation of the wall frame's origin, hi and lo parts [m]
    t_hi: vec4<f32>,
    t_lo: vec4<f32>,
    // velocity of the origin [m/s] and angular velocity [rad/s], world frame
    vel: vec4<f32>,
    omega: vec4<f32>,
    // plane: unit normal (xyz, wall frame) and its offset n.p (w); bowl: inner radius, outer radius,
    // floor z, 0
    shape: vec4<f32>,
    // kind (0 plane, 1 bowl), material, 0, 0
    info: vec4<u32>,
};

const MAX_WALLS: u32 = 6u;

struct Particle {
    // centre hi part (xyz) and radius (w)
    hi: vec4<f32>,
    // centre lo part (xyz)
    lo: vec4<f32>,
    // velocity (xyz) and 1/m (w)
    vel: vec4<f32>,
    // angular velocity (xyz) and 1/I (w)
    omega: vec4<f32>,
};

// One material pair (src/scene/material.rs PairParams): E*, -c beta (c the law's damping factor), mu,
// S_t/S_n; sqrt(S_t/S_n), the linear law's stiffness, 0, 0.
struct Pair {
    a: vec4<f32>,
    b: vec4<f32>,
};

@group(0) @binding(0) var<uniform> params: Params;
// the walls' poses this step: written once for fixed walls, copied from the batch's schedule each step for
// prescribed ones, placed by machine_open (shaders/dem_machine.wgsl) for a dynamic container
@group(0) @binding(1) var<storage, read_write> walls: array<Wall, MAX_WALLS>;
@group(0) @binding(2) var<storage, read_write> particles: array<Particle>;
// force (2i) and torque (2i + 1) on each sphere, contacts only (gravity is added in the kick)
@group(0) @binding(3) var<storage, read_write> loads: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> material: array<u32>;
@group(0) @binding(5) var<storage, read> pair_table: array<Pair>;
// the compact grid (a counting sort, one slot per sphere): [0, C) each cell's count, [C, 2C) its start
// within its scan block, [2C, 3C) the spheres placed so far, [3C, 3C + B) each scan block's start, then
// the spheres' indices cell by cell (C cells, B = ceil(C / SCAN) blocks)
@group(0) @binding(6) var<storage, read_write> cells: array<atomic<u32>>;
// pair history: K slots per sphere (the partner's slot, xi as f32 bits), read from the last step's, written
// to this step's (the two swap every step); a slot with partner EMPTY ends a sphere's list. A sphere's
// slots (and its wall slots) are its row, numbered by the sphere's index in the world (`order`), so
// that re-sorting the spheres moves no history: only the partners' slots are renamed. Each step's slots
// lie in two buffers, [0, K/2) in one and [K/2, K) in the other, so that no one binding exceeds what an
// adapter binds at a million spheres (lavapipe: 128 MiB)
@group(0) @binding(7) var<storage, read_write> hist_old: array<vec4<u32>>;
@group(0) @binding(8) var<storage, read_write> hist_new: array<vec4<u32>>;
@group(0) @binding(13) var<storage, read_write> hist_old_b: array<vec4<u32>>;
@group(0) @binding(14) var<storage, read_write> hist_new_b: array<vec4<u32>>;
// wall-contact history, WALL_SLOTS per sphere and wall: xi (xyz, f32 bits), the contact's key + 1 (w; 0:
// no contact)
@group(0) @binding(9) var<storage, read_write> wall_hist: array<vec4<u32>>;

// the sphere in each slot: its index in the world (the host's mirror), also its history's row; the
// spheres are re-sorted by cell now and then (sort_gather, sort_put)
@group(0) @binding(18) var<storage, read_write> order: array<u32>;

// per workgroup and wall: reaction force (2k) and moment about the wall's origin (2k + 1)
@group(0) @binding(10) var<storage, read_write> partials: array<vec4<f32>>;
// 0 pair contacts (counted from both ends), 1 wall contacts, 2 largest overlap / radius (f32 bits),
// 3 history slots that did not fit, 4 cells holding more than CROWD spheres, 5 largest speed^2 (f32 bits),
// 6 spheres with a non-finite state, 7 mesh contacts past a sphere's WALL_SLOTS on one wall
@group(0) @binding(11) var<storage, read_write> stats: array<atomic<u32>>;
// per wall: reaction force (2w) and moment (2w + 1)
@group(0) @binding(12) var<storage, read_write> reaction: array<vec4<f32>>;

//#if tangential
const KH: u32 = K / 2u;

// Slot s of sphere i's history, last step's.
fn history_old(i: u32, s: u32) -> vec4<u32> {
    if (s < KH) {
        return hist_old[i * KH + s];
    }
    return hist_old_b[i * KH + s - KH];
}

fn history_write(i: u32, s: u32, v: vec4<u32>) {
    if (s < KH) {
        hist_new[i * KH + s] = v;
    } else {
        hist_new_b[i * KH + s - KH] = v;
    }
}

// Rewrites slot s of last step's row i (a re-sort renames the partners).
fn history_rename(i: u32, s: u32, v: vec4<u32>) {
    if (s < KH) {
        hist_old[i * KH + s] = v;
    } else {
        hist_old_b[i * KH + s - KH] = v;
    }
}
//#endif

const EMPTY: u32 = 0xffffffffu;
const WG: u32 = 64u;

// Integration mode (velocity Verlet): 0 opening half kick and drift, 1 closing half kick, 2 the closing
// half kick of one step then the next step's opening kick and drift (the same forces).
override MODE: u32 = 0u;

const GRID: f32 = 9.5367431640625e-7; // 2^-20 m

// hi + lo + d as a new (hi, lo): lo keeps the part under half a grid step
fn advance(hi: vec3<f32>, lo: vec3<f32>, d: vec3<f32>) -> array<vec3<f32>, 2> {
    let b = lo + d;
    let q = floor(b * (1.0 / GRID) + 0.5) * GRID;
    return array<vec3<f32>, 2>(hi + q, b - q);
}

fn not_finite(v: vec3<f32>) -> bool {
    let e = bitcast<vec3<u32>>(v) & vec3<u32>(0x7f800000u);
    return any(e == vec3<u32>(0x7f800000u));
}

var<workgroup> wg_speed2: atomic<u32>;
var<workgroup> wg_bad: atomic<u32>;

@compute @workgroup_size(64)
fn integrate(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let i = gid.x;
    if (i < params.grid_dims.w) {
        var p = particles[i];
        let h = 0.5 * params.gravity.w;
        let dv = (loads[2u * i].xyz * p.vel.w + params.gravity.xyz) * h;
        let dw = loads[2u * i + 1u].xyz * (p.omega.w * h);
        var v = p.vel.xyz;
        var w = p.omega.xyz;
        if (MODE >= 1u) {
            v += dv;
            w += dw;
            atomicMax(&wg_speed2, bitcast<u32>(dot(v, v)));
            if (not_finite(v) || not_finite(w) || not_finite(p.hi.xyz)) {
                atomicAdd(&wg_bad, 1u);
            }
        }
        if (MODE != 1u) {
            v += dv;
            w += dw;
            let s = advance(p.hi.xyz, p.lo.xyz, v * params.gravity.w);
            p.hi = vec4<f32>(s[0], p.hi.w);
            p.lo = vec4<f32>(s[1], 0.0);
        }
        p.vel = vec4<f32>(v, p.vel.w);
        p.omega = vec4<f32>(w, p.omega.w);
        particles[i] = p;
    }
    if (MODE >= 1u) {
        workgroupBarrier();
        if (li == 0u) {
            atomicMax(&stats[5], atomicLoad(&wg_speed2));
            atomicAdd(&stats[6], atomicLoad(&wg_bad));
        }
    }
}

fn cell_coords(x: vec3<f32>) -> vec3<i32> {
    let g = vec3<i32>(floor((x - params.grid_origin.xyz) * params.grid_origin.w));
    return clamp(g, vec3<i32>(0), vec3<i32>(params.grid_dims.xyz) - vec3<i32>(1));
}

fn cell_index(c: vec3<i32>) -> u32 {
    return u32(c.x) + params.grid_dims.x * (u32(c.y) + params.grid_dims.y * u32(c.z));
}

// The grid is a counting sort (Green, "Particle simulation using CUDA", NVIDIA 2010; Hoetzlein's
// Fast Fixed-Radius Nearest Neighbors, GTC 2014): count the spheres of each cell, scan the counts into
// each cell's start, place every sphere at its cell's start plus its arrival rank, then sort each cell's
// few indices so that every later sum runs in one order whatever the hardware's scheduling.
const SCAN: u32 = 256u;
var<workgroup> scan_tmp: array<u32, SCAN>;

fn n_cells() -> u32 {
    return params.counts.w;
}

fn n_blocks() -> u32 {
    return (n_cells() + SCAN - 1u) / SCAN;
}

fn sorted_base() -> u32 {
    return 3u * n_cells() + n_blocks();
}

// Where cell c's spheres begin among the sorted indices (after the scans).
fn cell_start(c: u32) -> u32 {
    return sorted_base() + atomicLoad(&cells[n_cells() + c]) + atomicLoad(&cells[3u * n_cells() + c / SCAN]);
}

// In place: scan_tmp[0..SCAN) becomes its inclusive prefix sums (Hillis & Steele).
fn scan_workgroup(li: u32) {
    for (var off = 1u; off < SCAN; off = off * 2u) {
        var add = 0u;
        if (li >= off) {
            add = scan_tmp[li - off];
        }
        workgroupBarrier();
        scan_tmp[li] = scan_tmp[li] + add;
        workgroupBarrier();
    }
}

@compute @workgroup_size(64)
fn bin_count(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.grid_dims.w) {
        return;
    }
    atomicAdd(&cells[cell_index(cell_coords(particles[i].hi.xyz))], 1u);
}

// Each workgroup scans SCAN cells' counts: every cell's start within the block, and the block's total.
@compute @workgroup_size(256)
fn scan_cells(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let block = wid.x + wid.y * groups.x;
    let c = block * SCAN + li;
    var v = 0u;
    if (c < n_cells()) {
        v = atomicLoad(&cells[c]);
    }
    scan_tmp[li] = v;
    workgroupBarrier();
    scan_workgroup(li);
    if (c < n_cells()) {
        atomicStore(&cells[n_cells() + c], scan_tmp[li] - v);
    }
    if (li == SCAN - 1u && block < n_blocks()) {
        atomicStore(&cells[3u * n_cells() + block], scan_tmp[li]);
    }
}

// One workgroup turns the blocks' totals into their starts: each thread sums its run of blocks, the
// runs' totals are scanned, and each thread writes its blocks' starts.
@compute @workgroup_size(256)
fn scan_blocks(@builtin(local_invocation_index) li: u32) {
    let base = 3u * n_cells();
    let per = (n_blocks() + SCAN - 1u) / SCAN;
    let lo = li * per;
    let hi = min(lo + per, n_blocks());
    var sum = 0u;
    for (var b = lo; b < hi; b++) {
        sum += atomicLoad(&cells[base + b]);
    }
    scan_tmp[li] = sum;
    workgroupBarrier();
    scan_workgroup(li);
    var run = scan_tmp[li] - sum;
    for (var b = lo; b < hi; b++) {
        let s = atomicLoad(&cells[base + b]);
        atomicStore(&cells[base + b], run);
        run += s;
    }
}

@compute @workgroup_size(64)
fn bin_place(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.grid_dims.w) {
        return;
    }
    let c = cell_index(cell_coords(particles[i].hi.xyz));
    let k = atomicAdd(&cells[2u * n_cells() + c], 1u);
    atomicStore(&cells[cell_start(c) + k], i);
}

// The order in which spheres entered a cell depends on the hardware's scheduling; sorting each cell's
// few slots by their spheres' world indices (insertion sort, in place) makes every later sum run in one
// order, so a run repeats bit for bit on the same adapter, and a sphere's sums are the same whatever
// slots a re-sort gave the spheres.
@compute @workgroup_size(64)
fn bin_sort(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    // a 2D dispatch where the cells need more than 65535 workgroups
    let c = gid.x + gid.y * groups.x * WG;
    if (c >= n_cells()) {
        return;
    }
    let count = atomicLoad(&cells[c]);
    if (count > CROWD) {
        // spheres piled up (thrown out of the grid's box into its edge cells): the step stops, named
        atomicAdd(&stats[4], 1u);
        return;
    }
    if (count < 2u) {
        return;
    }
    let base = cell_start(c);
    for (var k = 1u; k < count; k++) {
        let v = atomicLoad(&cells[base + k]);
        let key = order[v];
        var m = k;
        while (m > 0u && order[atomicLoad(&cells[base + m - 1u])] > key) {
            atomicStore(&cells[base + m], atomicLoad(&cells[base + m - 1u]));
            m--;
        }
        atomicStore(&cells[base + m], v);
    }
}

// Re-sorting the spheres by cell, every SORT_EVERY steps (src/gpu/mod.rs), between the grid and the forces:
// slot k takes the sphere the grid lists k-th, so that the spheres of a cell and of its neighbours lie
// together in memory and a workgroup's reads of its neighbours hit the same cache lines (the reordering of
// Anderson, Lorenz & Travesset, J. Comput. Phys. 227 (2008), HOOMD-blue; LAMMPS's atom_modify sort). The
// spheres' buffer moves through the loads' (free between the grid and the forces, 32 bytes a sphere) in three
// parts: MODE 0 the centre, 1 the velocities, 2 material and world index, after which each old slot's new one
// is left in the loads (a whole number in an f32, exact below 2^24 spheres) for the history's partners to be
// renamed by (sort_rename). The histories' rows, numbered by world index, stay.
fn sorted_sphere(k: u32) -> u32 {
    return atomicLoad(&cells[sorted_base() + k]);
}

@compute @workgroup_size(64)
fn sort_gather(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if (k >= params.grid_dims.w) {
        return;
    }
    let o = sorted_sphere(k);
    if (MODE == 0u) {
        loads[2u * k] = particles[o].hi;
        loads[2u * k + 1u] = particles[o].lo;
    } else if (MODE == 1u) {
        loads[2u * k] = particles[o].vel;
        loads[2u * k + 1u] = particles[o].omega;
    } else {
        loads[2u * k] = vec4<f32>(f32(material[o]), f32(order[o]), 0.0, 0.0);
    }
}

@compute @workgroup_size(64)
fn sort_put(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if (k >= params.grid_dims.w) {
        return;
    }
    let a = loads[2u * k];
    if (MODE == 0u) {
        particles[k].hi = a;
        particles[k].lo = loads[2u * k + 1u];
    } else if (MODE == 1u) {
        particles[k].vel = a;
        particles[k].omega = loads[2u * k + 1u];
    } else {
        let o = sorted_sphere(k);
        material[k] = u32(a.x);
        order[k] = u32(a.y);
        // the odd entries are free: slot o's new number, for the renaming
        loads[2u * o + 1u] = vec4<f32>(f32(k), 0.0, 0.0, 0.0);
        // the grid now lists slot k k-th
        atomicStore(&cells[sorted_base() + k], k);
    }
}

//#if tangential
// Last step's history partners renamed to their new slots (row by row; the rows do not move).
@compute @workgroup_size(64)
fn sort_rename(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = gid.x;
    if (r >= params.grid_dims.w) {
        return;
    }
    for (var s = 0u; s < K; s++) {
        let slot = history_old(r, s);
        if (slot.x == EMPTY) {
            break;
        }
        history_rename(r, s, vec4<u32>(u32(loads[2u * slot.x + 1u].x), slot.yzw));
    }
}
//#endif

// One contact of a sphere with a wall, in the wall's frame: the unit normal from the wall into the sphere,
// the centre's distance from the wall, the contact point and the feature's key (0 on an analytic wall).
struct WallHit {
    n: vec3<f32>,
    d: f32,
    q: vec3<f32>,
    key: u32,
};

// What a contact does to sphere i (src/contact/mod.rs ContactLaw::respond): normal force with damping,
// then the tangential part with its history.
struct Response {
    force: vec3<f32>,
    tangential: vec3<f32>,
    // the normal force (signed) and its elastic part [N], and whether the contact slides (Coulomb cap)
    f_n: f32,
    f_el: f32,
    sliding: bool,
};

fn respond(pp: Pair, n: vec3<f32>, overlap: f32, r_eff: f32, m_eff: f32, v_rel: vec3<f32>, xi: ptr<function, vec3<f32>>) -> Response {
    let el = normal_elastic(pp, overlap, r_eff);
    let v_n = dot(v_rel, n);
    // gamma_n = -c beta sqrt(S_n m*) >= 0
    let gamma_n = pp.a.y * sqrt(el.y * m_eff);
    var f_n = el.x - gamma_n * v_n;
    if (params.counts.z == 0u) {
        f_n = max(f_n, 0.0);
    }
    var out: Response;
    out.force = n * f_n;
    out.tangential = vec3<f32>(0.0);
    out.f_n = f_n;
    out.f_el = el.x;
    out.sliding = false;
//#if tangential
    let v_t = v_rel - n * v_n;
    slid = false;
    out.tangential = tangential_force(xi, n, v_t, pp.a.w * el.y, gamma_n * pp.b.x, pp.a.z * abs(f_n), params.gravity.w);
    out.sliding = slid;
    out.force += out.tangential;
//#endif
    return out;
}

fn bowl_distance(p: vec3<f32>, shape: vec4<f32>) -> vec4<f32> {
    // src/geometry/bowl.rs signed_distance: (distance, normal from the wall into the sphere)
    let r = sqrt(p.x * p.x + p.y * p.y);
    var e_r = vec3<f32>(1.0, 0.0, 0.0);
    if (r > 0.0) {
        e_r = vec3<f32>(p.x / r, p.y / r, 0.0);
    }
    let inner = shape.x;
    let outer = shape.y;
    let a = 0.5 * (outer - inner);
    let zb = shape.z + a;
    if (p.z >= zb) {
        let d_inner = r - inner;
        let d_outer = outer - r;
        if (d_inner <= d_outer) {
            return vec4<f32>(e_r, d_inner);
        }
        return vec4<f32>(-e_r, d_outer);
    }
    let dr = r - 0.5 * (outer + inner);
    let dz = p.z - zb;
    let d = sqrt(dr * dr + dz * dz);
    if (d > 0.0) {
        return vec4<f32>((e_r * dr + vec3<f32>(0.0, 0.0, dz)) * (-1.0 / d), a - d);
    }
    return vec4<f32>(0.0, 0.0, 1.0, a);
}

var<workgroup> red_f: array<vec4<f32>, 384>;
var<workgroup> red_m: array<vec4<f32>, 384>;

// Sums each wall's WG entries of red_f and red_m into entry w * WG, as a tree in a fixed order (so the sum
// repeats bit for bit). Called by every invocation of the workgroup (it has barriers).
fn tree_sum(li: u32, n_walls: u32) {
    workgroupBarrier();
    for (var stride = WG / 2u; stride > 0u; stride = stride / 2u) {
        if (li < stride) {
            for (var w = 0u; w < n_walls; w++) {
                red_f[w * WG + li] += red_f[w * WG + li + stride];
                red_m[w * WG + li] += red_m[w * WG + li + stride];
            }
        }
        workgroupBarrier();
    }
}
var<workgroup> wg_pairs: atomic<u32>;
var<workgroup> wg_walls: atomic<u32>;
var<workgroup> wg_overlap: atomic<u32>;
var<workgroup> wg_dropped: atomic<u32>;
var<workgroup> wg_wall_dropped: atomic<u32>;

@compute @workgroup_size(64)
fn forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = gid.x;
    let n_walls = params.counts.x;
    var wall_f: array<vec3<f32>, MAX_WALLS>;
    var wall_m: array<vec3<f32>, MAX_WALLS>;
    if (i < params.grid_dims.w) {
        let me = particles[i];
        let ri = me.hi.w;
        let inv_mi = me.vel.w;
        let vi = me.vel.xyz;
        let wi = me.omega.xyz;
        let mat_i = material[i];
        let row = order[i];
        let n_mat = params.counts.y;
        var f = vec3<f32>(0.0);
        var t = vec3<f32>(0.0);
        var contacts = 0u;
        var worst = 0.0;
//#if surfaces
        var media_work = 0.0;
//#endif
//#if tangential
        var written = 0u;
        var dropped = 0u;
//#endif
        let c = cell_coords(me.hi.xyz);
        for (var dz = -1; dz <= 1; dz++) {
            for (var dy = -1; dy <= 1; dy++) {
                for (var dx = -1; dx <= 1; dx++) {
                    let cc = c + vec3<i32>(dx, dy, dz);
                    if (any(cc < vec3<i32>(0)) || any(cc >= vec3<i32>(params.grid_dims.xyz))) {
                        continue;
                    }
                    let cell = cell_index(cc);
                    let count = atomicLoad(&cells[cell]);
                    let base = cell_start(cell);
                    for (var k = 0u; k < count; k++) {
                        let j = atomicLoad(&cells[base + k]);
                        if (j == i) {
                            continue;
                        }
                        let other = particles[j];
                        let d = (me.hi.xyz - other.hi.xyz) + (me.lo.xyz - other.lo.xyz);
                        let rj = other.hi.w;
                        let rs = ri + rj;
                        let dist2 = dot(d, d);
                        if (dist2 >= rs * rs) {
                            continue;
                        }
                        let dist = sqrt(dist2);
                        let nrm = d / dist;
                        let overlap = rs - dist;
                        contacts += 1u;
                        worst = max(worst, overlap / min(ri, rj));
                        let ai = ri - 0.5 * overlap;
                        let aj = rj - 0.5 * overlap;
                        let v_rel = vi - other.vel.xyz - cross(wi * ai + other.omega.xyz * aj, nrm);
                        let pp = pair_table[mat_i * n_mat + material[j]];
                        var xi = vec3<f32>(0.0);
//#if tangential
                        for (var s = 0u; s < K; s++) {
                            let slot = history_old(row, s);
                            if (slot.x == EMPTY) {
                                break;
                            }
                            if (slot.x == j) {
                                xi = bitcast<vec3<f32>>(slot.yzw);
                                break;
                            }
                        }
//#endif
                        let resp = respond(pp, nrm, overlap, ri * rj / rs, 1.0 / (inv_mi + other.vel.w), v_rel, &xi);
                        f += resp.force;
//#if surfaces
                        media_work += contact_work(resp, nrm, v_rel);
//#endif
//#if tangential
                        t += cross(nrm, resp.tangential) * (-ai);
                        if (written < K) {
                            history_write(row, written, vec4<u32>(j, bitcast<vec3<u32>>(xi)));
                            written += 1u;
                        } else {
                            dropped += 1u;
                        }
//#endif
                    }
                }
            }
        }
//#if tangential
        if (written < K) {
            history_write(row, written, vec4<u32>(EMPTY, 0u, 0u, 0u));
        }
        if (dropped > 0u) {
            atomicAdd(&wg_dropped, dropped);
        }
//#endif
        atomicAdd(&wg_pairs, contacts);
        var wall_contacts = 0u;
        for (var w = 0u; w < n_walls; w++) {
            let wl = walls[w];
            let rel = (me.hi.xyz - wl.t_hi.xyz) + (me.lo.xyz - wl.t_lo.xyz);
            let local = vec3<f32>(dot(wl.c0.xyz, rel), dot(wl.c1.xyz, rel), dot(wl.c2.xyz, rel));
            var hits: array<WallHit, WALL_SLOTS>;
            var found = 0u;
            if (wl.info.x < 2u) {
                var nd: vec4<f32>;
                if (wl.info.x == 0u) {
                    nd = vec4<f32>(wl.shape.xyz, dot(local, wl.shape.xyz) - wl.shape.w);
                } else {
                    nd = bowl_distance(local, wl.shape);
                }
                if (nd.w < ri) {
                    hits[0] = WallHit(nd.xyz, nd.w, local - nd.xyz * nd.w, 0u);
                    found = 1u;
                }
            }
//#if mesh
            if (wl.info.x == 2u) {
                let got = mesh_contacts(wl, local, ri, &hits);
                found = got.x;
                if (got.y > 0u) {
                    atomicAdd(&wg_wall_dropped, got.y);
                }
            }
//#endif
//#if tangential
            // last step's histories of this sphere and wall, matched to the contacts found by their key
            // (face, edge or vertex of a mesh; 0 for an analytic wall): a slot is (xi, key + 1), 0 empty
            var known: array<vec4<u32>, WALL_SLOTS>;
            let slots = (row * n_walls + w) * WALL_SLOTS;
            for (var k = 0u; k < WALL_SLOTS; k++) {
                known[k] = wall_hist[slots + k];
            }
//#endif
            for (var h = 0u; h < found; h++) {
                let hit = hits[h];
                let overlap = ri - hit.d;
                wall_contacts += 1u;
                worst = max(worst, overlap / ri);
                let nrm = wl.c0.xyz * hit.n.x + wl.c1.xyz * hit.n.y + wl.c2.xyz * hit.n.z;
                // contact point relative to the wall's origin, world axes
                let arm = wl.c0.xyz * hit.q.x + wl.c1.xyz * hit.q.y + wl.c2.xyz * hit.q.z;
                let a = ri - overlap;
                let v_wall = wl.vel.xyz + cross(wl.omega.xyz, arm);
                let v_rel = vi - cross(wi * a, nrm) - v_wall;
                let pp = pair_table[mat_i * n_mat + wl.info.y];
                var xi = vec3<f32>(0.0);
//#if tangential
                for (var k = 0u; k < WALL_SLOTS; k++) {
                    if (known[k].w == hit.key + 1u) {
                        xi = bitcast<vec3<f32>>(known[k].xyz);
                        break;
                    }
                }
//#endif
                let resp = respond(pp, nrm, overlap, ri, 1.0 / inv_mi, v_rel, &xi);
                f += resp.force;
//#if surfaces
                if (params.flags.x != 0u) {
                    var cell = wl.info.w;
//#if mesh
                    if (wl.info.x == 2u) {
                        cell += mesh_triangle_of_key(wl.info.z, hit.key);
                    }
//#endif
                    // an impact: the sphere touched no feature of this wall the step before
                    var begins = h == 0u;
                    for (var k = 0u; k < WALL_SLOTS; k++) {
                        begins = begins && known[k].w == 0u;
                    }
                    account_wall_contact(cell, begins, resp, nrm, v_rel, 1.0 / inv_mi);
                }
//#endif
//#if tangential
                t += cross(nrm, resp.tangential) * (-a);
                wall_hist[slots + h] = vec4<u32>(bitcast<vec3<u32>>(xi), hit.key + 1u);
//#endif
                wall_f[w] -= resp.force;
                wall_m[w] -= cross(arm, resp.force);
            }
//#if tangential
            for (var k = found; k < WALL_SLOTS; k++) {
                wall_hist[slots + k] = vec4<u32>(0u);
            }
//#endif
        }
        atomicAdd(&wg_walls, wall_contacts);
//#if surfaces
        // each pair is seen from both ends
        if (params.flags.x != 0u) {
            add_fixed_workgroup(0.5 * media_work);
        }
//#endif
        atomicMax(&wg_overlap, bitcast<u32>(worst));
        loads[2u * i] = vec4<f32>(f, 0.0);
        loads[2u * i + 1u] = vec4<f32>(t, 0.0);
    }
    // the walls' reactions: a tree sum in the workgroup (fixed order), one partial per workgroup and wall
    for (var w = 0u; w < MAX_WALLS; w++) {
        red_f[w * WG + li] = vec4<f32>(wall_f[w], 0.0);
        red_m[w * WG + li] = vec4<f32>(wall_m[w], 0.0);
    }
    tree_sum(li, n_walls);
    if (li == 0u) {
        for (var w = 0u; w < n_walls; w++) {
            partials[2u * (wid.x * MAX_WALLS + w)] = red_f[w * WG];
            partials[2u * (wid.x * MAX_WALLS + w) + 1u] = red_m[w * WG];
        }
        atomicAdd(&stats[0], atomicLoad(&wg_pairs));
        atomicAdd(&stats[1], atomicLoad(&wg_walls));
        atomicMax(&stats[2], atomicLoad(&wg_overlap));
        atomicAdd(&stats[3], atomicLoad(&wg_dropped));
        atomicAdd(&stats[7], atomicLoad(&wg_wall_dropped));
//#if surfaces
        add_media_work_of_workgroup();
//#endif
    }
}

// Sums the per-workgroup partials of each wall in a fixed order (one workgroup): deterministic.
@compute @workgroup_size(64)
fn reduce_walls(@builtin(local_invocation_index) li: u32) {
    let groups = (params.grid_dims.w + WG - 1u) / WG;
    let n_walls = params.counts.x;
    for (var w = 0u; w < n_walls; w++) {
        var f = vec4<f32>(0.0);
        var m = vec4<f32>(0.0);
        for (var g = li; g < groups; g += WG) {
            f += partials[2u * (g * MAX_WALLS + w)];
            m += partials[2u * (g * MAX_WALLS + w) + 1u];
        }
        red_f[w * WG + li] = f;
        red_m[w * WG + li] = m;
    }
    tree_sum(li, n_walls);
    if (li == 0u) {
        for (var w = 0u; w < n_walls; w++) {
            reaction[2u * w] = red_f[w * WG];
            reaction[2u * w + 1u] = red_m[w * WG];
        }
    }
}
