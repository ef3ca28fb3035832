//! Running a scene: the engine on its backend, the fill-and-settle stage, and the headless loop with its
//! outputs and progress.

pub mod bench;
pub mod checkpoint;
pub mod live;
mod periods;
pub use periods::PeriodLog;
pub mod state;

use crate::error::{Error, Result};
use crate::io::{self, CsvSink, Sample};
use crate::scene::Scene;
pub use crate::scene::build_world;
pub use crate::step::build_stepper;
use crate::step::{StageTimes, Stepper};
use crate::world::{Particles, World};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// Which engine runs the step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// The CPU engine (f64, threads).
    #[default]
    Cpu,
    /// The wgpu compute-shader engine (f32; feature `gpu`), on any adapter, Mesa's lavapipe included.
    Gpu,
    /// The GPU engine where a hardware GPU adapter is at hand (not a software rasteriser such as
    /// lavapipe) and the scene is one it runs; else the CPU engine. The app's default.
    Auto,
}

/// The threads a run takes by default: every core this machine offers (the engine's results are the
/// same for any count), 1 where the count cannot be read, 256 (the most a run takes) at most.
pub fn every_core() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get).min(256)
}

/// The stepper on `backend`. The GPU engine needs the `gpu` feature, an adapter and a scene it runs;
/// where one is missing the CPU engine runs instead and the second value says why (for the user).
pub fn build_stepper_on(scene: &Scene, world: World, threads: usize, backend: Backend) -> (Box<dyn Stepper>, Option<String>) {
    build_stepper_on_device(scene, world, threads, backend, None)
}

/// The device a GPU engine is built on: its own (`None`), or one shared with a viewer that draws from the
/// engine's buffers.
#[cfg(feature = "gpu")]
pub type DeviceChoice<'a> = Option<&'a crate::gpu::SharedDevice>;
#[cfg(not(feature = "gpu"))]
pub type DeviceChoice<'a> = Option<&'a std::convert::Infallible>;

/// [`build_stepper_on`] with the GPU engine on a given device.
pub fn build_stepper_on_device(scene: &Scene, world: World, threads: usize, backend: Backend, device: DeviceChoice) -> (Box<dyn Stepper>, Option<String>) {
    match backend {
        Backend::Cpu => (build_stepper(scene, world, threads), None),
        #[cfg(feature = "gpu")]
        Backend::Gpu | Backend::Auto => {
            // auto takes the GPU engine on a hardware adapter only
            let auto = backend == Backend::Auto;
            let software = |a: &wgpu::AdapterInfo| auto && a.device_type == wgpu::DeviceType::Cpu;
            let made = match device {
                Some(d) if software(&d.adapter) => Err(format!("{} is a software rasteriser", d.adapter.name)),
                Some(d) => {
                    crate::gpu::GpuEngine::with_device(scene, world.clone(), d.device.clone(), d.queue.clone(), d.adapter.clone()).map_err(|e| e.to_string())
                }
                None => crate::gpu::GpuEngine::new(scene, world.clone()).map_err(|e| e.to_string()),
            }
            .and_then(|e| if software(e.adapter()) { Err(format!("{} is a software rasteriser", e.adapter().name)) } else { Ok(e) });
            match made {
                Ok(e) => (Box::new(e), None),
                Err(why) if auto => (build_stepper(scene, world, threads), Some(format!("auto chose the CPU engine: {why}"))),
                Err(why) => (build_stepper(scene, world, threads), Some(format!("GPU backend unavailable: {why}; running on the CPU backend"))),
            }
        }
        #[cfg(not(feature = "gpu"))]
        Backend::Gpu => {
            let _ = device;
            (build_stepper(scene, world, threads), Some("this build has no GPU backend (build with `--features gpu`); running on the CPU backend".into()))
        }
        #[cfg(not(feature = "gpu"))]
        Backend::Auto => {
            let _ = device;
            (build_stepper(scene, world, threads), None)
        }
    }
}

/// The build that wrote a summary.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Program {
    pub name: &'static str,
    pub version: &'static str,
    /// `git rev-parse HEAD` of the source at build time (`-dirty` with uncommitted changes to tracked
    /// files; `unknown` outside a git checkout).
    pub commit: &'static str,
}

impl Program {
    pub const THIS: Program = Program { name: env!("CARGO_PKG_NAME"), version: env!("CARGO_PKG_VERSION"), commit: env!("VIBROBOWL_GIT_COMMIT") };
}

