//! The live simulation: a thread that owns the engine, takes [`Command`]s from a bounded channel at step
//! boundaries and publishes [`Snapshot`]s through a latest-value handoff ([`arc_swap::ArcSwap`]), so that
//! neither the simulation nor a viewer ever waits on the other. The app (feature `gui`) and live sinks are
//! thin readers of these snapshots; nothing here knows of windows.
//!
//! Operating conditions ([`OperatingPoint`]) change live: the preset is re-read with the new values, so
//! they are validated like any preset and the time step is re-derived (auto dt); the running engine then
//! takes the new pair table and dt ([`Stepper::retune`]) and the drive its new speed and phase
//! ([`Machine::take_operating_point`]), keeping positions, velocities and contact histories.

use crate::error::{Error, Result};
use crate::machine::Machine;
use crate::scene::Scene;
use crate::step::{ContactForce, Stepper};
use crate::world::World;
use arc_swap::ArcSwap;
use glam::{DQuat, DVec3};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::time::{Duration, Instant};

/// The preset text a live simulation is built from (kept, so that a change re-reads it).
#[derive(Debug, Clone)]
pub struct SceneSource {
    pub text: String,
    /// Where it came from, for messages.
    pub origin: String,
    /// Resolves relative mesh paths.
    pub base_dir: PathBuf,
    /// Why there is no preset text (a file not found or unreadable): the scene is then this error.
    pub unreadable: Option<String>,
}

impl SceneSource {
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let text = crate::io::read_text(path)?;
        Ok(SceneSource { text, origin: path.display().to_string(), base_dir: path.parent().map(PathBuf::from).unwrap_or_default(), unreadable: None })
    }

    /// Preset text that did not come from a file (a built-in preset, a test's scene).
    pub fn from_text(text: impl Into<String>, origin: impl Into<String>) -> Self {
        SceneSource { text: text.into(), origin: origin.into(), base_dir: PathBuf::new(), unreadable: None }
    }

    /// A source whose scene is the error `why` (the app opens and says it).
    pub fn failed(origin: impl Into<String>, why: impl Into<String>) -> Self {
        SceneSource { text: String::new(), origin: origin.into(), base_dir: PathBuf::new(), unreadable: Some(why.into()) }
    }

    /// The scene with the operating point and media count applied (`None`: as the preset has them).
    pub fn scene(&self, op: Option<&OperatingPoint>, count: Option<usize>) -> Result<Scene> {
        if let Some(why) = &self.unreadable {
            return Err(Error::Unreadable {
                path: PathBuf::from(&self.origin),
                problem: why.clone(),
                fix: "give a preset file that exists, or pick a built-in preset from the menu".into(),
            });
        }
        Scene::from_toml_edited(&self.text, &self.origin, &self.base_dir, &[], |raw| {
            if let Some(op) = op {
                op.apply(raw)?;
            }
            if let Some(n) = count {
                raw.fill
                    .as_mut()
                    .ok_or_else(|| Error::invalid("fill.count", n, "this scene has no [fill] to refill", "pick a preset with a [fill] table"))?
                    .count = n;
            }
            Ok(())
        })
    }
}

pub use crate::scene::OperatingPoint;

/// What a viewer asks of the simulation; taken between steps.
#[derive(Debug, Clone)]
pub enum Command {
    Play,
    Pause,
    /// Advance this many steps, then pause.
    Step(u64),
    /// Back to the start of the scene (fill placed again, same seed and media count).
    Reset,
    /// Fill again with this many media.
    Refill {
        count: usize,
    },
    SetOperatingPoint(OperatingPoint),
    /// Which contacts the snapshots' force network carries.
    SetContactThreshold(NetworkThreshold),
    /// Sets the surface accounts back to zero (after a change of operating point, so that the maps show
    /// the new one alone).
    ResetSurfaces,
    /// End the thread.
    Shutdown,
}

/// Where the scene is: the media fall into the bowl under gravity, then the shaft spins (paper sec. 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Filling,
    Spinning,
}

/// Which contacts a frame's force network carries.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum NetworkThreshold {
    /// The strong network: contacts at or above the frame's mean contact force, the part of the contacts
    /// that carries most of the load (Radjai et al., Phys. Rev. Lett. 80, 61, 1998). It follows the bed
    /// as it is filled, shaken or stiffened, so the network shows at any scale.
    #[default]
    StrongNetwork,
    /// Contacts at or above this force [N].
    Newtons(f64),
}

