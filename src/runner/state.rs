//! A settled state written at the end of the fill (`settled.json`) and read back by `run --start-from`:
//! the particles, the container's pose and velocities, and the time (the container's build and the drive
//! are taken from the scene, so one fill serves runs at several phase angles or speeds). Contact histories are not
//! kept: a settled bed rebuilds them within a few steps.

use crate::error::{Error, Result};
use crate::machine::Machine;
use crate::world::{ParticleInit, World};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The format version of settled-state files.
pub const STATE_VERSION: u32 = 1;

#[derive(Debug, Serialize, Deserialize)]
pub struct SettledState {
    pub format: String,
    pub version: u32,
    pub time: f64,
    /// In id order (the id is the index).
    pub particles: Vec<ParticleInit>,
    pub machine: Machine,
    /// The free parts where the fill left them.
    #[serde(default)]
    pub bodies: Vec<crate::world::body::FreeBody>,
}

impl SettledState {
    pub fn of(world: &World) -> Self {
        let p = &world.particles;
        let mut order = Vec::new();
        p.by_id(&mut order);
        SettledState {
            format: "vibrobowl settled state".into(),
            version: STATE_VERSION,
            time: world.time,
            particles: order.iter().map(|&k| p.init_of(k as usize)).collect(),
            machine: world.machine.clone(),
            bodies: world.bodies.clone(),
        }
    }

    pub fn write(&self, path: &Path) -> Result<()> {
        crate::io::write_json(path, self)
    }

    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
        let s: SettledState = serde_json::from_str(&text).map_err(|e| {
            Error::invalid("--start-from", path.display(), format!("not a settled-state file: {e}"), "give the settled.json that a run with a fill wrote")
        })?;
        if s.version != STATE_VERSION {
            return Err(Error::invalid(
                "--start-from",
                path.display(),
                format!("state format version {} (this build reads {STATE_VERSION})", s.version),
                "re-run the fill with this build",
            ));
        }
        Ok(s)
    }

    /// Replaces the world's particles, machine and time with this state's.
    pub fn apply(&self, world: &mut World, material_count: usize) -> Result<()> {
        if self.particles.is_empty() {
            return Err(Error::invalid(
                "--start-from",
                "particles",
                "the state holds no particles",
                "start from the settled.json of a run whose fill placed media",
            ));
        }
        let mut particles = crate::world::Particles::default();
        for (k, p) in self.particles.iter().enumerate() {
            if p.material as usize >= material_count
                || !(p.radius > 0.0 && p.density > 0.0)
                || !(p.pos.abs().max_element() <= crate::geometry::MAX_COORDINATE && p.vel.is_finite() && p.omega.is_finite())
            {
                return Err(Error::invalid(
                    "--start-from",
                    format!("particle {k}"),
                    "its material does not exist in this scene, its radius or density is not positive, or its position or velocity is absurd",
                    "use a settled.json written for this scene",
                ));
            }
            particles.push(p);
        }
        // a mesh wall's contact grid was built for the scene's largest sphere: a larger one would miss
        // contacts (its cells are inflated by that radius)
        let r_max = particles.radius.iter().cloned().fold(0.0, f64::max);
        if let Some(m) = world.walls.iter().find_map(|w| if let crate::geometry::WallShape::Mesh(m) = &w.shape { Some(m) } else { None })
            && r_max > m.grid_margin() * (1.0 + 1e-9)
        {
            return Err(Error::invalid(
                "--start-from",
                "particles",
                format!("its largest sphere (radius {r_max} m) is larger than the scene's mesh walls were built for ({} m)", m.grid_margin()),
                "give the scene a [fill] or [[particles]] with the largest radius of the state",
            ));
        }
        world.particles = particles;
        // only the container's motion state comes from the file: its build (mass, supports) and the drive
        // (speed, phase) are the scene's, so that a settled fill can be spun under other conditions
        match (world.machine.container_mut(), self.machine.container()) {
            (Some(c), Some(saved)) => {
                c.position = saved.position;
                c.rotation = saved.rotation;
                c.velocity = saved.velocity;
                c.angular_velocity = saved.angular_velocity;
            }
            (None, None) => {}
            _ => {
                return Err(Error::invalid(
                    "--start-from",
                    "machine",
                    "the state's container mode differs from the scene's",
                    "start from a state written by a run of the same scene",
                ));
            }
        }
        if self.bodies.len() != world.bodies.len() || self.bodies.iter().zip(&world.bodies).any(|(a, b)| a.wall != b.wall) {
            return Err(Error::invalid(
                "--start-from",
                "bodies",
                "the state's free parts differ from the scene's",
                "start from a state written by a run of the same scene",
            ));
        }
        world.bodies = self.bodies.clone();
        world.time = self.time;
        world.machine.place_walls(&mut world.walls, world.time);
        for b in &world.bodies {
            b.place(&mut world.walls[b.wall]);
        }
        Ok(())
    }
}
