//! Helpers shared by the physics tests.
#![allow(dead_code)]

use glam::DVec3;
use std::path::Path;
use vibrobowl::runner::{build_stepper, build_world};
use vibrobowl::scene::Scene;
use vibrobowl::step::Stepper;

pub fn scene(text: &str) -> Scene {
    Scene::from_toml(text, "test scene", Path::new("."), &[]).unwrap_or_else(|e| panic!("{e}"))
}

pub fn stepper(scene: &Scene, threads: usize) -> Box<dyn Stepper> {
    build_stepper(scene, build_world(scene).unwrap(), threads)
}

/// Index of the particle with this id (particles are re-sorted by cell).
pub fn at(s: &dyn Stepper, id: u32) -> usize {
    s.world().particles.id.iter().position(|&i| i == id).unwrap()
}

pub fn pos(s: &dyn Stepper, id: u32) -> DVec3 {
    s.world().particles.pos[at(s, id)]
}
pub fn vel(s: &dyn Stepper, id: u32) -> DVec3 {
    s.world().particles.vel[at(s, id)]
}
pub fn omega(s: &dyn Stepper, id: u32) -> DVec3 {
    s.world().particles.omega[at(s, id)]
}
pub fn force(s: &dyn Stepper, id: u32) -> DVec3 {
    s.world().particles.force[at(s, id)]
}

/// Relative error.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// A material table line.
pub fn material(name: &str, e: f64, nu: f64, rho: f64, rest: f64, mu: f64) -> String {
    format!(
        "[[materials]]\nname = \"{name}\"\nyoung_modulus = {e:e}\npoisson_ratio = {nu}\ndensity = {rho}\nrestitution = {rest}\nfriction = {mu}\n"
    )
}

/// sum_k (1 - x^(5/2))^(-1/2) dx from 0 to 1: the Hertz impact duration is t_c = 2 I delta_max / v
/// (Johnson 1985, sec. 11.4). Computed here by substitution x = 1 - u^2 to remove the end singularity.
pub fn hertz_duration_integral() -> f64 {
    let n = 200_000;
    let mut s = 0.0;
    for k in 0..n {
        let u = (k as f64 + 0.5) / n as f64;
        let x: f64 = 1.0 - u * u;
        // dx = -2u du ; integrand 1/sqrt(1 - x^2.5)
        s += 2.0 * u / (1.0 - x.powf(2.5)).sqrt() / n as f64;
    }
    s
}