/// How a run ended.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Summary {
    pub scene: String,
    pub status: String,
    pub error: Option<String>,
    /// The program that ran and the scene it ran: preset, `--set` assignments and every value after them
    /// and the defaults (SI units), so a result can be traced and rerun.
    pub program: Program,
    pub origin: crate::scene::SceneOrigin,
    pub scene_resolved: serde_json::Value,
    pub particles: usize,
    pub steps: u64,
    pub dt: f64,
    pub sim_time: f64,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    pub kinetic_energy: f64,
    pub rotational_energy: f64,
    pub contacts: usize,
    pub contact_law: String,
    pub integrator: String,
    pub threads: usize,
    /// The engine that ran: `cpu`, or `gpu (ADAPTER)`.
    pub backend: String,
    pub seed: u64,
    pub neighbour_builds: u64,
    pub settle: Option<SettleReport>,
    pub stage_seconds: StageTimes,
    /// The machine's response and the media's flow, when the bowl moves.
    pub machine: Option<MachineSummary>,
    /// Seconds the run's thread spent on frame sinks (building snapshots and handing them to a Rerun
    /// logger, which runs on its own thread).
    pub sink_seconds: f64,
    /// What the media did to each wall and workpiece during the spin (empty without `output.surfaces`).
    pub surfaces: Vec<crate::surface::SurfaceSummary>,
    /// Media taken out where free parts were dropped in after the settle (`placement = "after_settle"`).
    pub media_removed_for_parts: usize,
    /// With surface accounting: the media-media contacts' damping and tangential work over the accounted
    /// time [J] (the walls' share is in `surfaces`).
    pub media_contact_work_j: Option<f64>,
}

/// Container motion and media flow over the last shaft periods of the run.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct MachineSummary {
    pub omega: f64,
    /// Whole shaft periods averaged over (the last ones of the run, after the ramp).
    pub periods_averaged: usize,
    /// First-harmonic amplitude at the shaft speed of the CG displacement x, y, z [m] and of the rotation
    /// vector x, y, z [rad], fitted over those periods.
    pub amplitude: [f64; 6],
    /// Their phase lag behind the top weight's direction [rad].
    pub phase: [f64; 6],
    /// Mean circulation and roll-over speed over those periods [m/s], and per period.
    pub circulation: f64,
    pub rollover: f64,
    pub circulation_per_period: Vec<f64>,
    pub rollover_per_period: Vec<f64>,
    pub wall_impacts: Option<crate::diagnostics::ImpactSummary>,
    pub drive_work: f64,
    pub damper_work: f64,
}

/// One run-stage sample of the machine.
#[derive(Debug, Clone, Copy)]
struct MachineSample {
    t: f64,
    shaft: f64,
    coords: [f64; 6],
    flow: crate::diagnostics::BowlFlow,
}

fn machine_sample(s: &dyn Stepper, bowl: Option<usize>) -> MachineSample {
    let w = s.world();
    let (coords, shaft) = match &w.machine {
        crate::machine::Machine::Dynamic { container, .. } => {
            let (d, r) = container.displacement();
            let shaft = container.drive.as_ref().filter(|_| container.drive_on).map(|d| d.shaft(w.time).0).unwrap_or(0.0);
            ([d.x, d.y, d.z, r.x, r.y, r.z], shaft)
        }
        crate::machine::Machine::Prescribed { motion, carried, rest, running } => {
            let wall = &w.walls[carried[0]];
            let d = wall.state.translation - rest[0].1;
            let r = (wall.state.rotation * rest[0].0.inverse()).to_scaled_axis();
            let shaft = if *running { motion.omega * (w.time - motion.start_time) } else { 0.0 };
            ([d.x, d.y, d.z, r.x, r.y, r.z], shaft)
        }
        crate::machine::Machine::Fixed => ([0.0; 6], 0.0),
    };
    let flow = bowl.map(|b| crate::diagnostics::bowl_flow(&w.particles, &w.walls[b])).unwrap_or_default();
    MachineSample { t: w.time, shaft, coords, flow }
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SettleReport {
    pub time: f64,
    pub steps: u64,
    pub settled: bool,
    pub kinetic_energy: f64,
}

/// Options of a headless run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    /// Replace another run's outputs in `out_dir` (else such a folder is refused).
    pub overwrite: bool,
    /// Overrides the scene's duration [s].
    pub duration: Option<f64>,
    pub threads: usize,
    /// Progress bar on a terminal, plain lines otherwise; `false`: silent.
    pub progress: bool,
    /// Start from a settled state (skips fill and settle).
    pub start_from: Option<PathBuf>,
    /// With `start_from`: settle that state again under this scene before the spin (a bed settled with
    /// another modulus holds that modulus' overlaps; at a 3000x stiffer one they would throw it up).
    pub resettle: bool,
    /// Write `checkpoint.vbck` every this many simulated seconds of the run stage.
    pub checkpoint_every: Option<f64>,
    /// Continue a run from its checkpoint (in the same output folder: its CSVs are cut back to the
    /// checkpoint and appended to).
    pub resume: Option<PathBuf>,
    /// Write ParaView frames every this many simulated seconds of the run stage.
    pub vtk_every: Option<f64>,
    /// The engine asked for (the CPU one runs where the GPU one cannot; the summary says which ran).
    pub backend: Backend,
}

impl RunOptions {
    /// Headless, quiet, one thread, nothing optional.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        RunOptions {
            overwrite: false,
            out_dir: out_dir.into(),
            duration: None,
            threads: 1,
            progress: false,
            start_from: None,
            resettle: false,
            checkpoint_every: None,
            resume: None,
            vtk_every: None,
            backend: Backend::Cpu,
        }
    }
}

