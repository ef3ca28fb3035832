//! One time step: integrate, move walls, neighbours, contact forces, integrate.
//!
//! [`Engine`] is generic over the contact law's parts, so each supported combination is its own compiled
//! loop. Particles are kept in cell order. The pair loop evaluates each pair once and adds both shares at
//! once; it runs over the neighbour list's chunks of rows by fixed domains (or, for small lists, colour
//! by colour), so that the chunks running together write disjoint particles (see [`crate::neighbour`] and
//! `force_pass`). The per-particle pass (wall contacts, kick, drift) runs in fixed chunks (at most [`CHUNK`]),
//! each right after the last pair chunk that writes its particles. Wall reactions are summed per chunk,
//! then over chunks in order. The arithmetic is the same whether the chunks run on one thread or many,
//! so results are bit-identical for any thread count.

use crate::contact::{ContactKinematics, ContactLaw, History, NormalModel, RollingModel, TangentialModel};
use crate::diagnostics::{ImpactHistogram, StepStats};
use crate::error::{Error, Result};
use crate::geometry::{ContactBuf, MAX_CONTACTS_PER_WALL};
use crate::integrate::team::{DisjointMut, Team, for_each_task};
use crate::integrate::{self, CHUNK};
use crate::neighbour::NeighbourList;
use crate::scene::material::{PairParams, PairTable};
use crate::scene::{GuardSpec, Integrator};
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
    /// Where the spheres live on a device, for a viewer that draws them there (the GPU backend's buffer,
    /// type-erased so that the engine names no GPU crate); `None` for the CPU engine.
    fn device_particles(&self) -> Option<std::sync::Arc<dyn std::any::Any + Send + Sync>> {
        None
    }
    /// With `true`, `step_n` no longer brings [`Stepper::world`]'s particles up to date (an engine whose
    /// particles live elsewhere then copies them only on [`Stepper::sync_world`]); time, walls and machine
    /// stay current. A no-op for the CPU engine, whose world is always current.
    fn defer_world(&mut self, _on: bool) {}
    /// Brings the particles of [`Stepper::world`] up to date (see [`Stepper::defer_world`]).
    fn sync_world(&mut self) {}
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
    pub walls: Vec<crate::world::WallState>,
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

/// Where a sphere's centre was (wall frame, f32) when its clearance from a wall was last known, and how
/// far it may move from there without touching the wall (`slack`, negative: query every step) [m].
#[derive(Debug, Clone, Copy)]
struct WallSkip {
    at: [f32; 3],
    slack: f32,
}

impl WallSkip {
    const QUERY: WallSkip = WallSkip { at: [0.0; 3], slack: -1.0 };

    /// From a clearance bound (see [`crate::geometry::WallShape::contacts`]). The f32 position is off by at
    /// most 2^-24 |x| per axis, and the slack by as much again: taking 1e-9 m + 4e-7 |x| off covers both.
    #[inline]
    fn new(local: DVec3, clearance: f64, r: f64) -> WallSkip {
        let at = local.as_vec3();
        let slack = clearance - r - 1e-9 - 4e-7 * local.abs().max_element();
        WallSkip { at: at.to_array(), slack: slack as f32 }
    }

    /// Whether the centre, now at `local`, is still too far from the wall to touch it.
    #[inline]
    fn clear(&self, local: DVec3) -> bool {
        self.slack > 0.0 && {
            let d = local - glam::DVec3::new(self.at[0] as f64, self.at[1] as f64, self.at[2] as f64);
            d.length_squared() < (self.slack as f64) * (self.slack as f64)
        }
    }
}

/// The history of one (sphere, wall) contact, kept from step to step. Only spheres touching a wall have
/// any, so they are kept sparse: per particle chunk, in sphere, wall, slot order (the wall pass's order).
#[derive(Debug, Clone, Copy, Default)]
struct WallMemory<H> {
    /// The sphere's index (in the current particle order).
    sphere: u32,
    wall: u32,
    /// The contact's place among the sphere's contacts with this wall (< [`MAX_CONTACTS_PER_WALL`]).
    slot: u32,
    /// The wall's name for the contact's feature ([`crate::geometry::WallContact::key`]).
    key: u32,
    history: H,
}

/// One particle chunk's wall-contact histories: those of the last step, read by this step's wall pass,
/// which writes the next; swapped after the pass. A cache line of its own (tasks of neighbouring chunks
/// would otherwise fight over the headers' line).
#[derive(Debug, Clone, Default)]
#[repr(align(64))]
struct ChunkWallMemory<H> {
    last: Vec<WallMemory<H>>,
    next: Vec<WallMemory<H>>,
}

/// One particle chunk's surface accounting in a wall pass: the events on mesh triangles (added to the
/// totals in order after the pass), and per wall the sum on an analytic wall (one cell). A cache line of
/// its own, and each wall's sum too: tasks of neighbouring chunks write them at once (sharing lines, the
/// accounting cost 8 % of a two-thread step instead of 3).
#[derive(Debug, Clone, Default)]
#[repr(align(64))]
struct ChunkSurfaces {
    events: Vec<SurfaceEvent>,
    whole: Vec<WholeWall>,
}

/// An analytic wall's sum in one chunk, on a cache line of its own.
#[derive(Debug, Clone, Copy, Default)]
#[repr(align(64))]
struct WholeWall(crate::surface::CellTotals);

/// The key of an empty slot in a checkpoint's dense table of wall-contact histories.
const EMPTY: u32 = u32::MAX;

/// Spheres per chunk of the per-particle pass, and the fewest rows per chunk of the pair loop (whose
/// chunks are whole particle chunks, more where the list's reach needs it): at most [`CHUNK`], and as even
/// as `n` allows. 10^4 spheres make 40 chunks of 250, not 39 of 256 and one of 16: the pair loop's
/// domains, whole chunks, then split the spheres evenly between threads (with 256, the first of two
/// threads had 20 chunks and the second 19.06, 2.4 % over an even share; docs/performance.md).
fn particle_chunk(n: usize) -> usize {
    n.div_ceil(n.div_ceil(CHUNK).max(1)).max(1)
}

/// (Sphere, wall) pairs gathered per batch of the wall pass before their contacts are made.
const NEAR_BATCH: usize = 64;

/// Rows ahead whose farthest partner the pair loop prefetches.
const PREFETCH_ROWS: usize = 8;

/// The list's reach (largest j - i, about a slab of cells) from which the pair loop prefetches partners.
/// Measured on the box bed, one thread, prefetch on against off in one process: at 1e4 particles (reach
/// ~540) it costs 2-3 %, at 2e4 (~780) it is within the noise (-5 to +5 %), at 5e4 (~1210) 0 to +2 %, at
/// 2e5 (~1780) +7 %: a partner a slab ahead is then farther than the core's cache holds (docs/performance.md).
const PREFETCH_REACH: usize = 1000;

/// Rows of the old neighbour list per task when contact histories are carried over a rebuild.
const CARRY_BLOCK: usize = 1024;

/// Most domains of the pair loop (see `force_pass`): enough tasks for a few threads to share evenly.
const PAIR_DOMAINS: usize = 16;

