//! The DEM step in wgpu compute shaders (`shaders/dem*.wgsl`), a second backend of [`Stepper`].
//!
//! What runs where: everything of a step runs on the device (single precision, positions as hi + lo pairs,
//! see the shader's notes), up to `MAX_BATCH` steps in one submission: the half kicks and drift of velocity
//! Verlet, binning into a compact grid of cells of one sphere diameter (a counting sort: counts by atomics, a
//! prefix scan into each cell's start, one slot per sphere, then each cell's few slots sorted by world index
//! so every sum runs in a fixed order; every `SORT_EVERY` steps the spheres themselves re-sorted into the
//! grid's order), the contact forces (each sphere sums its own pairs, so there are no atomics on forces; each
//! pair's tangential history is kept at both ends, K slots per sphere keyed by the partner, in rows by world
//! index), plane, bowl and mesh walls (shaders/dem_mesh.wgsl, each shared feature counted once, a history per
//! feature), a fixed-order sum of the walls' reactions, the dynamic container (shaders/dem_machine.wgsl) and
//! the surface accounts (shaders/dem_surfaces.wgsl, integer sums). What depends on time alone (the shaft's
//! angle, prescribed walls' poses) is computed on the host in f64 and written before a batch; the host waits
//! once a batch, for the statistics, the guards' maxima, the container, the reactions and the accounts, and
//! the CPU's [`World`] is a mirror brought up to date then (the spheres too unless deferred).
//!
//! Supported: Hertz or linear normal, Mindlin history or no tangential force, no rolling resistance,
//! velocity Verlet, up to six plane, analytic-bowl or mesh walls, fixtured parts, no free parts. Anything
//! else is refused with the reason (the runner then runs the CPU engine).
//!
//! Results are deterministic on one adapter (fixed-order sums throughout); they differ from the CPU
//! engine's by single-precision round-off, which the tests bound against the CPU engine.

mod build;
mod machine;
mod mesh;
mod shader;
mod stepper;
mod transfer;
mod upload;
use transfer::*;
use upload::*;

pub use shader::{KernelSpec, NormalPart, assemble, every_spec};

use crate::contact::material::{PairParams, PairTable};
use crate::contact::{Hertz, LinearSpring, NormalModel};
use crate::diagnostics::{ImpactHistogram, StepStats};
use crate::error::{Error, Result};
use crate::geometry::WallShape;
use crate::machine::Machine;
use crate::scene::{GuardSpec, Integrator, NormalSpec, RollingKind, Scene, TangentialKind};
use crate::step::{ContactForce, EngineState, MemoryUse, OnDevice, StageTimes, Stepper};
use crate::world::World;
use glam::{DMat3, DVec3};
use std::time::Instant;

const MAX_WALLS: usize = 6;
const WG: u32 = 64;
/// The most workgroups of one dispatch dimension (WebGPU's default limit), so at most 64 x 65535 spheres.
const MAX_GROUPS: u64 = 65535;
/// The most grid cells (12 bytes each in the compact grid: about 190 MB).
const MAX_CELLS: f64 = 16.0e6;
/// Cells one workgroup of the grid's scan takes (shaders/dem.wgsl `SCAN`).
const SCAN: u32 = 256;
/// The most steps recorded into one submission: a batch is the steps of one `step_n` (the runner's
/// snapshot or sample interval), split where longer, and the host waits for the device once a batch.
const MAX_BATCH: u64 = 1000;
/// Steps between re-sorts of the spheres by cell (shaders/dem.wgsl `sort_gather`): LAMMPS's default
/// interval for its spatial sort (atom_modify sort 1000); media move a small part of a cell in as many
/// steps, so the order decays slowly.
pub const SORT_EVERY: u64 = 1000;

/// Bytes of the compact grid of `cells` cells and `n` spheres (shaders/dem.wgsl): a count, a start and a
/// placed-so-far counter a cell, a start a scan block, an index a sphere.
fn grid_bytes(cells: u32, n: usize) -> usize {
    (3 * cells as usize + cells.div_ceil(SCAN) as usize + n) * 4
}