impl NetworkThreshold {
    /// The threshold in newtons for these contacts.
    pub fn resolve(self, forces: &[ContactForce]) -> f64 {
        match self {
            NetworkThreshold::Newtons(f) => f.max(0.0),
            NetworkThreshold::StrongNetwork if forces.is_empty() => 0.0,
            NetworkThreshold::StrongNetwork => forces.iter().map(|c| c.force).sum::<f64>() / forces.len() as f64,
        }
    }
}

impl std::str::FromStr for NetworkThreshold {
    type Err = Error;
    /// `mean` (the strong network) or a force in newtons.
    fn from_str(s: &str) -> Result<Self> {
        if s == "mean" {
            return Ok(NetworkThreshold::StrongNetwork);
        }
        match s.parse::<f64>() {
            Ok(f) if f.is_finite() && f >= 0.0 => Ok(NetworkThreshold::Newtons(f)),
            _ => Err(Error::invalid("--rerun-contacts", s, "not a contact threshold", "give `mean` (the strong network) or a force in newtons, e.g. 0.02")),
        }
    }
}

/// The most contact lines a frame carries: a bed of 1e5 media has ~3e5 contacts, and a frame of them all
/// costs the viewer more than it shows; the strongest are kept.
pub const MAX_NETWORK_LINES: usize = 50_000;

/// The contacts at or above `threshold` [N], the strongest [`MAX_NETWORK_LINES`] where there are more.
fn force_network(forces: &[ContactForce], threshold: f64, out: &mut Vec<ContactLine>) {
    out.clear();
    out.extend(forces.iter().filter(|c| c.force >= threshold).map(|c| ContactLine {
        a: c.a.as_vec3().to_array(),
        b: c.b.as_vec3().to_array(),
        force: c.force as f32,
        wall: c.j.is_none(),
    }));
    if out.len() > MAX_NETWORK_LINES {
        out.select_nth_unstable_by(MAX_NETWORK_LINES, |x, y| y.force.total_cmp(&x.force));
        out.truncate(MAX_NETWORK_LINES);
    }
}

/// Turns of a drawn support spring.
pub const SPRING_TURNS: usize = 7;
/// The radius of a drawn support spring's coil [m] (the paper machine's springs are a few cm across).
pub const SPRING_COIL_RADIUS: f32 = 0.015;

/// A support spring drawn as a coil from `a` to `b` [m]: straight leads (a tenth of the length each),
/// then [`SPRING_TURNS`] turns of a helix of radius [`SPRING_COIL_RADIUS`] about the axis, 12 points a
/// turn.
pub fn spring_coil(a: [f32; 3], b: [f32; 3]) -> Vec<[f32; 3]> {
    let (turns, coil_radius) = (SPRING_TURNS, SPRING_COIL_RADIUS);
    let (a, b) = (glam::Vec3::from_array(a), glam::Vec3::from_array(b));
    let axis = b - a;
    let Some(dir) = axis.try_normalize() else { return vec![a.to_array(), b.to_array()] };
    let (u, v) = dir.any_orthonormal_pair();
    let (start, end) = (a + 0.1 * axis, a + 0.9 * axis);
    let n = 12 * turns;
    let mut out = Vec::with_capacity(n + 3);
    out.push(a.to_array());
    for k in 0..=n {
        let f = k as f32 / n as f32;
        let phi = std::f32::consts::TAU * turns as f32 * f;
        // the radius grows over the first half turn and shrinks over the last, so the coil meets its leads
        let fade = (2.0 * turns as f32 * f.min(1.0 - f)).min(1.0);
        out.push((start.lerp(end, f) + coil_radius * fade * (phi.cos() * u + phi.sin() * v)).to_array());
    }
    out.push(b.to_array());
    out
}

/// One contact of the force network, in single precision for drawing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLine {
    pub a: [f32; 3],
    pub b: [f32; 3],
    /// Elastic normal force [N].
    pub force: f32,
    pub wall: bool,
}

impl Snapshot {
    /// The range of the contact forces in the frame's force network [N] (`None` without contacts): the
    /// ends of its width and colour scales, in the app and in Rerun.
    pub fn network_range(&self) -> Option<(f32, f32)> {
        let (lo, hi) = self.contacts.iter().fold((f32::MAX, f32::MIN), |(lo, hi), c| (lo.min(c.force), hi.max(c.force)));
        (lo <= hi).then_some((lo, hi))
    }
}

/// A wall as drawn: its shape and pose now, and its rest pose (for the magnified displacement).
#[derive(Debug, Clone)]
pub struct WallView {
    pub shape: crate::geometry::WallShape,
    pub rotation: DQuat,
    pub translation: DVec3,
    pub rest_translation: DVec3,
    pub on_container: bool,
}

