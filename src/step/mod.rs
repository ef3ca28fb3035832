//! One time step: integrate, move walls, neighbours, contact forces, integrate.
//!
//! [`Engine`] is generic over the contact law's parts, so each supported combination is its own compiled
//! loop. Particles are kept in cell order. The pair loop evaluates each pair once and adds both shares at
//! once; it runs over the neighbour list's chunks of rows by fixed domains (or, for small lists, colour
//! by colour), so that the chunks running together write disjoint particles (see [`crate::neighbour`] and
//! `run_domains` in pass.rs). The per-particle pass (wall contacts, kick, drift) runs in fixed chunks (at most [`CHUNK`]),
//! each right after the last pair chunk that writes its particles. Wall reactions are summed per chunk,
//! then over chunks in order. The arithmetic is the same whether the chunks run on one thread or many,
//! so results are bit-identical for any thread count.
//!
//! By stage: `pass.rs` (one force evaluation and its schedule), `pairs.rs` (the pair loop), `walls.rs`
//! (the per-particle pass), `rebuild.rs` (the neighbour rebuild), `stepper.rs` (the engine as a
//! [`Stepper`], its state saved and restored), `build.rs` (the contact-law whitelist).

use crate::contact::material::{PairParams, PairTable};
use crate::contact::{ContactKinematics, ContactLaw, History, NormalModel, RollingModel, TangentialModel};
use crate::diagnostics::{ImpactHistogram, StepStats};
use crate::error::{Error, Result};
use crate::geometry::Wall;
use crate::geometry::{ContactBuf, MAX_CONTACTS_PER_WALL, WallContact, WallShape};
use crate::integrate::team::{DisjointMut, Team, for_each_task};
use crate::integrate::{self, CHUNK};
use crate::neighbour::NeighbourList;
use crate::scene::{GuardSpec, Integrator, Scene};
use crate::surface::{SurfaceAccounts, SurfaceEvent};
use crate::world::{Particles, PermuteScratch, World};
use glam::DVec3;
use std::time::Instant;

/// Wall-clock seconds spent per stage since the engine was made.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct StageTimes {
    pub neighbours: f64,
    pub pair_forces: f64,
    /// The per-particle pass: wall contacts, closing half kick (and, inside a batch, the next opening kick
    /// and drift).
    pub walls_and_kick: f64,
    /// The particles' kick and drift when not fused into the wall pass (the first step of a batch).
    pub integration: f64,
    /// The container: spring, damper and drive forces, its own integration, placing its walls.
    pub container: f64,
}

/// Bytes held by the engine's arrays (capacity), by what they hold.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct MemoryUse {
    /// Per-sphere state: position, velocity, angular velocity, force, torque, radius, masses, material, id.
    pub particle_state: usize,
    /// Neighbour list, cell grid, sort order and build positions.
    pub neighbour_list: usize,
    /// Per-sphere wall bookkeeping (the clearance cache) and per-chunk partial sums.
    pub scratch: usize,
    /// Tangential (and rolling) history of sphere pairs and sphere-wall contacts.
    pub contact_history: usize,
}

impl MemoryUse {
    pub fn total(&self) -> usize {
        self.particle_state + self.neighbour_list + self.scratch + self.contact_history
    }
}