#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    grid_origin: [f32; 4],
    grid_dims: [u32; 4],
    gravity: [f32; 4],
    counts: [u32; 4],
    /// Accounting this step (x); where the media contact work follows the accounted cells (y).
    flags: [u32; 4],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct WallGpu {
    c0: [f32; 4],
    c1: [f32; 4],
    c2: [f32; 4],
    t_hi: [f32; 4],
    t_lo: [f32; 4],
    vel: [f32; 4],
    omega: [f32; 4],
    shape: [f32; 4],
    info: [u32; 4],
}

/// The walls' buffer (shaders/dem.wgsl `walls`).
type WallsGpu = [WallGpu; MAX_WALLS];
const WALLS_BYTES: u64 = std::mem::size_of::<WallsGpu>() as u64;

/// One sphere as the shaders hold it (64 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ParticleGpu {
    /// Centre, hi part [m], and radius [m].
    pub hi: [f32; 4],
    /// Centre, lo part [m].
    pub lo: [f32; 4],
    /// Velocity [m/s] and 1/m [1/kg].
    pub vel: [f32; 4],
    /// Angular velocity [rad/s] and 1/I [1/(kg m^2)].
    pub omega: [f32; 4],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct PairGpu {
    a: [f32; 4],
    b: [f32; 4],
}

/// Slots of the stats buffer (see shaders/dem.wgsl).
const STAT_PAIRS: usize = 0;
const STAT_WALLS: usize = 1;
const STAT_OVERLAP: usize = 2;
const STAT_HISTORY_FULL: usize = 3;
const STAT_CROWDED: usize = 4;
const STAT_SPEED2: usize = 5;
const STAT_NOT_FINITE: usize = 6;
const STAT_WALL_DROPPED: usize = 7;
const STATS: usize = 8;

/// Why the GPU backend does not run a scene (the runner then runs the CPU engine and says why).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GpuError {
    /// No adapter, or one that refused a device, the kernels or the buffers' sizes.
    #[error("{0}")]
    Device(String),
    /// The scene needs what this backend does not have (a model, a mesh wall, more walls or spheres).
    #[error("{0}")]
    Unsupported(String),
}

/// A device for the GPU backend: the adapter's own limits (large scenes need more than WebGPU's
/// defaults), any adapter, Mesa's software Vulkan (lavapipe) included.
pub fn open_device() -> std::result::Result<(wgpu::Device, wgpu::Queue, wgpu::AdapterInfo), GpuError> {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: None,
        ..Default::default()
    }))
    .map_err(|e| {
        GpuError::Device(format!("no GPU adapter ({e}); without a GPU, Mesa's software Vulkan driver gives one: apt-get install mesa-vulkan-drivers"))
    })?;
    let info = adapter.get_info();
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("vibrobowl gpu backend"),
        required_limits: device_limits(&adapter),
        ..Default::default()
    }))
    .map_err(|e| GpuError::Device(format!("the adapter {} refused a device: {e}", info.name)))?;
    Ok((device, queue, info))
}

/// The limits the backend asks for: what the adapter has (storage buffers of a million spheres' history
/// exceed WebGPU's 128 MiB default). The app asks for the same, so that it can share its device.
pub fn device_limits(adapter: &wgpu::Adapter) -> wgpu::Limits {
    adapter.limits()
}

enum Normal {
    Hertz,
    Linear(f64),
}

impl Normal {
    fn elastic(&self, pair: &PairParams, overlap: f64, r_eff: f64) -> (f64, f64) {
        match self {
            Normal::Hertz => Hertz.elastic(pair, overlap, r_eff),
            Normal::Linear(k) => LinearSpring { stiffness: *k }.elastic(pair, overlap, r_eff),
        }
    }
    fn potential(&self, pair: &PairParams, overlap: f64, r_eff: f64) -> f64 {
        match self {
            Normal::Hertz => Hertz.potential(pair, overlap, r_eff),
            Normal::Linear(k) => LinearSpring { stiffness: *k }.potential(pair, overlap, r_eff),
        }
    }
    fn damping_factor(&self) -> f64 {
        match self {
            Normal::Hertz => Hertz::DAMPING_FACTOR,
            Normal::Linear(_) => LinearSpring::DAMPING_FACTOR,
        }
    }
}