/// The container's motion (present only for a dynamic or prescribed machine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContainerView {
    /// Displacement of the container's reference point from rest [m].
    pub displacement: DVec3,
    /// Rotation vector from rest [rad] (tilt about x and y, yaw about z).
    pub tilt: DVec3,
    /// Shaft angle [rad] (0 before the spin).
    pub shaft_angle: f64,
}

/// The engine's spheres on a device (the GPU backend's buffer, type-erased: the engine names no GPU
/// crate; the app downcasts it to `gpu::DeviceParticles`). Shared, not copied.
#[derive(Clone)]
pub struct DeviceParticles(pub Arc<dyn std::any::Any + Send + Sync>);

impl std::fmt::Debug for DeviceParticles {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("DeviceParticles")
    }
}

/// Everything a viewer shows of one moment; published whole, never mutated after.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Where the spheres are now, on the viewer's device, when the engine runs there (the GPU backend on
    /// a device shared with the app): draw them from it, with no copy back.
    pub device_particles: Option<DeviceParticles>,
    /// Counts publications (a viewer sees whether it is new).
    pub seq: u64,
    pub scene_name: String,
    pub running: bool,
    pub stage: Stage,
    pub time: f64,
    pub step: u64,
    pub dt: f64,
    /// The stability limit of the scene at this operating point [s].
    pub dt_limit: f64,
    /// Centres [m], radii [m] and speeds [m/s], in the engine's order. With `device_particles`, these
    /// (and the contacts and flow figures) are refreshed only a few times a second.
    pub positions: Vec<[f32; 3]>,
    pub radii: Vec<f32>,
    pub speeds: Vec<f32>,
    /// Each sphere's id, in the same order (a viewer that follows spheres shows them in id order).
    pub ids: Vec<u32>,
    /// Sum of the normal contact forces on each sphere [N] (colour by contact force).
    pub contact_load: Vec<f32>,
    /// Contacts above the threshold.
    pub contacts: Vec<ContactLine>,
    /// Contacts in all (above any threshold).
    pub contact_count: usize,
    pub walls: Vec<WallView>,
    pub container: Option<ContainerView>,
    pub kinetic_energy: f64,
    /// Period-free instantaneous mean circulation and roll-over speed in the bowl [m/s].
    pub circulation: f64,
    pub rollover: f64,
    pub steps_per_second: f64,
    pub particle_steps_per_second: f64,
    /// Simulated seconds per wall second.
    pub real_time_factor: f64,
    /// The operating point in effect, read back from the engine (the phase from the drive's weights).
    pub operating_point: Option<OperatingPoint>,
    /// A blow-up or a refused change, with its cause and fix; the app shows it and stays up.
    pub error: Option<String>,
    /// The last notice (e.g. a re-derived dt).
    pub notice: Option<String>,
    /// The engine that runs the step (`cpu`, `gpu (ADAPTER)`), and why where it is not the one asked for.
    pub engine: String,
    /// Smallest contact force in `contacts` [N] (the threshold resolved for this frame).
    pub contact_threshold: f64,
    /// Each support spring: its attachment on the container and its seat on the ground [m].
    pub springs: Vec<[[f32; 3]; 2]>,
    /// What the media have done to each wall and workpiece so far (empty without surface accounting).
    pub surfaces: Vec<SurfaceView>,
}

/// One accounted surface for a viewer: per triangle (meshes only) its intensity fields, and its rates.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SurfaceView {
    /// The wall it is (index into `walls`).
    pub wall: usize,
    pub name: String,
    /// Per triangle, each of [`crate::surface::Intensity::ALL`] (empty for an analytic wall).
    pub fields: [Vec<f32>; 3],
    /// Impact energy and sliding work per second of accounted time [W].
    pub impact_power: f64,
    pub sliding_power: f64,
    /// Accounted time [s].
    pub seconds: f64,
}

impl Snapshot {
    pub fn empty(scene_name: String) -> Self {
        Snapshot {
            device_particles: None,
            seq: 0,
            scene_name,
            running: false,
            stage: Stage::Filling,
            time: 0.0,
            step: 0,
            dt: 0.0,
            dt_limit: 0.0,
            positions: Vec::new(),
            radii: Vec::new(),
            speeds: Vec::new(),
            ids: Vec::new(),
            contact_load: Vec::new(),
            contacts: Vec::new(),
            contact_count: 0,
            walls: Vec::new(),
            container: None,
            kinetic_energy: 0.0,
            circulation: 0.0,
            rollover: 0.0,
            steps_per_second: 0.0,
            particle_steps_per_second: 0.0,
            real_time_factor: 0.0,
            operating_point: None,
            error: None,
            notice: None,
            engine: String::new(),
            contact_threshold: 0.0,
            springs: Vec::new(),
            surfaces: Vec::new(),
        }
    }
}