/// What the runner needs of an engine, whatever its contact law.
pub trait Stepper: Send {
    /// Advances `n` steps; stops with [`Error::BlowUp`] when a guard trips.
    fn step_n(&mut self, n: u64) -> Result<()>;
    fn world(&self) -> &World;
    fn stats(&self) -> StepStats;
    fn law_name(&self) -> String;
    fn dt(&self) -> f64;
    fn neighbour_builds(&self) -> u64;
    fn neighbour_pairs(&self) -> usize;
    fn stage_times(&self) -> StageTimes;
    /// Bytes held by the engine's arrays (capacity).
    fn memory(&self) -> MemoryUse;
    /// The machine (container state, drive), mutable between steps.
    fn machine_mut(&mut self) -> &mut crate::machine::Machine;
    /// Elastic energy stored in the contacts now [J] (a diagnostic: loops over every contact).
    fn contact_elastic_energy(&self) -> f64;
    /// Starts (or stops) gathering wall-impact statistics; returns what was gathered so far.
    fn record_impacts(&mut self, on: bool) -> ImpactHistogram;
    /// Starts (or stops) surface accounting ([`crate::surface`]): per triangle of every mesh wall and per
    /// analytic wall, from the next step on. The totals are kept when it stops.
    fn record_surfaces(&mut self, _on: bool) {}
    /// The surface totals so far (`None`: never started, or an engine without accounting).
    fn surfaces(&self) -> Option<&SurfaceAccounts> {
        None
    }
    /// Sets the surface totals back to zero (a new operating point in the app).
    fn reset_surfaces(&mut self) {}
    /// Everything needed to continue exactly (postcard bytes of an [`EngineState`]).
    fn save_state(&self) -> Vec<u8>;
    /// Restores a state saved by an engine of the same scene and contact law.
    fn load_state(&mut self, bytes: &[u8]) -> Result<()>;
    /// Takes new pair parameters and a new time step between two steps (a live change of materials in the
    /// app). Contact histories, positions and velocities are kept; the forces are recomputed before the
    /// next step, so velocity Verlet goes on consistently with the new dt.
    fn retune(&mut self, pairs: PairTable, dt: f64);
    /// Appends the contacts now carrying an elastic normal force of at least `min_force` [N] (for the
    /// contact-force network). Loops over every neighbour pair and wall: a diagnostic, not for every step.
    fn contact_forces(&self, min_force: f64, out: &mut Vec<ContactForce>);
    /// The engine that runs the step: `cpu`, or `gpu (ADAPTER)`.
    fn backend(&self) -> String {
        "cpu".into()
    }
    /// The engine's device side, when its spheres live on a device (the GPU backend); `None` for the CPU
    /// engine, whose world is always current.
    fn on_device(&mut self) -> Option<&mut dyn OnDevice> {
        None
    }
}

/// What an engine whose spheres live on a device offers beyond [`Stepper`].
pub trait OnDevice {
    /// Where the spheres are, for a viewer that draws them there (the GPU backend's buffer, type-erased
    /// so that the engine names no GPU crate).
    fn device_particles(&self) -> std::sync::Arc<dyn std::any::Any + Send + Sync>;
    /// With `true`, `step_n` no longer brings [`Stepper::world`]'s particles up to date (they are copied
    /// only on [`OnDevice::sync_world`]); time, walls and machine stay current.
    fn defer_world(&mut self, on: bool);
    /// Brings the particles of [`Stepper::world`] up to date (see [`OnDevice::defer_world`]).
    fn sync_world(&mut self);
}

/// One contact of the force network: the centres of the two spheres (for a wall contact, the sphere's
/// centre and its contact point on the wall) and the elastic normal force [N].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactForce {
    pub a: DVec3,
    pub b: DVec3,
    /// Index of the sphere(s) in the world's current (cell) order; `j` is `None` for a wall.
    pub i: u32,
    pub j: Option<u32>,
    pub force: f64,
}

/// The engine's whole state between two steps. The neighbour list is rebuilt from the positions it was
/// built at (cell order makes that rebuild give the same list), so a restored run repeats the original
/// bit for bit. There is no random-number state to keep: randomness is only used to place the fill.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct EngineState {
    pub law: String,
    pub particles: Particles,
    pub walls: Vec<crate::geometry::WallState>,
    pub machine: crate::machine::Machine,
    pub time: f64,
    pub step: u64,
    pub time_origin: f64,
    pub step_origin: u64,
    pub dt: f64,
    pub build_positions: Vec<DVec3>,
    /// postcard of the pair histories and the wall-contact histories, the latter as a dense table of
    /// (key, history) slots, particles x walls x MAX_CONTACTS_PER_WALL (key `u32::MAX`: empty)
    pub histories: Vec<u8>,
    pub forces_current: bool,
    pub max_overlap_since_check: f64,
    pub record_impacts: bool,
    pub impacts: (Vec<u32>, u64, f64, Vec<u32>, u64, f64),
    pub stats: StepStats,
    /// The surface totals and whether they are being gathered.
    pub surfaces: Option<SurfaceAccounts>,
    pub record_surfaces: bool,
    /// The free parts.
    pub bodies: Vec<crate::world::body::FreeBody>,
}