struct Pipelines {
    open: wgpu::ComputePipeline,
    close: wgpu::ComputePipeline,
    close_open: wgpu::ComputePipeline,
    bin_count: wgpu::ComputePipeline,
    scan_cells: wgpu::ComputePipeline,
    scan_blocks: wgpu::ComputePipeline,
    bin_place: wgpu::ComputePipeline,
    bin_sort: wgpu::ComputePipeline,
    forces: wgpu::ComputePipeline,
    reduce: wgpu::ComputePipeline,
    /// The re-sort by cell, gather and put of each part (the centres, the velocities, material and
    /// world index); then the history's partners renamed (with a tangential history only).
    sort: [[wgpu::ComputePipeline; 2]; 3],
    rename: Option<wgpu::ComputePipeline>,
    /// The container's kernels (shaders/dem_machine.wgsl), for a dynamic container only: before the
    /// media's step, after it, and the priming evaluation.
    machine: Option<[wgpu::ComputePipeline; 3]>,
}

struct Buffers {
    params: wgpu::Buffer,
    walls: wgpu::Buffer,
    particles: wgpu::Buffer,
    loads: wgpu::Buffer,
    material: wgpu::Buffer,
    /// Each slot's sphere by its index in the world (shaders/dem.wgsl `order`).
    order: wgpu::Buffer,
    pairs: wgpu::Buffer,
    cells: wgpu::Buffer,
    /// The pair history of each parity, each in two halves of K/2 slots a sphere.
    history: [[wgpu::Buffer; 2]; 2],
    wall_history: wgpu::Buffer,
    /// Every mesh wall's words (src/gpu/mesh.rs), and where each wall's begin (0: an analytic wall).
    meshes: wgpu::Buffer,
    mesh_headers: Vec<u32>,
    /// Per workgroup and wall, the reactions' partial sums.
    partials: wgpu::Buffer,
    stats: wgpu::Buffer,
    reaction: wgpu::Buffer,
    /// The dynamic container's state (`machine::MachineGpu`).
    machine: wgpu::Buffer,
    /// What the batch's steps read by time: the shaft (dynamic) or the walls (prescribed), step by step.
    schedule: wgpu::Buffer,
    read_particles: wgpu::Buffer,
    read_loads: wgpu::Buffer,
    read_order: wgpu::Buffer,
    read_stats: wgpu::Buffer,
    read_reaction: wgpu::Buffer,
    read_machine: wgpu::Buffer,
    /// The surface accounts of the batch (shaders/dem_surfaces.wgsl), read and cleared after it.
    accounts: wgpu::Buffer,
    read_accounts: wgpu::Buffer,
}

/// The GPU engine of one scene.
pub struct GpuEngine {
    world: World,
    pairs: PairTable,
    normal: Normal,
    spec: KernelSpec,
    attractive: bool,
    dt: f64,
    guard: GuardSpec,
    adapter: wgpu::AdapterInfo,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipelines: Pipelines,
    buffers: Buffers,
    bind_groups: [wgpu::BindGroup; 2],
    params: Params,
    n: usize,
    /// The world index of the sphere in each device slot, as of the last copy of the spheres (the
    /// device re-sorts them by cell every `sort_every` steps; 0: never).
    order: Vec<u32>,
    sort_every: u64,
    /// Where each wall's accounted cells begin, and the host's f64 totals (`Some` once accounting
    /// started).
    cell_base: Vec<u32>,
    surfaces: Option<crate::surface::SurfaceAccounts>,
    record_surfaces: bool,
    cells: u32,
    /// Which history buffer holds the last step's slots.
    parity: usize,
    /// The last step's closing half kick is still to be made (inside a batch it is fused into the next
    /// step's opening one).
    pending_close: bool,
    /// The GPU's loads belong to the current positions.
    forces_current: bool,
    stats: StepStats,
    times: StageTimes,
    time_origin: f64,
    step_origin: u64,
    steps_run: u64,
    /// `step_n` leaves the mirror's particles as they were (see [`Stepper::defer_world`]).
    deferred: bool,
    /// Times the host has waited for the device (a batch waits once).
    host_waits: std::sync::atomic::AtomicU64,
}

