// The dynamic container on the device (src/machine/mod.rs Container, src/integrate/rigid.rs): its half
// kicks and drift, the walls it carries placed at its pose, and its loads (gravity, the supports' springs
// and dampers, the eccentric drive, the media's reaction on the carried walls), each step in the same
// submission as the media. Assembled into the step only for a scene with a dynamic container.
//
// Precision: the state is kept as small quantities in f32: the CG's displacement from its reference
// position (mm, not the 0.3 m of its position), the rotation's vector part (the scalar part follows from
// |q| = 1; the rotation stays far below 180 deg), and every rotated offset R x as x + (R x - x), the second
// term from the quaternion directly (rotated_change), so a support's stretch of a few mm is not the
// difference of two 0.3 m vectors. Each carried wall's origin is its reference position (hi + lo, from
// the host in f64) advanced by its small displacement, as the spheres' centres are.

struct Support {
    // attachment point from the CG, body frame [m] (xyz), stiffness [N/m] (w)
    arm: vec4<f32>,
    // unit direction, world (xyz), damping [N s/m] (w)
    dir: vec4<f32>,
    // (reference CG + arm) - the attachment's rest point [m] (xyz): zero unless the rest points were
    // taken elsewhere
    offset: vec4<f32>,
};

struct MachineState {
    // CG position - reference position [m]
    disp: vec4<f32>,
    // rotation (world from body): its vector part (xyz)
    q: vec4<f32>,
    // CG velocity [m/s], angular velocity [rad/s], world
    vel: vec4<f32>,
    omega: vec4<f32>,
    // force [N] and moment about the CG [N m] at the last evaluation
    force: vec4<f32>,
    torque: vec4<f32>,
    // the drive's force and moment at the last evaluation (the work's trapezoid)
    last_drive_f: vec4<f32>,
    last_drive_m: vec4<f32>,
    // work of the drive (x) and of the dampers (y) since the host last read it [J]
    work: vec4<f32>,
    // the shaft at this step's time: angle mod 2 pi [rad], speed [rad/s], angular acceleration
    // [rad/s^2], 1 when the drive turns (copied from the batch's schedule before each step)
    shaft: vec4<f32>,
    // carried walls (bit mask), supports, weights, 0
    info: vec4<u32>,
    // mass [kg] (x); gravity [m/s^2] (yzw)
    mass_gravity: vec4<f32>,
    // inertia about the CG and its inverse, body axes, as columns
    inertia: array<vec4<f32>, 3>,
    inv_inertia: array<vec4<f32>, 3>,
    // the bowl frame's origin from the CG, body frame: -cg [m]
    origin_arm: vec4<f32>,
    // the bowl frame's origin at the reference pose, hi and lo parts [m]
    origin_hi: vec4<f32>,
    origin_lo: vec4<f32>,
    supports: array<Support, 16>,
    // per weight: mass x arm radius [kg m], arm radius [m], height above the CG [m], angle offset [rad]
    weights: array<vec4<f32>, 4>,
};

@group(0) @binding(15) var<storage, read_write> machine: MachineState;

fn q_full() -> vec4<f32> {
    let v = machine.q.xyz;
    return vec4<f32>(v, sqrt(max(1.0 - dot(v, v), 0.0)));
}

// R x - x for the unit quaternion q = (v, w): 2 w (v x x) + 2 v x (v x x), small where the rotation is.
fn rotated_change(q: vec4<f32>, x: vec3<f32>) -> vec3<f32> {
    let t = cross(q.xyz, x);
    return 2.0 * (q.w * t + cross(q.xyz, t));
}

fn rotate(q: vec4<f32>, x: vec3<f32>) -> vec3<f32> {
    return x + rotated_change(q, x);
}

// R M R^T y for a body-frame matrix M given as columns.
fn world_times(q: vec4<f32>, m: array<vec4<f32>, 3>, y: vec3<f32>) -> vec3<f32> {
    let qc = vec4<f32>(-q.xyz, q.w);
    let b = rotate(qc, y);
    return rotate(q, m[0].xyz * b.x + m[1].xyz * b.y + m[2].xyz * b.z);
}

// v += F/M h, w += I_w^-1 (T - w x I_w w) h
fn container_kick(h: f32) {
    let q = q_full();
    machine.vel = vec4<f32>(machine.vel.xyz + machine.force.xyz * (h / machine.mass_gravity.x), 0.0);
    let w = machine.omega.xyz;
    let gyro = cross(w, world_times(q, machine.inertia, w));
    machine.omega = vec4<f32>(w + world_times(q, machine.inv_inertia, machine.torque.xyz - gyro) * h, 0.0);
}

// x += v dt, q = exp(w dt) q (src/integrate/rigid.rs drift)
fn container_drift(dt: f32) {
    machine.disp = vec4<f32>(machine.disp.xyz + machine.vel.xyz * dt, 0.0);
    let a = machine.omega.xyz * dt;
    let angle = length(a);
    var d = vec4<f32>(0.0, 0.0, 0.0, 1.0);
    if (angle > 0.0) {
        d = vec4<f32>(a * (sin(0.5 * angle) / angle), cos(0.5 * angle));
    }
    let q = q_full();
    // the vector part of d q (the scalar part follows from the norm)
    machine.q = vec4<f32>(d.w * q.xyz + q.w * d.xyz + cross(d.xyz, q.xyz), 0.0);
}

