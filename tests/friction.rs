//! Friction and rolling: analytic results for a sphere on a plane, energy and momentum of frictional
//! impacts, and the Off parts doing nothing.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

mod common;
use common::*;
use glam::DVec3;

const G: f64 = 9.81;

/// A sphere resting on a rigid plane at its static Hertz overlap, started with velocity v and spin w.
fn sphere_on_plane(v: DVec3, w: DVec3, mu: f64, contact: &str, rolling_friction: f64) -> String {
    let (r, e, nu, rho): (f64, f64, f64, f64) = (0.005, 1e9, 0.3, 2500.0);
    let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let e_star = e / (1.0 - nu * nu);
    // m g = 4/3 E* sqrt(R) d^(3/2)
    let d = (m * G / (4.0 / 3.0 * e_star * r.sqrt())).powf(2.0 / 3.0);
    format!(
        "format_version = 1\nduration = 1.0\n[contact]\n{contact}\n\
         [[materials]]\nname = \"m\"\nyoung_modulus = {e:e}\npoisson_ratio = {nu}\ndensity = {rho}\nrestitution = 0.5\nfriction = {mu}\nrolling_friction = {rolling_friction}\n\
         [[materials]]\nname = \"floor\"\nyoung_modulus = 1e30\npoisson_ratio = 0.3\ndensity = 1\nrestitution = 0.5\nfriction = {mu}\nrolling_friction = {rolling_friction}\n\
         [[walls]]\ntype = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\nmaterial = \"floor\"\n\
         [[particles]]\nposition = [0, 0, {z:e}]\nvelocity = [{}, {}, {}]\nangular_velocity = [{}, {}, {}]\nradius = {r}\nmaterial = \"m\"\n",
        v.x,
        v.y,
        v.z,
        w.x,
        w.y,
        w.z,
        z = r - d
    )
}

/// Slides, then rolls: the friction force mu m g slows the centre and spins the sphere up until the
/// contact point stops, at t = 2 v0 / (7 mu g) with v = 5 v0 / 7 (solid sphere, I = 2/5 m R^2). The slip
/// speed falls linearly, so stopping the clock when it is below 1e-3 v0 errs by 1e-3 at most: well inside
/// the 1 %.
#[test]
fn sliding_sphere_starts_rolling_at_the_analytic_time_and_speed() {
    let (v0, mu) = (1.0, 0.3);
    let sc = scene(&sphere_on_plane(DVec3::new(v0, 0.0, 0.0), DVec3::ZERO, mu, "", 0.0));
    let mut s = stepper(&sc, 1);
    let r = 0.005;
    let expect_t = 2.0 * v0 / (7.0 * mu * G);
    loop {
        s.step_n(1).unwrap();
        let (v, w) = (vel(s.as_ref(), 0), omega(s.as_ref(), 0));
        let slip = v.x - r * w.y;
        if slip < 1e-3 * v0 {
            let t = s.world().time;
            assert!(rel(t, expect_t) < 0.01, "rolling from t = {t}, expected {expect_t}");
            assert!(rel(v.x, 5.0 / 7.0 * v0) < 0.01, "speed {} vs {}", v.x, 5.0 / 7.0 * v0);
            break;
        }
        assert!(s.world().time < 2.0 * expect_t, "never started rolling");
    }
    // and then it keeps rolling at that speed (no rolling resistance)
    s.step_n((0.05 / s.dt()) as u64).unwrap();
    assert!(rel(vel(s.as_ref(), 0).x, 5.0 / 7.0 * v0) < 0.01);
}

/// With the tangential part off nothing turns the sphere: the spin stays exactly zero and the sliding
/// speed exactly v0 (there is no tangential code in the loop at all).
#[test]
fn frictionless_scene_has_no_tangential_force() {
    let sc = scene(&sphere_on_plane(DVec3::new(1.0, 0.0, 0.0), DVec3::ZERO, 0.3, "tangential = \"off\"", 0.0));
    let mut s = stepper(&sc, 1);
    s.step_n(20_000).unwrap();
    assert_eq!(omega(s.as_ref(), 0), DVec3::ZERO);
    assert_eq!(vel(s.as_ref(), 0).x, 1.0);
}

