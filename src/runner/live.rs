//! The live simulation: a thread that owns a [`Run`] (the same state machine the headless run steps),
//! takes [`Command`]s from a bounded channel between steps and publishes [`Snapshot`]s through a
//! latest-value handoff ([`arc_swap::ArcSwap`]), so that neither the simulation nor a viewer ever waits
//! on the other. The app (feature `gui`) is a thin reader of these snapshots; nothing here knows of
//! windows. Outputs attached while it runs (a Rerun recording) are [`Sink`]s, as in the headless run.
//!
//! The preset is read and validated once. Operating conditions ([`OperatingPoint`]) change live through
//! the scene's stored schema ([`Scene::with_operating_point`]: validated like any preset, the time step
//! re-derived, no file read); the running engine then takes the new pair table and dt
//! ([`Run::retune`]) and the drive its new speed and phase, keeping positions, velocities and contact
//! histories.

use super::run::{EngineChoice, Moments, Run, Start};
use super::sink::{Marks, Sink, Sinks};
pub use super::snapshot::*;
use crate::error::{Error, Result};
use crate::scene::Scene;
use crate::step::ContactForce;
use arc_swap::ArcSwap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::time::{Duration, Instant};

pub use super::run::Stage;
pub use crate::scene::OperatingPoint;

/// The preset text a live simulation is built from (read and validated once; a reset after a failed
/// read tries again).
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

    /// The preset read and validated.
    pub fn scene(&self) -> Result<Scene> {
        if let Some(why) = &self.unreadable {
            return Err(Error::Unreadable {
                path: PathBuf::from(&self.origin),
                problem: why.clone(),
                fix: "give a preset file that exists, or pick a built-in preset from the menu".into(),
            });
        }
        Scene::from_toml(&self.text, &self.origin, &self.base_dir, &[])
    }
}

/// What a viewer asks of the simulation; taken between steps.
#[derive(Debug)]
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
    /// Attaches an output (a Rerun recording): it sees the run from the next stop on.
    Attach(AttachedSink),
    /// Finishes and drops every attached output; the notice says how each closed.
    DetachAll,
    /// Sends a copy of the run's state now (world and surface accounts) to the given channel: for tests
    /// and scripts that compare a live run with a headless one.
    Inspect(SyncSender<Inspection>),
    /// End the thread.
    Shutdown,
}

/// An output to attach to a live run.
pub struct AttachedSink(pub Box<dyn Sink>);

impl std::fmt::Debug for AttachedSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "AttachedSink({})", self.0.name())
    }
}

/// A live run's state at a step boundary ([`Command::Inspect`]).
#[derive(Debug, Clone)]
pub struct Inspection {
    pub world: crate::world::World,
    pub stage: Stage,
    pub surfaces: Option<crate::surface::SurfaceAccounts>,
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

impl LiveOptions {
    fn engine(&self) -> EngineChoice {
        EngineChoice {
            threads: self.threads.max(1),
            backend: self.backend,
            #[cfg(feature = "gpu")]
            device: self.device.clone(),
        }
    }
}

/// What the live thread says of itself in a snapshot, beside the run's state.
#[derive(Debug, Clone, Default)]
pub struct LiveStatus {
    pub running: bool,
    pub error: Option<String>,
    pub notice: Option<String>,
    /// The engine that runs, and why not the one asked for where they differ.
    pub engine: String,
    /// Steps per wall second and simulated seconds per wall second, over about a second.
    pub rates: (f64, f64),
    pub operating_point: Option<OperatingPoint>,
    pub device_particles: Option<DeviceParticles>,
}

/// The app's snapshots as a sink: each stop it is shown builds a [`Snapshot`] and publishes it as the
/// latest (the live thread shows it a stop about 30 times a wall second).
pub struct SnapshotSink {
    out: Arc<ArcSwap<Snapshot>>,
    seq: u64,
    forces: Vec<ContactForce>,
    pub threshold: NetworkThreshold,
    pub status: LiveStatus,
    /// Named where there is no run (a scene that does not build).
    pub origin: String,
}

impl SnapshotSink {
    pub fn new(out: Arc<ArcSwap<Snapshot>>, threshold: NetworkThreshold, origin: String) -> Self {
        SnapshotSink { out, seq: 0, forces: Vec::new(), threshold, status: LiveStatus::default(), origin }
    }

