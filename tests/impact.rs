//! Single impacts against Hertz theory and the published values of Chung & Ooi (2011), Granular Matter
//! 13:643 (tests 1, 2, 3 and 7), as collected in docs/physics.md.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

mod common;
use common::*;
use vibrobowl::diagnostics::{hertz_max_force, hertz_max_overlap};
use vibrobowl::study::impact::{Impact, pair_overlap, sphere_on_rigid_plane, two_spheres};

fn measure(text: &str, overlap_of: impl Fn(&dyn vibrobowl::step::Stepper) -> f64) -> Impact {
    vibrobowl::study::impact::measure(text, overlap_of).unwrap_or_else(|e| panic!("{e}"))
}

/// Tolerances. The published values are given to 3-4 digits: Hertz theory must meet each to half a unit
/// of its last digit (measured: 2.9e-4, 9.8e-4 and 4.1e-4 of 4.7e-4, 1.2e-3 and 1.8e-3 here). The
/// simulation meets Hertz to 1e-5: velocity Verlet's error at dt = t_c/1000 is of order (dt/t_c)^2 = 1e-6
/// (measured: 5.1e-7 duration, 1.2e-6 force, 8.0e-7 overlap), so a bound ten times that fails on any
/// error of the law or the integrator that is not round-off.
const HERTZ: f64 = 1e-5;

/// The simulation's relative errors against Hertz, printed (`cargo test --release --test impact --
/// --nocapture` shows the figures the tolerance above is read against).
fn report(name: &str, got: &Impact, t_c: f64, f_max: f64, d_max: f64) {
    eprintln!(
        "{name}: duration {:.2e}, peak force {:.2e}, peak overlap {:.2e} relative to Hertz",
        rel(got.duration, t_c),
        rel(got.peak_force, f_max),
        rel(got.peak_overlap, d_max)
    );
}

/// Whether `x` rounds to the published `value` given to `unit` in its last digit.
fn published(x: f64, value: f64, unit: f64) -> bool {
    (x - value).abs() <= 0.5 * unit
}

/// Chung & Ooi test 1: Hertz theory against the published values, the simulation against Hertz (and an
/// elastic rebound at the approach speed).
#[test]
fn chung_ooi_1_two_glass_spheres() {
    let (r, v, e, nu, rho): (f64, f64, f64, f64, f64) = (0.01, 10.0, 48e9, 0.2, 2800.0);
    let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let (m_eff, r_eff, e_star) = (m / 2.0, r / 2.0, e / (2.0 * (1.0 - nu * nu)));
    let v_rel = 2.0 * v;
    let d_max = hertz_max_overlap(m_eff, r_eff, e_star, v_rel);
    let f_max = hertz_max_force(m_eff, r_eff, e_star, v_rel);
    let t_c = 2.0 * hertz_duration_integral() * d_max / v_rel;
    // published (Chung & Ooi 2011, test 1)
    assert!(published(f_max, 10.70e3, 0.01e3), "{f_max}");
    assert!(published(t_c, 40.3e-6, 0.1e-6), "{t_c}");
    assert!(published(d_max, 274e-6, 1e-6), "{d_max}");
    let text = two_spheres(r, v, &material("m", e, nu, rho, 1.0, 0.0), t_c / 1000.0, "");
    let got = measure(&text, pair_overlap(r));
    report("test 1", &got, t_c, f_max, d_max);
    assert!(rel(got.duration, t_c) < HERTZ, "duration {} vs {t_c}", got.duration);
    assert!(rel(got.peak_force, f_max) < HERTZ, "force {} vs {f_max}", got.peak_force);
    assert!(rel(got.peak_overlap, d_max) < HERTZ, "overlap {} vs {d_max}", got.peak_overlap);
    assert!(rel(got.rebound_speed, v) < 1e-4, "elastic rebound {}", got.rebound_speed);
}

/// Chung & Ooi test 2, a sphere on a rigid plane, the same two ways.
#[test]
fn chung_ooi_2_aluminium_sphere_on_rigid_plane() {
    let (r, v, e, nu, rho): (f64, f64, f64, f64, f64) = (0.1, 0.2, 70e9, 0.3, 2699.0);
    let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let e_star = e / (1.0 - nu * nu);
    let d_max = hertz_max_overlap(m, r, e_star, v);
    let f_max = hertz_max_force(m, r, e_star, v);
    let t_c = 2.0 * hertz_duration_integral() * d_max / v;
    assert!(published(f_max, 11.37e3, 0.01e3), "{f_max}");
    assert!(published(t_c, 732e-6, 1e-6), "{t_c}");
    assert!(published(d_max, 49.7e-6, 0.1e-6), "{d_max}");
    let text = sphere_on_rigid_plane(r, v, &material("m", e, nu, rho, 1.0, 0.0), t_c / 1000.0, "", 1.0);
    let got = measure(&text, move |s| r - pos(s, 0).z);
    report("test 2", &got, t_c, f_max, d_max);
    assert!(rel(got.duration, t_c) < HERTZ, "duration {} vs {t_c}", got.duration);
    assert!(rel(got.peak_force, f_max) < HERTZ, "force {} vs {f_max}", got.peak_force);
    assert!(rel(got.peak_overlap, d_max) < HERTZ, "overlap {} vs {d_max}", got.peak_overlap);
}