pub use wgpu::AdapterInfo;

/// Whether an adapter is a software rasteriser (Mesa's lavapipe, WARP): `--backend auto` takes the CPU
/// engine there.
pub fn is_software(adapter: &AdapterInfo) -> bool {
    adapter.device_type == wgpu::DeviceType::Cpu
}

/// A device and queue to build the engine on, shared with a viewer (the app's, from eframe).
#[derive(Debug, Clone)]
pub struct SharedDevice {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: wgpu::AdapterInfo,
}

/// The spheres' buffer of a running engine ([`ParticleGpu`] each, `count` of them), as
/// [`Stepper::device_particles`] hands it out.
#[derive(Debug, Clone)]
pub struct DeviceParticles {
    pub buffer: wgpu::Buffer,
    pub count: u32,
}

impl GpuEngine {
    /// The GPU engine for `scene`, on a device of its own; `Err` says why the scene or the machine cannot
    /// run it.
    pub fn new(scene: &Scene, world: World) -> std::result::Result<GpuEngine, GpuError> {
        Self::check_scene(scene, &world)?;
        let (device, queue, info) = open_device()?;
        Self::with_device(scene, world, device, queue, info)
    }

    /// What the backend cannot run, named.
    pub fn check_scene(scene: &Scene, world: &World) -> std::result::Result<(), GpuError> {
        if scene.time_step.integrator != Integrator::VelocityVerlet {
            return Err(GpuError::Unsupported("the GPU backend integrates with velocity Verlet only (time_step.integrator)".into()));
        }
        if matches!(scene.contact.normal, NormalSpec::Tabular { .. }) {
            return Err(GpuError::Unsupported("the GPU backend has the hertz and linear normal laws, not tabular (contact.normal)".into()));
        }
        if matches!(scene.contact.tangential, TangentialKind::Coulomb { .. }) {
            return Err(GpuError::Unsupported("the GPU backend has the \"history\" tangential law, not \"coulomb\" (contact.tangential)".into()));
        }
        if scene.contact.rolling != RollingKind::Off {
            return Err(GpuError::Unsupported("the GPU backend has no rolling resistance (contact.rolling)".into()));
        }
        if scene.output.surfaces && scene.contact.tangential != TangentialKind::History {
            return Err(GpuError::Unsupported(
                "the GPU backend accounts surfaces (output.surfaces) with the \"history\" tangential law only (its wall histories give the impacts' onsets)"
                    .into(),
            ));
        }
        if world.walls.len() > MAX_WALLS {
            return Err(GpuError::Unsupported(format!("the GPU backend takes at most {MAX_WALLS} walls; this scene has {}", world.walls.len())));
        }
        if !world.bodies.is_empty() {
            return Err(GpuError::Unsupported("the GPU backend has no free parts (rigid bodies moved by the media)".into()));
        }
        let moving = world.walls.iter().any(|w| w.state.motion != crate::geometry::WallMotion::Fixed);
        if moving && matches!(world.machine, Machine::Dynamic { .. }) {
            return Err(GpuError::Unsupported("the GPU backend moves walls by their own motion or by a dynamic container, not both in one scene".into()));
        }
        machine::check(&world.machine, world.walls.len()).map_err(GpuError::Unsupported)
    }