    /// Publishes the run's state now (or the status alone without a run).
    pub fn publish(&mut self, run: Option<&Run>) {
        self.seq += 1;
        let name = run.map_or_else(|| self.origin.clone(), |r| r.scene().name.clone());
        let mut s = Snapshot::empty(name);
        s.seq = self.seq;
        let st = &self.status;
        s.running = st.running;
        s.error = st.error.clone();
        s.notice = st.notice.clone();
        s.engine = st.engine.clone();
        s.device_particles = st.device_particles.clone();
        if let Some(run) = run {
            s.stage = run.stage();
            fill_snapshot(&mut s, run.stepper(), run.scene(), self.threshold, &mut self.forces);
            let w = run.world();
            s.steps_per_second = st.rates.0;
            s.particle_steps_per_second = st.rates.0 * w.particles.len() as f64;
            s.real_time_factor = st.rates.1;
            s.operating_point = st.operating_point.map(|op| OperatingPoint {
                phase_deg: w.machine.phase().map(f64::to_degrees).or(op.phase_deg),
                omega: w.machine.omega().or(op.omega),
                ..op
            });
        }
        self.out.store(Arc::new(s));
    }
}

impl Sink for SnapshotSink {
    fn name(&self) -> &'static str {
        "app snapshot"
    }
    fn observe(&mut self, run: &Run, _: &Moments, _: &Marks) -> Result<()> {
        self.publish(Some(run));
        Ok(())
    }
}

/// The thread's state.
struct LiveSim {
    source: SceneSource,
    options: LiveOptions,
    /// The preset's scene, read and validated once (`None` until it reads).
    base: Option<Scene>,
    run: Option<Run>,
    op: Option<OperatingPoint>,
    count: Option<usize>,
    snapshots: SnapshotSink,
    /// Outputs attached while the run goes (a recording).
    attached: Sinks,
    steps_left: Option<u64>,
    /// (wall time, sim time, step) at the start of the rate window.
    rate_mark: (Instant, f64, u64),
    /// The run's particles live on the viewer's device and are copied back only when synced, last at
    /// this time.
    deferred: Option<Instant>,
}

/// How often a deferred world is copied back for the snapshot's CPU figures (plots, contact network).
const DEFERRED_SYNC: Duration = Duration::from_millis(200);

impl LiveSim {
    fn new(source: SceneSource, options: LiveOptions, out: Arc<ArcSwap<Snapshot>>) -> Self {
        let snapshots = SnapshotSink::new(out, options.contact_threshold, source.origin.clone());
        let mut s = LiveSim {
            source,
            count: options.count,
            options,
            base: None,
            run: None,
            op: None,
            snapshots,
            attached: Sinks::new(),
            steps_left: None,
            rate_mark: (Instant::now(), 0.0, 0),
            deferred: None,
        };
        s.snapshots.status.running = s.options.autoplay;
        s.rebuild();
        s
    }

    fn status(&mut self) -> &mut LiveStatus {
        &mut self.snapshots.status
    }

    /// The scene at the operating point and media count asked for, from the preset read once.
    fn scene(&mut self) -> Result<Scene> {
        if self.base.is_none() {
            self.base = Some(self.source.scene()?);
        }
        let (op, count) = (self.op, self.count);
        let base = self.base.as_ref().expect("read above");
        base.edited(|raw| {
            if let Some(op) = op {
                op.apply(raw)?;
            }
            if let Some(n) = count {
                let fill = raw.fill.as_mut();
                fill.ok_or_else(|| Error::invalid("fill.count", n, "this scene has no [fill] to refill", "pick a preset with a [fill] table"))?.count = n;
            }
            Ok(())
        })
    }

