//! Single impacts of Chung & Ooi (2011), Granular Matter 13:643 (tests 1, 2 and 3, as collected in
//! docs/physics.md): the scenes, their analytic Hertz values, and the measurement of a simulated impact
//! (duration with crossing times interpolated in the step, peak force, peak overlap, rebound speed).
//! Shared by tests/impact.rs and the convergence study.

use crate::diagnostics::{hertz_max_force, hertz_max_overlap};
use crate::error::{Error, Result};
use crate::runner::build_world;
use crate::scene::Scene;
use crate::step::Stepper;
use std::path::Path;

/// `integral_0^1 (1 - x^(5/2))^(-1/2) dx`: the Hertz impact duration is `t_c = 2 I delta_max / v`
/// (Johnson 1985, sec. 11.4). Midpoint rule after x = 1 - u^2, which removes the end singularity.
pub fn hertz_duration_integral() -> f64 {
    let n = 200_000;
    let mut s = 0.0;
    for k in 0..n {
        let u = (k as f64 + 0.5) / n as f64;
        let x: f64 = 1.0 - u * u;
        s += 2.0 * u / (1.0 - x.powf(2.5)).sqrt() / n as f64;
    }
    s
}

/// What a simulated impact gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impact {
    pub duration: f64,
    pub peak_force: f64,
    pub peak_overlap: f64,
    pub rebound_speed: f64,
}

/// A material table (TOML).
pub fn material(name: &str, e: f64, nu: f64, rho: f64, rest: f64, mu: f64) -> String {
    format!("[[materials]]\nname = \"{name}\"\nyoung_modulus = {e:e}\npoisson_ratio = {nu}\ndensity = {rho}\nrestitution = {rest}\nfriction = {mu}\n")
}

/// Two equal spheres of material `m` meeting head on at +-v along x, just apart.
pub fn two_spheres(r: f64, v: f64, mat: &str, dt: f64, extra: &str) -> String {
    format!(
        "format_version = 1\nduration = 1.0\ngravity = [0, 0, 0]\n[time_step]\ndt = {dt:e}\n{extra}\n{mat}\n\
         [[particles]]\nposition = [{x0}, 0, 0]\nvelocity = [{v}, 0, 0]\nradius = {r}\nmaterial = \"m\"\n\
         [[particles]]\nposition = [{x1}, 0, 0]\nvelocity = [{mv}, 0, 0]\nradius = {r}\nmaterial = \"m\"\n",
        x0 = -r - 1e-6,
        x1 = r + 1e-6,
        mv = -v
    )
}

/// A sphere of material `m` falling at v onto a rigid plane z = 0 (pair restitution e).
pub fn sphere_on_rigid_plane(r: f64, v: f64, mat: &str, dt: f64, extra: &str, e: f64) -> String {
    // the plane's material is effectively rigid: (1 - nu^2)/E -> 0
    format!(
        "format_version = 1\nduration = 1.0\ngravity = [0, 0, 0]\n[time_step]\ndt = {dt:e}\n{extra}\n{mat}\n{rigid}\n\
         [[walls]]\ntype = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\nmaterial = \"rigid\"\n\
         [[particles]]\nposition = [0, 0, {z}]\nvelocity = [0, 0, {mv}]\nradius = {r}\nmaterial = \"m\"\n\
         [[material_pairs]]\na = \"m\"\nb = \"rigid\"\nrestitution = {e}\n",
        rigid = material("rigid", 1e30, 0.3, 1.0, 1.0, 0.0),
        z = r + 1e-7,
        mv = -v
    )
}

/// Index of the particle with this id (particles are re-sorted by cell).
fn at(s: &dyn Stepper, id: u32) -> usize {
    s.world().particles.id.iter().position(|&i| i == id).expect("particle id")
}

/// Steps the scene until the contact of particle 0 has ended, measuring duration, peak force of particle
/// 0, peak overlap (given by `overlap_of`) and the rebound speed of particle 0.
pub fn measure(text: &str, overlap_of: impl Fn(&dyn Stepper) -> f64) -> Result<Impact> {
    measure_on(text, crate::runner::Backend::Cpu, overlap_of)
}

/// [`measure`] on the given backend; an error if that backend cannot run the scene (no fallback: a
/// measurement must say which engine made it).
pub fn measure_on(text: &str, backend: crate::runner::Backend, overlap_of: impl Fn(&dyn Stepper) -> f64) -> Result<Impact> {
    let sc = Scene::from_toml(text, "impact", Path::new("."), &[])?;
    let (mut s, fallback) = crate::runner::build_stepper_on(&sc, build_world(&sc)?, 1, backend);
    if let Some(why) = fallback {
        return Err(Error::invalid("backend", format!("{backend:?}"), why, "run the measurement on the CPU backend"));
    }
    let dt = s.dt();
    let (mut start, mut end) = (None, None);
    let (mut peak_f, mut peak_d) = (0.0f64, 0.0f64);
    let mut prev = overlap_of(s.as_ref());
    for _ in 0..10_000_000 {
        s.step_n(1)?;
        let d = overlap_of(s.as_ref());
        let t = s.world().time;
        if prev <= 0.0 && d > 0.0 && start.is_none() {
            start = Some(t - dt * d / (d - prev));
        }
        if start.is_some() {
            peak_d = peak_d.max(d);
            peak_f = peak_f.max(s.world().particles.force[at(s.as_ref(), 0)].length());
            if prev > 0.0 && d <= 0.0 {
                end = Some(t - dt * (-d) / (prev - d));
                break;
            }
        }
        prev = d;
    }
    let (Some(start), Some(end)) = (start, end) else {
        return Err(Error::invalid("impact", "(measurement)", "the contact did not start and end within 1e7 steps", "use a smaller dt or a faster approach"));
    };
    Ok(Impact { duration: end - start, peak_force: peak_f, peak_overlap: peak_d, rebound_speed: s.world().particles.vel[at(s.as_ref(), 0)].length() })
}

