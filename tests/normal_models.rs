//! The linear and tabular normal laws against their analytic impacts, and walls (mesh, bowl) carrying a
//! resting sphere with the static Hertz overlap.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

mod common;
use common::*;
use glam::DVec3;

fn head_on(contact: &str, e: f64, dt: f64) -> (f64, f64) {
    // two 10 mm spheres at +-0.5 m/s; returns (rebound ratio, contact duration)
    let r = 0.01;
    let text = format!(
        "format_version = 1\nduration = 1.0\ngravity = [0, 0, 0]\n[time_step]\ndt = {dt:e}\n[contact]\n{contact}\n{}\
         [[particles]]\nposition = [-0.0100001, 0, 0]\nvelocity = [0.5, 0, 0]\nradius = {r}\nmaterial = \"m\"\n\
         [[particles]]\nposition = [0.0100001, 0, 0]\nvelocity = [-0.5, 0, 0]\nradius = {r}\nmaterial = \"m\"\n",
        material("m", 5e7, 0.3, 2500.0, e, 0.0)
    );
    let sc = scene(&text);
    let mut s = stepper(&sc, 1);
    let (mut t0, mut touched) = (0.0, false);
    for _ in 0..10_000_000 {
        s.step_n(1).unwrap();
        let gap = (pos(s.as_ref(), 0) - pos(s.as_ref(), 1)).length() - 2.0 * r;
        if gap < 0.0 && !touched {
            touched = true;
            t0 = s.world().time;
        }
        if touched && gap > 0.0 {
            return (-vel(s.as_ref(), 0).x / 0.5, s.world().time - t0);
        }
    }
    panic!("no impact")
}

/// Linear spring-dashpot: with gamma = -2 beta sqrt(k m*) the rebound is e exactly and the contact lasts
/// half a damped period, pi / sqrt(k/m* - (gamma/2m*)^2). Tolerances: 1e-3 on e (the issue's, for the
/// attractive mode) and 0.2 % on the duration (one step of t_c/1000, plus the start gap).
#[test]
fn linear_spring_rebounds_with_e_and_lasts_half_a_damped_period() {
    let k = 2e4;
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * 1e-6;
    let m_eff = m / 2.0;
    for e in [0.3, 0.7, 1.0] {
        let beta = vibrobowl::contact::material::beta_from_restitution(e);
        let gamma = -2.0 * beta * (k * m_eff).sqrt();
        let w_d = (k / m_eff - (gamma / (2.0 * m_eff)).powi(2)).sqrt();
        let t_c = std::f64::consts::PI / w_d;
        let (got_e, got_t) = head_on(&format!("normal = \"linear\"\nlinear_stiffness = {k}"), e, t_c / 1000.0);
        assert!((got_e - e).abs() < 1e-3, "e = {e}: rebound {got_e}");
        assert!(rel(got_t, t_c) < 2e-3, "e = {e}: duration {got_t} vs {t_c}");
    }
}

/// A table sampled from the Hertz curve at 400 points reproduces the Hertz impact: piecewise-linear
/// interpolation of F ~ d^1.5 errs by < 0.1 % at that density; the tabular law's damping uses the segment
/// slope as S_n, which for a fine table is Hertz's S_n, so e comes out as for Hertz (1e-3).
#[test]
fn a_table_sampled_from_hertz_behaves_like_hertz() {
    let (e_mod, nu) = (5e7, 0.3);
    let e_star = e_mod / (2.0 * (1.0 - nu * nu));
    let r_eff: f64 = 0.005;
    let d_max = 4e-4;
    let pts: Vec<String> = (1..=400)
        .map(|k| {
            let d = d_max * k as f64 / 400.0;
            format!("[{d:e}, {:e}]", 4.0 / 3.0 * e_star * r_eff.sqrt() * d.powf(1.5))
        })
        .collect();
    let table = format!("normal = \"tabular\"\ntable = [{}]", pts.join(", "));
    let (e_h, t_h) = head_on("normal = \"hertz\"", 0.6, 1e-7);
    let (e_t, t_t) = head_on(&table, 0.6, 1e-7);
    assert!((e_h - 0.6).abs() < 1e-3, "hertz {e_h}");
    assert!((e_t - e_h).abs() < 1e-3, "tabular {e_t} vs hertz {e_h}");
    assert!(rel(t_t, t_h) < 2e-3, "duration tabular {t_t} vs hertz {t_h}");
}

/// A sphere resting under gravity on a wall settles at the static Hertz overlap (m g = 4/3 E* sqrt(R) d^1.5,
/// rigid wall). Over a mesh's shared edge or vertex this also shows the contact is counted once: counted
/// twice, the overlap would be 2^(-2/3) = 0.63 of it. Tolerance 1e-3 (the bounce has died out, e = 0.1).
/// Starts touching at `at` (centre one radius above the floor) and returns how far the centre sank.
fn rest_overlap(wall: &str, at: DVec3) -> f64 {
    let r: f64 = 0.005;
    let text = format!(
        "format_version = 1\nduration = 1.0\n{}{}\n[[walls]]\n{wall}\nmaterial = \"rigid\"\n\
         [[particles]]\nposition = [{}, {}, {}]\nradius = {r}\nmaterial = \"m\"\n",
        material("m", 1e8, 0.3, 2500.0, 0.1, 0.3),
        material("rigid", 1e30, 0.3, 1.0, 0.1, 0.3),
        at.x,
        at.y,
        at.z
    );
    let sc = scene(&text);
    let mut s = stepper(&sc, 1);
    s.step_n((0.3 / s.dt()) as u64).unwrap();
    at.z - pos(s.as_ref(), 0).z
}

fn static_hertz_overlap() -> f64 {
    let (r, e_star) = (0.005f64, 1e8 / (1.0 - 0.09));
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    (m * 9.81 / (4.0 / 3.0 * e_star * r.sqrt())).powf(2.0 / 3.0)
}

#[test]
fn resting_on_a_plane_a_mesh_edge_a_mesh_vertex_and_the_bowl_floor() {
    let d = static_hertz_overlap();
    let r = 0.005;
    // plane
    let got = rest_overlap("type = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]", DVec3::new(0.0, 0.0, r));
    assert!(rel(got, d) < 1e-3, "plane: {got} vs {d}");
    // box mesh floor (two triangles a face): over the diagonal edge, and over the centre vertex of a
    // floor split into 5 x 5 cm squares
    for (wall, xy) in [
        ("type = \"box_mesh\"\nmin = [-0.1, -0.1, 0]\nmax = [0.1, 0.1, 0.1]", DVec3::new(0.03, 0.03, 0.0)),
        ("type = \"box_mesh\"\nmin = [-0.1, -0.1, 0]\nmax = [0.1, 0.1, 0.1]\ncell = 0.05", DVec3::new(0.0, 0.0, 0.0)),
    ] {
        let z = rest_overlap(wall, xy + DVec3::new(0.0, 0.0, r));
        assert!(rel(z, d) < 1e-3, "{wall}: overlap {z}, static overlap {d}");
    }
    // analytic bowl: resting at the bottom of the trough (R* = R: the wall is treated as flat)
    let z = rest_overlap("type = \"bowl\"\ninner_radius = 0.1\nouter_radius = 0.2\nfloor_z = 0.0", DVec3::new(0.15, 0.0, r));
    assert!(rel(z, d) < 1e-3, "bowl: {z} vs {d}");
}
