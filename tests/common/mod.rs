//! Helpers shared by the physics tests.
#![allow(dead_code)]
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use glam::DVec3;
use std::path::Path;
use vibrobowl::runner::{build_stepper, build_world};
use vibrobowl::scene::Scene;
use vibrobowl::step::Stepper;

/// The paper machine with no media (presets/paper-table1.toml with its [fill] table cut out), `extra`
/// given as --set values.
pub fn empty_machine(extra: &[&str]) -> Scene {
    let text = std::fs::read_to_string(format!("{}/presets/paper-table1.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let (head, tail) = text.split_once("[fill]").unwrap();
    let tail = &tail[tail.find("[output]").unwrap()..];
    let over: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    Scene::from_toml(&format!("{head}{tail}"), "empty machine", Path::new("."), &over).unwrap()
}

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

#[allow(unused_imports)]
pub use vibrobowl::study::impact::{hertz_duration_integral, material};