/// Rolling without slip under a rolling-resistance torque mu_r R m g: the sphere decelerates at
/// 5/7 mu_r g (I = 2/5 m R^2). Checked on the speed lost over 0.5 s, to 1 %. The EPSD model's spring
/// saturates within a few micro-radians of rolling, after which it is the same plastic torque.
fn rolling_deceleration(model: &str) -> (f64, f64) {
    let (v0, r, mu_r) = (0.5, 0.005, 0.05);
    let sc = scene(&sphere_on_plane(DVec3::new(v0, 0.0, 0.0), DVec3::new(0.0, v0 / r, 0.0), 0.5, &format!("rolling = \"{model}\""), mu_r));
    let mut s = stepper(&sc, 1);
    let t = 0.5;
    s.step_n((t / s.dt()).round() as u64).unwrap();
    let lost = v0 - vel(s.as_ref(), 0).x;
    (lost, 5.0 / 7.0 * mu_r * G * t)
}

#[test]
fn constant_directional_torque_decelerates_at_five_sevenths_mu_r_g() {
    let (lost, expect) = rolling_deceleration("cdt");
    assert!(rel(lost, expect) < 0.01, "lost {lost}, expected {expect}");
}

#[test]
fn epsd_decelerates_at_five_sevenths_mu_r_g_and_then_stays_at_rest() {
    let (lost, expect) = rolling_deceleration("epsd");
    assert!(rel(lost, expect) < 0.01, "lost {lost}, expected {expect}");
    // from a slow roll it stops within v0 / a = 0.05 / 0.35 s and stays stopped: its damping (eta_r = 0.3)
    // stills the elastic rocking of the rolling spring; a creep over 0.1 s of 1 um would be 1e-5 m/s
    let sc = scene(&sphere_on_plane(DVec3::new(0.05, 0.0, 0.0), DVec3::new(0.0, 10.0, 0.0), 0.5, "rolling = \"epsd\"", 0.05));
    let mut s = stepper(&sc, 1);
    s.step_n((0.4 / s.dt()) as u64).unwrap();
    let x0 = pos(s.as_ref(), 0).x;
    s.step_n((0.1 / s.dt()) as u64).unwrap();
    assert!((pos(s.as_ref(), 0).x - x0).abs() < 1e-6, "still creeping: {}", pos(s.as_ref(), 0).x - x0);
    assert!(vel(s.as_ref(), 0).length() < 1e-4);
}

fn two_sphere_scene(r: [f64; 2], x: [DVec3; 2], v: [DVec3; 2], w: [DVec3; 2], e: f64, mu: f64, dt: &str) -> String {
    let mut s = format!("format_version = 1\nduration = 1.0\ngravity = [0, 0, 0]\n[time_step]\ndt = {dt}\n{}", material("m", 48e9, 0.2, 2800.0, e, mu));
    for k in 0..2 {
        s += &format!(
            "[[particles]]\nposition = [{}, {}, {}]\nvelocity = [{}, {}, {}]\nangular_velocity = [{}, {}, {}]\nradius = {}\nmaterial = \"m\"\n",
            x[k].x, x[k].y, x[k].z, v[k].x, v[k].y, v[k].z, w[k].x, w[k].y, w[k].z, r[k]
        );
    }
    s
}

fn total_energy(s: &dyn vibrobowl::step::Stepper) -> f64 {
    let (t, r) = s.world().particles.kinetic_energy();
    t + r
}

/// Runs until the spheres have separated again.
fn collide(s: &mut Box<dyn vibrobowl::step::Stepper>, r: [f64; 2]) {
    let mut touched = false;
    for _ in 0..1_000_000 {
        s.step_n(1).unwrap();
        let gap = (pos(s.as_ref(), 0) - pos(s.as_ref(), 1)).length() - r[0] - r[1];
        touched |= gap < 0.0;
        if touched && gap > 1e-7 {
            return;
        }
    }
    panic!("no collision");
}

/// Elastic (e = 1) impacts with friction on, where the contact sticks or the tangential motion is nil,
/// keep the kinetic energy to 1e-4 at dt = t_c/50: head on; head on with spins that do not slip
/// (Chung & Ooi 7); and a glancing impact that sticks throughout (mu = 10, small tangential speed). The
/// tolerance is the issue's; velocity Verlet's energy error over one Hertz contact at t_c/50 is ~1e-5.
#[test]
fn elastic_frictional_impacts_keep_energy() {
    let r = [0.01, 0.01];
    let x = [DVec3::new(-0.0100001, 0.0, 0.0), DVec3::new(0.0100001, 0.0, 0.0)];
    let t_c = 2.0
        * hertz_duration_integral()
        * vibrobowl::diagnostics::hertz_max_overlap(2800.0 * 4.0 / 3.0 * std::f64::consts::PI * 1e-6 / 2.0, 0.005, 48e9 / (2.0 * 0.96), 1.0);
    let dt = format!("{:e}", t_c / 50.0);
    let cases = [
        ([DVec3::new(0.5, 0.0, 0.0), DVec3::new(-0.5, 0.0, 0.0)], [DVec3::ZERO; 2], 0.35),
        ([DVec3::new(0.5, 0.0, 0.0), DVec3::new(-0.5, 0.0, 0.0)], [DVec3::new(0.0, 30.0, 0.0), DVec3::new(0.0, -30.0, 0.0)], 0.35),
        ([DVec3::new(0.5, 0.01, 0.0), DVec3::new(-0.5, -0.01, 0.0)], [DVec3::ZERO; 2], 10.0),
    ];
    for (k, (v, w, mu)) in cases.iter().enumerate() {
        let sc = scene(&two_sphere_scene(r, x, *v, *w, 1.0, *mu, &dt));
        let mut s = stepper(&sc, 1);
        let e0 = total_energy(s.as_ref());
        collide(&mut s, r);
        let e1 = total_energy(s.as_ref());
        assert!(rel(e1, e0) < 1e-4, "case {k}: energy {e0} -> {e1} ({:.2e})", rel(e1, e0));
    }
}

