//! Streaming to Rerun (feature `rerun`, the SDK only): a live viewer (`spawn`, `connect=ADDR`) or an
//! `.rrd` recording (`save=FILE`). The logging runs on its own thread, fed snapshots through a bounded
//! channel; the simulation only builds the snapshot.
//!
//! What is logged, on the timelines `sim_time` (simulated seconds) and `step`:
//! - `world`: ViewCoordinates, z up (the viewer's default eye then frames the bowl from above);
//! - `world/media`: Points3D with radii, coloured by speed ([`crate::io::media_colour`], 0 to
//!   `speed_scale` m/s), in id order (instance i is sphere i in every frame), with a `particle_id`
//!   component beside each instance (the selection panel names the sphere);
//! - `world/contacts`: LineStrips3D of the force network (by default the strong network: contacts at or
//!   above the frame's mean force), width and colour by force over the frame's drawn range;
//! - `world/walls/K/intensity` (with surface accounting): each mesh surface coloured by impact energy
//!   per area, every few frames; `plots/surfaces/NAME/{impact_power,sliding_power}` [W].
//! - `world/walls/K`: Transform3D of each wall's pose every frame, with its Mesh3D logged once, static,
//!   in the wall frame (the bowl wall moves with the container this way);
//! - `world/springs`: the support springs as coils from their attachment on the container to their seat;
//! - `plots/...`: container displacement [mm] and tilt [mrad] (in a headless run at every timeseries row,
//!   20 or more a shaft period by default, not at the frame rate, which would alias the shaft's
//!   frequency), circulation and roll-over speed [mm/s], kinetic energy [J], contacts, dt [s].
//! - properties `program` (version, git commit) and `scene` (preset and `--set`s), and `scene`: the
//!   resolved scene as a document; the last state is logged at the end of a run.
//!
//! A default blueprint (the 3D view beside the plots, on `sim_time`) is sent first, so a recording opens
//! readable.
//!
//! A recording is written as it goes (Rerun's file sink), and [`RerunSink::close`] flushes it, so a run
//! stopped by an error or by Ctrl-C leaves a readable file up to its last frame.

use crate::error::{Error, Result};
use crate::runner::snapshot::{NetworkThreshold, Snapshot, fill_snapshot};
use crate::runner::{FrameClock, Marks, Moments, Run, Sink};
use rerun::blueprint::{Blueprint, BlueprintActivation, Horizontal, Spatial3DView, TimePanel, TimeSeriesView, Vertical};
use rerun::external::arrow;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{SyncSender, sync_channel};
use std::thread::JoinHandle;

/// Where the stream goes.
#[derive(Debug, Clone, PartialEq)]
pub enum RerunTarget {
    /// Write an .rrd file.
    Save(PathBuf),
    /// Start a Rerun viewer (the `rerun` command on PATH) and stream to it.
    Spawn,
    /// Stream to a running viewer at this gRPC address (e.g. rerun+http://127.0.0.1:9876/proxy).
    Connect(String),
}

impl std::str::FromStr for RerunTarget {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let bad = || Error::invalid("--rerun", s, "not a Rerun target", "use --rerun save=FILE.rrd, --rerun spawn or --rerun connect=ADDR");
        match s.split_once('=') {
            Some(("save", f)) if !f.is_empty() => Ok(RerunTarget::Save(PathBuf::from(f))),
            Some(("connect", a)) if !a.is_empty() => Ok(RerunTarget::Connect(a.to_string())),
            None if s == "spawn" => Ok(RerunTarget::Spawn),
            _ => Err(bad()),
        }
    }
}

/// Options of the sink.
#[derive(Debug, Clone, Copy)]
pub struct RerunOptions {
    /// Simulated seconds between frames (default 1/30: about 30 frames per simulated second).
    pub interval: f64,
    /// Which contacts are drawn (default: the strong network, at or above the frame's mean force).
    pub contact_threshold: NetworkThreshold,
    /// Speed of the top of the colour map [m/s].
    pub speed_scale: f32,
}