/// Takes snapshots of a headless run every `interval` simulated seconds (a Rerun recording). Defined
/// here so the runner knows no sink's crate; implemented behind features.
pub trait FrameSink {
    /// Simulated seconds between frames.
    fn interval(&self) -> f64;
    /// Which contacts a frame's force network carries.
    fn contact_threshold(&self) -> live::NetworkThreshold;
    /// What the run is, before its first frame: the scene (a recording carries its provenance).
    fn begin(&mut self, _scene: &Scene) -> Result<()> {
        Ok(())
    }
    /// A sample of the machine at every timeseries row (by default at least 20 a shaft period), between
    /// frames: time [s], CG displacement [m] and rotation vector [rad], so that a plot of the container's
    /// motion is sampled from the step, not at the frame rate (which would alias the shaft's frequency).
    fn machine_sample(&mut self, _t: f64, _coords: &[f64; 6]) -> Result<()> {
        Ok(())
    }
    fn frame(&mut self, snapshot: live::Snapshot) -> Result<()>;
    /// Flushes and closes (also on an error: what was written stays readable).
    fn finish(&mut self) -> Result<()>;
}

/// Set (by the command line's Ctrl-C handler) to stop a headless run between steps, with its outputs
/// complete up to there.
pub static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn interrupted() -> Result<()> {
    if INTERRUPTED.load(std::sync::atomic::Ordering::Relaxed) || orphaned() {
        return Err(Error::Interrupted);
    }
    Ok(())
}

pub use crate::io::claim::PARENT_ENV;

/// Whether this run was started by a sweep that has since died (killed): it then stops between steps as
/// if interrupted, so that no orphan goes on writing beside the sweep's restart.
fn orphaned() -> bool {
    static PARENT: std::sync::OnceLock<Option<u32>> = std::sync::OnceLock::new();
    let parent = PARENT.get_or_init(|| std::env::var(PARENT_ENV).ok().and_then(|v| v.parse().ok()));
    parent.is_some_and(|p| std::os::unix::process::parent_id() != p)
}

/// The kinetic energy below which a fill counts as settled: 1/2 M v_s^2 (v_s = fill.settle_rms_speed).
pub(crate) fn settle_energy(w: &World, f: &crate::scene::FillSpec) -> f64 {
    0.5 * w.particles.total_mass() * f.settle_rms_speed.powi(2)
}

/// Whether a fill has settled, looked at now and then: its kinetic energy is below 1/2 M v_s^2 after
/// it has moved. Media placed at rest are below that threshold until they have fallen a while, so a look
/// that early (a short output interval) would call the fill settled before it moved: the energy must first
/// have risen above the threshold, or the media have had the time to fall the fill's height.
pub(crate) struct SettleWatch {
    threshold: f64,
    fall_time: f64,
    moved: bool,
}

impl SettleWatch {
    pub(crate) fn new(scene: &Scene, w: &World, f: &crate::scene::FillSpec) -> Self {
        // NaN without gravity: the media then count as moved only by their energy
        let fall_time = (2.0 * fill_height(scene, f) / w.gravity.length()).sqrt();
        SettleWatch { threshold: settle_energy(w, f), fall_time, moved: false }
    }

    /// A look at kinetic energy `ke` [J], `elapsed` seconds into the fill.
    pub(crate) fn settled(&mut self, ke: f64, elapsed: f64) -> bool {
        self.moved |= ke >= self.threshold || elapsed >= self.fall_time;
        self.moved && ke < self.threshold
    }
}

/// Height of the fill's region along gravity [m] (a bowl region: from the trough's floor to `z_max`).
fn fill_height(scene: &Scene, f: &crate::scene::FillSpec) -> f64 {
    match f.region {
        crate::scene::FillRegion::Box { min, max } => (max - min).dot(scene.gravity.normalize_or_zero()).abs(),
        crate::scene::FillRegion::Bowl { wall, z_max } => match &scene.walls[wall].shape {
            crate::geometry::WallShape::Bowl(b) => (z_max - b.floor_z).max(0.0),
            _ => 0.0,
        },
    }
}

/// Lets the fill settle under gravity until its kinetic energy is below 1/2 M v_s^2 or the time limit.
pub fn settle(scene: &Scene, stepper: &mut dyn Stepper, on_sample: &mut dyn FnMut(&dyn Stepper) -> Result<()>) -> Result<Option<SettleReport>> {
    settle_from(scene, stepper, false, on_sample)
}

