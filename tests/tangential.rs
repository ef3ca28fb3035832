//! The two tangential laws in oblique impacts of a sphere on a rigid plane, against the rigid-body law of
//! Coulomb friction: in gross sliding the tangential impulse is mu times the normal impulse, so the
//! contact point's tangential velocity changes by mu (1 + m R^2 / I) = 7/2 mu times the normal velocity's
//! change (a solid sphere). `tangential = "coulomb"` caps the whole force (spring and damping) at
//! mu max(F_n, 0) and meets it; `"history"` (LIGGGHTS') caps the spring alone and lets its damping, and
//! friction under the attractive end of a damped contact, add more.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

mod common;
use common::*;
use glam::DVec3;

/// What one impact did to the sphere: changes of velocity [m/s] and spin [rad/s], and the repulsive
/// part of the normal impulse over the mass, the sum of max(F_n, 0) dt / m [m/s] (the damped normal force
/// pulls at the end of a contact: the net impulse is m dv.z).
struct Impact {
    dv: DVec3,
    dw: DVec3,
    repulsive: f64,
}

/// A sphere of radius `r` just above a rigid plane z = 0, moving at `v` with spin `w`, no gravity; the
/// impact run at dt = t_c / 400 until the sphere has left the plane.
#[allow(clippy::too_many_arguments)]
fn impact(law: &str, r: f64, (e_mod, nu, rho): (f64, f64, f64), restitution: f64, mu: f64, v: DVec3, w: DVec3) -> Impact {
    let m_star = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let e_star = e_mod / (1.0 - nu * nu);
    // Hertz contact time at the normal speed (docs/physics.md), R* = R, m* = m for a rigid plane
    let t_c = 2.87 * (m_star * m_star / (r * e_star * e_star * v.z.abs())).powf(0.2);
    let text = format!(
        "format_version = 1\nduration = 1.0\ngravity = [0, 0, 0]\n[time_step]\ndt = {dt:e}\nimpact_speed = {v_n:e}\n[contact]\ntangential = \"{law}\"\n\
         {}{}\
         [[walls]]\ntype = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\nmaterial = \"floor\"\n\
         [[particles]]\nposition = [0, 0, {z:e}]\nvelocity = [{}, {}, {}]\nangular_velocity = [{}, {}, {}]\nradius = {r}\nmaterial = \"m\"\n",
        material("m", e_mod, nu, rho, restitution, mu),
        material("floor", 1e30, 0.3, 1.0, restitution, mu),
        v.x,
        v.y,
        v.z,
        w.x,
        w.y,
        w.z,
        dt = t_c / 400.0,
        z = r * (1.0 + 1e-6),
        v_n = v.z.abs(),
    );
    let mut s = stepper(&scene(&text), 1);
    let (v0, w0) = (vel(s.as_ref(), 0), omega(s.as_ref(), 0));
    let (mut touched, mut repulsive) = (false, 0.0);
    for _ in 0..100_000 {
        s.step_n(1).unwrap();
        repulsive += force(s.as_ref(), 0).z.max(0.0) * s.dt() / m_star;
        let gap = pos(s.as_ref(), 0).z - r;
        touched |= gap < 0.0;
        if touched && gap > 0.0 {
            return Impact { dv: vel(s.as_ref(), 0) - v0, dw: omega(s.as_ref(), 0) - w0, repulsive };
        }
    }
    panic!("the sphere never left the plane");
}

/// The contact point's tangential velocity change over 7/2 mu times the repulsive normal impulse (over
/// the mass): 1 in gross sliding by the rigid-body law of Coulomb friction.
fn sliding_ratio(i: &Impact, r: f64, mu: f64) -> f64 {
    // contact point at -R z: v_c = v + w x (-R z), so v_c.x = v.x - R w.y
    let dvc = i.dv.x - r * i.dw.y;
    dvc.abs() / (3.5 * mu * i.repulsive)
}