    /// Builds the run afresh (start, reset, refill).
    fn rebuild(&mut self) {
        let built = self.scene().and_then(|scene| Run::new(scene, Start::Fill, self.options.engine(), None));
        match built {
            Ok(mut run) => {
                run.keep_periods(false);
                let engine = run.stepper().backend();
                self.status().engine = match run.fallback() {
                    Some(why) => format!("{engine} ({why})"),
                    None => engine,
                };
                if let Some(why) = run.fallback() {
                    eprintln!("{why}");
                }
                self.deferred = None;
                // an engine on the viewer's device: the viewer draws its spheres there, so they need not
                // come back every batch
                #[cfg(feature = "gpu")]
                if self.options.device.is_some() && run.stepper_mut().on_device().is_some() {
                    run.defer_world(true);
                    self.deferred = Some(Instant::now());
                }
                if self.op.is_none() {
                    self.op = Some(OperatingPoint::of(run.scene()));
                }
                self.status().operating_point = self.op;
                self.status().error = None;
                self.run = Some(run);
            }
            Err(e) => {
                self.run = None;
                self.status().error = Some(format!("{e}"));
                self.status().running = false;
            }
        }
        self.rate_mark = (Instant::now(), 0.0, 0);
    }

    /// Applies a new operating point to the running engine, through the scene's stored schema.
    fn retune(&mut self, op: OperatingPoint) {
        let Some(run) = self.run.as_mut() else {
            self.op = Some(op);
            return;
        };
        let scene = match run.scene().with_operating_point(&op) {
            Ok(s) => s,
            Err(e) => {
                self.status().notice = Some(format!("change refused: {e}"));
                return;
            }
        };
        let limit = scene.time_step.limit;
        let (old_dt, new_dt) = run.retune(scene);
        self.op = Some(op);
        self.status().operating_point = Some(op);
        if new_dt != old_dt {
            self.status().notice = Some(format!("time step re-derived: {old_dt:.3e} s -> {new_dt:.3e} s (limit {limit:.3e} s)"));
        }
    }

    /// Takes a command; false: end the thread.
    fn handle(&mut self, c: Command) -> bool {
        let can_run = self.run.is_some() && self.status().error.is_none();
        match c {
            Command::Play => {
                self.status().running = can_run;
                self.steps_left = None;
            }
            Command::Pause => self.status().running = false,
            Command::Step(n) => {
                self.status().running = can_run;
                self.steps_left = Some(n.max(1));
            }
            Command::Reset => {
                self.rebuild();
                self.status().notice = Some("reset".into());
            }
            Command::Refill { count } => {
                self.count = Some(count);
                self.rebuild();
                self.status().notice = Some(format!("refilled with {count} media"));
            }
            Command::SetOperatingPoint(op) => self.retune(op),
            Command::SetContactThreshold(f) => self.snapshots.threshold = f,
            Command::ResetSurfaces => {
                if let Some(r) = self.run.as_mut() {
                    r.reset_surfaces();
                }
                self.status().notice = Some("surface accounts reset".into());
            }
            Command::Attach(AttachedSink(sink)) => self.attach(sink),
            Command::DetachAll => self.detach_all(),
            Command::Inspect(reply) => {
                if let Some(r) = self.run.as_mut() {
                    r.sync_world();
                    let _ = reply.try_send(Inspection { world: r.world().clone(), stage: r.stage(), surfaces: r.stepper().surfaces().cloned() });
                }
            }
            Command::Shutdown => return false,
        }
        true
    }

    fn attach(&mut self, mut sink: Box<dyn Sink>) {
        let Some(run) = self.run.as_ref() else {
            self.status().notice = Some(format!("{}: no run to attach to", sink.name()));
            return;
        };
        match sink.begin(run) {
            Ok(()) => self.attached.push(sink),
            Err(e) => self.status().notice = Some(format!("{}: {e}", sink.name())),
        }
    }