/// Options of the live thread.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    pub threads: usize,
    /// The engine (the CPU one where the GPU one cannot run the scene; the reason goes to stderr).
    pub backend: super::Backend,
    /// The viewer's device: the GPU engine is built on it and its spheres are drawn from its buffer,
    /// copied back to the CPU only a few times a second (for plots and the contact network).
    #[cfg(feature = "gpu")]
    pub device: Option<crate::gpu::SharedDevice>,
    /// Start stepping at once.
    pub autoplay: bool,
    /// Snapshots per wall second at most.
    pub publish_hz: f64,
    /// Which contacts the force network carries.
    pub contact_threshold: NetworkThreshold,
    /// Media count of the first fill (`None`: the preset's).
    pub count: Option<usize>,
}

impl Default for LiveOptions {
    fn default() -> Self {
        LiveOptions {
            threads: 1,
            backend: super::Backend::Cpu,
            #[cfg(feature = "gpu")]
            device: None,
            autoplay: true,
            publish_hz: 30.0,
            contact_threshold: NetworkThreshold::default(),
            count: None,
        }
    }
}

/// The viewer's end: send commands, read the latest snapshot.
pub struct LiveHandle {
    commands: SyncSender<Command>,
    latest: Arc<ArcSwap<Snapshot>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl LiveHandle {
    /// Starts the simulation thread on a scene. A scene that does not build is reported in the first
    /// snapshot's `error`; the thread stays up and takes a [`Command::Reset`] or a refill.
    pub fn spawn(source: SceneSource, options: LiveOptions) -> Self {
        let (tx, rx) = mpsc::sync_channel(64);
        let latest = Arc::new(ArcSwap::from_pointee(Snapshot::empty(source.origin.clone())));
        let out = latest.clone();
        let thread = std::thread::Builder::new()
            .name("vibrobowl-sim".into())
            .spawn(move || LiveSim::new(source, options, out).run(rx))
            .expect("spawn the simulation thread");
        LiveHandle { commands: tx, latest, thread: Some(thread) }
    }

    /// Queues a command; never blocks. Returns false when the queue is full (the command is dropped)
    /// or the thread has ended.
    pub fn send(&self, c: Command) -> bool {
        match self.commands.try_send(c) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => false,
        }
    }

    /// The latest snapshot (cheap: an `Arc`).
    pub fn latest(&self) -> Arc<Snapshot> {
        self.latest.load_full()
    }

    /// Waits (polling) until `pred` holds for a snapshot, up to `timeout`; for tests and scripts.
    pub fn wait_for(&self, timeout: Duration, pred: impl Fn(&Snapshot) -> bool) -> Option<Arc<Snapshot>> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            let s = self.latest();
            if pred(&s) {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        None
    }
}

/// Throughput of a live simulation: the mean of its one-second particle-steps/s windows over `secs` of
/// wall time once the shaft spins (for the viewer-cost measurement of `vibrobowl gui --measure`).
#[derive(Debug, Default, Clone)]
pub struct RateMeter {
    started: Option<Instant>,
    last: f64,
    pub windows: Vec<f64>,
}

impl RateMeter {
    /// Feeds a snapshot; returns true once `secs` have been measured.
    pub fn feed(&mut self, s: &Snapshot, secs: f64) -> bool {
        if s.stage != Stage::Spinning || s.particle_steps_per_second <= 0.0 {
            return false;
        }
        let started = *self.started.get_or_insert_with(Instant::now);
        // skip the first window, which may hold the fill
        if s.particle_steps_per_second != self.last && started.elapsed().as_secs_f64() > 1.0 {
            self.windows.push(s.particle_steps_per_second);
        }
        self.last = s.particle_steps_per_second;
        started.elapsed().as_secs_f64() >= secs
    }

    pub fn mean(&self) -> f64 {
        self.windows.iter().sum::<f64>() / self.windows.len().max(1) as f64
    }
}