/// [`settle`]; `from_rest`: the media lie settled already (a `--resettle` start), so the watch does not
/// wait for them to fall first: the bed is settled as soon as its energy is under the threshold.
fn settle_from(
    scene: &Scene,
    stepper: &mut dyn Stepper,
    from_rest: bool,
    on_sample: &mut dyn FnMut(&dyn Stepper) -> Result<()>,
) -> Result<Option<SettleReport>> {
    let Some(f) = scene.fill.filter(|f| f.settle_time > 0.0) else {
        return Ok(None);
    };
    let dt = stepper.dt();
    let total = (f.settle_time / dt).ceil() as u64;
    let mut watch = SettleWatch::new(scene, stepper.world(), &f);
    watch.moved |= from_rest;
    let check = ((scene.output.timeseries_every / dt).round() as u64).clamp(1, 1000);
    let start = stepper.world().step;
    let mut settled = false;
    while stepper.world().step - start < total {
        let n = check.min(total - (stepper.world().step - start));
        stepper.step_n(n)?;
        on_sample(stepper)?;
        let (ke, _) = stepper.world().particles.kinetic_energy();
        if watch.settled(ke, (stepper.world().step - start) as f64 * dt) && stepper.world().step - start > 10 {
            settled = true;
            break;
        }
    }
    let w = stepper.world();
    Ok(Some(SettleReport { time: w.time, steps: w.step - start, settled, kinetic_energy: w.particles.kinetic_energy().0 }))
}

/// The most bytes a checkpoint of `scene` can hold: its engine state (several times the memory estimate's
/// per-particle and per-pair bytes), its surface accounts (under 200 bytes a triangle), and room for the
/// run's per-period machine sums (~1e6 periods of 250 bytes).
fn checkpoint_bound(scene: &Scene) -> u64 {
    let triangles: usize = scene.walls.iter().map(|w| if let crate::geometry::WallShape::Mesh(m) = &w.shape { m.triangles.len() } else { 1 }).sum();
    4 * scene.memory_estimate() as u64 + 200 * triangles as u64 + (256 << 20)
}

/// Runs a scene headless, writing `timeseries.csv`, `particles.csv` (when asked) and `summary.json` to
/// `opts.out_dir`. On a blow-up the outputs so far stay complete and the summary names the cause.
pub fn run_headless(scene: &Scene, opts: &RunOptions) -> Result<Summary> {
    run_headless_with(scene, opts, None)
}