/// Spheres per chunk of the per-particle pass, and the fewest rows per chunk of the pair loop (whose
/// chunks are whole particle chunks, more where the list's reach needs it): at most [`CHUNK`], and as even
/// as `n` allows. 10^4 spheres make 40 chunks of 250, not 39 of 256 and one of 16: the pair loop's
/// domains, whole chunks, then split the spheres evenly between threads (with 256, the first of two
/// threads had 20 chunks and the second 19.06, 2.4 % over an even share; docs/performance.md).
fn particle_chunk(n: usize) -> usize {
    n.div_ceil(n.div_ceil(CHUNK).max(1)).max(1)
}

#[derive(Debug, Clone, Copy, Default)]
struct ChunkStats {
    /// A particle drifted past half the skin (in a pass that also drifts).
    moved: bool,
    contacts: usize,
    dropped: usize,
    max_overlap_ratio: f64,
    /// Time the chunk took [s] (for the stage shares of the interleaved passes).
    seconds: f64,
    /// With surface accounting: the pair contacts' damping and tangential work this step [J].
    contact_work: f64,
}

impl ChunkStats {
    fn merge(self, o: ChunkStats) -> ChunkStats {
        ChunkStats {
            moved: self.moved | o.moved,
            contacts: self.contacts + o.contacts,
            dropped: self.dropped + o.dropped,
            max_overlap_ratio: self.max_overlap_ratio.max(o.max_overlap_ratio),
            seconds: self.seconds + o.seconds,
            contact_work: self.contact_work + o.contact_work,
        }
    }
}

/// A pair in contact carried over a neighbour rebuild: its new indices (i < j) and its history.
type CarriedPair<T, R> = (u32, u32, History<T, R>);

/// The DEM engine for one contact law.
pub struct Engine<N: NormalModel, T: TangentialModel, R: RollingModel> {
    pub law: ContactLaw<N, T, R>,
    pub world: World,
    pub pairs: PairTable,
    pub dt: f64,
    pub integrator: Integrator,
    pub guard: GuardSpec,
    nlist: NeighbourList,
    /// The history of each listed pair (indexed like the neighbour list's pairs).
    pair_history: Vec<History<T, R>>,
    /// Per particle chunk, the wall-contact histories (none when the law keeps no history).
    wall_memory: Vec<ChunkWallMemory<History<T, R>>>,
    /// n_particles x max(n_walls, 1): when each sphere next needs to look for contacts with each wall.
    /// Reset at every neighbour rebuild (which reorders the spheres).
    wall_skip: Vec<WallSkip>,
    /// Each wall's rotation as a matrix, made once a step.
    wall_frames: Vec<WallFrame>,
    /// Per chunk, per wall: reaction force and moment.
    wall_partials: Vec<WallPartial>,
    order: Vec<u32>,
    inverse: Vec<u32>,
    /// Per block of [`CARRY_BLOCK`] rows of the old list: its pairs in contact, as (new i, new j, history).
    carry: Vec<Vec<CarriedPair<T, R>>>,
    /// The wall-contact histories on their way to their spheres' new places at a rebuild.
    wall_carry: Vec<WallMemory<History<T, R>>>,
    permute_scratch: PermuteScratch,
    /// Per pair-loop domain, its rows' shares for the next domain's spheres (see `run_domains` in pass.rs).
    crossings: Crossings,
    /// Worker threads (none for one thread).
    team: Option<Team>,
    /// One result per chunk of the pair loop and per chunk of the particle pass, reduced in order.
    pair_stats: Vec<ChunkStats>,
    particle_stats: Vec<ChunkStats>,
    /// Per chunk of the particle pass, while impacts are recorded (else empty): kept out of
    /// `ChunkStats`, whose copies and sums every step they would make 20 times larger.
    impact_partials: Vec<ImpactHistogram>,
    max_radius: f64,
    stats: StepStats,
    max_overlap_since_check: f64,
    forces_current: bool,
    /// Set when the last particle pass already made the next step's opening half kick and drift (with
    /// whether a particle then moved past half the skin).
    drifted: Option<bool>,
    /// The last (fused) particle pass left the force and torque arrays zeroed for the next pair pass.
    forces_zeroed: bool,
    times: StageTimes,
    time_origin: f64,
    step_origin: u64,
    /// Whether wall-impact statistics are being gathered (they need the wall-contact history, so only
    /// laws with a tangential or rolling part record them).
    record_impacts: bool,
    impacts: ImpactHistogram,
    /// Surface totals (once accounting has started) and whether they are being gathered.
    surfaces: Option<SurfaceAccounts>,
    record_surfaces: bool,
    /// Per particle chunk, the surface events of the step's wall pass (added to `surfaces` in chunk order).
    surface_events: Vec<ChunkSurfaces>,
    /// Contact onsets are not known in the next accounted pass (the wall-contact memory of a law without
    /// history has just been started, so every touching sphere would look new).
    onsets_unknown: bool,
    /// Runs the pair loop's domains without the particle chunks, and the particle pass after the pair
    /// loop (the reference the fused schedule is tested against).
    #[cfg(test)]
    unfused: bool,
}