/// Overlap of particles 0 and 1 of radius r.
pub fn pair_overlap(r: f64) -> impl Fn(&dyn Stepper) -> f64 {
    move |s| {
        let p = &s.world().particles;
        2.0 * r - (p.pos[at(s, 0)] - p.pos[at(s, 1)]).length()
    }
}

/// Overlap of particle 0 of radius r with the plane z = 0.
pub fn plane_overlap(r: f64) -> impl Fn(&dyn Stepper) -> f64 {
    move |s| r - s.world().particles.pos[at(s, 0)].z
}

/// One of the published impacts with its analytic values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpactCase {
    pub name: &'static str,
    pub radius: f64,
    /// Speed of each body towards the contact [m/s].
    pub speed: f64,
    pub young_modulus: f64,
    pub poisson_ratio: f64,
    pub density: f64,
    pub restitution: f64,
    /// Two spheres (true) or a sphere on a rigid plane.
    pub pair: bool,
    /// Hertz values: duration [s], peak force [N], peak overlap [m].
    pub contact_time: f64,
    pub peak_force: f64,
    pub peak_overlap: f64,
}

impl ImpactCase {
    #[allow(clippy::too_many_arguments)] // the case's eight physical inputs, named at each call
    fn new(name: &'static str, pair: bool, r: f64, v: f64, e: f64, nu: f64, rho: f64, rest: f64) -> Self {
        let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        let (m_eff, r_eff, e_star, v_rel) = if pair { (m / 2.0, r / 2.0, e / (2.0 * (1.0 - nu * nu)), 2.0 * v) } else { (m, r, e / (1.0 - nu * nu), v) };
        let d_max = hertz_max_overlap(m_eff, r_eff, e_star, v_rel);
        ImpactCase {
            name,
            radius: r,
            speed: v,
            young_modulus: e,
            poisson_ratio: nu,
            density: rho,
            restitution: rest,
            pair,
            contact_time: 2.0 * hertz_duration_integral() * d_max / v_rel,
            peak_force: hertz_max_force(m_eff, r_eff, e_star, v_rel),
            peak_overlap: d_max,
        }
    }

    /// Test 1: two glass spheres, 10 m/s each, elastic (published 10.70 kN, 40.3 us, 274 um).
    pub fn chung_ooi_1() -> Self {
        Self::new("Chung & Ooi 1 (glass spheres)", true, 0.01, 10.0, 48e9, 0.2, 2800.0, 1.0)
    }
    /// Test 2: an aluminium sphere on a rigid plane at 0.2 m/s, elastic (11.37 kN, 732 us, 49.7 um).
    pub fn chung_ooi_2() -> Self {
        Self::new("Chung & Ooi 2 (aluminium on plane)", false, 0.1, 0.2, 70e9, 0.3, 2699.0, 1.0)
    }
    /// Test 3: an alumina sphere on a rigid plane at 3.9 m/s with restitution e.
    pub fn chung_ooi_3(e: f64) -> Self {
        Self::new("Chung & Ooi 3 (alumina on plane)", false, 0.0025, 3.9, 380e9, 0.23, 4000.0, e)
    }

    /// The scene at time step dt; `extra` is more TOML (e.g. a [contact] table).
    pub fn scene_text(&self, dt: f64, extra: &str) -> String {
        let mat = material("m", self.young_modulus, self.poisson_ratio, self.density, self.restitution, 0.0);
        if self.pair {
            two_spheres(self.radius, self.speed, &mat, dt, extra)
        } else {
            sphere_on_rigid_plane(self.radius, self.speed, &mat, dt, extra, self.restitution)
        }
    }

    /// Runs the impact at dt.
    pub fn run(&self, dt: f64, extra: &str) -> Result<Impact> {
        self.run_on(dt, extra, crate::runner::Backend::Cpu)
    }

    /// Runs the impact at dt on a backend.
    pub fn run_on(&self, dt: f64, extra: &str, backend: crate::runner::Backend) -> Result<Impact> {
        let text = self.scene_text(dt, extra);
        if self.pair { measure_on(&text, backend, pair_overlap(self.radius)) } else { measure_on(&text, backend, plane_overlap(self.radius)) }
    }
}