impl Drop for LiveHandle {
    fn drop(&mut self) {
        // a full queue cannot hold the shutdown back: the channel closing ends the thread too
        let _ = self.commands.try_send(Command::Shutdown);
        let (tx, _) = mpsc::sync_channel(1);
        drop(std::mem::replace(&mut self.commands, tx));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The thread's state.
struct LiveSim {
    source: SceneSource,
    options: LiveOptions,
    out: Arc<ArcSwap<Snapshot>>,
    scene: Option<Scene>,
    stepper: Option<Box<dyn Stepper>>,
    op: Option<OperatingPoint>,
    count: Option<usize>,
    stage: Stage,
    /// Fill time at which the settle criterion is next looked at [s].
    next_settle_look: f64,
    /// The settle criterion of this fill (made at its first look).
    settle_watch: Option<super::SettleWatch>,
    running: bool,
    steps_left: Option<u64>,
    error: Option<String>,
    notice: Option<String>,
    /// The engine that runs, and why not the one asked for where they differ.
    engine: String,
    seq: u64,
    contact_threshold: NetworkThreshold,
    /// (wall time, sim time, step) at the start of the rate window.
    rate_mark: (Instant, f64, u64),
    rates: (f64, f64),
    forces: Vec<ContactForce>,
    /// The stepper's particles live on the viewer's device and are copied back only on `sync_world`,
    /// last at this time.
    deferred: Option<Instant>,
}

/// How often a deferred world is copied back for the snapshot's CPU figures (plots, contact network).
const DEFERRED_SYNC: Duration = Duration::from_millis(200);

impl LiveSim {
    fn new(source: SceneSource, options: LiveOptions, out: Arc<ArcSwap<Snapshot>>) -> Self {
        let (count, running, contact_threshold) = (options.count, options.autoplay, options.contact_threshold);
        let mut s = LiveSim {
            source,
            options,
            out,
            scene: None,
            stepper: None,
            op: None,
            count,
            stage: Stage::Filling,
            next_settle_look: 0.0,
            settle_watch: None,
            running,
            steps_left: None,
            error: None,
            notice: None,
            engine: String::new(),
            seq: 0,
            contact_threshold,
            rate_mark: (Instant::now(), 0.0, 0),
            rates: (0.0, 0.0),
            forces: Vec::new(),
            deferred: None,
        };
        s.rebuild();
        s
    }

    /// Builds the world afresh (start, reset, refill).
    fn rebuild(&mut self) {
        let built = self.source.scene(self.op.as_ref(), self.count).and_then(|scene| {
            let world = super::build_world(&scene)?;
            Ok((scene, world))
        });
        match built {
            Ok((scene, world)) => {
                #[cfg(feature = "gpu")]
                let device = self.options.device.as_ref();
                #[cfg(not(feature = "gpu"))]
                let device = None;
                let shared = device.is_some();
                let (mut stepper, fallback) = super::build_stepper_on_device(&scene, world, self.options.threads, self.options.backend, device);
                self.engine = match &fallback {
                    Some(why) => format!("{} ({why})", stepper.backend()),
                    None => stepper.backend(),
                };
                if let Some(why) = fallback {
                    eprintln!("{why}");
                }
                // an engine on the viewer's device: the viewer draws its spheres there, so they need not
                // come back every batch
                self.deferred = match stepper.on_device() {
                    Some(d) if shared => {
                        d.defer_world(true);
                        Some(Instant::now())
                    }
                    _ => None,
                };
                if self.op.is_none() {
                    self.op = Some(OperatingPoint::of(&scene));
                }
                self.stage = if scene.fill.is_some_and(|f| f.settle_time > 0.0) { Stage::Filling } else { Stage::Spinning };
                self.next_settle_look = 0.0;
                self.settle_watch = None;
                self.scene = Some(scene);
                self.stepper = Some(stepper);
                if self.stage == Stage::Spinning {
                    self.start_spin();
                }
                self.error = None;
            }
            Err(e) => {
                self.error = Some(format!("{e}"));
                self.running = false;
            }
        }
        self.rate_mark = (Instant::now(), 0.0, 0);
    }

    fn start_spin(&mut self) {
        if let (Some(s), Some(scene)) = (self.stepper.as_mut(), self.scene.as_ref()) {
            // free parts placed after the settle drop in now
            match super::drop_parts(scene, s, self.options.threads, self.options.backend) {
                Ok(n) if n > 0 => self.notice = Some(format!("the parts dropped in; {n} media they overlapped taken out")),
                Ok(_) => {}
                Err(e) => self.error = Some(e.to_string()),
            }
        }
        if let Some(s) = self.stepper.as_mut() {
            let t = s.world().time;
            s.machine_mut().start_spin(t);
            s.record_impacts(true);
            if self.scene.as_ref().is_some_and(|sc| sc.output.surfaces) {
                s.record_surfaces(true);
            }
        }
        self.stage = Stage::Spinning;
    }

    /// Applies a new operating point to the running engine: re-reads the preset with it (validation and
    /// auto dt as for any preset), then hands the pair table, dt and drive to the engine.
    fn retune(&mut self, op: OperatingPoint) {
        let scene = match self.source.scene(Some(&op), self.count) {
            Ok(s) => s,
            Err(e) => {
                self.notice = Some(format!("change refused: {e}"));
                return;
            }
        };
        self.op = Some(op);
        if let Some(stepper) = self.stepper.as_mut() {
            let old_dt = stepper.dt();
            let new_dt = scene.time_step.dt;
            stepper.retune(scene.pairs.clone(), new_dt);
            let t = stepper.world().time;
            stepper.machine_mut().take_operating_point(&scene.machine, t);
            if new_dt != old_dt {
                self.notice = Some(format!("time step re-derived: {old_dt:.3e} s -> {new_dt:.3e} s (limit {:.3e} s)", scene.time_step.limit));
            }
        }
        self.scene = Some(scene);
    }

    fn handle(&mut self, c: Command) -> bool {
        match c {
            Command::Play => {
                self.running = self.stepper.is_some() && self.error.is_none();
                self.steps_left = None;
            }
            Command::Pause => self.running = false,
            Command::Step(n) => {
                self.running = self.stepper.is_some() && self.error.is_none();
                self.steps_left = Some(n.max(1));
            }
            Command::Reset => {
                self.rebuild();
                self.notice = Some("reset".into());
            }
            Command::Refill { count } => {
                self.count = Some(count);
                self.rebuild();
                self.notice = Some(format!("refilled with {count} media"));
            }
            Command::SetOperatingPoint(op) => self.retune(op),
            Command::SetContactThreshold(f) => self.contact_threshold = f,
            Command::ResetSurfaces => {
                if let Some(s) = self.stepper.as_mut() {
                    s.reset_surfaces();
                }
                self.notice = Some("surface accounts reset".into());
            }
            Command::Shutdown => return false,
        }
        true
    }

    fn run(mut self, rx: Receiver<Command>) {
        let publish_every = Duration::from_secs_f64(1.0 / self.options.publish_hz.max(1.0));
        let mut last_publish = Instant::now() - publish_every;
        let mut batch: u64 = 1;
        let mut dirty = true;
        let mut publish_cost = Duration::ZERO;
        loop {
            // commands at the step boundary; wait for one only while idle
            loop {
                let c = if self.running {
                    match rx.try_recv() {
                        Ok(c) => c,
                        Err(mpsc::TryRecvError::Empty) => break,
                        Err(mpsc::TryRecvError::Disconnected) => return,
                    }
                } else {
                    match rx.recv_timeout(Duration::from_millis(50)) {
                        Ok(c) => c,
                        Err(RecvTimeoutError::Timeout) => break,
                        Err(RecvTimeoutError::Disconnected) => return,
                    }
                };
                if !self.handle(c) {
                    return;
                }
                dirty = true;
            }
            if self.running {
                let n = self.steps_left.map_or(batch, |left| left.min(batch));
                let started = Instant::now();
                self.advance(n);
                // size batches to about a quarter of the publishing interval, so commands are taken soon
                let took = started.elapsed().as_secs_f64().max(1e-6);
                let target = publish_every.as_secs_f64() * 0.25;
                batch = ((n as f64 * target / took).round() as u64).clamp(1, 10_000);
                if let Some(left) = self.steps_left.as_mut() {
                    *left -= n.min(*left);
                    if *left == 0 {
                        self.running = false;
                        self.steps_left = None;
                    }
                }
                dirty = true;
            }
            // a snapshot costs O(particles + contacts): publish no more often than every ten of its own
            // costs, so that publishing takes at most about a tenth of the simulation's time
            if dirty && (last_publish.elapsed() >= publish_every.max(publish_cost * 10) || !self.running) {
                let t = Instant::now();
                self.publish();
                publish_cost = t.elapsed();
                last_publish = Instant::now();
                dirty = false;
            }
        }
    }

    fn advance(&mut self, n: u64) {
        let (Some(stepper), Some(scene)) = (self.stepper.as_mut(), self.scene.as_ref()) else {
            self.running = false;
            return;
        };
        if let Err(e) = stepper.step_n(n) {
            self.error = Some(format!("{e}"));
            self.running = false;
            return;
        }
        if self.stage == Stage::Filling
            && let Some(f) = scene.fill
        {
            let w = stepper.world();
            let watch = self.settle_watch.get_or_insert_with(|| super::SettleWatch::new(scene, w, &f));
            // a fill starts at t = 0 (every rebuild makes a new world)
            let elapsed = w.time;
            // as the headless settle: the energy is looked at once per output interval (the media
            // start at rest, so a look in the first steps would call them settled)
            let interval = scene.output.timeseries_every.max(10.0 * stepper.dt());
            let looked = elapsed >= self.next_settle_look;
            if looked {
                self.next_settle_look = elapsed + interval;
                if let (Some(d), true) = (stepper.on_device(), self.deferred.is_some()) {
                    d.sync_world();
                    self.deferred = Some(Instant::now());
                }
            }
            let w = stepper.world();
            if elapsed >= f.settle_time || (looked && elapsed >= interval && watch.settled(w.particles.kinetic_energy().0, elapsed)) {
                self.start_spin();
                self.notice = Some(format!("filled in {elapsed:.3} s; the shaft spins"));
            }
        }
        // throughput over windows of about a second
        let (t0, sim0, step0) = self.rate_mark;
        let Some(w) = self.stepper.as_ref().map(|s| s.world()) else { return };
        let wall = t0.elapsed().as_secs_f64();
        if wall >= 1.0 || step0 == 0 {
            if step0 != 0 && wall > 0.0 {
                self.rates = ((w.step - step0) as f64 / wall, (w.time - sim0) / wall);
            }
            self.rate_mark = (Instant::now(), w.time, w.step);
        }
    }

    fn publish(&mut self) {
        self.seq += 1;
        let mut s = Snapshot::empty(self.scene.as_ref().map(|s| s.name.clone()).unwrap_or_else(|| self.source.origin.clone()));
        s.seq = self.seq;
        s.running = self.running;
        s.stage = self.stage;
        s.error = self.error.clone();
        s.notice = self.notice.clone();
        s.engine = self.engine.clone();
        if let (Some(device), Some(synced)) = (self.stepper.as_mut().and_then(|s| s.on_device()), self.deferred.as_mut()) {
            if synced.elapsed() >= DEFERRED_SYNC || !self.running {
                device.sync_world();
                *synced = Instant::now();
            }
            s.device_particles = Some(DeviceParticles(device.device_particles()));
        }
        if let (Some(stepper), Some(scene)) = (self.stepper.as_ref(), self.scene.as_ref()) {
            fill_snapshot(&mut s, stepper.as_ref(), scene, self.contact_threshold, &mut self.forces);
            let w = stepper.world();
            let p = &w.particles;
            s.steps_per_second = self.rates.0;
            s.particle_steps_per_second = self.rates.0 * p.len() as f64;
            s.real_time_factor = self.rates.1;
            s.operating_point = self.op.map(|op| OperatingPoint {
                phase_deg: w.machine.phase().map(f64::to_degrees).or(op.phase_deg),
                omega: w.machine.omega().or(op.omega),
                ..op
            });
        }
        self.out.store(Arc::new(s));
    }
}

/// Fills a snapshot's state from the engine (everything but the live thread's own fields: seq, running,
/// rates, notices). `forces` is scratch. Used by the live thread and by the headless frame sinks.
pub fn fill_snapshot(s: &mut Snapshot, stepper: &dyn Stepper, scene: &Scene, network: NetworkThreshold, forces: &mut Vec<ContactForce>) {
    let w: &World = stepper.world();
    let p = &w.particles;
    s.scene_name = scene.name.clone();
    s.time = w.time;
    s.step = w.step;
    s.dt = stepper.dt();
    s.dt_limit = scene.time_step.limit;
    s.positions = p.pos.iter().map(|x| x.as_vec3().to_array()).collect();
    s.radii = p.radius.iter().map(|&r| r as f32).collect();
    s.speeds = p.vel.iter().map(|v| v.length() as f32).collect();
    s.ids.clone_from(&p.id);
    forces.clear();
    stepper.contact_forces(0.0, forces);
    s.contact_count = forces.len();
    let mut load = vec![0.0f32; p.len()];
    for c in forces.iter() {
        load[c.i as usize] += c.force as f32;
        if let Some(j) = c.j {
            load[j as usize] += c.force as f32;
        }
    }
    s.contact_load = load;
    s.contact_threshold = network.resolve(forces);
    force_network(forces, s.contact_threshold, &mut s.contacts);
    let carried: Vec<usize> = match &w.machine {
        Machine::Dynamic { carried, .. } | Machine::Prescribed { carried, .. } => carried.clone(),
        Machine::Fixed => Vec::new(),
    };
    s.walls = w
        .walls
        .iter()
        .enumerate()
        .map(|(k, wall)| WallView {
            shape: wall.shape.clone(),
            rotation: wall.state.rotation,
            translation: wall.state.translation,
            rest_translation: wall.state.rest_translation,
            on_container: carried.contains(&k),
        })
        .collect();
    let m = super::machine_sample(stepper, w.walls.iter().position(|x| matches!(x.shape, crate::geometry::WallShape::Bowl(_))));
    s.container = None;
    s.springs.clear();
    if !matches!(w.machine, Machine::Fixed) {
        s.container = Some(ContainerView {
            displacement: DVec3::new(m.coords[0], m.coords[1], m.coords[2]),
            tilt: DVec3::new(m.coords[3], m.coords[4], m.coords[5]),
            shaft_angle: m.shaft,
        });
    }
    if let Some(c) = w.machine.container() {
        for sp in &c.supports {
            // drawn from the attachment to a seat 80 mm back along the spring's axis from its rest position
            s.springs.push([c.world_point(sp.point).as_vec3().to_array(), (sp.rest_world - sp.direction * 0.08).as_vec3().to_array()]);
        }
    }
    s.circulation = m.flow.circulation;
    s.rollover = m.flow.rollover;
    let (t, r) = p.kinetic_energy();
    s.kinetic_energy = t + r;
    fill_surfaces(&mut s.surfaces, w, stepper.surfaces());
}

/// The snapshot's surface views from the engine's accounts.
fn fill_surfaces(out: &mut Vec<SurfaceView>, w: &World, accounts: Option<&crate::surface::SurfaceAccounts>) {
    use crate::surface::Intensity;
    out.clear();
    let Some(acc) = accounts else { return };
    for (k, (wall, cells)) in w.walls.iter().zip(&acc.walls).enumerate() {
        let fields = match &wall.shape {
            crate::geometry::WallShape::Mesh(m) => {
                Intensity::ALL.map(|i| cells.iter().enumerate().map(|(t, c)| i.of(c, m.triangle_area(t), acc.seconds) as f32).collect())
            }
            _ => Default::default(),
        };
        let total = acc.wall_total(k);
        let rate = |x: f64| if acc.seconds > 0.0 { x / acc.seconds } else { 0.0 };
        out.push(SurfaceView {
            wall: k,
            name: wall.name.clone(),
            fields,
            impact_power: rate(total.impact_energy),
            sliding_power: rate(total.sliding_work),
            seconds: acc.seconds,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contact(force: f64) -> ContactForce {
        ContactForce { a: DVec3::ZERO, b: DVec3::X, i: 0, j: Some(1), force }
    }

    /// The strong network is every contact at or above the mean force; a threshold in newtons is that
    /// force; the text forms parse and bad ones are refused by name.
    #[test]
    fn the_network_threshold_resolves_and_parses() {
        let forces: Vec<ContactForce> = [1.0, 2.0, 3.0, 10.0].map(contact).to_vec();
        assert_eq!(NetworkThreshold::StrongNetwork.resolve(&forces), 4.0);
        assert_eq!(NetworkThreshold::StrongNetwork.resolve(&[]), 0.0);
        assert_eq!(NetworkThreshold::Newtons(0.5).resolve(&forces), 0.5);
        let mut lines = Vec::new();
        force_network(&forces, 4.0, &mut lines);
        assert_eq!(lines.iter().map(|l| l.force).collect::<Vec<_>>(), vec![10.0]);
        assert_eq!("mean".parse::<NetworkThreshold>().ok(), Some(NetworkThreshold::StrongNetwork));
        assert_eq!("0.02".parse::<NetworkThreshold>().ok(), Some(NetworkThreshold::Newtons(0.02)));
        for bad in ["-1", "NaN", "inf", "strong"] {
            let e = bad.parse::<NetworkThreshold>().unwrap_err().to_string();
            assert!(e.contains("--rerun-contacts") && e.contains("mean"), "{bad}: {e}");
        }
    }

    /// A drawn spring starts and ends at its two points, its coil stays within its radius of the axis
    /// and reaches it, and it turns SPRING_TURNS times about the axis.
    #[test]
    fn a_spring_coil_joins_its_ends_and_turns_about_its_axis() {
        let (a, b) = ([0.1, 0.0, 0.0], [0.1, 0.0, -0.08]);
        let coil = spring_coil(a, b);
        assert_eq!((coil[0], coil[coil.len() - 1]), (a, b));
        let off_axis: Vec<glam::Vec2> = coil.iter().map(|p| glam::Vec2::new(p[0] - 0.1, p[1])).collect();
        let widest = off_axis.iter().map(|v| v.length()).fold(0.0f32, f32::max);
        assert!((widest - SPRING_COIL_RADIUS).abs() < 1e-6, "{widest}");
        // the winding number about the axis: the sum of the angle steps where the coil is off the axis
        // (the first and the last step start or end on it: 2 of the 12 steps a turn are not counted)
        let turned: f32 = off_axis.windows(2).filter(|w| w[0].length() > 1e-4 && w[1].length() > 1e-4).map(|w| w[0].angle_to(w[1])).sum();
        let turns = (turned / std::f32::consts::TAU).abs();
        assert!((turns - (SPRING_TURNS as f32 - 2.0 / 12.0)).abs() < 1e-3, "{turns} turns");
    }
}