/// An oblique, spinning, frictional, dissipative impact of unequal spheres conserves linear momentum and
/// angular momentum about the origin to round-off: each pair force is applied once with opposite signs,
/// and the torque arms R - overlap/2 add up to the distance of the centres (LIGGGHTS' convention), so the
/// moments cancel exactly. Tolerance: 1e-12 of the momentum scale (double precision, ~1e5 steps).
#[test]
fn frictional_impacts_conserve_linear_and_angular_momentum() {
    let r = [0.01, 0.006];
    let x = [DVec3::new(-0.011, 0.002, 0.0), DVec3::new(0.006, -0.003, 0.001)];
    let v = [DVec3::new(1.0, 0.2, -0.1), DVec3::new(-0.8, 0.1, 0.3)];
    let w = [DVec3::new(10.0, -40.0, 5.0), DVec3::new(-20.0, 3.0, 60.0)];
    let sc = scene(&two_sphere_scene(r, x, v, w, 0.5, 0.35, "\"auto\""));
    let mut s = stepper(&sc, 1);
    let p = &s.world().particles;
    let (p0, l0) = (p.momentum(), p.angular_momentum());
    let p_scale = (0..p.len()).map(|k| p.mass(k) * p.vel[k].length()).sum::<f64>();
    let l_scale = p_scale * 0.02 + p.omega.iter().zip(&p.inv_inertia).map(|(w, ii)| w.length() / ii).sum::<f64>();
    collide(&mut s, r);
    let p = &s.world().particles;
    let (p1, l1) = (p.momentum(), p.angular_momentum());
    assert!(
        total_energy(s.as_ref())
            < 0.9 * {
                let sc = scene(&two_sphere_scene(r, x, v, w, 0.5, 0.35, "\"auto\""));
                total_energy(stepper(&sc, 1).as_ref())
            },
        "the impact dissipated energy (it really was frictional and damped)"
    );
    assert!((p1 - p0).length() < 1e-12 * p_scale, "momentum {p0} -> {p1}");
    assert!((l1 - l0).length() < 1e-12 * l_scale, "angular momentum {l0} -> {l1}");
}

/// Tangential history survives neighbour rebuilds and re-sorting: a sticking oblique impact (mu = 10) of two
/// spheres, and one of a third sphere on a plane, run once with a 1 mm skin (no rebuild during the
/// contacts) and once with a 1e-12 m skin (a rebuild, and a re-sort, at every step). Had a rebuild dropped or
/// misplaced a history, the sticking contacts would slip and the spins differ at order one; kept, they
/// agree to round-off (1e-9 relative: the summation order changes with the particle order).
#[test]
fn tangential_history_survives_rebuilds() {
    let run = |skin: &str| {
        let text = format!(
            "format_version = 1\nduration = 1.0\ngravity = [0, 0, 0]\n[neighbour]\nskin = {skin}\n{}{}\
             [[walls]]\ntype = \"plane\"\npoint = [0, 0, -0.05]\nnormal = [0, 0, 1]\nmaterial = \"m\"\n\
             [[particles]]\nposition = [-0.0100001, 0, 0]\nvelocity = [0.5, 0.1, 0]\nradius = 0.01\nmaterial = \"m\"\n\
             [[particles]]\nposition = [0.0100001, 0, 0]\nvelocity = [-0.5, -0.1, 0]\nradius = 0.01\nmaterial = \"m\"\n\
             [[particles]]\nposition = [0.1, 0.1, -0.0399999]\nvelocity = [0.1, 0, -0.5]\nradius = 0.01\nmaterial = \"m\"\n",
            material("m", 48e9, 0.2, 2800.0, 0.8, 10.0),
            ""
        );
        let sc = scene(&text);
        let mut s = stepper(&sc, 1);
        s.step_n(2000).unwrap();
        let builds = s.neighbour_builds();
        ((0..3).map(|id| (vel(s.as_ref(), id), omega(s.as_ref(), id))).collect::<Vec<_>>(), builds)
    };
    let (a, builds_a) = run("1e-3");
    let (b, builds_b) = run("1e-12");
    assert!(builds_b > 1000 && builds_a < 5, "rebuilds: {builds_a} vs {builds_b}");
    for id in 0..3 {
        let (va, wa) = a[id];
        let (vb, wb) = b[id];
        assert!(wa.length() > 1.0, "particle {id} did not spin up: the contact did not act");
        assert!((va - vb).length() < 1e-9 * va.length(), "particle {id}: v {va} vs {vb}");
        assert!((wa - wb).length() < 1e-9 * wa.length(), "particle {id}: w {wa} vs {wb}");
    }
}