impl<N: NormalModel, T: TangentialModel, R: RollingModel> Engine<N, T, R> {
    /// An engine of `law` for `world`, with the scene's pair table, time step, integrator, skin and guards,
    /// on `threads` threads.
    pub fn new(law: ContactLaw<N, T, R>, world: World, scene: &Scene, threads: usize) -> Self {
        let (pairs, dt, integrator, skin, guard) = (scene.pairs.clone(), scene.time_step.dt, scene.time_step.integrator, scene.skin, scene.guard);
        let max_radius = world.particles.radius.iter().cloned().fold(0.0, f64::max);
        let team = (threads > 1).then(|| Team::new(threads));
        let mut e = Engine {
            law,
            world,
            pairs,
            dt,
            integrator,
            guard,
            nlist: NeighbourList::new(skin),
            pair_history: Vec::new(),
            wall_memory: Vec::new(),
            wall_skip: Vec::new(),
            wall_frames: Vec::new(),
            wall_partials: Vec::new(),
            order: Vec::new(),
            inverse: Vec::new(),
            carry: Vec::new(),
            wall_carry: Vec::new(),
            permute_scratch: PermuteScratch::default(),
            crossings: Crossings { sized_for: u64::MAX, ..Default::default() },
            team,
            pair_stats: Vec::new(),
            particle_stats: Vec::new(),
            impact_partials: Vec::new(),
            max_radius,
            stats: StepStats::default(),
            max_overlap_since_check: 0.0,
            forces_current: false,
            drifted: None,
            forces_zeroed: false,
            times: StageTimes::default(),
            time_origin: 0.0,
            step_origin: 0,
            record_impacts: false,
            impacts: ImpactHistogram::default(),
            surfaces: None,
            record_surfaces: false,
            surface_events: Vec::new(),
            onsets_unknown: false,
            #[cfg(test)]
            unfused: false,
        };
        e.time_origin = e.world.time;
        e.step_origin = e.world.step;
        if Self::KEEPS_HISTORY && !e.world.walls.is_empty() {
            e.wall_memory.resize_with(e.world.particles.len().div_ceil(particle_chunk(e.world.particles.len())), Default::default);
        }
        e.world.place_walls();
        e
    }

    const KEEPS_HISTORY: bool = std::mem::size_of::<History<T, R>>() > 0;
    /// Kick by `h`, drift by dt; returns whether a particle moved past half the skin.
    fn kick_drift(&mut self, h: f64) -> bool {
        let team = self.team.as_ref();
        let g = self.world.gravity;
        let dt = self.dt;
        let limit = 0.5 * self.nlist.skin;
        let reference = self.nlist.build_positions();
        let p = &mut self.world.particles;
        integrate::kick_drift(&mut p.pos, &mut p.vel, &mut p.omega, &p.force, &p.torque, &p.inv_mass, &p.inv_inertia, g, h, dt, reference, limit, team)
    }