/// The pair loop's shares for the spheres of the next domain's head (see `force_pass`): made by the
/// domain whose rows they are, added by the spheres' own domain in the second loop, so that each sphere's
/// force is only ever written by one thread. Per domain a range of entries (its room, counted once per
/// neighbour list), each a sphere, and its force and torque shares: those in the rebuild's buffer of
/// vectors ([`PermuteScratch::vectors`], idle between rebuilds), two per entry, so that they take no
/// memory of their own.
#[derive(Debug, Default)]
struct Crossings {
    /// Per domain its first entry, and the total at the end.
    start: Vec<usize>,
    /// Per domain, the entries it made this step.
    made: Vec<usize>,
    /// Per entry, the sphere (of the next domain).
    sphere: Vec<u32>,
    /// The neighbour list build the room was counted for.
    sized_for: u64,
}

/// One domain's room for its crossing shares, filled in order (rows, then partners, ascending).
struct CrossingSink<'a> {
    sphere: &'a mut [u32],
    shares: &'a mut [DVec3],
    made: usize,
}

impl CrossingSink<'_> {
    #[inline]
    fn push(&mut self, j: u32, force: DVec3, torque: DVec3) {
        let k = self.made;
        self.sphere[k] = j;
        self.shares[2 * k] = force;
        self.shares[2 * k + 1] = torque;
        self.made = k + 1;
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct PairOut {
    force: DVec3,
    torque_i: DVec3,
    torque_j: DVec3,
}

/// One chunk's reaction on one wall: force and moment about the wall's origin. A cache line each, so that
/// threads summing neighbouring chunks do not share one (false sharing, measured as poor 2-thread scaling
/// of the wall pass).
#[derive(Debug, Clone, Copy, Default)]
#[repr(align(64))]
struct WallPartial {
    force: DVec3,
    moment: DVec3,
}

/// A wall's rotation as matrices, made once a step (cheaper per sphere than turning by the quaternion).
struct WallFrame {
    to_world: glam::DMat3,
    to_local: glam::DMat3,
    /// Whether the rotation is other than the identity (else positions are only shifted).
    turned: bool,
}

/// Read-only particle state the pair kernel needs.
#[derive(Clone, Copy)]
struct ParticleView<'a> {
    pos: &'a [DVec3],
    vel: &'a [DVec3],
    omega: &'a [DVec3],
    radius: &'a [f64],
    inv_mass: &'a [f64],
    material: &'a [u16],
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

/// How many fixed domains the pair loop runs in (see `Engine::force_pass`; 0: too few chunks, colour by
/// colour): at least 2k chunks each (k the list's colours), at most [`PAIR_DOMAINS`], and a power of two,
/// so that 2, 4, 8 ... threads share them evenly (9 domains on 2 threads left one thread idle for a ninth
/// of the loop). A function of the list only, never of the threads.
fn pair_domains(nl: &NeighbourList) -> usize {
    let chunks = nl.chunk_start.len().saturating_sub(1);
    match (chunks / (2 * nl.colours.max(1))).min(PAIR_DOMAINS) {
        0 => 0,
        d => 1 << d.ilog2(),
    }
}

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
    carry: Vec<Vec<(u32, u32, History<T, R>)>>,
    /// The wall-contact histories on their way to their spheres' new places at a rebuild.
    wall_carry: Vec<WallMemory<History<T, R>>>,
    permute_scratch: PermuteScratch,
    /// Per pair-loop domain, its rows' shares for the next domain's spheres (see `force_pass`).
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
    pub fn new(law: ContactLaw<N, T, R>, world: World, pairs: PairTable, dt: f64, integrator: Integrator, skin: f64, guard: GuardSpec, threads: usize) -> Self {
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
        for w in &mut e.world.walls {
            w.apply_motion(e.world.time);
        }
        let (machine, walls, t) = (&e.world.machine, &mut e.world.walls, e.world.time);
        machine.place_walls(walls, t);
        for b in &e.world.bodies {
            b.place(&mut e.world.walls[b.wall]);
        }
        e
    }

    const KEEPS_HISTORY: bool = std::mem::size_of::<History<T, R>>() > 0;

    fn rebuild(&mut self) {
        let t0 = Instant::now();
        let n = self.world.particles.len();
        let order = self.nlist.cell_order(&self.world.particles.pos, self.max_radius);
        self.order.clear();
        self.order.extend_from_slice(order);
        self.inverse.clear();
        self.inverse.resize(n, 0);
        for (new, &old) in self.order.iter().enumerate() {
            self.inverse[old as usize] = new as u32;
        }
        // carry the history of pairs in contact over to the new indices, each block of old rows into its
        // own list (in parallel); which block a pair is in decides nothing but where it waits
        let rows = self.nlist.row_start.len().saturating_sub(1);
        let blocks = if Self::KEEPS_HISTORY { rows.div_ceil(CARRY_BLOCK) } else { 0 };
        if self.carry.len() < blocks {
            self.carry.resize_with(blocks, Vec::new);
        }
        if Self::KEEPS_HISTORY {
            let (nl, history, inverse) = (&self.nlist, &self.pair_history, &self.inverse);
            let lists = DisjointMut::new(&mut self.carry[..blocks]);
            for_each_task(self.team.as_ref(), blocks, &|b| {
                // SAFETY: one list per task
                let list = unsafe { &mut lists.range(b, b + 1)[0] };
                // filled as a local and put back (the lists' headers share cache lines between tasks)
                let mut out = std::mem::take(list);
                out.clear();
                let zero = History::<T, R>::default();
                for i in b * CARRY_BLOCK..((b + 1) * CARRY_BLOCK).min(rows) {
                    for p in nl.row_start[i] as usize..nl.row_start[i + 1] as usize {
                        let h = history[p];
                        if h != zero {
                            let (a, b) = (inverse[i], inverse[nl.pair_j[p] as usize]);
                            out.push((a.min(b), a.max(b), h));
                        }
                    }
                }
                *list = out;
            });
        }
        if !self.wall_memory.is_empty() {
            // wall-contact histories follow their spheres (few: those touching a wall), sorted back
            // into sphere, wall, slot order, which is unique (no allocation: an unstable sort)
            self.wall_carry.clear();
            for m in self.wall_memory.iter_mut().flat_map(|c| c.last.drain(..)) {
                self.wall_carry.push(WallMemory { sphere: self.inverse[m.sphere as usize], ..m });
            }
            self.wall_carry.sort_unstable_by_key(|m| (m.sphere, m.wall, m.slot));
            let chunk = particle_chunk(n);
            for m in &self.wall_carry {
                self.wall_memory[m.sphere as usize / chunk].last.push(*m);
            }
        }
        self.world.particles.permute(&self.order, &mut self.permute_scratch, self.team.as_ref());
        // the spheres are reordered: every clearance is forgotten (the wall pass sizes the array afresh)
        self.wall_skip.clear();
        self.nlist.build_sorted(&self.world.particles.pos, &self.world.particles.radius, particle_chunk(n), self.team.as_ref());
        let pairs = self.nlist.pair_count();
        crate::neighbour::reserve_with_headroom(&mut self.pair_history, pairs);
        self.pair_history.resize(pairs, Default::default());
        let history = DisjointMut::new(&mut self.pair_history);
        // every listed pair starts with no history (in parallel: a serial fill is Amdahl's share)
        const FILL_BLOCK: usize = 4096;
        for_each_task(self.team.as_ref(), pairs.div_ceil(FILL_BLOCK), &|b| {
            let (lo, hi) = (b * FILL_BLOCK, ((b + 1) * FILL_BLOCK).min(pairs));
            // SAFETY: each task its own range
            unsafe { history.range(lo, hi).fill(Default::default()) };
        });
        let (nl, carry) = (&self.nlist, &self.carry[..blocks]);
        for_each_task(self.team.as_ref(), blocks, &|b| {
            for &(a, b, h) in &carry[b] {
                // a pair that left the list is farther apart than the skin: not in contact
                if let Some(p) = nl.find(a, b) {
                    // SAFETY: a pair is listed once, so no two tasks write the same entry
                    unsafe { history.range(p, p + 1)[0] = h };
                }
            }
        });
        self.times.neighbours += t0.elapsed().as_secs_f64();
    }

    /// Contact forces and torques on every particle, and the walls' reactions; then, with `kick`, the
    /// particles' closing half kick. `moved`: whether the drift took a particle past half the skin
    /// (`None`: find out).
    /// `account`: the step's own evaluation, whose contacts the surface accounts count (not a priming one).
    fn compute_forces(&mut self, moved: Option<bool>, kick: Option<f64>, then_drift: bool, account: bool) {
        let moved = moved.unwrap_or_else(|| self.nlist.needs_rebuild(&self.world.particles.pos));
        if moved || self.nlist.build_positions().len() != self.world.particles.len() {
            self.rebuild();
        }
        let t0 = Instant::now();
        let account = account && self.record_surfaces && !self.world.walls.is_empty();
        let (pair_stats, wall_stats) = self.force_pass(kick, then_drift, account);
        if account {
            // the chunks' events in chunk order: the same sums whatever the thread count
            if let Some(s) = self.surfaces.as_mut() {
                for c in &self.surface_events {
                    s.add_events(&c.events, self.dt);
                    for (w, t) in c.whole.iter().enumerate() {
                        s.walls[w][0].merge(&t.0);
                    }
                }
                s.seconds += self.dt;
                s.media_contact_work += pair_stats.contact_work;
            }
            self.onsets_unknown = false;
        }
        // the pair loop and the particle pass are interleaved: their wall time is split in proportion
        // to the time the tasks spent in each
        let elapsed = t0.elapsed().as_secs_f64();
        let busy = pair_stats.seconds + wall_stats.seconds;
        let wall_share = if busy > 0.0 { wall_stats.seconds / busy } else { 0.0 };
        if then_drift {
            self.drifted = Some(wall_stats.moved);
            self.forces_zeroed = true;
        }
        self.times.pair_forces += elapsed * (1.0 - wall_share);
        self.times.walls_and_kick += elapsed * wall_share;
        self.stats = StepStats {
            contacts: pair_stats.contacts,
            wall_contacts: wall_stats.contacts,
            max_overlap_ratio: pair_stats.max_overlap_ratio.max(wall_stats.max_overlap_ratio),
            dropped_wall_contacts: wall_stats.dropped,
        };
        self.max_overlap_since_check = self.max_overlap_since_check.max(self.stats.max_overlap_ratio);
        if !self.world.bodies.is_empty() {
            // the free parts' loads: the media's reaction on their walls (just summed) and their corners'
            // contacts with the other walls, which load those walls (before the container reads them)
            let w = &mut self.world;
            crate::world::body::evaluate(&mut w.bodies, &mut w.walls, w.gravity, &self.pairs);
        }
        if self.record_impacts {
            // over the chunks in order, then into the total, the same sums whatever the thread count
            let step = self.impact_partials.iter().fold(ImpactHistogram::default(), |mut a, b| {
                a.merge(b);
                a
            });
            self.impacts.merge(&step);
        }
        self.forces_current = true;
    }
    #[inline(always)]
    /// One pair's contact; with `account`, its damping and tangential work against the relative motion is
    /// added to `stats.contact_work` (the media-media share of the surface accounts' energy balance).
    #[allow(clippy::too_many_arguments)]
    fn pair_kernel(
        law: &ContactLaw<N, T, R>,
        table: &PairTable,
        p: ParticleView,
        i: usize,
        j: usize,
        history: &mut History<T, R>,
        dt: f64,
        account: bool,
        stats: &mut ChunkStats,
    ) -> Option<PairOut> {
        let d = p.pos[i] - p.pos[j];
        let dist2 = d.length_squared();
        let (ri, rj) = (p.radius[i], p.radius[j]);
        let rs = ri + rj;
        if dist2 >= rs * rs {
            *history = Default::default();
            return None;
        }
        let dist = dist2.sqrt();
        // 1/rs and 1/(1/m_i + 1/m_j) from one division (Montgomery's simultaneous inversion: q = 1/(x y)
        // gives 1/x = q y), which needs no distance: it runs beside the square root, and the effective
        // radius and mass are ready when the overlap is. The kernel waits on its chain of square roots
        // and divisions (distance, Hertz stiffness, damping, Coulomb cap); 1/dist, off that chain, is
        // a division of its own.
        let inv_mass_sum = p.inv_mass[i] + p.inv_mass[j];
        let q = 1.0 / (rs * inv_mass_sum);
        let n = d * (1.0 / dist);
        let overlap = rs - dist;
        stats.contacts += 1;
        // the ratio's division only when it may be a new largest (rarely)
        let r_min = ri.min(rj);
        if overlap > stats.max_overlap_ratio * r_min {
            stats.max_overlap_ratio = overlap / r_min;
        }
        let (ai, aj) = (ri - 0.5 * overlap, rj - 0.5 * overlap);
        let (wi, wj) = (p.omega[i], p.omega[j]);
        let k = ContactKinematics {
            n,
            overlap,
            r_eff: ri * rj * (q * inv_mass_sum),
            m_eff: q * rs,
            v_rel: p.vel[i] - p.vel[j] - (wi * ai + wj * aj).cross(n),
            w_rel: wi - wj,
            rolling_inertia: if R::ENABLED {
                // I + m R^2 = 7/5 m R^2 for a solid sphere
                let (ii, ij) = (1.4 * ri * ri / p.inv_mass[i], 1.4 * rj * rj / p.inv_mass[j]);
                ii * ij / (ii + ij)
            } else {
                0.0
            },
        };
        let resp = law.respond(history, table.get(p.material[i], p.material[j]), &k, dt);
        if account {
            let v_n = k.v_rel.dot(n);
            stats.contact_work -= ((resp.normal_force - resp.normal_elastic) * v_n + resp.tangential.dot(k.v_rel - n * v_n)) * dt;
        }
        let mut out = PairOut { force: resp.force, ..Default::default() };
        if T::ENABLED {
            let c = n.cross(resp.tangential);
            out.torque_i = c * -ai;
            out.torque_j = c * -aj;
        }
        if R::ENABLED {
            out.torque_i += resp.rolling_torque;
            out.torque_j -= resp.rolling_torque;
        }
        Some(out)
    }

    /// The pair loop and the per-particle pass; returns the stats of each.
    ///
    /// The pair loop runs over the neighbour list's chunks of rows, by fixed domains or, for a short
    /// list, colour by colour. The per-particle pass runs in chunks of `particle_chunk(n)` particles: each
    /// particle's wall contacts; then, with `kick`, the closing half kick of velocity Verlet, and with
    /// `then_drift` the next step's opening half kick and drift. With domains, a particle chunk runs in
    /// the same task as the last pair chunk that writes it, right after it (while its particles are in
    /// cache, and with no loop of its own). Either way each particle's sums, and each particle chunk's
    /// wall reactions, are made in one fixed order, so the results are the same for any thread count.
    fn force_pass(&mut self, kick: Option<f64>, then_drift: bool, account: bool) -> (ChunkStats, ChunkStats) {
        let n = self.world.particles.len();
        let nw = self.world.walls.len();
        let stride = nw.max(1);
        let chunk = particle_chunk(n);
        let part_chunks = n.div_ceil(chunk);
        let pair_chunks = self.nlist.chunk_start.len().saturating_sub(1);
        self.wall_partials.clear();
        self.wall_partials.resize(part_chunks * stride, WallPartial::default());
        if self.wall_skip.len() != n * stride {
            // emptied by a neighbour rebuild or a restored state: every sphere queries its walls once
            self.wall_skip.clear();
            self.wall_skip.resize(n * stride, WallSkip::QUERY);
        }
        self.wall_frames.clear();
        self.wall_frames.extend(self.world.walls.iter().map(|w| {
            let to_world = glam::DMat3::from_quat(w.state.rotation);
            WallFrame { to_world, to_local: to_world.transpose(), turned: w.state.rotation != glam::DQuat::IDENTITY }
        }));
        // one slot per chunk, each written by its chunk (no reset needed)
        self.pair_stats.resize(pair_chunks, ChunkStats::default());
        self.particle_stats.resize(part_chunks, ChunkStats::default());
        let zero_first = !std::mem::take(&mut self.forces_zeroed);
        #[cfg(not(test))]
        let fused = true;
        #[cfg(test)]
        let fused = !self.unfused;
        let team = self.team.as_ref();
        let (law, table, dt, nl) = (&self.law, &self.pairs, self.dt, &self.nlist);
        let (walls, frames) = (&self.world.walls, &self.wall_frames);
        // wall-contact memory: the law's history, or the contacts alone for surface accounting's onsets
        let keeps = !self.wall_memory.is_empty() && nw > 0;
        let record = self.record_impacts && Self::KEEPS_HISTORY && keeps;
        if account {
            self.surface_events.resize_with(part_chunks, Default::default);
            for c in &mut self.surface_events {
                c.events.clear();
                c.whole.clear();
                c.whole.resize(nw, Default::default());
            }
        }
        let onsets_known = !self.onsets_unknown;
        self.impact_partials.clear();
        if record {
            self.impact_partials.resize(part_chunks, ImpactHistogram::default());
        }
        let gravity = self.world.gravity;
        let reference = nl.build_positions();
        let lim2 = 0.25 * nl.skin * nl.skin;
        let Particles { pos, vel, omega, force, torque, radius, inv_mass, inv_inertia, material, .. } = &mut self.world.particles;
        let (radius, material, inv_mass, inv_inertia) = (&*radius, &*material, &*inv_mass, &*inv_inertia);
        let (xs, vs, ws) = (DisjointMut::new(pos), DisjointMut::new(vel), DisjointMut::new(omega));
        let (fs, ts) = (DisjointMut::new(force), DisjointMut::new(torque));
        let hist = DisjointMut::new(&mut self.pair_history);
        let (mems, sks, pas) = (DisjointMut::new(&mut self.wall_memory), DisjointMut::new(&mut self.wall_skip), DisjointMut::new(&mut self.wall_partials));
        let (pair_out, part_out) = (DisjointMut::new(&mut self.pair_stats), DisjointMut::new(&mut self.particle_stats));
        let impact_out = DisjointMut::new(&mut self.impact_partials);
        let event_out = DisjointMut::new(&mut self.surface_events);
        // Every `range` below is of what one task alone touches while the loop runs (SAFETY): a
        // particle chunk's own particles; the forces and torques of a pair chunk's window up to its
        // domain's end (chunks running together write disjoint ones) and its own pairs' histories; one
        // stats slot and one wall memory per chunk, each run once; a domain's crossing shares. Every
        // `read` is of positions and velocities no task writes while the loop runs: a particle chunk
        // runs only when no pair chunk still to run reads or writes it (see the domains below). All the
        // slices outlive the pass.
        if zero_first {
            for_each_task(team, part_chunks, &|c| {
                let (lo, hi) = (c * chunk, ((c + 1) * chunk).min(n));
                // SAFETY: see above
                unsafe {
                    fs.range(lo, hi).fill(DVec3::ZERO);
                    ts.range(lo, hi).fill(DVec3::ZERO);
                }
            });
        }
        // Pair chunk c; with `cross`, rows' partners from `limit` on belong to the next domain, whose task
        // may be reading them: their shares go to `buf` instead of their spheres (see the domains below)
        let pair_chunk = |c: usize, cross: Option<(usize, &mut CrossingSink)>| {
            let started = Instant::now();
            let mut s = ChunkStats::default();
            let (lo, hi) = (nl.chunk_start[c] as usize, nl.chunk_start[c + 1] as usize);
            let (w0, w1) = nl.chunk_window(c);
            let (limit, mut buf) = match cross {
                Some((limit, buf)) => (limit.clamp(hi, w1), Some(buf)),
                None => (w1, None),
            };
            let (p0, p1) = (nl.row_start[lo] as usize, nl.row_start[hi] as usize);
            // SAFETY: see above
            let (x, v, w, f, t, hist) =
                unsafe { (xs.read(w0, w1), vs.read(w0, w1), ws.read(w0, w1), fs.range(w0, limit), ts.range(w0, limit), hist.range(p0, p1)) };
            let view = ParticleView { pos: x, vel: v, omega: w, radius: &radius[w0..w1], inv_mass: &inv_mass[w0..w1], material: &material[w0..w1] };
            #[cfg(target_arch = "x86_64")]
            let prefetch = nl.reach >= PREFETCH_REACH;
            for i in lo..hi {
                let li = i - w0;
                #[cfg(target_arch = "x86_64")]
                if prefetch && i + PREFETCH_ROWS < hi {
                    // the partner farthest ahead of a row a few rows on: its particle, read for the first
                    // time this step, is not in cache when the list reaches far (see `PREFETCH_REACH`)
                    let r = i + PREFETCH_ROWS;
                    let (a, b) = (nl.row_start[r] as usize, nl.row_start[r + 1] as usize);
                    if b > a {
                        let lj = nl.pair_j[b - 1] as usize - w0;
                        let line = |ptr: *const u8| {
                            // SAFETY: a prefetch is only a hint; it never faults, whatever the address
                            unsafe { std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(ptr as *const i8) }
                        };
                        // addresses only (never read through): the partner may lie past `limit`
                        line(x.as_ptr().wrapping_add(lj) as *const u8);
                        line(v.as_ptr().wrapping_add(lj) as *const u8);
                        line(w.as_ptr().wrapping_add(lj) as *const u8);
                        line(f.as_ptr().wrapping_add(lj) as *const u8);
                        line(t.as_ptr().wrapping_add(lj) as *const u8);
                        line(radius.as_ptr().wrapping_add(w0 + lj) as *const u8);
                        line(inv_mass.as_ptr().wrapping_add(w0 + lj) as *const u8);
                    }
                }
                let (a, mut b) = (nl.row_start[i] as usize, nl.row_start[i + 1] as usize);
                let end = b;
                if buf.is_some() {
                    // the row's partners are ascending: those of the next domain are its tail
                    while b > a && nl.pair_j[b - 1] as usize >= limit {
                        b -= 1;
                    }
                }
                // i's sums stay in registers over its row (j > i never aliases i)
                let (mut fi, mut ti) = (f[li], t[li]);
                for p in a..b {
                    let lj = nl.pair_j[p] as usize - w0;
                    if let Some(o) = Self::pair_kernel(law, table, view, li, lj, &mut hist[p - p0], dt, account, &mut s) {
                        fi += o.force;
                        f[lj] -= o.force;
                        if T::ENABLED || R::ENABLED {
                            ti += o.torque_i;
                            t[lj] += o.torque_j;
                        }
                    }
                }
                if let Some(buf) = buf.as_deref_mut() {
                    for p in b..end {
                        let j = nl.pair_j[p];
                        if let Some(o) = Self::pair_kernel(law, table, view, li, j as usize - w0, &mut hist[p - p0], dt, account, &mut s) {
                            fi += o.force;
                            if T::ENABLED || R::ENABLED {
                                ti += o.torque_i;
                            }
                            buf.push(j, o.force, o.torque_j);
                        }
                    }
                }
                f[li] = fi;
                t[li] = ti;
            }
            s.seconds = started.elapsed().as_secs_f64();
            // SAFETY: see above
            unsafe { pair_out.range(c, c + 1)[0] = s };
        };
        let particle_chunk = |c: usize| {
            let started = Instant::now();
            let (lo, hi) = (c * chunk, ((c + 1) * chunk).min(n));
            // SAFETY: see above
            let (pos, vel, omega, force, torque, skips, partial) = unsafe {
                (
                    xs.range(lo, hi),
                    vs.range(lo, hi),
                    ws.range(lo, hi),
                    fs.range(lo, hi),
                    ts.range(lo, hi),
                    sks.range(lo * stride, hi * stride),
                    pas.range(c * stride, (c + 1) * stride),
                )
            };
            let mut s = ChunkStats::default();
            // SAFETY: see above
            let mut impacts = if record { Some(unsafe { &mut impact_out.range(c, c + 1)[0] }) } else { None };
            // SAFETY: see above
            let mut memory = if keeps { Some(unsafe { &mut mems.range(c, c + 1)[0] }) } else { None };
            // SAFETY: see above
            let mut events = if account { Some(unsafe { &mut event_out.range(c, c + 1)[0] }) } else { None };
            if let Some(m) = memory.as_deref_mut() {
                m.next.clear();
            }
            // where the next (sphere, wall) pair's histories start in last step's list
            let mut cursor = 0;
            let mut buf = ContactBuf::default();
            // a sphere's centre in a wall's frame (matrices per wall and step: cheaper per sphere than
            // turning by the quaternion)
            let to_local = |x: DVec3, w: usize| {
                let (frame, wall) = (&frames[w], &walls[w]);
                if frame.turned { frame.to_local * (x - wall.state.translation) } else { x - wall.state.translation }
            };
            // First the (sphere, wall) pairs that may touch, a batch at a time, in sphere-then-wall order:
            // a short loop over every sphere (most are clear of every wall), then the contacts of the
            // batch, in the same order as sphere by sphere
            let mut near = [(0u32, 0u32); NEAR_BATCH];
            let (mut sk, mut sw) = (0, 0);
            while nw > 0 && sk < hi - lo {
                let mut m = 0;
                while sk < hi - lo && m < NEAR_BATCH {
                    // a positive slack is only ever stored with no contact (and so no history kept)
                    if !skips[sk * stride + sw].clear(to_local(pos[sk], sw)) {
                        near[m] = (sk as u32, sw as u32);
                        m += 1;
                    }
                    sw += 1;
                    if sw == nw {
                        (sk, sw) = (sk + 1, 0);
                    }
                }
                for &(k, w) in &near[..m] {
                    let (k, w) = (k as usize, w as usize);
                    let g = lo + k;
                    let (r, wall, to_world) = (radius[g], &walls[w], &frames[w].to_world);
                    let local = to_local(pos[k], w);
                    let skip = &mut skips[k * stride + w];
                    buf.clear();
                    let clearance = wall.shape.contacts(local, r, &mut buf);
                    *skip = WallSkip::new(local, clearance, r);
                    // this pair's histories of last step: the run at the cursor. A pair with histories
                    // is queried every step (it stores no positive slack), so nothing is passed over; if
                    // something were, it is kept as it is
                    let mine = match memory.as_deref_mut() {
                        Some(m) => {
                            let at = (g as u32, w as u32);
                            while m.last.get(cursor).is_some_and(|e| (e.sphere, e.wall) < at) {
                                m.next.push(m.last[cursor]);
                                cursor += 1;
                            }
                            let start = cursor;
                            while m.last.get(cursor).is_some_and(|e| (e.sphere, e.wall) == at) {
                                cursor += 1;
                            }
                            &m.last[start..cursor]
                        }
                        None => &[],
                    };
                    if buf.is_empty() {
                        continue;
                    }
                    s.dropped += buf.dropped;
                    // an impact: the sphere touched no feature of this wall the step before
                    let begins = mine.is_empty() && onsets_known;
                    // the histories of the contacts found, by the contact's key (a contact's slot may
                    // move when the set changes)
                    let known: [Option<History<T, R>>; MAX_CONTACTS_PER_WALL] = std::array::from_fn(|ci| {
                        let wc = buf.as_slice().get(ci)?;
                        mine.iter().find(|e| e.key == wc.key).map(|e| e.history)
                    });
                    for (ci, wc) in buf.as_slice().iter().enumerate() {
                        let known = known[ci];
                        let onset = known.is_none();
                        let mut h = known.unwrap_or_default();
                        let nrm = *to_world * wc.normal;
                        let point = wall.state.translation + *to_world * wc.point;
                        let a = r - wc.overlap;
                        let wv = omega[k];
                        let kin = ContactKinematics {
                            n: nrm,
                            overlap: wc.overlap,
                            r_eff: r,
                            m_eff: 1.0 / inv_mass[g],
                            v_rel: vel[k] - (wv * a).cross(nrm) - wall.velocity_at(point),
                            w_rel: wv - wall.state.angular_velocity,
                            rolling_inertia: 1.4 * r * r / inv_mass[g],
                        };
                        s.contacts += 1;
                        s.max_overlap_ratio = s.max_overlap_ratio.max(wc.overlap / r);
                        let resp = law.respond(&mut h, table.get(material[g], wall.material), &kin, dt);
                        if let Some(ev) = events.as_deref_mut() {
                            let e = surface_event(w, &wall.shape, wc.key, begins && ci == 0, &kin, &resp, dt);
                            // an analytic wall is one cell: summed here, in the chunk's order
                            match wall.shape {
                                crate::geometry::WallShape::Mesh(_) => ev.events.push(e),
                                _ => ev.whole[w].0.add(&e, dt),
                            }
                        }
                        if let Some(impacts) = impacts.as_deref_mut() {
                            if onset {
                                impacts.add_impact((-kin.v_rel.dot(nrm)).max(0.0));
                            }
                            impacts.add_force(resp.normal_force.abs());
                        }
                        force[k] += resp.force;
                        let mut tq = DVec3::ZERO;
                        if T::ENABLED {
                            tq = nrm.cross(resp.tangential) * -a;
                        }
                        if R::ENABLED {
                            tq += resp.rolling_torque;
                        }
                        torque[k] += tq;
                        // reaction on the wall, moment about its origin
                        let pw = &mut partial[w];
                        pw.force -= resp.force;
                        pw.moment -= (point - wall.state.translation).cross(resp.force);
                        if R::ENABLED {
                            pw.moment -= resp.rolling_torque;
                        }
                        if let Some(m) = memory.as_deref_mut() {
                            m.next.push(WallMemory { sphere: g as u32, wall: w as u32, slot: ci as u32, key: wc.key, history: h });
                        }
                    }
                }
            }
            if let Some(m) = memory {
                m.next.extend_from_slice(&m.last[cursor..]);
                std::mem::swap(&mut m.last, &mut m.next);
            }
            // the kicks in a loop of their own, after every wall contact of the chunk: a short loop apart
            // from the wall code (3 % faster than inside its loop); each particle's sums are the same
            if let Some(h) = kick {
                for k in 0..hi - lo {
                    let g = lo + k;
                    // the same expression as `integrate::kick_drift`, so that a fused step is bit for bit
                    // the unfused one
                    let (dv, dw) = integrate::half_kick(force[k], torque[k], inv_mass[g], inv_inertia[g], gravity, h);
                    vel[k] += dv;
                    omega[k] += dw;
                    if then_drift {
                        // the next step's opening half kick (the same forces) and its drift, while the
                        // particle is in cache (velocity Verlet, as `kick_drift`)
                        vel[k] += dv;
                        omega[k] += dw;
                        pos[k] += vel[k] * dt;
                        s.moved |= (pos[k] - reference[g]).length_squared() > lim2;
                        // used for the last time: zeroed here for the next pair pass (one pass less)
                        force[k] = DVec3::ZERO;
                        torque[k] = DVec3::ZERO;
                    }
                }
            }
            s.seconds = started.elapsed().as_secs_f64();
            // SAFETY: see above
            unsafe { part_out.range(c, c + 1)[0] = s };
        };
        let k = nl.colours.max(1); // 0 before the first build (no particles)
        let domains = pair_domains(nl);
        if domains >= 2 {
            // Fixed domains of at least 2k chunks (their number depends on the list, not on the threads),
            // in two loops a step whatever k is. First each domain's pair chunks, in order: a chunk's
            // window reaches the next k - 1 chunks, so the rows of a domain's last k - 1 chunks reach into
            // the next domain's first k - 1 (its head). Those rows' shares for the head's spheres are
            // kept in the domain's room of `Crossings` instead: each sphere's force is written by its own domain's
            // task alone, and the spheres read across a boundary are only read while the loop runs. The
            // second loop adds each domain's head its previous domain's shares, in the order they were
            // made, and finishes the head's particle chunks (kicks them), on the thread that owns them.
            // (Written straight into the head by the other thread, its spheres' forces went to and fro
            // between the cores every step: 1.8 % slower at 10^4 on two threads, docs/performance.md.)
            //
            // Pair chunk c is written (and read) by chunks c - k + 1 ..= c, so its particles are final
            // once chunk c has run, if chunks c - k + 1 .. c ran before it in the same task: in the first
            // loop from a domain's chunk k - 1 on; the head's after the second loop's shares. Each
            // particle's sum runs over its chunks in one fixed order (a head's previous domain's shares
            // after its own domain's). Domain 0, which has no previous domain, also finishes its head in
            // the second loop, so that both loops have one task per domain of about the same work. Pair
            // chunks are whole particle chunks (`cut_chunks`).
            debug_assert!(nl.chunk_start[..pair_chunks].iter().all(|&s| (s as usize).is_multiple_of(chunk)));
            let bound = |d: usize| d * pair_chunks / domains;
            let particles_of = |c: usize| {
                if fused { nl.chunk_start[c] as usize / chunk..(nl.chunk_start[c + 1] as usize).div_ceil(chunk) } else { 0..0 }
            };
            let cr = &mut self.crossings;
            if cr.made.len() != domains || cr.sized_for != nl.builds {
                // room for every listed pair that crosses (nothing to allocate inside the loop), counted
                // once per list: a row's partners are ascending, so its crossing ones are its last
                cr.start.clear();
                cr.start.push(0);
                for d in 0..domains {
                    let crossing: usize = if d + 1 < domains {
                        let limit = nl.chunk_start[bound(d + 1)] as usize;
                        (nl.chunk_start[bound(d + 1) + 1 - k] as usize..limit)
                            .map(|i| {
                                let row = &nl.pair_j[nl.row_start[i] as usize..nl.row_start[i + 1] as usize];
                                row.iter().rev().take_while(|&&j| j as usize >= limit).count()
                            })
                            .sum()
                    } else {
                        0
                    };
                    cr.start.push(cr.start[d] + crossing);
                }
                cr.made.resize(domains, 0);
                cr.sphere.resize(cr.start[domains], 0);
                cr.sized_for = nl.builds;
            }
            let total = cr.start[domains];
            let vectors = self.permute_scratch.vectors();
            if vectors.len() < 2 * total {
                vectors.resize(2 * total, DVec3::ZERO);
            }
            let (start, spheres, shares, made) = (&cr.start, DisjointMut::new(&mut cr.sphere), DisjointMut::new(vectors), DisjointMut::new(&mut cr.made));
            for_each_task(team, domains, &|d| {
                let next = (d + 1 < domains).then(|| nl.chunk_start[bound(d + 1)] as usize);
                let (a, b) = (start[d], start[d + 1]);
                // SAFETY: a domain's room is written by its own task of this loop alone
                let mut sink = next.map(|_| unsafe { CrossingSink { sphere: spheres.range(a, b), shares: shares.range(2 * a, 2 * b), made: 0 } });
                for c in bound(d)..bound(d + 1) {
                    let cross = match (next, sink.as_mut()) {
                        (Some(limit), Some(s)) if c + k > bound(d + 1) => Some((limit, s)),
                        _ => None,
                    };
                    pair_chunk(c, cross);
                    if c >= bound(d) + k - 1 {
                        particles_of(c).for_each(particle_chunk);
                    }
                }
                // SAFETY: as above
                unsafe { made.range(d, d + 1)[0] = sink.map_or(0, |s| s.made) };
            });
            for_each_task(team, domains, &|d| {
                let head = bound(d)..bound(d) + k - 1;
                if d > 0 {
                    let (lo, hi) = (nl.chunk_start[head.start] as usize, nl.chunk_start[head.end] as usize);
                    // SAFETY: the previous domain's room, written in the first loop; the head's spheres
                    // are this task's alone
                    let (a, m) = (start[d - 1], unsafe { made.read(d - 1, d)[0] });
                    let (sphere, share, f, t) = unsafe { (spheres.read(a, a + m), shares.read(2 * a, 2 * (a + m)), fs.range(lo, hi), ts.range(lo, hi)) };
                    for (&j, s) in sphere.iter().zip(share.chunks_exact(2)) {
                        let l = j as usize - lo;
                        f[l] -= s[0];
                        if T::ENABLED || R::ENABLED {
                            t[l] += s[1];
                        }
                    }
                }
                head.for_each(|c| particles_of(c).for_each(particle_chunk));
            });
            if !fused {
                for_each_task(team, part_chunks, &particle_chunk);
            }
        } else {
            // too few chunks for domains: colour by colour, then the particles
            for colour in 0..k.min(pair_chunks) {
                for_each_task(team, (pair_chunks - colour).div_ceil(k), &|t| pair_chunk(colour + t * k, None));
            }
            for_each_task(team, part_chunks, &particle_chunk);
        }
        // the stats, and the walls' reactions, summed over the chunks in order
        let sum = |stats: &[ChunkStats]| stats.iter().fold(ChunkStats::default(), |a, b| a.merge(*b));
        let (pair_stats, particle_stats) = (sum(&self.pair_stats), sum(&self.particle_stats));
        for (w, wall) in self.world.walls.iter_mut().enumerate() {
            let mut f = DVec3::ZERO;
            let mut t = DVec3::ZERO;
            for c in 0..part_chunks {
                f += self.wall_partials[c * stride + w].force;
                t += self.wall_partials[c * stride + w].moment;
            }
            wall.state.reaction_force = f;
            wall.state.reaction_torque = t;
        }
        (pair_stats, particle_stats)
    }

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
        for w in &mut self.world.walls {
            w.apply_motion(self.world.time);
        }
        let (machine, walls, t) = (&self.world.machine, &mut self.world.walls, self.world.time);
        machine.place_walls(walls, t);
        for b in &self.world.bodies {
            b.place(&mut self.world.walls[b.wall]);
        }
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

/// One contact step of a sphere on wall `w` for the surface accounts (see [`crate::surface`] for the
/// definitions): the triangle that holds the contact's feature, and this step's impact energy (when the
/// contact `begins`), normal force, dissipated normal work, sliding work and Archard load-distance.
#[inline]
fn surface_event(
    w: usize,
    shape: &crate::geometry::WallShape,
    key: u32,
    begins: bool,
    kin: &ContactKinematics,
    resp: &crate::contact::ContactResponse,
    dt: f64,
) -> SurfaceEvent {
    let v_n = kin.v_rel.dot(kin.n);
    let slip = kin.v_rel - kin.n * v_n;
    let cell = match shape {
        crate::geometry::WallShape::Mesh(m) => m.triangle_of_key(key),
        _ => 0,
    };
    SurfaceEvent {
        wall: w as u32,
        cell,
        onset: begins,
        // the approach speed (v_n < 0 approaching; a contact found already separating brings none)
        impact_energy: if begins { 0.5 * kin.m_eff * v_n.min(0.0).powi(2) } else { 0.0 },
        normal_force: resp.normal_force,
        dissipated: -(resp.normal_force - resp.normal_elastic) * v_n * dt,
        sliding: if resp.sliding { resp.tangential.dot(slip).abs() * dt } else { 0.0 },
        tangential: -resp.tangential.dot(slip) * dt,
        load_slide: resp.normal_force.max(0.0) * slip.length() * dt,
    }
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

impl<N: NormalModel, T: TangentialModel, R: RollingModel> Stepper for Engine<N, T, R> {
    fn step_n(&mut self, n: u64) -> Result<()> {
        // the workers spin through the batch, so a parallel loop costs no wake-up
        if let Some(t) = &self.team {
            t.spin(true);
        }
        let mut r = Ok(());
        for k in 0..n {
            // fused drifts only inside the batch, and never into a guard check, so that the state a caller
            // or a check sees is always a whole step's
            let fuse = k + 1 < n && !(self.world.step + 1).is_multiple_of(self.guard.check_every);
            self.step_inner(fuse);
            if self.world.step.is_multiple_of(self.guard.check_every) {
                r = self.check_guards();
                if r.is_err() {
                    break;
                }
            }
        }
        if let Some(t) = &self.team {
            t.spin(false);
        }
        r
    }
    fn world(&self) -> &World {
        &self.world
    }
    fn stats(&self) -> StepStats {
        self.stats
    }
    fn law_name(&self) -> String {
        self.law.name()
    }
    fn dt(&self) -> f64 {
        self.dt
    }
    fn neighbour_builds(&self) -> u64 {
        self.nlist.builds
    }
    fn neighbour_pairs(&self) -> usize {
        self.nlist.pair_count()
    }
    fn stage_times(&self) -> StageTimes {
        self.times
    }
    fn record_impacts(&mut self, on: bool) -> ImpactHistogram {
        self.record_impacts = on;
        self.impacts
    }
    fn record_surfaces(&mut self, on: bool) {
        self.record_surfaces = on;
        if on && self.surfaces.is_none() {
            let cells = self.world.walls.iter().map(|w| match &w.shape {
                crate::geometry::WallShape::Mesh(m) => m.triangles.len(),
                _ => 1,
            });
            self.surfaces = Some(SurfaceAccounts::new(cells));
        }
        if on && self.wall_memory.is_empty() && !self.world.walls.is_empty() {
            // a law without history keeps no wall memory of its own: the contacts alone, for the onsets
            let n = self.world.particles.len();
            self.wall_memory.resize_with(n.div_ceil(particle_chunk(n)), Default::default);
            self.onsets_unknown = true;
        }
    }
    fn surfaces(&self) -> Option<&SurfaceAccounts> {
        self.surfaces.as_ref()
    }
    fn reset_surfaces(&mut self) {
        if let Some(s) = self.surfaces.as_mut() {
            s.reset();
        }
    }
    fn save_state(&self) -> Vec<u8> {
        // the wall-contact histories as a dense table of n x walls x MAX_CONTACTS_PER_WALL slots (the
        // checkpoint format from before they were kept sparse)
        let (nw, n) = (self.world.walls.len(), self.world.particles.len());
        let mut slots: Vec<(u32, History<T, R>)> =
            if self.wall_memory.is_empty() { Vec::new() } else { vec![(EMPTY, Default::default()); n * nw * MAX_CONTACTS_PER_WALL] };
        for m in self.wall_memory.iter().flat_map(|c| &c.last) {
            slots[(m.sphere as usize * nw + m.wall as usize) * MAX_CONTACTS_PER_WALL + m.slot as usize] = (m.key, m.history);
        }
        let histories = postcard::to_allocvec(&(&self.pair_history, &slots)).expect("histories serialise");
        let w = &self.world;
        let state = EngineState {
            law: self.law.name(),
            particles: w.particles.clone(),
            walls: w.walls.iter().map(|x| x.state).collect(),
            machine: w.machine.clone(),
            time: w.time,
            step: w.step,
            time_origin: self.time_origin,
            step_origin: self.step_origin,
            dt: self.dt,
            build_positions: self.nlist.build_positions().to_vec(),
            histories,
            forces_current: self.forces_current,
            max_overlap_since_check: self.max_overlap_since_check,
            record_impacts: self.record_impacts,
            impacts: self.impacts.to_parts(),
            stats: self.stats,
            surfaces: self.surfaces.clone(),
            record_surfaces: self.record_surfaces,
            bodies: w.bodies.clone(),
        };
        postcard::to_allocvec(&state).expect("engine state serialises")
    }
    fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
        let bad = |problem: String| {
            Error::invalid("--resume", "checkpoint", problem, "resume with the scene (and --set values) of the run that wrote the checkpoint")
        };
        let st: EngineState = postcard::from_bytes(bytes).map_err(|e| bad(format!("the engine state does not decode: {e}")))?;
        if st.law != self.law.name() {
            return Err(bad(format!("written with contact law `{}`, this scene uses `{}`", st.law, self.law.name())));
        }
        if st.walls.len() != self.world.walls.len() {
            return Err(bad(format!("written with {} walls, this scene has {}", st.walls.len(), self.world.walls.len())));
        }
        if st.dt != self.dt {
            return Err(bad(format!("written with dt = {:e} s, this scene's dt is {:e} s", st.dt, self.dt)));
        }
        let (pair_history, slots): (Vec<History<T, R>>, Vec<(u32, History<T, R>)>) =
            postcard::from_bytes(&st.histories).map_err(|e| bad(format!("the contact histories do not decode: {e}")))?;
        st.particles.check(self.pairs.material_count()).map_err(&bad)?;
        let n = st.particles.len();
        if st.build_positions.iter().any(|p| p.is_nan() || p.abs().max_element() > crate::scene::MAX_COORDINATE) {
            return Err(bad("its neighbour list was built at absurd positions".into()));
        }
        self.world.particles = st.particles;
        for (w, s) in self.world.walls.iter_mut().zip(&st.walls) {
            w.state = *s;
        }
        st.machine.check_like(&self.world.machine).map_err(&bad)?;
        if st.walls.iter().any(|w| !(w.rotation.is_finite() && w.translation.is_finite() && w.velocity.is_finite() && w.angular_velocity.is_finite())) {
            return Err(bad("its wall poses are not finite".into()));
        }
        self.world.machine = st.machine;
        self.world.time = st.time;
        self.world.step = st.step;
        self.time_origin = st.time_origin;
        self.step_origin = st.step_origin;
        self.max_radius = self.world.particles.radius.iter().cloned().fold(0.0, f64::max);
        // the neighbour list as it was built: same positions in cell order give the same list
        self.nlist = NeighbourList::new(self.nlist.skin);
        self.wall_skip.clear();
        if st.build_positions.len() == n && n > 0 {
            let order = self.nlist.cell_order(&st.build_positions, self.max_radius);
            if order.iter().enumerate().any(|(k, &o)| o as usize != k) {
                return Err(bad("its particles are not in the cell order of their neighbour list".into()));
            }
            self.nlist.build_sorted(&st.build_positions, &self.world.particles.radius, particle_chunk(n), self.team.as_ref());
            if pair_history.len() != self.nlist.pair_count() {
                return Err(bad("its contact histories do not match its neighbour list".into()));
            }
            self.pair_history = pair_history;
        }
        let nw = self.world.walls.len();
        if (Self::KEEPS_HISTORY && nw > 0) || !slots.is_empty() {
            if slots.len() != n * nw * MAX_CONTACTS_PER_WALL {
                return Err(bad("its wall-contact histories do not match the particles and walls".into()));
            }
            self.wall_memory.clear();
            let chunk = particle_chunk(n);
            self.wall_memory.resize_with(n.div_ceil(chunk), Default::default);
            // in index order, which is sphere, wall, slot order
            for (at, &(key, history)) in slots.iter().enumerate().filter(|(_, s)| s.0 != EMPTY) {
                let (sphere, wall, slot) = (at / (nw * MAX_CONTACTS_PER_WALL), at / MAX_CONTACTS_PER_WALL % nw, at % MAX_CONTACTS_PER_WALL);
                let m = WallMemory { sphere: sphere as u32, wall: wall as u32, slot: slot as u32, key, history };
                self.wall_memory[sphere / chunk].last.push(m);
            }
        }
        self.forces_current = st.forces_current;
        self.max_overlap_since_check = st.max_overlap_since_check;
        self.record_impacts = st.record_impacts;
        self.impacts = ImpactHistogram::from_parts(&st.impacts).ok_or_else(|| bad("its impact statistics do not decode".into()))?;
        self.stats = st.stats;
        if let Some(s) = &st.surfaces {
            let fits = s.walls.len() == nw
                && s.walls.iter().zip(&self.world.walls).all(|(c, w)| {
                    c.len()
                        == match &w.shape {
                            crate::geometry::WallShape::Mesh(m) => m.triangles.len(),
                            _ => 1,
                        }
                });
            if !fits {
                return Err(bad("its surface accounts do not match this scene's walls".into()));
            }
        }
        if st.bodies.len() != self.world.bodies.len() || st.bodies.iter().zip(&self.world.bodies).any(|(a, b)| a.wall != b.wall) {
            return Err(bad("its free parts do not match this scene's".into()));
        }
        self.world.bodies = st.bodies;
        self.surfaces = st.surfaces;
        self.record_surfaces = st.record_surfaces;
        self.onsets_unknown = false;
        Ok(())
    }
    fn retune(&mut self, pairs: PairTable, dt: f64) {
        assert_eq!(pairs.material_count(), self.pairs.material_count(), "retune keeps the scene's materials");
        self.pairs = pairs;
        if dt != self.dt {
            // time is counted from the last change of dt (see advance_walls)
            self.time_origin = self.world.time;
            self.step_origin = self.world.step;
            self.dt = dt;
        }
        self.forces_current = false;
    }
    fn contact_forces(&self, min_force: f64, out: &mut Vec<ContactForce>) {
        let pos = &self.world.particles.pos;
        self.for_each_contact(|i, j, pair, overlap, r_eff, b| {
            let (f, _) = self.law.normal.elastic(pair, overlap, r_eff);
            if f >= min_force {
                out.push(ContactForce { a: pos[i], b, i: i as u32, j: j.map(|j| j as u32), force: f });
            }
        });
    }
    fn machine_mut(&mut self) -> &mut crate::machine::Machine {
        self.forces_current = false;
        &mut self.world.machine
    }
    fn contact_elastic_energy(&self) -> f64 {
        let mut e = 0.0;
        self.for_each_contact(|_, _, pair, overlap, r_eff, _| e += self.law.normal.potential(pair, overlap, r_eff));
        e
    }
    fn memory(&self) -> MemoryUse {
        use std::mem::size_of;
        let p = &self.world.particles;
        let v3 = size_of::<DVec3>();
        let particle_state = (p.pos.capacity() + p.vel.capacity() + p.omega.capacity() + p.force.capacity() + p.torque.capacity()) * v3
            + (p.radius.capacity() + p.inv_mass.capacity() + p.inv_inertia.capacity()) * 8
            + p.id.capacity() * 4
            + p.material.capacity() * 2;
        let neighbour_list = self.nlist.memory() + (self.order.capacity() + self.inverse.capacity()) * 4 + self.permute_scratch.memory();
        let scratch = self.wall_skip.capacity() * size_of::<WallSkip>()
            + self.wall_partials.capacity() * size_of::<WallPartial>()
            + (self.pair_stats.capacity() + self.particle_stats.capacity()) * size_of::<ChunkStats>()
            + self.impact_partials.capacity() * size_of::<ImpactHistogram>()
            + self.surface_events.iter().map(|c| c.events.capacity() * size_of::<SurfaceEvent>() + c.whole.capacity() * size_of::<WholeWall>()).sum::<usize>()
            + self.surfaces.as_ref().map_or(0, |s| s.walls.iter().map(Vec::capacity).sum::<usize>() * size_of::<crate::surface::CellTotals>())
            + (self.crossings.start.capacity() + self.crossings.made.capacity()) * size_of::<usize>()
            + self.crossings.sphere.capacity() * 4;
        let contact_history = self.pair_history.capacity() * size_of::<History<T, R>>()
            + (self.wall_memory.iter().map(|c| c.last.capacity() + c.next.capacity()).sum::<usize>() + self.wall_carry.capacity())
                * size_of::<WallMemory<History<T, R>>>()
            + self.wall_memory.capacity() * size_of::<ChunkWallMemory<History<T, R>>>()
            + self.carry.iter().map(Vec::capacity).sum::<usize>() * size_of::<(u32, u32, History<T, R>)>();
        MemoryUse { particle_state, neighbour_list, scratch, contact_history }
    }
}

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
            let world = crate::runner::build_world(&scene).unwrap();
            let law = ContactLaw { normal: Hertz, tangential: MindlinHistory, rolling: RollingOff, attractive: scene.contact.attractive };
            let ts = &scene.time_step;
            let mut e = Engine::new(law, world, scene.pairs.clone(), ts.dt, ts.integrator, scene.skin, scene.guard, threads);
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