/// The history law with mu = 0 and the law with its tangential part off give the same trajectories (a
/// Coulomb cap of zero leaves no tangential force): what the benchmark's "same trajectories" comparison
/// of their speeds rests on. Bitwise equal positions after 20000 steps of a bed settling in a box.
#[test]
fn friction_zero_and_tangential_off_follow_the_same_trajectories() {
    let text = |tangential: &str| {
        format!(
            "format_version = 1\nseed = 3\nduration = 1.0\n[contact]\ntangential = \"{tangential}\"\n{}\
             [[walls]]\ntype = \"box_mesh\"\nmin = [-0.03, -0.03, 0]\nmax = [0.03, 0.03, 0.2]\nmaterial = \"m\"\n\
             [fill]\ncount = 150\nmaterial = \"m\"\nradius_min = 0.003\nradius_max = 0.004\n\
             region = {{ type = \"box\", min = [-0.03, -0.03, 0], max = [0.03, 0.03, 0.2] }}\narrangement = \"lattice\"\n",
            material("m", 5e7, 0.3, 2500.0, 0.5, 0.0)
        )
    };
    let run = |t: &str| {
        let sc = scene(&text(t));
        let mut s = stepper(&sc, 1);
        s.step_n(20000).unwrap();
        assert!(s.stats().contacts > 50, "the bed has contacts: {}", s.stats().contacts);
        s.world().particles.pos.clone()
    };
    assert_eq!(run("history"), run("off"));
}

/// A sphere spinning about the normal of its only contact (a plane, at rest under its weight) is slowed
/// by EPSD's twisting friction at Lubkin's limit torque 3 pi / 16 mu a m g (Johnson 1985, sec. 7.3; a =
/// sqrt(R d) at the static Hertz overlap): its spin falls linearly and stops at t = w0 I / M, I = 2/5 m
/// R^2; the half-way spin within 1 % of w0 / 2 (the twisting spring's elastic start, a few microseconds,
/// is the difference), and at rest after 1.05 t. Without twisting resistance it spun on for ever (the
/// creep of docs/epsd-bed.toml).
#[test]
fn epsd_stops_a_sphere_twisting_on_its_contact_at_lubkins_rate() {
    let (r, mu, w0) = (0.005f64, 0.5, 20.0);
    let sc = scene(&sphere_on_plane(DVec3::ZERO, DVec3::new(0.0, 0.0, w0), mu, "rolling = \"epsd\"", 0.02));
    let (e, nu, rho) = (1e9f64, 0.3, 2500.0);
    let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let d = (m * G / (4.0 / 3.0 * e / (1.0 - nu * nu) * r.sqrt())).powf(2.0 / 3.0);
    let a = (r * d).sqrt();
    let torque = 3.0 * std::f64::consts::PI / 16.0 * mu * a * m * G;
    let t_stop = w0 * 0.4 * m * r * r / torque;
    let mut s = stepper(&sc, 1);
    s.step_n((0.5 * t_stop / s.dt()).round() as u64).unwrap();
    let half = omega(s.as_ref(), 0).z;
    assert!(rel(half, 0.5 * w0) < 0.01, "spin {half} rad/s half way, expected {}", 0.5 * w0);
    s.step_n((0.55 * t_stop / s.dt()).round() as u64).unwrap();
    let end = omega(s.as_ref(), 0).z;
    assert!(end.abs() < 1e-3 * w0, "still spinning at {end} rad/s after 1.05 t_stop = {} s", 1.05 * t_stop);
}