    fn advance_walls(&mut self) {
        // time from the step count (not a running sum of dt), so long runs do not drift
        self.world.time = self.time_origin + (self.world.step - self.step_origin) as f64 * self.dt;
        self.world.place_walls();
    }

    /// Container forces at the current state (after the walls' reactions are known). `work_dt` is the
    /// time over which the drive and damper powers count (0 when only priming the forces).
    fn container_forces(&mut self, work_dt: f64) {
        let w = &mut self.world;
        if let crate::machine::Machine::Dynamic { container, carried } = &mut w.machine {
            container.evaluate(w.gravity, w.time, &w.walls, carried, work_dt);
        }
    }

    /// The container's and the free parts' half kick.
    fn container_kick(&mut self, h: f64) {
        if let Some(c) = self.world.machine.container_mut() {
            c.kick(h);
        }
        for b in &mut self.world.bodies {
            b.kick(h);
        }
    }

    /// The container's and the free parts' drift.
    fn container_drift(&mut self) {
        let dt = self.dt;
        if let Some(c) = self.world.machine.container_mut() {
            c.drift(dt);
        }
        for b in &mut self.world.bodies {
            b.drift(dt);
        }
    }

    /// One step.
    pub fn step(&mut self) {
        self.step_inner(false)
    }

    /// One step; with `fuse`, the next step's opening half kick and drift are made in this step's last
    /// pass (so the state between the two is not a whole step's: only inside a batch).
    fn step_inner(&mut self, fuse: bool) {
        match self.integrator {
            Integrator::VelocityVerlet => {
                if !self.forces_current {
                    self.compute_forces(None, None, false, false);
                    self.container_forces(0.0);
                    self.drifted = None;
                }
                let t0 = Instant::now();
                let moved = match self.drifted.take() {
                    Some(moved) => moved,
                    None => self.kick_drift(0.5 * self.dt),
                };
                let t1 = Instant::now();
                self.container_kick(0.5 * self.dt);
                self.container_drift();
                self.world.step += 1;
                self.advance_walls();
                self.times.integration += (t1 - t0).as_secs_f64();
                self.times.container += t1.elapsed().as_secs_f64();
                // forces, and the particles' closing half kick in the same pass
                self.compute_forces(Some(moved), Some(0.5 * self.dt), fuse, true);
                let t2 = Instant::now();
                self.container_forces(self.dt);
                self.container_kick(0.5 * self.dt);
                self.times.container += t2.elapsed().as_secs_f64();
            }
            Integrator::SymplecticEuler => {
                self.compute_forces(None, None, false, true);
                self.container_forces(self.dt);
                let t0 = Instant::now();
                self.kick_drift(self.dt);
                self.container_kick(self.dt);
                self.container_drift();
                self.world.step += 1;
                self.advance_walls();
                self.forces_current = false;
                self.times.integration += t0.elapsed().as_secs_f64();
            }
        }
    }

    /// Every contact now (a diagnostic: loops over every listed pair and every wall): sphere i, sphere j or
    /// `None` for a wall, the pair's parameters, the overlap, the effective radius, and the contact's
    /// other end (sphere j's centre, or the contact point on the wall).
    fn for_each_contact(&self, f: impl FnMut(usize, Option<usize>, &PairParams, f64, f64, DVec3)) {
        for_each_contact_in(&self.world, &self.pairs, self.nlist.pairs(), f)
    }