/// [`run_headless`] with a frame sink fed every `sink.interval()` simulated seconds, in the fill as in
/// the run; the sink is finished however the run ends.
pub fn run_headless_with(scene: &Scene, opts: &RunOptions, mut sink: Option<&mut dyn FrameSink>) -> Result<Summary> {
    let out = &opts.out_dir;
    // the folder is this run's while it writes (released however the run ends); what the run starts from
    // must not be among what --overwrite clears
    let inside = |p: &Option<PathBuf>| p.as_ref().is_some_and(|p| p.parent().is_some_and(|d| d.canonicalize().ok() == out.canonicalize().ok()));
    if opts.overwrite && inside(&opts.start_from) {
        return Err(Error::invalid(
            "--start-from",
            opts.start_from.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
            "it lies in the --out folder that --overwrite clears",
            "copy it elsewhere first, or give another --out folder",
        ));
    }
    // refused before the folder is claimed or written
    if opts.resettle && scene.fill.is_none_or(|f| f.settle_time <= 0.0) {
        return Err(Error::invalid(
            "--resettle",
            "(given)",
            "the scene has no [fill] with a settle_time, whose settle criterion (settle_time, settle_rms_speed) a re-settle uses",
            "give the scene a [fill] with settle_time > 0, or drop --resettle",
        ));
    }
    let _claim = io::claim::claim(out, opts.overwrite, opts.resume.is_some())?;
    std::fs::write(out.join("scene.txt"), scene.report()).map_err(|source| Error::Output { path: out.join("scene.txt"), source })?;
    let scene_keys = scene.resolved_keys();
    let resume = match &opts.resume {
        Some(path) => {
            let ck = checkpoint::read(path, checkpoint_bound(scene))?;
            let differ = crate::scene::differences(&ck.scene_keys, &scene_keys, 4);
            if !differ.is_empty() {
                return Err(Error::invalid(
                    "--resume",
                    path.display(),
                    format!("the checkpoint was written by a run of another scene (or other --set values) than `{}`: {}", scene.name, differ.join("; ")),
                    format!("resume with the scene and --set values of the run that wrote it (scene `{}`)", ck.scene_name),
                ));
            }
            Some(ck)
        }
        None => None,
    };
    let mut world = build_world(scene)?;
    if let Some(path) = &opts.start_from {
        state::SettledState::read(path)?.apply(&mut world, scene.materials.len())?;
    }
    let moving = !matches!(world.machine, crate::machine::Machine::Fixed);
    // the flow is measured about the analytic bowl's axis, else about the frame of the first wall the
    // container carries (a meshed bowl)
    let carried = match &world.machine {
        crate::machine::Machine::Dynamic { carried, .. } | crate::machine::Machine::Prescribed { carried, .. } => carried.first().copied(),
        crate::machine::Machine::Fixed => None,
    };
    let bowl = world.walls.iter().position(|w| matches!(w.shape, crate::geometry::WallShape::Bowl(_))).or(carried);
    let (mut stepper, fallback) = build_stepper_on(scene, world, opts.threads, opts.backend);
    if let Some(why) = &fallback {
        eprintln!("{why}");
    }
    if let Some(ck) = &resume {
        stepper.load_state(&ck.engine)?;
    }
    let mut header = if moving { format!("{},{}", io::TIMESERIES_HEADER, MACHINE_COLUMNS) } else { io::TIMESERIES_HEADER.to_string() };
    let infos = scene.surface_infos();
    if scene.output.surfaces {
        for i in &infos {
            header.push_str(&format!(",{0}_impact_power,{0}_sliding_power", i.name));
        }
    }
    // a free part's centre of mass [m] and orientation (unit quaternion, world from body)
    for b in &scene.bodies {
        header.push_str(&format!(",{0}_x,{0}_y,{0}_z,{0}_qw,{0}_qx,{0}_qy,{0}_qz", scene.walls[b.wall].name));
    }
    // the surface totals at the last row, for the next row's powers
    let surface_rows = std::cell::RefCell::new(resume.as_ref().map(|ck| ck.surface_rows.clone()).unwrap_or_default());
    let (mut ts, mut frames) = match &resume {
        None => (
            CsvSink::create(&out.join("timeseries.csv"), &header)?,
            match scene.output.particles_every {
                Some(_) => Some(CsvSink::create(&out.join("particles.csv"), io::PARTICLES_HEADER)?),
                None => None,
            },
        ),
        Some(ck) => (
            CsvSink::append(&out.join("timeseries.csv"), ck.timeseries_bytes)?,
            match ck.particles_bytes {
                Some(len) => Some(CsvSink::append(&out.join("particles.csv"), len)?),
                None => None,
            },
        ),
    };
    let started = Instant::now();
    let first_step = stepper.world().step;
    let dt = stepper.dt();
    let n = stepper.world().particles.len();
    let mut summary = Summary {
        scene: scene.name.clone(),
        status: "running".into(),
        error: None,
        program: Program::THIS,
        origin: scene.origin.clone(),
        scene_resolved: scene.resolved(),
        particles: n,
        steps: 0,
        dt,
        sim_time: 0.0,
        wall_seconds: 0.0,
        particle_steps_per_second: 0.0,
        kinetic_energy: 0.0,
        rotational_energy: 0.0,
        contacts: 0,
        contact_law: stepper.law_name(),
        integrator: format!("{:?}", scene.time_step.integrator),
        threads: opts.threads,
        backend: stepper.backend(),
        seed: scene.seed,
        neighbour_builds: 0,
        settle: None,
        stage_seconds: StageTimes::default(),
        machine: None,
        sink_seconds: 0.0,
        surfaces: Vec::new(),
        media_removed_for_parts: 0,
        media_contact_work_j: None,
    };
    let mut periods = match &resume {
        Some(ck) => ck.periods.clone(),
        None => periods::PeriodLog::new(stepper.world().machine.omega()),
    };
    let mut vtk_frames: Vec<(f64, String)> = resume.as_ref().map(|ck| ck.vtk_frames.clone()).unwrap_or_default();
    // neighbour-list builds of earlier engines (before a resume, or before free parts were dropped in and
    // the engine built afresh) and the count of the present engine when it took over
    let mut builds_before = resume.as_ref().map_or(0, |ck| ck.neighbour_builds);
    let mut builds_at_start = stepper.neighbour_builds();
    if let Some(ck) = &resume {
        summary.settle = ck.settle;
        summary.media_removed_for_parts = ck.media_removed_for_parts;
    }
    let write_row = |ts: &mut CsvSink, s: &dyn Stepper, stage: &str| -> Result<Option<MachineSample>> {
        let row = Sample::of(s.world(), s.stats());
        let mut powers = if scene.output.surfaces { surface_powers(s, &mut surface_rows.borrow_mut()) } else { String::new() };
        for b in &s.world().bodies {
            let (p, q) = (b.position, b.rotation);
            powers.push_str(&format!(",{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e}", p.x, p.y, p.z, q.w, q.x, q.y, q.z));
        }
        if !moving {
            row.write_with(ts, stage, &powers)?;
            return Ok(None);
        }
        let m = machine_sample(s, bowl);
        row.write_with(
            ts,
            stage,
            &format!(
                ",{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.6e},{:.6e}{powers}",
                m.coords[0], m.coords[1], m.coords[2], m.coords[3], m.coords[4], m.coords[5], m.flow.circulation, m.flow.rollover
            ),
        )?;
        Ok(Some(m))
    };
    let wear: Vec<Option<(f64, f64)>> = infos.iter().map(|i| i.wear).collect();
    let steps_of = |secs: f64| ((secs / dt).round() as u64).max(1);
    let mut sink_forces = Vec::new();
    let mut sink_seconds = 0.0;
    let mut next_frame_time = 0.0;
    let result = (|| -> Result<()> {
        // a recording's provenance, for a resumed run too
        if let Some(k) = sink.as_deref_mut() {
            k.begin(scene)?;
        }
        let mut order = Vec::new();
        let (first, run_steps, mut done) = match &resume {
            Some(ck) => (ck.run_first_step, opts.duration.map(&steps_of).unwrap_or(ck.run_steps), ck.done),
            None => {
                write_row(&mut ts, stepper.as_ref(), "start")?;
                if let Some(k) = sink.as_deref_mut() {
                    send_frame(k, stepper.as_ref(), scene, &mut sink_forces, &mut sink_seconds)?;
                    next_frame_time = stepper.world().time + k.interval();
                }
                if opts.start_from.is_none() || opts.resettle {
                    let from_rest = opts.start_from.is_some();
                    summary.settle = settle_from(scene, stepper.as_mut(), from_rest, &mut |s| {
                        interrupted()?;
                        if let Some(k) = sink.as_deref_mut()
                            && s.world().time >= next_frame_time - 1e-12
                        {
                            send_frame(k, s, scene, &mut sink_forces, &mut sink_seconds)?;
                            next_frame_time = s.world().time + k.interval();
                        }
                        match (write_row(&mut ts, s, "settle")?, sink.as_deref_mut()) {
                            (Some(m), Some(k)) => k.machine_sample(m.t, &m.coords),
                            _ => Ok(()),
                        }
                    })?;
                    if scene.fill.is_some() {
                        state::SettledState::of(stepper.world()).write(&out.join("settled.json"))?;
                    }
                }
                // dropping parts in builds the engine afresh (its build count starts again)
                let dropping = stepper.world().bodies.iter().any(|b| b.parked);
                let builds_so_far = stepper.neighbour_builds() - builds_at_start;
                let removed = drop_parts(scene, &mut stepper, opts.threads, opts.backend)?;
                if dropping {
                    builds_before += builds_so_far;
                    builds_at_start = stepper.neighbour_builds();
                }
                if removed > 0 {
                    summary.media_removed_for_parts = removed;
                    summary.particles = stepper.world().particles.len();
                }
                let t_spin = stepper.world().time;
                stepper.machine_mut().start_spin(t_spin);
                stepper.record_impacts(true);
                if let Some(f) = frames.as_mut() {
                    io::write_particles(f, stepper.world(), &mut order)?;
                }
                if opts.vtk_every.is_some() {
                    write_vtk_frame(out, stepper.as_ref(), &wear, &mut vtk_frames)?;
                }
                (stepper.world().step, steps_of(opts.duration.unwrap_or(scene.duration)), 0)
            }
        };
        let every_ts = steps_of(scene.output.timeseries_every);
        let every_frame = scene.output.particles_every.map(steps_of);
        let every_vtk = opts.vtk_every.map(steps_of);
        let every_ck = opts.checkpoint_every.map(steps_of);
        let every_sink = sink.as_ref().map(|k| steps_of(k.interval()));
        // the surface accounts cover the steady spin: from the end of the drive's ramp
        let accounts_from = scene.output.surfaces.then(|| {
            let ramp = stepper.world().machine.ramp_time();
            if ramp > 0.0 { steps_of(ramp).min(run_steps) } else { 0 }
        });
        let start_accounts = |s: &mut dyn Stepper, done: u64| {
            if accounts_from == Some(done) {
                s.record_surfaces(true);
            }
        };
        start_accounts(stepper.as_mut(), done);
        let to_next = |done: u64, e: Option<u64>| e.map(|e| e - done % e).unwrap_or(u64::MAX);
        let mut progress = Progress::new(opts.progress, run_steps, n);
        while done < run_steps {
            let batch = (every_ts - done % every_ts)
                .min(to_next(done, every_frame))
                .min(to_next(done, every_vtk))
                .min(to_next(done, every_ck))
                .min(to_next(done, every_sink))
                .min(accounts_from.filter(|&a| a > done).map_or(u64::MAX, |a| a - done))
                .min(run_steps - done)
                .min(5000);
            interrupted()?;
            stepper.step_n(batch)?;
            done = stepper.world().step - first;
            start_accounts(stepper.as_mut(), done);
            if let (Some(k), Some(e)) = (sink.as_deref_mut(), every_sink)
                && done % e == 0
            {
                send_frame(k, stepper.as_ref(), scene, &mut sink_forces, &mut sink_seconds)?;
            }
            if (done % every_ts == 0 || done == run_steps)
                && let Some(m) = write_row(&mut ts, stepper.as_ref(), "run")?
            {
                periods.push(m.t, m.shaft, &m.coords, m.flow.circulation, m.flow.rollover);
                if let Some(k) = sink.as_deref_mut() {
                    k.machine_sample(m.t, &m.coords)?;
                }
            }
            if let (Some(f), Some(e)) = (frames.as_mut(), every_frame)
                && done % e == 0
            {
                io::write_particles(f, stepper.world(), &mut order)?;
            }
            if every_vtk.is_some_and(|e| done % e == 0) {
                write_vtk_frame(out, stepper.as_ref(), &wear, &mut vtk_frames)?;
            }
            if every_ck.is_some_and(|e| done % e == 0) && done < run_steps {
                let ck = checkpoint::Checkpoint {
                    scene_keys: scene_keys.clone(),
                    scene_name: scene.name.clone(),
                    run_first_step: first,
                    run_steps,
                    done,
                    timeseries_bytes: ts.written(),
                    particles_bytes: frames.as_ref().map(|f| f.written()),
                    vtk_frames: vtk_frames.clone(),
                    engine: stepper.save_state(),
                    periods: periods.clone(),
                    surface_rows: surface_rows.borrow().clone(),
                    settle: summary.settle,
                    neighbour_builds: builds_before + stepper.neighbour_builds() - builds_at_start,
                    media_removed_for_parts: summary.media_removed_for_parts,
                };
                checkpoint::write(&out.join("checkpoint.vbck"), &ck)?;
            }
            progress.update(done, stepper.world().time);
        }
        // the last state, where the run did not end on a frame
        if let (Some(k), Some(e)) = (sink.as_deref_mut(), every_sink)
            && done % e != 0
        {
            send_frame(k, stepper.as_ref(), scene, &mut sink_forces, &mut sink_seconds)?;
        }
        progress.finish();
        Ok(())
    })();
    let wall = started.elapsed().as_secs_f64();
    let w = stepper.world();
    let (ke, re) = w.particles.kinetic_energy();
    summary.steps = w.step;
    summary.sim_time = w.time;
    summary.wall_seconds = wall;
    // the steps of this invocation (a resumed run counts from its checkpoint)
    summary.particle_steps_per_second = w.particles.len() as f64 * (w.step - first_step) as f64 / wall.max(1e-9);
    summary.kinetic_energy = ke;
    summary.rotational_energy = re;
    summary.contacts = stepper.stats().contacts;
    summary.neighbour_builds = builds_before + stepper.neighbour_builds() - builds_at_start;
    summary.stage_seconds = stepper.stage_times();
    summary.sink_seconds = sink_seconds;
    if moving {
        summary.machine = Some(machine_summary(stepper.as_mut(), &periods));
    }
    let mut surfaces_written = Ok(());
    if let Some(acc) = stepper.surfaces() {
        summary.surfaces = infos.iter().zip(&acc.walls).map(|(i, c)| crate::surface::SurfaceSummary::of(i, c, acc.seconds)).collect();
        summary.media_contact_work_j = Some(acc.media_contact_work);
        surfaces_written = io::vtk::write_surfaces(out, stepper.world(), acc, &wear, None);
    }
    // the sink is closed however the run ended, so a recording is readable up to its last frame
    let result = match (result, sink.map(|k| k.finish())) {
        (Err(e), _) => Err(e),
        (Ok(()), Some(Err(e))) => Err(e),
        (Ok(()), _) => surfaces_written,
    };
    match &result {
        Ok(()) => summary.status = "completed".into(),
        Err(e) => {
            summary.status = match e {
                Error::BlowUp { .. } => "blew_up".into(),
                Error::Interrupted => "interrupted".into(),
                _ => "failed".into(),
            };
            summary.error = Some(e.to_string());
        }
    }
    // the first failure is the one to report (a full disk fails the CSV row before the summary)
    match (result, io::write_json(&out.join("summary.json"), &summary)) {
        (Ok(()), Ok(())) => Ok(summary),
        (Ok(()), Err(e)) => Err(e),
        (Err(e), written) => {
            if let Err(w) = written {
                eprintln!("{w}");
            }
            Err(e)
        }
    }
}