impl Default for RerunOptions {
    fn default() -> Self {
        RerunOptions { interval: 1.0 / 30.0, contact_threshold: NetworkThreshold::StrongNetwork, speed_scale: 0.5 }
    }
}

/// An error of the Rerun SDK in the logging thread (logging a frame, or the last flush).
type LogError = Box<dyn std::error::Error + Send + Sync>;

pub struct RerunSink {
    /// The stream, for what the run thread logs itself (the provenance, the machine samples; a stream is
    /// a shared handle, its times are per thread).
    rec: rerun::RecordingStream,
    /// Set once the run feeds machine samples: the frames then leave the container plots to them.
    sampled: Arc<std::sync::atomic::AtomicBool>,
    options: RerunOptions,
    tx: Option<SyncSender<Arc<Snapshot>>>,
    /// The logging thread: the frames it logged, or the SDK's error.
    thread: Option<JoinHandle<std::result::Result<usize, LogError>>>,
    frames: usize,
    clock: FrameClock,
    forces: Vec<crate::step::ContactForce>,
}

fn rerun_error(target: &RerunTarget, e: impl std::fmt::Display) -> Error {
    let fix = match target {
        RerunTarget::Save(_) => "check that the folder exists and is writable",
        RerunTarget::Spawn => "install the viewer of the same version (pip install rerun-sdk==0.36.3) so that `rerun` is on PATH, or use --rerun save=FILE.rrd",
        RerunTarget::Connect(_) => "start a viewer (rerun) and give its address, e.g. connect=rerun+http://127.0.0.1:9876/proxy",
    };
    Error::invalid("--rerun", format!("{target:?}"), e.to_string(), fix)
}

impl RerunSink {
    pub fn new(target: RerunTarget, recording_name: &str, options: RerunOptions) -> Result<Self> {
        let builder = rerun::RecordingStreamBuilder::new("vibrobowl").recording_name(recording_name);
        if let RerunTarget::Save(path) = &target
            && let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
        {
            std::fs::create_dir_all(dir).map_err(|e| rerun_error(&target, e))?;
        }
        let rec = match &target {
            RerunTarget::Save(path) => builder.save(path.clone()),
            RerunTarget::Spawn => builder.spawn(),
            RerunTarget::Connect(addr) => builder.connect_grpc_opts(addr.clone()),
        }
        .map_err(|e| rerun_error(&target, e))?;
        default_blueprint().send(&rec, BlueprintActivation { make_active: true, make_default: true }).map_err(|e| rerun_error(&target, e))?;
        // a few frames of slack; a slower logger holds the run back rather than dropping frames, so a
        // recording holds every frame it was asked for
        let (tx, rx) = sync_channel::<Arc<Snapshot>>(8);
        let speed_scale = options.speed_scale;
        let stream = rec.clone();
        let sampled = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let samples_come = sampled.clone();
        let thread = std::thread::Builder::new()
            .name("vibrobowl-rerun".into())
            .spawn(move || {
                let mut n = 0;
                for s in rx {
                    let container_plots = !samples_come.load(std::sync::atomic::Ordering::Relaxed);
                    log_frame(&rec, &s, n, speed_scale, container_plots)?;
                    n += 1;
                }
                rec.flush_blocking()?;
                Ok(n)
            })
            .map_err(|e| rerun_error(&target, e))?;
        Ok(RerunSink {
            rec: stream,
            sampled,
            options,
            tx: Some(tx),
            thread: Some(thread),
            frames: 0,
            clock: FrameClock::new(options.interval),
            forces: Vec::new(),
        })
    }

    /// Frames handed to the logger so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Hands a snapshot to the logging thread.
    pub fn send(&mut self, s: Arc<Snapshot>) -> Result<()> {
        let tx = self.tx.as_ref().ok_or_else(|| Error::invalid("--rerun", "sink", "the recording is already closed", "start a new recording"))?;
        if tx.send(s).is_err() {
            // the logger stopped: its error comes out of finish
            return self.close().map(|_| ());
        }
        self.frames += 1;
        Ok(())
    }
}