    fn detach_all(&mut self) {
        let mut sinks = std::mem::take(&mut self.attached);
        if let Some(run) = self.run.as_ref() {
            let names = sinks.names().join(", ");
            self.status().notice = Some(match sinks.finish(run, &Ok(())) {
                Ok(()) => format!("closed {names}"),
                Err(e) => e.to_string(),
            });
        }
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
                let c = if self.status().running {
                    match rx.try_recv() {
                        Ok(c) => c,
                        Err(mpsc::TryRecvError::Empty) => break,
                        Err(mpsc::TryRecvError::Disconnected) => return self.close(),
                    }
                } else {
                    match rx.recv_timeout(Duration::from_millis(50)) {
                        Ok(c) => c,
                        Err(RecvTimeoutError::Timeout) => break,
                        Err(RecvTimeoutError::Disconnected) => return self.close(),
                    }
                };
                if !self.handle(c) {
                    return self.close();
                }
                dirty = true;
            }
            if self.status().running {
                let n = self.steps_left.map_or(batch, |left| left.min(batch));
                let started = Instant::now();
                let taken = self.advance(n);
                // size batches to about a quarter of the publishing interval, so commands are taken soon
                let took = started.elapsed().as_secs_f64().max(1e-6);
                let target = publish_every.as_secs_f64() * 0.25;
                batch = ((taken.max(1) as f64 * target / took).round() as u64).clamp(1, 10_000);
                if let Some(left) = self.steps_left.as_mut() {
                    *left -= taken.min(*left);
                    if *left == 0 {
                        self.status().running = false;
                        self.steps_left = None;
                    }
                }
                dirty = true;
            }
            // a snapshot costs O(particles + contacts): publish no more often than every ten of its own
            // costs, so that publishing takes at most about a tenth of the simulation's time
            if dirty && (last_publish.elapsed() >= publish_every.max(publish_cost * 10) || !self.status().running) {
                let t = Instant::now();
                self.publish();
                publish_cost = t.elapsed();
                last_publish = Instant::now();
                dirty = false;
            }
        }
    }

    /// The attached outputs finished as the thread ends (a recording stays readable).
    fn close(mut self) {
        self.detach_all();
    }

    /// Up to `n` steps, through the run's own stops (each shown to the attached outputs); the steps taken.
    fn advance(&mut self, n: u64) -> u64 {
        let Some(run) = self.run.as_mut() else {
            self.snapshots.status.running = false;
            return 0;
        };
        let first = run.step();
        while run.step() - first < n {
            let before = run.step();
            let at = match run.advance(n - (run.step() - first)) {
                Ok(at) => at,
                Err(e) => {
                    self.snapshots.status.error = Some(format!("{e}"));
                    self.snapshots.status.running = false;
                    break;
                }
            };
            if at.spin_started {
                let t = run.world().time;
                self.snapshots.status.notice = Some(match run.media_removed_for_parts() {
                    0 => format!("filled in {t:.3} s; the shaft spins"),
                    k => format!("filled in {t:.3} s; the parts dropped in, {k} media they overlapped taken out; the shaft spins"),
                });
            }
            if let Err(e) = self.attached.observe(run, &at) {
                // a failing output stops itself, not the run
                self.snapshots.status.notice = Some(e.to_string());
                let _ = self.attached.finish(run, &Err(Error::Interrupted));
                self.attached = Sinks::new();
            }
            if at.finished || (run.step() == before && !at.spin_started) {
                break;
            }
        }
        let taken = run.step() - first;
        self.measure_rates();
        taken
    }

    /// Throughput over windows of about a second.
    fn measure_rates(&mut self) {
        let (t0, sim0, step0) = self.rate_mark;
        let Some(w) = self.run.as_ref().map(|r| r.world()) else { return };
        let wall = t0.elapsed().as_secs_f64();
        if wall >= 1.0 || step0 == 0 {
            let (step, time) = (w.step, w.time);
            if step0 != 0 && wall > 0.0 {
                self.status().rates = ((step - step0) as f64 / wall, (time - sim0) / wall);
            }
            self.rate_mark = (Instant::now(), time, step);
        }
    }

    fn publish(&mut self) {
        if let (Some(run), Some(synced)) = (self.run.as_mut(), self.deferred.as_mut()) {
            if synced.elapsed() >= DEFERRED_SYNC || !self.snapshots.status.running {
                run.sync_world();
                *synced = Instant::now();
            }
            self.snapshots.status.device_particles = run.stepper_mut().on_device().map(|d| DeviceParticles(d.device_particles()));
        }
        self.snapshots.publish(self.run.as_ref());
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
        if !s.stage.spinning() || s.particle_steps_per_second <= 0.0 {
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