/// The surfaces' impact and sliding power since the last row [W], as CSV columns (`,P_imp,P_slide` a
/// surface); `last` holds the time and totals of the last row and is moved on.
fn surface_powers(s: &dyn Stepper, last: &mut (f64, Vec<(f64, f64)>)) -> String {
    let t = s.world().time;
    let walls = s.world().walls.len();
    let now: Vec<(f64, f64)> = match s.surfaces() {
        Some(acc) => (0..walls)
            .map(|w| {
                let c = acc.wall_total(w);
                (c.impact_energy, c.sliding_work)
            })
            .collect(),
        None => vec![(0.0, 0.0); walls],
    };
    let span = t - last.0;
    let mut out = String::new();
    for (k, &(e, w)) in now.iter().enumerate() {
        let (e0, w0) = last.1.get(k).copied().unwrap_or((0.0, 0.0));
        let rate = |a: f64, b: f64| if span > 0.0 { (a - b) / span } else { 0.0 };
        out.push_str(&format!(",{:.6e},{:.6e}", rate(e, e0), rate(w, w0)));
    }
    *last = (t, now);
    out
}

/// A VTK frame: particles and walls, and with surface accounts each mesh surface's totals so far.
fn write_vtk_frame(out: &std::path::Path, s: &dyn Stepper, wear: &[Option<(f64, f64)>], frames: &mut Vec<(f64, String)>) -> Result<()> {
    io::vtk::write_frame(out, s.world(), frames)?;
    match s.surfaces() {
        Some(acc) => io::vtk::write_surfaces(out, s.world(), acc, wear, Some(frames.len() - 1)),
        None => Ok(()),
    }
}

