//! All the state a run has: particles (structure of arrays), walls with their poses, time and step.
//!
//! Particles are kept in cell order (the engine re-sorts them at each neighbour rebuild); `id` is the
//! stable identity a user sees in outputs.

pub mod body;

use crate::geometry::Wall;
use glam::DVec3;

/// Spheres as a structure of arrays (f64).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Particles {
    pub id: Vec<u32>,
    pub pos: Vec<DVec3>,
    pub vel: Vec<DVec3>,
    pub omega: Vec<DVec3>,
    pub force: Vec<DVec3>,
    pub torque: Vec<DVec3>,
    pub radius: Vec<f64>,
    /// 1 / m (the mass itself is [`Particles::mass`]; not stored, to keep the hot arrays few).
    pub inv_mass: Vec<f64>,
    /// 1 / (2/5 m r^2), a solid sphere.
    pub inv_inertia: Vec<f64>,
    pub material: Vec<u16>,
}

/// A sphere as a user gives it (and as a settled state stores it).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ParticleInit {
    pub pos: DVec3,
    pub vel: DVec3,
    pub omega: DVec3,
    pub radius: f64,
    pub density: f64,
    pub material: u16,
}

impl Particles {
    /// The particle at index k as an initial state.
    pub fn init_of(&self, k: usize) -> ParticleInit {
        let r = self.radius[k];
        ParticleInit {
            pos: self.pos[k],
            vel: self.vel[k],
            omega: self.omega[k],
            radius: r,
            density: self.mass(k) / (4.0 / 3.0 * std::f64::consts::PI * r.powi(3)),
            material: self.material[k],
        }
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Mass of particle k [kg].
    #[inline]
    pub fn mass(&self, k: usize) -> f64 {
        1.0 / self.inv_mass[k]
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    pub fn push(&mut self, p: &ParticleInit) {
        let m = p.density * 4.0 / 3.0 * std::f64::consts::PI * p.radius.powi(3);
        self.id.push(self.pos.len() as u32);
        self.pos.push(p.pos);
        self.vel.push(p.vel);
        self.omega.push(p.omega);
        self.force.push(DVec3::ZERO);
        self.torque.push(DVec3::ZERO);
        self.radius.push(p.radius);
        self.inv_mass.push(1.0 / m);
        self.inv_inertia.push(1.0 / (0.4 * m * p.radius * p.radius));
        self.material.push(p.material);
    }

    /// Reorders every array by `order` (new index k takes old index order[k]), in parallel chunks on
    /// `team` when given; `scratch` avoids allocating after the first call.
    pub fn permute(&mut self, order: &[u32], scratch: &mut PermuteScratch, team: Option<&crate::integrate::team::Team>) {
        let s = scratch;
        gather_groups(&mut self.id, order, 1, &mut s.u32s, team);
        gather_groups(&mut self.pos, order, 1, &mut s.vecs, team);
        gather_groups(&mut self.vel, order, 1, &mut s.vecs, team);
        gather_groups(&mut self.omega, order, 1, &mut s.vecs, team);
        gather_groups(&mut self.force, order, 1, &mut s.vecs, team);
        gather_groups(&mut self.torque, order, 1, &mut s.vecs, team);
        gather_groups(&mut self.radius, order, 1, &mut s.f64s, team);
        gather_groups(&mut self.inv_mass, order, 1, &mut s.f64s, team);
        gather_groups(&mut self.inv_inertia, order, 1, &mut s.f64s, team);
        gather_groups(&mut self.material, order, 1, &mut s.u16s, team);
    }

    /// Translational and rotational kinetic energy [J].
    pub fn kinetic_energy(&self) -> (f64, f64) {
        let mut t = 0.0;
        let mut r = 0.0;
        for k in 0..self.len() {
            t += 0.5 * self.mass(k) * self.vel[k].length_squared();
            r += 0.5 / self.inv_inertia[k] * self.omega[k].length_squared();
        }
        (t, r)
    }

    /// Gravitational potential energy relative to the origin, -m g.x [J].
    pub fn potential_energy(&self, gravity: DVec3) -> f64 {
        (0..self.len()).map(|k| -self.mass(k) * gravity.dot(self.pos[k])).sum()
    }

    pub fn total_mass(&self) -> f64 {
        (0..self.len()).map(|k| self.mass(k)).sum()
    }

    /// Linear momentum [kg m/s].
    pub fn momentum(&self) -> DVec3 {
        (0..self.len()).map(|k| self.vel[k] * self.mass(k)).sum()
    }

    /// Angular momentum about the origin, orbital plus spin [kg m^2/s].
    pub fn angular_momentum(&self) -> DVec3 {
        (0..self.len()).map(|k| self.pos[k].cross(self.vel[k]) * self.mass(k) + self.omega[k] / self.inv_inertia[k]).sum()
    }

    /// Whether arrays read from a file (a checkpoint) make a world the engine can step: every array as
    /// long as the ids, the ids 0..n each once, positions within [`crate::geometry::MAX_COORDINATE`] (a
    /// finite but absurd one would size the neighbour grid for ever), every other value finite, radii,
    /// inverse masses and inertias positive, materials of the scene. Returns what is wrong.
    pub fn check(&self, material_count: usize) -> std::result::Result<(), ParticleStateError> {
        let n = self.id.len();
        let lens = [self.pos.len(), self.vel.len(), self.omega.len(), self.force.len(), self.torque.len()];
        let more = [self.radius.len(), self.inv_mass.len(), self.inv_inertia.len(), self.material.len()];
        if lens.iter().chain(&more).any(|&l| l != n) {
            return Err(ParticleStateError::Lengths { ids: n, vectors: lens, scalars: more });
        }
        let mut seen = vec![false; n];
        for &i in &self.id {
            match seen.get_mut(i as usize) {
                Some(s) if !*s => *s = true,
                _ => return Err(ParticleStateError::Id { id: i, count: n }),
            }
        }
        let positive = |x: f64| x > 0.0 && x.is_finite();
        for k in 0..n {
            let finite = self.vel[k].is_finite() && self.omega[k].is_finite() && self.force[k].is_finite() && self.torque[k].is_finite();
            let placed = self.pos[k].abs().max_element() <= crate::geometry::MAX_COORDINATE;
            let solid = positive(self.radius[k]) && positive(self.inv_mass[k]) && positive(self.inv_inertia[k]);
            if !(finite && placed && solid && (self.material[k] as usize) < material_count) {
                return Err(ParticleStateError::Absurd { id: self.id[k] });
            }
        }
        Ok(())
    }

    /// Indices ordered by id, for outputs.
    pub fn by_id(&self, out: &mut Vec<u32>) {
        out.clear();
        out.resize(self.len(), 0);
        for (k, &id) in self.id.iter().enumerate() {
            out[id as usize] = k as u32;
        }
    }
}

/// What is wrong with particle arrays read from a file ([`Particles::check`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParticleStateError {
    #[error("its particle arrays differ in length ({ids} ids; {vectors:?}, {scalars:?})")]
    Lengths { ids: usize, vectors: [usize; 5], scalars: [usize; 4] },
    #[error("particle id {id} is out of range or repeated ({count} particles)")]
    Id { id: u32, count: usize },
    #[error("particle {id} has an absurd position, velocity, force, size, mass or material")]
    Absurd { id: u32 },
}

/// Buffers reused by [`Particles::permute`].
#[derive(Debug, Default)]
pub struct PermuteScratch {
    u32s: Vec<u32>,
    u16s: Vec<u16>,
    f64s: Vec<f64>,
    vecs: Vec<DVec3>,
}

/// `v` reordered by `order` (new index k takes old index `order[k] * group .. + group`, `group` items per
/// index), through `tmp` (whose memory is kept); in parallel chunks on `team`.
pub fn gather_groups<T: Copy + Default + Send + Sync>(
    v: &mut Vec<T>,
    order: &[u32],
    group: usize,
    tmp: &mut Vec<T>,
    team: Option<&crate::integrate::team::Team>,
) {
    use crate::integrate::team::{DisjointMut, for_each_task};
    // one block per thread, cut as the team cuts a loop's tasks: each thread gathers about the part of the
    // sorted arrays that its pair-loop domains own in the steps after (a pure copy: the cut changes no
    // result). Timed per rebuild (temporary clock, box bed on two threads, one run each): 2x10^3 4.8-6.2
    // ms over 71 rebuilds against 7.7-8.1 with blocks of 2048 (one task: the caller alone), 10^4 16.1-16.7
    // against 18.4-18.6
    let block = order.len().div_ceil(team.map_or(1, |t| t.threads())).max(1);
    // every element is written below: no fill unless the length changed (a serial pass over the
    // whole array; without it the gather of the (then dense) wall-contact slots went from 0.56 to
    // 0.31 ms a rebuild, 1e4 spheres on 2 threads)
    tmp.resize(order.len() * group, T::default());
    let (src, dst) = (&*v, DisjointMut::new(tmp));
    for_each_task(team, order.len().div_ceil(block), &|b| {
        let (lo, hi) = (b * block, ((b + 1) * block).min(order.len()));
        // SAFETY: each task writes its own block
        let out = unsafe { dst.range(lo * group, hi * group) };
        for (k, &o) in order[lo..hi].iter().enumerate() {
            out[k * group..(k + 1) * group].copy_from_slice(&src[o as usize * group..(o as usize + 1) * group]);
        }
    });
    std::mem::swap(v, tmp);
}

impl PermuteScratch {
    /// The buffer of vectors, idle between rebuilds: the engine's pair loop keeps its crossing shares in it
    /// (so that they take no memory of their own).
    pub fn vectors(&mut self) -> &mut Vec<DVec3> {
        &mut self.vecs
    }

    /// Bytes held (capacity).
    pub fn memory(&self) -> usize {
        self.u32s.capacity() * 4 + self.u16s.capacity() * 2 + self.f64s.capacity() * 8 + self.vecs.capacity() * 24
    }
}

/// The state of a run.
#[derive(Debug, Clone)]
pub struct World {
    pub particles: Particles,
    pub walls: Vec<Wall>,
    pub gravity: DVec3,
    /// Simulated time [s].
    pub time: f64,
    pub step: u64,
    /// The machine that moves the carried walls.
    pub machine: crate::machine::Machine,
    /// Free parts: rigid bodies that place their own walls ([`body`]).
    pub bodies: Vec<body::FreeBody>,
}

impl World {
    /// Every wall at its pose at the world's time: prescribed wall motion, the machine's pose on the walls
    /// it carries, each free part's pose on its mesh wall (every engine, at its start and after each drift).
    pub fn place_walls(&mut self) {
        for w in &mut self.walls {
            w.apply_motion(self.time);
        }
        self.machine.place_walls(&mut self.walls, self.time);
        for b in &self.bodies {
            b.place(&mut self.walls[b.wall]);
        }
    }
}