    /// Checks the blow-up guards; names the first that tripped.
    pub fn check_guards(&mut self) -> Result<()> {
        let p = &self.world.particles;
        let mut worst = 0.0f64;
        let mut bad = None;
        for k in 0..p.len() {
            let v2 = p.vel[k].length_squared();
            if !v2.is_finite() || !p.pos[k].is_finite() || !p.omega[k].is_finite() {
                bad = Some(k);
                break;
            }
            worst = worst.max(v2);
        }
        let blow = |cause: String, fix: &str| Error::BlowUp { time: self.world.time, step: self.world.step, cause, fix: fix.to_string() };
        let fix = "use time_step.dt = \"auto\" (or a smaller dt), and check stiffness, restitution and the start overlap";
        if let Some(k) = bad {
            return Err(blow(format!("particle {} has a non-finite position or velocity", p.id[k]), fix));
        }
        for b in &self.world.bodies {
            let name = &self.world.walls[b.wall].name;
            if !(b.position.is_finite() && b.velocity.is_finite() && b.angular_velocity.is_finite()) {
                return Err(blow(format!("the free part `{name}` has a non-finite position or velocity"), fix));
            }
            if b.velocity.length() > self.guard.max_speed {
                return Err(blow(
                    format!("the free part `{name}` reached {:.3e} m/s, above guard.max_speed = {} m/s", b.velocity.length(), self.guard.max_speed),
                    fix,
                ));
            }
        }
        if worst.sqrt() > self.guard.max_speed {
            return Err(blow(
                format!(
                    "a particle reached {:.3e} m/s, above guard.max_speed = {} m/s (its kinetic energy grew past the bound)",
                    worst.sqrt(),
                    self.guard.max_speed
                ),
                fix,
            ));
        }
        if self.max_overlap_since_check > self.guard.max_overlap_ratio {
            return Err(blow(
                format!(
                    "an overlap reached {:.3} of the radius, above guard.max_overlap_ratio = {}",
                    self.max_overlap_since_check, self.guard.max_overlap_ratio
                ),
                fix,
            ));
        }
        self.max_overlap_since_check = 0.0;
        Ok(())
    }
}

impl EngineState {
    /// Takes the world's part of a saved state (particles, wall poses, machine, time and step) into `world`,
    /// every engine's check of it first: nothing is taken unless the particles make a world the engine can
    /// step with `material_count` materials, the machine is built as `world`'s and the wall poses are
    /// finite. `bad` makes the error from what is wrong.
    pub fn restore_world(&mut self, world: &mut World, material_count: usize, bad: &dyn Fn(String) -> Error) -> Result<()> {
        self.particles.check(material_count).map_err(|e| bad(e.to_string()))?;
        self.machine.check_like(&world.machine).map_err(|e| bad(e.to_string()))?;
        if self.walls.len() != world.walls.len() {
            return Err(bad(format!("written with {} walls, this scene has {}", self.walls.len(), world.walls.len())));
        }
        if self.walls.iter().any(|w| !(w.rotation.is_finite() && w.translation.is_finite() && w.velocity.is_finite() && w.angular_velocity.is_finite())) {
            return Err(bad("its wall poses are not finite".into()));
        }
        world.particles = std::mem::take(&mut self.particles);
        for (w, s) in world.walls.iter_mut().zip(&self.walls) {
            w.state = *s;
        }
        world.machine = self.machine.clone();
        world.time = self.time;
        world.step = self.step;
        Ok(())
    }
}

/// A live change of pair parameters and time step, as every engine takes it (see [`Stepper::retune`]): the
/// table replaced (same materials), and with a new dt the time counted afresh from now (`origin`: the time
/// and step the step count starts from).
pub fn retune_time(pairs: &mut PairTable, dt: &mut f64, origin: (&mut f64, &mut u64), world: &World, new_pairs: PairTable, new_dt: f64) {
    assert_eq!(new_pairs.material_count(), pairs.material_count(), "retune keeps the scene's materials");
    *pairs = new_pairs;
    if new_dt != *dt {
        // time is counted from the last change of dt (see advance_walls)
        *origin.0 = world.time;
        *origin.1 = world.step;
        *dt = new_dt;
    }
}

/// The contact-force network (see [`Stepper::contact_forces`]) among the `candidates` pairs and every wall,
/// with `elastic` the normal law's elastic force (pair, overlap, effective radius) [N].
pub fn contact_network(
    world: &World,
    table: &PairTable,
    candidates: impl IntoIterator<Item = (usize, usize)>,
    elastic: impl Fn(&PairParams, f64, f64) -> f64,
    min_force: f64,
    out: &mut Vec<ContactForce>,
) {
    let pos = &world.particles.pos;
    for_each_contact_in(world, table, candidates, |i, j, pair, overlap, r_eff, b| {
        let f = elastic(pair, overlap, r_eff);
        if f >= min_force {
            out.push(ContactForce { a: pos[i], b, i: i as u32, j: j.map(|j| j as u32), force: f });
        }
    });
}