/// Drops the free parts that wait for the end of the settle (`placement = "after_settle"`) in at their
/// pose: the media they would overlap (touching or inside the part) are taken out, the others keep their
/// state and are numbered again in id order, and the engine is built afresh from that state (contact
/// histories start anew). Returns how many media were taken out (0, and nothing done, without such parts).
pub fn drop_parts(scene: &Scene, stepper: &mut Box<dyn Stepper>, threads: usize, backend: Backend) -> Result<usize> {
    if !stepper.world().bodies.iter().any(|b| b.parked) {
        return Ok(0);
    }
    let mut world = stepper.world().clone();
    for b in &mut world.bodies {
        b.parked = false;
    }
    for b in &world.bodies {
        b.place(&mut world.walls[b.wall]);
    }
    let parts: Vec<usize> = world.bodies.iter().map(|b| b.wall).collect();
    let p = &world.particles;
    let mut order = Vec::new();
    p.by_id(&mut order);
    let mut kept = Particles::default();
    let mut buf = crate::geometry::ContactBuf::default();
    for &k in &order {
        let k = k as usize;
        let hit = parts.iter().any(|&w| {
            let wall = &world.walls[w];
            let local = wall.state.rotation.inverse() * (p.pos[k] - wall.state.translation);
            buf.clear();
            wall.shape.contacts(local, p.radius[k], &mut buf);
            !buf.is_empty() || matches!(&wall.shape, crate::geometry::WallShape::Mesh(m) if m.contains(local))
        });
        if !hit {
            kept.push(&p.init_of(k));
        }
    }
    let removed = p.len() - kept.len();
    if kept.is_empty() {
        return Err(Error::invalid(
            "workpieces",
            "placement = \"after_settle\"",
            "the dropped parts overlap every medium",
            "drop the parts where the bed is, not over all of it",
        ));
    }
    world.particles = kept;
    *stepper = build_stepper_on(scene, world, threads, backend).0;
    Ok(removed)
}