impl RerunSink {
    /// The recording's properties: the program (version, git commit) and where the scene came from
    /// (preset and `--set`s); and the resolved scene (every value, SI units) as a text document `scene`.
    fn provenance(&mut self, scene: &crate::scene::Scene) -> Result<()> {
        let p = crate::runner::Program::THIS;
        let program = format!("{} {} (git commit {})", p.name, p.version, p.commit);
        let origin = std::iter::once(scene.origin.preset.clone()).chain(scene.origin.set.iter().map(|s| format!("--set {s}"))).collect::<Vec<_>>().join(" ");
        let resolved = serde_json::to_string_pretty(&scene.resolved()).unwrap_or_default();
        let logged = self
            .rec
            .send_property("program", &rerun::TextDocument::new(program))
            .and_then(|_| self.rec.send_property("scene", &rerun::TextDocument::new(origin)))
            .and_then(|_| self.rec.log_static("scene", &rerun::TextDocument::from_markdown(format!("```json\n{resolved}\n```"))));
        logged.map_err(|e| Error::invalid("--rerun", "properties", e.to_string(), "check the target (file, viewer) and run again"))
    }

    /// `plots/displacement/{x,y,z}` [mm] and `plots/tilt/{x,y}` [mrad] at the sample's time.
    fn machine_sample(&mut self, t: f64, c: &[f64; 6]) -> Result<()> {
        self.sampled.store(true, std::sync::atomic::Ordering::Relaxed);
        self.rec.set_duration_secs("sim_time", t);
        let scalar = |path: &str, v: f64| self.rec.log(path, &rerun::Scalars::single(v));
        let logged = scalar("plots/displacement/x", c[0] * 1e3)
            .and_then(|_| scalar("plots/displacement/y", c[1] * 1e3))
            .and_then(|_| scalar("plots/displacement/z", c[2] * 1e3))
            .and_then(|_| scalar("plots/tilt/x", c[3] * 1e3))
            .and_then(|_| scalar("plots/tilt/y", c[4] * 1e3));
        logged.map_err(|e| Error::invalid("--rerun", "machine sample", e.to_string(), "check the target (file, viewer) and run again"))
    }

    /// A frame of the run now.
    fn frame_of(&mut self, run: &Run) -> Result<()> {
        let mut snap = Snapshot::empty(run.scene().name.clone());
        snap.stage = run.stage();
        fill_snapshot(&mut snap, run.stepper(), run.scene(), self.options.contact_threshold, &mut self.forces);
        self.send(Arc::new(snap))
    }

    /// Flushes and closes (also after an error: what was written stays readable); the frames logged.
    pub fn close(&mut self) -> Result<usize> {
        self.tx = None;
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(Ok(n))) => Ok(n),
            None => Ok(self.frames),
            Some(Ok(Err(e))) => Err(Error::invalid("--rerun", "logging", e.to_string(), "check the target (file, viewer) and run again")),
            Some(Err(_)) => Err(Error::invalid("--rerun", "logging", "the logging thread panicked", "report this with the scene")),
        }
    }
}

/// A run's stream: its provenance first, a frame every `interval` simulated seconds ([`FrameClock`]),
/// the machine at every timeseries sample (20 or more a shaft period, so that the container's plots are
/// not aliased by the frame rate), the last state at the end.
impl Sink for RerunSink {
    fn name(&self) -> &'static str {
        "rerun"
    }
    fn next_due(&self, run: &Run) -> Option<u64> {
        self.clock.next_due(run)
    }
    fn begin(&mut self, run: &Run) -> Result<()> {
        self.provenance(run.scene())?;
        if self.clock.at_begin(run) { self.frame_of(run) } else { Ok(()) }
    }
    fn observe(&mut self, run: &Run, at: &Moments, _: &Marks) -> Result<()> {
        if at.sample && run.moving() {
            let m = run.machine_sample();
            self.machine_sample(m.t, &m.coords)?;
        }
        if self.clock.due(run, at) { self.frame_of(run) } else { Ok(()) }
    }
    fn finish(&mut self, _: &Run, _: &Result<()>) -> Result<()> {
        self.close().map(|_| ())
    }
}