fn rebound_ratio(e: f64, attractive: bool) -> f64 {
    let (r, v): (f64, f64) = (0.0025, 3.9);
    let m = 4000.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let e_star = 380e9 / (1.0 - 0.23f64.powi(2));
    let t_c = 2.0 * hertz_duration_integral() * hertz_max_overlap(m, r, e_star, v) / v;
    let text = sphere_on_rigid_plane(r, v, &material("m", 380e9, 0.23, 4000.0, e, 0.0), t_c / 2000.0, &format!("[contact]\nattractive = {attractive}\n"), e);
    let got = measure(&text, move |s| r - pos(s, 0).z);
    got.rebound_speed / v
}

/// Chung & Ooi test 3. With the attractive end of contact allowed, the damping of docs/physics.md reproduces e
/// exactly (the damped Hertz oscillator is self-similar in v); the tolerance 1e-3 is the and
/// covers the time discretisation at t_c/2000.
#[test]
fn chung_ooi_3_rebound_equals_restitution_when_attraction_allowed() {
    for e in [0.2, 0.4, 0.6, 0.8, 1.0] {
        let got = rebound_ratio(e, true);
        assert!((got - e).abs() < 1e-3, "e = {e}: rebound ratio {got}");
    }
}

/// The clamped mode (normal force >= 0) rebounds livelier, because the contact ends before the overlap
/// returns to zero (the sphere leaves the damping behind). Reference values from an independent
/// integration of the dimensionless ODE (velocity Verlet, 1e5 steps per contact, written with this test):
/// e = 0.2 -> 0.3249, 0.4 -> 0.4720, 0.6 -> 0.6323, 0.8 -> 0.8081, 1.0 -> 1.0. Tolerance 2e-3: the same
/// discretisation allowance as above, doubled for the kink where the force is clamped.
#[test]
fn chung_ooi_3_clamped_mode_rebounds_livelier() {
    for (e, expect) in [(0.2, 0.3249), (0.4, 0.4720), (0.6, 0.6323), (0.8, 0.8081), (1.0, 1.0)] {
        let got = rebound_ratio(e, false);
        assert!((got - expect).abs() < 2e-3, "e = {e}: clamped rebound {got}, expected {expect}");
        assert!(got > e - 1e-4, "never less lively than e");
    }
}

/// Chung & Ooi test 7: two identical spheres meet head on with equal and opposite spins about an axis
/// normal to the line of centres; their contact points move together, nothing slips, and the spins come
/// out unchanged (to round-off) while the normal velocities reverse.
#[test]
fn chung_ooi_7_equal_and_opposite_spins_do_not_slip() {
    let (r, v, w) = (0.01, 0.2, 50.0);
    let mat = material("m", 48e9, 0.2, 2800.0, 1.0, 0.35);
    let text = format!(
        "format_version = 1\nduration = 2e-4\ngravity = [0, 0, 0]\n{mat}\n\
         [[particles]]\nposition = [{x0}, 0, 0]\nvelocity = [{v}, 0, 0]\nangular_velocity = [0, {w}, 0]\nradius = {r}\nmaterial = \"m\"\n\
         [[particles]]\nposition = [{x1}, 0, 0]\nvelocity = [-{v}, 0, 0]\nangular_velocity = [0, -{w}, 0]\nradius = {r}\nmaterial = \"m\"\n",
        x0 = -r - 1e-6,
        x1 = r + 1e-6
    );
    let sc = scene(&text);
    let mut s = stepper(&sc, 1);
    let mut touched = false;
    for _ in 0..100_000 {
        s.step_n(1).unwrap();
        let gap = (pos(s.as_ref(), 0) - pos(s.as_ref(), 1)).length() - 2.0 * r;
        touched |= gap < 0.0;
        if touched && gap > 1e-6 {
            break;
        }
    }
    assert!(touched);
    assert!((omega(s.as_ref(), 0) - glam::DVec3::new(0.0, w, 0.0)).length() < 1e-9 * w);
    assert!((omega(s.as_ref(), 1) - glam::DVec3::new(0.0, -w, 0.0)).length() < 1e-9 * w);
    let v0 = vel(s.as_ref(), 0);
    assert!((v0.x + v).abs() < 1e-4 * v, "normal velocity reversed: {v0}");
    assert!(v0.y.abs() + v0.z.abs() < 1e-9 * v, "no tangential velocity: {v0}");
}

/// Symplectic Euler, the first-order integrator, also reproduces Chung & Ooi test 1 at t_c/1000 (its
/// O(dt) error is ~1e-3 there; the 1 %).
#[test]
fn chung_ooi_1_with_symplectic_euler() {
    let (r, v): (f64, f64) = (0.01, 10.0);
    let m = 2800.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let (m_eff, r_eff, e_star) = (m / 2.0, r / 2.0, 48e9 / (2.0 * (1.0 - 0.04)));
    let d_max = hertz_max_overlap(m_eff, r_eff, e_star, 2.0 * v);
    let t_c = 2.0 * hertz_duration_integral() * d_max / (2.0 * v);
    let text = two_spheres(r, v, &material("m", 48e9, 0.2, 2800.0, 1.0, 0.0), t_c / 1000.0, "");
    let text = text.replace("[time_step]\n", "[time_step]\nintegrator = \"symplectic_euler\"\n");
    let got = measure(&text, pair_overlap(r));
    assert!(rel(got.duration, t_c) < 0.01, "duration {} vs {t_c}", got.duration);
    assert!(rel(got.peak_force, hertz_max_force(m_eff, r_eff, e_star, 2.0 * v)) < 0.01);
    assert!(rel(got.peak_overlap, d_max) < 0.01);
}