/// After Chung & Ooi's test 6 (an aluminium-alloy sphere R 0.1 m spinning as it meets a plane at v_n 0.2
/// m/s, mu 0.4, e 0.5): with the spin's surface speed 1 to 5 m/s the contact slides throughout (it would
/// need a change of 7/2 mu (1 + e) v_n = 0.42 m/s to stop), and the capped law meets the rigid-body law
/// within 2 % (the bound; the sum of the normal force over steps errs by ~1/400). The normal
/// impulse counted is the repulsive one: the attractive end of the damped contact (3 % of the net
/// impulse here) carries no friction under the capped law. LIGGGHTS' law changes the contact point's
/// velocity by more (1.11-1.13 of the rigid-body change): its tangential damping acts on top of the
/// cap, and its friction acts under the pull too.
#[test]
fn in_gross_sliding_the_capped_law_meets_the_rigid_body_law() {
    let (r, mu, e) = (0.1, 0.4, 0.5);
    let material = (70e9, 0.33, 2700.0);
    for surface_speed in [1.0, 2.0, 5.0] {
        let w = DVec3::new(0.0, surface_speed / r, 0.0);
        let v = DVec3::new(0.0, 0.0, -0.2);
        let capped = sliding_ratio(&impact("coulomb", r, material, e, mu, v, w), r, mu);
        let liggghts = sliding_ratio(&impact("history", r, material, e, mu, v, w), r, mu);
        eprintln!("R w = {surface_speed} m/s: capped {capped:.4}, history {liggghts:.4} (rigid body 1)");
        assert!((capped - 1.0).abs() < 0.02, "R w = {surface_speed}: capped law {capped} of the rigid-body change");
        assert!(liggghts > capped + 0.02, "R w = {surface_speed}: the history law ({liggghts}) should exceed the capped one ({capped})");
    }
}

/// After Chung & Ooi's test 4 (an alumina sphere R 2.5 mm at 3.9 m/s meeting a plane at incident angles
/// from the normal of 5 to 85 deg, mu 0.092), taken elastic here (e = 1, so that neither law damps and
/// both must agree). Where tan(theta) > 7/2 mu (1 + e) = 0.644 (theta > 33 deg) the rigid-body law slides
/// throughout: rebound spin 5/2 mu (1 + e) v_n / R and tangential speed v_t - mu (1 + e) v_n, met within
/// 3 % from 40 deg on (nearer the threshold the contact's tangential compliance sticks it for part of the
/// impact, as Maw, Barber & Fawcett 1976 show). At every angle Coulomb's bound holds: the tangential
/// impulse is at most mu times the normal one.
#[test]
fn chung_ooi_4_oblique_impacts_follow_coulomb_at_every_angle() {
    let (r, mu, e, speed) = (0.0025, 0.092, 1.0, 3.9);
    let material = (380e9, 0.23, 4000.0);
    for law in ["coulomb", "history"] {
        for deg in (5..=85).step_by(5) {
            let theta = (deg as f64).to_radians();
            let (v_t, v_n) = (speed * theta.sin(), speed * theta.cos());
            let i = impact(law, r, material, e, mu, DVec3::new(v_t, 0.0, -v_n), DVec3::ZERO);
            let (j_n, j_t) = (i.dv.z, i.dv.x.abs());
            assert!(j_t <= mu * j_n * (1.0 + 1e-9), "{law} at {deg} deg: tangential impulse {j_t} over mu times {j_n}");
            assert!((j_n / ((1.0 + e) * v_n) - 1.0).abs() < 0.01, "{law} at {deg} deg: normal rebound {j_n}");
            if deg >= 40 {
                let spin = 2.5 * mu * (1.0 + e) * v_n / r;
                let tangential = v_t - mu * (1.0 + e) * v_n;
                assert!(rel(i.dw.y, spin) < 0.03, "{law} at {deg} deg: rebound spin {} rad/s, rigid body {spin}", i.dw.y);
                assert!(rel(v_t + i.dv.x, tangential) < 0.03, "{law} at {deg} deg: rebound tangential speed {}, rigid body {tangential}", v_t + i.dv.x);
            }
        }
    }
}