/// Every contact of `world` now: among the `candidates` pairs (i, j) of spheres, and of every sphere with
/// every wall. Calls `f` with sphere i, sphere j or `None` for a wall, the pair's parameters, the overlap,
/// the effective radius, and the contact's other end (sphere j's centre, or the contact point on the wall).
/// A diagnostic (contact network, elastic energy) for both backends, not for every step.
pub fn for_each_contact_in(
    world: &World,
    table: &PairTable,
    candidates: impl IntoIterator<Item = (usize, usize)>,
    mut f: impl FnMut(usize, Option<usize>, &PairParams, f64, f64, DVec3),
) {
    let p = &world.particles;
    for (i, j) in candidates {
        let rs = p.radius[i] + p.radius[j];
        let d = rs - (p.pos[i] - p.pos[j]).length();
        if d > 0.0 {
            f(i, Some(j), table.get(p.material[i], p.material[j]), d, p.radius[i] * p.radius[j] / rs, p.pos[j]);
        }
    }
    let mut buf = ContactBuf::default();
    for k in 0..p.len() {
        for wall in &world.walls {
            buf.clear();
            wall.shape.contacts(wall.state.rotation.inverse() * (p.pos[k] - wall.state.translation), p.radius[k], &mut buf);
            for c in buf.as_slice() {
                let point = wall.state.rotation * c.point + wall.state.translation;
                f(k, None, table.get(p.material[k], wall.material), c.overlap, p.radius[k], point);
            }
        }
    }
}

mod build;
mod pairs;
mod pass;
mod rebuild;
mod stepper;
mod walls;

pub use build::build_stepper;
use pass::Pass;

use pairs::*;
use walls::*;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{Hertz, MindlinHistory, RollingOff};

    /// The fused schedule (particle chunks inside the pair loop's domain tasks, on 2 threads) gives bit
    /// for bit what the unfused one gives (the same pair loop, then every particle chunk, on 1 thread):
    /// a particle chunk run before the last pair chunk that writes it, or while another task reads it,
    /// would change the sums. A wide shaken bed with frictional history, so that
    /// rebuilds, sliding and wall contacts all happen.
    #[test]
    fn fused_schedule_equals_unfused() {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/presets/box-settle.toml")).unwrap();
        let set = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let overrides = set(&[
            "fill.count=4000",
            "walls[0].min=[-0.2,-0.2,0.0]",
            "walls[0].max=[0.2,0.2,0.3]",
            "fill.region.min=[-0.2,-0.2,0.0]",
            "fill.region.max=[0.2,0.2,0.06]",
        ]);
        let scene = crate::scene::Scene::from_toml(&text, "box-settle", std::path::Path::new("presets"), &overrides).unwrap();
        let run = |threads: usize, unfused: bool| {
            let world = crate::scene::build_world(&scene).unwrap();
            let law = ContactLaw { normal: Hertz, tangential: MindlinHistory, rolling: RollingOff, attractive: scene.contact.attractive };
            let mut e = Engine::new(law, world, &scene, threads);
            e.unfused = unfused;
            let mut domains_seen = false;
            for _ in 0..80 {
                e.step_n(100).unwrap();
                domains_seen |= pair_domains(&e.nlist) >= 2;
            }
            assert!(e.neighbour_builds() > 2 && e.stats.contacts > 300 && e.stats.wall_contacts > 100, "{:?}", e.stats);
            (e.world, domains_seen)
        };
        let (plain, _) = run(1, true);
        let (fused, seen) = run(2, false);
        assert!(seen, "the bed is too small for the pair loop's domains");
        assert_eq!(plain.particles.pos, fused.particles.pos);
        assert_eq!(plain.particles.vel, fused.particles.vel);
        assert_eq!(plain.particles.omega, fused.particles.omega);
        assert_eq!(plain.walls[0].state.reaction_force, fused.walls[0].state.reaction_force);
    }
}