    /// The GPU engine on a given device (the app's, so that it can draw from the particle buffer).
    pub fn with_device(
        scene: &Scene,
        world: World,
        device: wgpu::Device,
        queue: wgpu::Queue,
        adapter: wgpu::AdapterInfo,
    ) -> std::result::Result<GpuEngine, GpuError> {
        Self::check_scene(scene, &world)?;
        let n = world.particles.len();
        if (n as u64).div_ceil(WG as u64) > MAX_GROUPS {
            return Err(GpuError::Unsupported(format!("the GPU backend takes at most {} spheres; this scene has {n}", MAX_GROUPS * WG as u64)));
        }
        let spec = build::kernel_spec(scene, &world);
        let normal = match scene.contact.normal {
            NormalSpec::Linear { stiffness } => Normal::Linear(stiffness),
            _ => Normal::Hertz,
        };
        let grid = build::plan_grid(&world)?;
        // the accounted cells, wall after wall: a mesh wall's triangles, an analytic wall's one
        let cell_counts: Vec<usize> = world.walls.iter().map(|w| w.accounted_cells()).collect();
        let cell_base: Vec<u32> = cell_counts.iter().scan(0, |at, &c| Some(std::mem::replace(at, *at + c) as u32)).collect();
        let account_cells = cell_counts.iter().sum::<usize>() as u32;
        let (lo, [dx, dy, dz], cells) = (grid.origin, grid.dims, grid.cells);
        let params = Params {
            grid_origin: [lo.x as f32, lo.y as f32, lo.z as f32, (1.0 / grid.cell) as f32],
            grid_dims: [dx, dy, dz, n as u32],
            gravity: [world.gravity.x as f32, world.gravity.y as f32, world.gravity.z as f32, scene.time_step.dt as f32],
            counts: [world.walls.len() as u32, scene.pairs.material_count() as u32, scene.contact.attractive as u32, cells],
            flags: [0, account_cells, 0, 0],
        };
        let sizes = build::Sizes {
            n,
            spec,
            cells,
            accounts_bytes: if spec.surfaces { (account_cells as usize * 14 + 2) * 4 } else { 16 },
            material_count: scene.pairs.material_count(),
        };
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let layout = build::layout(&device);
        let pipelines = build::pipelines(&device, &layout, spec);
        let buffers = Buffers::new(&device, &adapter, &world, &sizes, &params)?;
        let bind_groups = buffers.bind_groups(&device, &layout);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Device(format!("the adapter {} rejected the DEM kernels: {e}", adapter.name)));
        }
        let mut e = GpuEngine {
            pairs: scene.pairs.clone(),
            normal,
            spec,
            attractive: scene.contact.attractive,
            dt: scene.time_step.dt,
            guard: scene.guard,
            adapter,
            device,
            queue,
            pipelines,
            buffers,
            bind_groups,
            params,
            n,
            order: (0..n as u32).collect(),
            sort_every: SORT_EVERY,
            cells,
            parity: 0,
            pending_close: false,
            forces_current: false,
            stats: StepStats::default(),
            times: StageTimes::default(),
            time_origin: world.time,
            step_origin: world.step,
            steps_run: 0,
            deferred: false,
            cell_base,
            surfaces: None,
            record_surfaces: false,
            host_waits: Default::default(),
            world,
        };
        e.world.place_walls();
        e.upload_particles();
        e.upload_pairs();
        e.clear_histories();
        Ok(e)
    }

    /// How many times the host has waited for the device so far (once a batch of steps, once a copy of
    /// the mirror or a checkpoint's histories).
    pub fn host_waits(&self) -> u64 {
        self.host_waits.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Re-sorts the spheres by cell every `steps` steps (0: never; [`SORT_EVERY`] unless set). A
    /// sphere's sums run in the same order whatever its slot, so on fixed or prescribed walls the
    /// spheres' paths do not depend on it; the walls' reaction sums run by slot.
    pub fn sort_spheres_every(&mut self, steps: u64) {
        self.sort_every = steps;
    }

    /// Each device slot's sphere by its index in the world, as of the last copy of the spheres.
    pub fn slot_spheres(&self) -> &[u32] {
        &self.order
    }

    /// The adapter the kernels run on.
    pub fn adapter(&self) -> &wgpu::AdapterInfo {
        &self.adapter
    }

    fn groups(&self) -> u32 {
        (self.n as u32).div_ceil(WG)
    }

    /// Records one step (the `k`-th of its batch; `None`: the forces of the present state only):
    /// the walls' poses for it, `before` (an integration kernel), binning (then the spheres re-sorted by
    /// cell if `sort`), contacts, the walls' sum, the container's kernels, then `after`.
    fn encode_step(
        &self,
        enc: &mut wgpu::CommandEncoder,
        k: Option<u64>,
        sort: bool,
        before: Option<&wgpu::ComputePipeline>,
        after: Option<&wgpu::ComputePipeline>,
    ) {
        let b = &self.buffers;
        match (k, Schedule::of(&self.world)) {
            (Some(k), Schedule::Walls) => enc.copy_buffer_to_buffer(&b.schedule, k * WALLS_BYTES, &b.walls, 0, Some(WALLS_BYTES)),
            (Some(k), Schedule::Shaft) => enc.copy_buffer_to_buffer(&b.schedule, k * 16, &b.machine, machine::SHAFT_OFFSET, Some(16)),
            _ => {}
        }
        // the counts and the placed-so-far counters (the starts are written whole by the scan)
        enc.clear_buffer(&b.cells, 0, Some(3 * self.cells as u64 * 4));
        enc.clear_buffer(&b.stats, 0, Some(8));
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("dem step"), timestamp_writes: None });
        pass.set_bind_group(0, &self.bind_groups[self.parity], &[]);
        let machine = self.pipelines.machine.as_ref();
        if let (Some(m), Some(_)) = (machine, k) {
            pass.set_pipeline(&m[0]);
            pass.dispatch_workgroups(1, 1, 1);
        }
        let g = self.groups();
        if g > 0 {
            if let Some(p) = before {
                pass.set_pipeline(p);
                pass.dispatch_workgroups(g, 1, 1);
            }
            self.encode_grid(&mut pass);
            if sort {
                self.encode_sort(&mut pass);
            }
            pass.set_pipeline(&self.pipelines.forces);
            pass.dispatch_workgroups(g, 1, 1);
        }
        pass.set_pipeline(&self.pipelines.reduce);
        pass.dispatch_workgroups(1, 1, 1);
        if let Some(m) = machine {
            pass.set_pipeline(if k.is_some() { &m[1] } else { &m[2] });
            pass.dispatch_workgroups(1, 1, 1);
        }
        if let (Some(p), true) = (after, g > 0) {
            pass.set_pipeline(p);
            pass.dispatch_workgroups(g, 1, 1);
        }
    }

    /// The compact grid: count, scan the counts into starts, place, sort each cell.
    fn encode_grid(&self, pass: &mut wgpu::ComputePass<'_>) {
        let g = self.groups();
        pass.set_pipeline(&self.pipelines.bin_count);
        pass.dispatch_workgroups(g, 1, 1);
        let blocks = self.cells.div_ceil(SCAN);
        pass.set_pipeline(&self.pipelines.scan_cells);
        pass.dispatch_workgroups(blocks.min(MAX_GROUPS as u32), blocks.div_ceil(MAX_GROUPS as u32), 1);
        pass.set_pipeline(&self.pipelines.scan_blocks);
        pass.dispatch_workgroups(1, 1, 1);
        pass.set_pipeline(&self.pipelines.bin_place);
        pass.dispatch_workgroups(g, 1, 1);
        pass.set_pipeline(&self.pipelines.bin_sort);
        let cell_groups = self.cells.div_ceil(WG);
        let rows = cell_groups.div_ceil(MAX_GROUPS as u32);
        pass.dispatch_workgroups(cell_groups.min(MAX_GROUPS as u32), rows, 1);
    }

    /// The spheres moved into the grid's order (slot k the k-th sphere it lists) part by part through the
    /// loads, then the history's partners renamed to their new slots.
    fn encode_sort(&self, pass: &mut wgpu::ComputePass<'_>) {
        let g = self.groups();
        for pipeline in self.pipelines.sort.iter().flatten().chain(&self.pipelines.rename) {
            pass.set_pipeline(pipeline);
            pass.dispatch_workgroups(g, 1, 1);
        }
    }

    /// Forces at the present state (the first step, or after a change between steps): the walls and the
    /// container go up from the host, nothing comes back.
    fn prime(&mut self) {
        let t0 = Instant::now();
        self.world.place_walls();
        self.write_walls();
        self.write_machine();
        // a priming evaluation is not accounted (as the CPU engine's)
        self.write_accounting(false);
        let mut enc = self.device.create_command_encoder(&Default::default());
        self.encode_step(&mut enc, None, false, None, None);
        self.queue.submit([enc.finish()]);
        self.parity ^= 1;
        self.forces_current = true;
        self.times.pair_forces += t0.elapsed().as_secs_f64();
    }

    /// `steps` velocity-Verlet steps in one submission, the container's with them; the host then waits
    /// once, for the statistics, the container and the walls' reactions (and the spheres unless
    /// deferred), and checks the guards against the batch's running maxima.
    fn run_batch(&mut self, steps: u64) -> Result<()> {
        if !self.forces_current {
            self.prime();
        }
        let t0 = Instant::now();
        self.write_schedule(steps);
        self.write_accounting(self.record_surfaces);
        let t1 = Instant::now();
        let mut enc = self.device.create_command_encoder(&Default::default());
        if self.accounted() {
            enc.clear_buffer(&self.buffers.accounts, 0, None);
        }
        for k in 0..steps {
            let last = k + 1 == steps;
            let before = if self.pending_close { &self.pipelines.close_open } else { &self.pipelines.open };
            // by the step's number, so that a run re-sorts at the same steps however it is batched
            let sort = self.sort_every > 0 && (self.world.step + k + 1).is_multiple_of(self.sort_every);
            self.encode_step(&mut enc, Some(k), sort, Some(before), last.then_some(&self.pipelines.close));
            self.parity ^= 1;
            self.pending_close = !last;
        }
        let with_particles = !self.deferred;
        self.copy_for_host(&mut enc, with_particles, self.accounted());
        self.queue.submit([enc.finish()]);
        self.steps_run += steps;
        self.world.step += steps;
        self.world.time = self.time_at(self.world.step);
        let (stats, done) = self.take_from_device(with_particles, steps);
        // the device's work is what the host waited for; the copies into the mirror are `integration`
        self.times.pair_forces += (done - t1).as_secs_f64();
        self.times.container += (t1 - t0).as_secs_f64();
        self.check_guards(stats)
    }

    /// Whether this batch's steps go into the surface accounts.
    fn accounted(&self) -> bool {
        self.spec.surfaces && self.params.flags[0] == 1
    }

    /// Whether the next submission's steps go into the surface accounts.
    fn write_accounting(&mut self, on: bool) {
        if self.params.flags[0] != on as u32 {
            self.params.flags[0] = on as u32;
            self.queue.write_buffer(&self.buffers.params, 0, bytemuck::bytes_of(&self.params));
        }
    }

    /// The blow-up guards and the backend's own limits, from the device's running maxima over the batch
    /// (then reset): nothing in the batch is missed; the time named is the batch's end.
    fn check_guards(&mut self, s: [u32; STATS]) -> Result<()> {
        // a failed run leaves the mirror at the state it stopped in (the sphere named is found there)
        if self.guard_error(&s).is_some() && self.deferred {
            self.download();
        }
        // running maxima start again (the step's counts are cleared by every step)
        self.queue.write_buffer(&self.buffers.stats, (STAT_OVERLAP * 4) as u64, &[0u8; (STATS - STAT_OVERLAP) * 4]);
        self.guard_error(&s).map_or(Ok(()), Err)
    }

    fn guard_error(&self, s: &[u32; STATS]) -> Option<Error> {
        let blow = |w: &World, cause: String, fix: &str| Error::BlowUp { time: w.time, step: w.step, cause, fix: fix.to_string() };
        let fix = "use time_step.dt = \"auto\" (or a smaller dt), and check stiffness, restitution and the start overlap";
        let r = if s[STAT_NOT_FINITE] > 0 {
            let p = &self.world.particles;
            let k = (0..p.len()).find(|&k| !(p.pos[k].is_finite() && p.vel[k].is_finite() && p.omega[k].is_finite())).unwrap_or(0);
            Err(blow(&self.world, format!("particle {} has a non-finite position or velocity", p.id[k]), fix))
        } else if (f32::from_bits(s[STAT_SPEED2]) as f64).sqrt() > self.guard.max_speed {
            let v = (f32::from_bits(s[STAT_SPEED2]) as f64).sqrt();
            Err(blow(
                &self.world,
                format!("a particle reached {v:.3e} m/s, above guard.max_speed = {} m/s (its kinetic energy grew past the bound)", self.guard.max_speed),
                fix,
            ))
        } else if f32::from_bits(s[STAT_OVERLAP]) as f64 > self.guard.max_overlap_ratio {
            Err(blow(
                &self.world,
                format!(
                    "an overlap reached {:.3} of the radius, above guard.max_overlap_ratio = {}",
                    f32::from_bits(s[STAT_OVERLAP]),
                    self.guard.max_overlap_ratio
                ),
                fix,
            ))
        } else if s[STAT_CROWDED] > 0 {
            Err(blow(
                &self.world,
                format!(
                    "{} cells of the GPU grid held more than {} spheres (spheres that leave the grid's box pile into its edge cells)",
                    s[STAT_CROWDED], self.spec.cell_crowd
                ),
                "run this scene with --backend cpu",
            ))
        } else if s[STAT_HISTORY_FULL] > 0 {
            Err(blow(
                &self.world,
                format!("a sphere touched more than {} others (the GPU's history slots)", self.spec.history_slots),
                "run this scene with --backend cpu",
            ))
        } else {
            Ok(())
        };
        r.err()
    }

    /// Every contact now, from the mirror (a diagnostic, as the CPU engine's): the candidate pairs from a
    /// hash grid of cells one diameter wide.
    fn for_each_contact(&self, f: impl FnMut(usize, Option<usize>, &PairParams, f64, f64, DVec3)) {
        crate::step::for_each_contact_in(&self.world, &self.pairs, self.contact_candidates(), f)
    }

    /// The sphere pairs (i < j) within a cell of the largest diameter of each other (for the diagnostics:
    /// the device's list stays on the device).
    fn contact_candidates(&self) -> Vec<(usize, usize)> {
        let p = &self.world.particles;
        let cell = 2.0 * p.radius.iter().cloned().fold(0.0, f64::max);
        let key = |x: DVec3| ((x / cell).floor().as_i64vec3()).to_array();
        let mut grid: std::collections::HashMap<[i64; 3], Vec<usize>> = Default::default();
        for k in 0..p.len() {
            grid.entry(key(p.pos[k])).or_default().push(k);
        }
        let mut candidates = Vec::new();
        for i in 0..p.len() {
            let [cx, cy, cz] = key(p.pos[i]);
            for (dx, dy, dz) in (-1..=1).flat_map(|a| (-1..=1).flat_map(move |b| (-1..=1).map(move |c| (a, b, c)))) {
                if let Some(js) = grid.get(&[cx + dx, cy + dy, cz + dz]) {
                    candidates.extend(js.iter().filter(|&&j| j > i).map(|&j| (i, j)));
                }
            }
        }
        candidates
    }

    fn law(&self) -> String {
        use crate::contact::{Hertz, LinearSpring, MindlinHistory, NormalModel, RollingModel, TangentialModel, TangentialOff};
        let normal = match self.normal {
            Normal::Hertz => Hertz::NAME,
            Normal::Linear(_) => LinearSpring::NAME,
        };
        let tangential = if self.spec.tangential { MindlinHistory::NAME } else { TangentialOff::NAME };
        crate::contact::law_name(normal, tangential, crate::contact::RollingOff::NAME, self.attractive)
    }

    /// The law as a checkpoint names it: its histories are this backend's.
    fn checkpoint_law(&self) -> String {
        // the pair history's layout (two halves a step) is part of what a checkpoint must match
        format!("gpu: {} (history in halves, rows by sphere)", self.law())
    }
}

#[cfg(test)]
mod tests {
    use super::slot_order;

    /// A checkpoint's slot order is taken only as a permutation of the scene's spheres: a repeated or
    /// out-of-range sphere, or a wrong length (a corrupt or foreign checkpoint), is refused.
    #[test]
    fn a_checkpoint_s_slot_order_must_name_each_sphere_once() {
        let bytes = |v: &[u32]| bytemuck::cast_slice::<u32, u8>(v).to_vec();
        assert_eq!(slot_order(&bytes(&[2, 0, 1]), 3), Some(vec![2, 0, 1]));
        assert_eq!(slot_order(&bytes(&[2, 0, 2]), 3), None);
        assert_eq!(slot_order(&bytes(&[3, 0, 1]), 3), None);
        assert_eq!(slot_order(&bytes(&[0, 1]), 3), None);
        assert_eq!(slot_order(&[0, 0, 0], 1), None);
    }
}