/// Builds a snapshot and hands it to the sink; adds the time it took to `seconds`.
fn send_frame(sink: &mut dyn FrameSink, s: &dyn Stepper, scene: &Scene, forces: &mut Vec<crate::step::ContactForce>, seconds: &mut f64) -> Result<()> {
    let t = Instant::now();
    let mut snap = live::Snapshot::empty(scene.name.clone());
    live::fill_snapshot(&mut snap, s, scene, sink.contact_threshold(), forces);
    let r = sink.frame(snap);
    *seconds += t.elapsed().as_secs_f64();
    r
}

/// Extra timeseries columns of a moving bowl: CG displacement [m], rotation vector [rad], flow [m/s].
pub const MACHINE_COLUMNS: &str = "cg_dx,cg_dy,cg_dz,rot_x,rot_y,rot_z,circulation,rollover";

fn machine_summary(s: &mut dyn Stepper, periods: &periods::PeriodLog) -> MachineSummary {
    let omega = s.world().machine.omega().unwrap_or(0.0);
    let mut m = MachineSummary { omega, ..Default::default() };
    if let Some(c) = s.world().machine.container() {
        m.drive_work = c.drive_work;
        m.damper_work = c.damper_work;
    }
    let impacts = s.record_impacts(false);
    m.wall_impacts = (impacts.speed_count > 0 || impacts.force_count > 0).then(|| impacts.summary());
    // whole periods counted back from the end, at most the second half of the run (past the ramp)
    if let Some(periods::PeriodFit { periods: n, amplitude, phase, circulation, rollover }) = periods.fit() {
        let mean = |v: &[f64]| if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 };
        m.periods_averaged = n;
        m.amplitude = amplitude;
        m.phase = phase;
        m.circulation = mean(&circulation);
        m.rollover = mean(&rollover);
        m.circulation_per_period = circulation;
        m.rollover_per_period = rollover;
    }
    m
}

/// A progress bar on a terminal; plain lines every few seconds otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    plain: bool,
    particles: usize,
    total: u64,
    started: Instant,
    last_line: Instant,
}

impl Progress {
    fn new(enabled: bool, total: u64, particles: usize) -> Self {
        let tty = std::io::stderr().is_terminal();
        let bar = (enabled && tty).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {msg}  ETA {eta}").expect("valid template"));
            b
        });
        Progress { bar, plain: enabled && !tty, particles, total, started: Instant::now(), last_line: Instant::now() }
    }

    fn update(&mut self, done: u64, t: f64) {
        let el = self.started.elapsed().as_secs_f64().max(1e-9);
        let sps = done as f64 / el;
        let msg = format!("t = {t:.4} s  {sps:.0} steps/s  {:.3e} particle-steps/s", sps * self.particles as f64);
        if let Some(b) = &self.bar {
            b.set_position(done);
            b.set_message(msg);
        } else if self.plain && self.last_line.elapsed().as_secs_f64() > 5.0 {
            self.last_line = Instant::now();
            let eta = (self.total - done) as f64 / sps;
            eprintln!("step {done}/{}  {msg}  ETA {eta:.0} s", self.total);
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}
