//! The world a scene starts from.

use super::Scene;
use crate::error::Result;
use crate::world::{Particles, World};

/// The world at the start of a scene: walls at rest, explicit particles, and the fill placed (not settled).
pub fn build_world(scene: &Scene) -> Result<World> {
    let mut particles = Particles::default();
    for p in &scene.particles {
        particles.push(p);
    }
    let mut walls = scene.walls.clone();
    for w in &mut walls {
        w.state.rest_translation = w.state.translation;
    }
    let mut machine = scene.machine.clone();
    if let crate::machine::Machine::Prescribed { carried, rest, .. } = &mut machine {
        *rest = carried.iter().map(|&i| (walls[i].state.rotation, walls[i].state.translation)).collect();
    }
    machine.place_walls(&mut walls, 0.0);
    if let Some(f) = &scene.fill {
        let density = scene.materials[f.material as usize].density;
        for p in super::fill::place(f, density, &walls, &scene.particles, scene.seed)? {
            particles.push(&p);
        }
    }
    Ok(World { particles, walls, gravity: scene.gravity, time: 0.0, step: 0, machine, bodies: scene.bodies.clone() })
}