impl Drop for RerunSink {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// The 3D view of `world` beside time series of the container, the flow, the contacts and dt, on the
/// `sim_time` timeline (simulated seconds: the plots read in seconds, not steps).
pub fn default_blueprint() -> Blueprint {
    Blueprint::new(Horizontal::new([
        Spatial3DView::new("bowl").with_origin("world").into(),
        Vertical::new([
            TimeSeriesView::new("container displacement [mm]").with_origin("plots/displacement").into(),
            TimeSeriesView::new("container tilt [mrad]").with_origin("plots/tilt").into(),
            TimeSeriesView::new("flow [mm/s]").with_origin("plots/flow").into(),
            TimeSeriesView::new("kinetic energy [J]").with_origin("plots/kinetic_energy").into(),
            TimeSeriesView::new("surface powers [W]").with_origin("plots/surfaces").into(),
            Horizontal::new([
                TimeSeriesView::new("contacts").with_origin("plots/contacts").into(),
                TimeSeriesView::new("dt [s]").with_origin("plots/dt").into(),
            ])
            .into(),
        ])
        .into(),
    ]))
    .with_time_panel(TimePanel::new().with_timeline("sim_time"))
}

fn rgb(c: [f32; 3]) -> rerun::Color {
    rerun::Color::from_rgb((c[0] * 255.0) as u8, (c[1] * 255.0) as u8, (c[2] * 255.0) as u8)
}

/// Frames between two logs of the surfaces' intensity maps (a mesh each: at 30 frames a second, 5 maps).
const SURFACE_EVERY: usize = 6;

/// Each accounted mesh surface as `world/walls/K/intensity`, in the wall's frame (it moves with the
/// wall): its triangles unwelded, each coloured by its impact energy per area on a viridis scale from 0
/// to the surface's largest value; and `plots/surfaces/NAME/impact_power` and `sliding_power` [W].
fn log_surfaces(rec: &rerun::RecordingStream, s: &Snapshot, maps: bool) -> rerun::RecordingStreamResult<()> {
    for v in &s.surfaces {
        rec.log(format!("plots/surfaces/{}/impact_power", v.name), &rerun::Scalars::single(v.impact_power))?;
        rec.log(format!("plots/surfaces/{}/sliding_power", v.name), &rerun::Scalars::single(v.sliding_power))?;
        let (Some(w), true) = (s.walls.get(v.wall), maps) else { continue };
        let crate::geometry::WallShape::Mesh(m) = &w.shape else { continue };
        let field = &v.fields[0];
        let top = field.iter().copied().fold(0.0f32, f32::max).max(f32::MIN_POSITIVE);
        let verts = m.triangles.iter().flat_map(|t| t.map(|k| m.vertices[k as usize].as_vec3().to_array()));
        let colours = field.iter().flat_map(|&e| [rgb(crate::io::viridis(e / top)); 3]);
        let mesh = rerun::Mesh3D::new(verts)
            .with_triangle_indices((0..m.triangles.len() as u32).map(|t| glam::UVec3::new(3 * t, 3 * t + 1, 3 * t + 2)))
            .with_vertex_colors(colours);
        rec.log(format!("world/walls/{}/intensity", v.wall), &mesh)?;
    }
    Ok(())
}

fn log_frame(rec: &rerun::RecordingStream, s: &Snapshot, n: usize, speed_scale: f32, container_plots: bool) -> rerun::RecordingStreamResult<()> {
    let first = n == 0;
    rec.set_duration_secs("sim_time", s.time);
    rec.set_time_sequence("step", s.step as i64);
    if first {
        // z up, so the viewer's default eye looks at the bowl from above its rim, not from inside it
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        let (lo, hi) = s.positions.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| (lo.min(p[2]), hi.max(p[2])));
        let z_top = if lo <= hi { (hi + (hi - lo).max(0.05)) as f64 } else { 0.3 };
        for (k, w) in s.walls.iter().enumerate() {
            let (verts, tris) = w.shape.display_mesh(z_top);
            let mesh = rerun::Mesh3D::new(verts)
                .with_triangle_indices(tris.into_iter().map(glam::UVec3::from_array))
                .with_albedo_factor(rerun::Rgba32::from_unmultiplied_rgba(170, 175, 190, 90));
            rec.log_static(format!("world/walls/{k}/mesh"), &mesh)?;
        }
    }
    for (k, w) in s.walls.iter().enumerate() {
        rec.log(format!("world/walls/{k}"), &rerun::Transform3D::from_translation_rotation(w.translation.as_vec3(), w.rotation.as_quat()))?;
    }
    // in id order: instance i is sphere i in every frame (the engine's order changes at each rebuild)
    let mut order: Vec<usize> = (0..s.positions.len()).collect();
    if s.ids.len() == order.len() {
        order.sort_unstable_by_key(|&k| s.ids[k]);
    }
    let colours: Vec<rerun::Color> = order.iter().map(|&k| rgb(crate::io::media_colour(s.speeds[k] / speed_scale))).collect();
    let points = rerun::Points3D::new(order.iter().map(|&k| s.positions[k])).with_radii(order.iter().map(|&k| s.radii[k])).with_colors(colours);
    // each instance's particle id beside it, so the selection panel names the sphere
    let ids = arrow::array::UInt32Array::from_iter_values(order.iter().map(|&k| s.ids.get(k).copied().unwrap_or(k as u32)));
    let ids = rerun::AnyValues::default().with_component_from_data("particle_id", Arc::new(ids));
    rec.log("world/media", &[&points as &dyn rerun::AsComponents, &ids])?;
    let (f_lo, f_hi) = s.network_range().unwrap_or((0.0, 0.0));
    let span = (f_hi - f_lo).max(1e-12);
    rec.log(
        "world/contacts",
        &rerun::LineStrips3D::new(s.contacts.iter().map(|c| [c.a, c.b]))
            .with_radii(s.contacts.iter().map(|c| 0.0003 + 0.0015 * (c.force - f_lo) / span))
            .with_colors(s.contacts.iter().map(|c| rgb(crate::io::force_colour((c.force - f_lo) / span)))),
    )?;
    if !s.springs.is_empty() {
        let coils = s.springs.iter().map(|&[a, b]| crate::runner::live::spring_coil(a, b));
        rec.log("world/springs", &rerun::LineStrips3D::new(coils).with_colors([rerun::Color::from_rgb(230, 200, 80)]).with_radii([0.0012]))?;
    }
    let scalar = |path: &str, v: f64| rec.log(path, &rerun::Scalars::single(v));
    if let Some(c) = s.container.filter(|_| container_plots) {
        scalar("plots/displacement/x", c.displacement.x * 1e3)?;
        scalar("plots/displacement/y", c.displacement.y * 1e3)?;
        scalar("plots/displacement/z", c.displacement.z * 1e3)?;
        scalar("plots/tilt/x", c.tilt.x * 1e3)?;
        scalar("plots/tilt/y", c.tilt.y * 1e3)?;
    }
    scalar("plots/flow/circulation", s.circulation * 1e3)?;
    scalar("plots/flow/rollover", s.rollover * 1e3)?;
    scalar("plots/kinetic_energy", s.kinetic_energy)?;
    scalar("plots/contacts", s.contact_count as f64)?;
    scalar("plots/dt", s.dt)?;
    log_surfaces(rec, s, n.is_multiple_of(SURFACE_EVERY))?;
    Ok(())
}