// The carried walls at the container's pose (src/machine/mod.rs Machine::place_walls).
fn place_carried_walls() {
    let q = q_full();
    let arm = rotate(q, machine.origin_arm.xyz);
    let moved = advance(machine.origin_hi.xyz, machine.origin_lo.xyz, machine.disp.xyz + rotated_change(q, machine.origin_arm.xyz));
    let v0 = machine.vel.xyz + cross(machine.omega.xyz, arm);
    let c0 = rotate(q, vec3<f32>(1.0, 0.0, 0.0));
    let c1 = rotate(q, vec3<f32>(0.0, 1.0, 0.0));
    let c2 = rotate(q, vec3<f32>(0.0, 0.0, 1.0));
    for (var w = 0u; w < MAX_WALLS; w++) {
        if ((machine.info.x & (1u << w)) == 0u) {
            continue;
        }
        walls[w].c0 = vec4<f32>(c0, 0.0);
        walls[w].c1 = vec4<f32>(c1, 0.0);
        walls[w].c2 = vec4<f32>(c2, 0.0);
        walls[w].t_hi = vec4<f32>(moved[0], 0.0);
        walls[w].t_lo = vec4<f32>(moved[1], 0.0);
        walls[w].vel = vec4<f32>(v0, 0.0);
        walls[w].omega = vec4<f32>(machine.omega.xyz, 0.0);
    }
}

// The drive's force and moment about the CG (src/machine/drive.rs EccentricDrive::load).
fn drive_load(q: vec4<f32>) -> array<vec3<f32>, 2> {
    var f = vec3<f32>(0.0);
    var m = vec3<f32>(0.0);
    let sh = machine.shaft;
    if (sh.w > 0.0) {
        for (var k = 0u; k < machine.info.z; k++) {
            let wt = machine.weights[k];
            let ang = sh.x + wt.w;
            let s = sin(ang);
            let c = cos(ang);
            let e_r = rotate(q, vec3<f32>(c, s, 0.0));
            let e_t = rotate(q, vec3<f32>(-s, c, 0.0));
            let fw = (e_r * (sh.y * sh.y) - e_t * sh.z) * wt.x;
            f += fw;
            m += cross(rotate(q, vec3<f32>(wt.y * c, wt.y * s, wt.z)), fw);
        }
    }
    return array<vec3<f32>, 2>(f, m);
}

// The container's loads at its present state (src/machine/mod.rs Container::evaluate); with `with_work`
// the step's drive and damper work is added (not at a priming evaluation, as the CPU's dt = 0).
fn container_evaluate(with_work: bool) {
    let q = q_full();
    let v = machine.vel.xyz;
    let w = machine.omega.xyz;
    var f = machine.mass_gravity.yzw * machine.mass_gravity.x;
    var m = vec3<f32>(0.0);
    var damper_power = 0.0;
    for (var k = 0u; k < machine.info.y; k++) {
        let s = machine.supports[k];
        let stretch = dot(machine.disp.xyz + rotated_change(q, s.arm.xyz) + s.offset.xyz, s.dir.xyz);
        let arm = rotate(q, s.arm.xyz);
        let rate = dot(v + cross(w, arm), s.dir.xyz);
        let fs = s.dir.xyz * (-s.arm.w * stretch - s.dir.w * rate);
        damper_power -= s.dir.w * rate * rate;
        f += fs;
        m += cross(arm, fs);
    }
    let drive = drive_load(q);
    f += drive[0];
    m += drive[1];
    let drive_power = 0.5 * (dot(machine.last_drive_f.xyz + drive[0], v) + dot(machine.last_drive_m.xyz + drive[1], w));
    machine.last_drive_f = vec4<f32>(drive[0], 0.0);
    machine.last_drive_m = vec4<f32>(drive[1], 0.0);
    let origin = rotate(q, machine.origin_arm.xyz);
    for (var k = 0u; k < params.counts.x; k++) {
        if ((machine.info.x & (1u << k)) != 0u) {
            let rf = reaction[2u * k].xyz;
            f += rf;
            m += reaction[2u * k + 1u].xyz + cross(origin, rf);
        }
    }
    machine.force = vec4<f32>(f, 0.0);
    machine.torque = vec4<f32>(m, 0.0);
    if (with_work) {
        let dt = params.gravity.w;
        machine.work = machine.work + vec4<f32>(drive_power * dt, damper_power * dt, 0.0, 0.0);
    }
}

// Before the media's step: the container's opening half kick and drift, and the walls it carries placed.
@compute @workgroup_size(1)
fn machine_open() {
    let dt = params.gravity.w;
    container_kick(0.5 * dt);
    container_drift(dt);
    place_carried_walls();
}

// After the walls' reactions are summed: the container's loads, then (MODE 0) its closing half kick;
// MODE 1 only evaluates (the forces of a state the run starts from).
@compute @workgroup_size(1)
fn machine_close() {
    container_evaluate(MODE == 0u);
    if (MODE == 0u) {
        container_kick(0.5 * params.gravity.w);
    }
}
