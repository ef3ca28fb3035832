// Surface accounting on the device (src/surface.rs, the CPU's src/step/walls.rs surface_event): per
// contact step on a wall, into the cell of the triangle that holds the contact's feature (an analytic wall
// is one cell): impacts and their energy 1/2 m* v_n^2 (at a contact that begins), the normal impulse,
// the dissipated normal work -(F_n - F_el) v_n dt, the sliding work |F_t . v_slip| dt (at the Coulomb
// cap), the tangential work -F_t . v_slip dt, the largest normal force and Archard's F_n |v_slip| dt; and
// the media-media contacts' damping and tangential work. Assembled into the step only when accounting.
//
// Fixed-order sums without floating-point atomics: every value goes in as a 64-bit fixed-point integer of
// QUANTUM (1e-18 of its SI unit) by two 32-bit atomics with a carry, and integer sums do not depend on
// the order the hardware adds them in, so a run repeats bit for bit. The host reads and clears them after
// every batch and adds them to its f64 totals. Each value is rounded to f32 first (relative 6e-8) and a
// negative one to 512 quanta at most; a batch's sum per cell stays below 2^63 quanta (9.2 J, N s, N m).

// A cell's words: impacts, largest normal force (f32 bits), then (lo, hi) of the normal impulse, impact
// energy, dissipated normal work, sliding work, tangential work, load x sliding distance. After every
// cell, the media-media contact work (lo, hi).
const CELL_WORDS: u32 = 14u;
const QUANTA_PER_UNIT: f32 = 1e18;

//#if surfaces
@group(0) @binding(17) var<storage, read_write> accounts: array<atomic<u32>>;
//#endif

// v as fixed point: (lo, hi) of the two's complement of round(v / QUANTUM).
fn fixed_parts(v: f32) -> vec2<u32> {
    let x = v * QUANTA_PER_UNIT;
    let hi = floor(x * 2.3283064365386963e-10);
    let lo = clamp(x - hi * 4294967296.0, 0.0, 4294967040.0);
    return vec2<u32>(u32(lo), bitcast<u32>(i32(hi)));
}

fn add_fixed(at: u32, v: f32) {
    let p = fixed_parts(v);
    let old = atomicAdd(&accounts[at], p.x);
    atomicAdd(&accounts[at + 1u], p.y + select(0u, 1u, old + p.x < old));
}

// A contact step on the accounted cell `cell` (src/step/walls.rs surface_event).
fn account_wall_contact(cell: u32, begins: bool, resp: Response, n: vec3<f32>, v_rel: vec3<f32>, m_eff: f32) {
    let dt = params.gravity.w;
    let v_n = dot(v_rel, n);
    let slip = v_rel - n * v_n;
    let base = cell * CELL_WORDS;
    if (begins) {
        atomicAdd(&accounts[base], 1u);
        let approach = min(v_n, 0.0);
        add_fixed(base + 4u, 0.5 * m_eff * approach * approach);
    }
    if (resp.f_n > 0.0) {
        atomicMax(&accounts[base + 1u], bitcast<u32>(resp.f_n));
    }
    add_fixed(base + 2u, resp.f_n * dt);
    add_fixed(base + 6u, -(resp.f_n - resp.f_el) * v_n * dt);
    let ft_slip = dot(resp.tangential, slip);
    if (resp.sliding) {
        add_fixed(base + 8u, abs(ft_slip) * dt);
    }
    add_fixed(base + 10u, -ft_slip * dt);
    add_fixed(base + 12u, max(resp.f_n, 0.0) * length(slip) * dt);
}

// A media-media contact's damping and tangential work this step (src/step/pairs.rs contact_work).
fn contact_work(resp: Response, n: vec3<f32>, v_rel: vec3<f32>) -> f32 {
    let v_n = dot(v_rel, n);
    return -((resp.f_n - resp.f_el) * v_n + dot(resp.tangential, v_rel - n * v_n)) * params.gravity.w;
}

var<workgroup> wg_work_lo: atomic<u32>;
var<workgroup> wg_work_hi: atomic<u32>;

// A sphere's share of the media contact work into its workgroup's sum (integers: any order).
fn add_fixed_workgroup(v: f32) {
    let p = fixed_parts(v);
    let old = atomicAdd(&wg_work_lo, p.x);
    atomicAdd(&wg_work_hi, p.y + select(0u, 1u, old + p.x < old));
}

// The workgroup's sum into the total after the cells (by one invocation, after a barrier).
fn add_media_work_of_workgroup() {
    let at = params.flags.y * CELL_WORDS;
    let lo = atomicLoad(&wg_work_lo);
    let old = atomicAdd(&accounts[at], lo);
    atomicAdd(&accounts[at + 1u], atomicLoad(&wg_work_hi) + select(0u, 1u, old + lo < old));
}
