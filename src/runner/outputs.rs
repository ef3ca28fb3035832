//! The headless run's files as sinks: `timeseries.csv`, `particles.csv`, VTK frames, the surface files,
//! the settled bed and checkpoints.

use super::checkpoint::{self, Checkpoint};
use super::run::{Moments, Run};
use super::sink::{Marks, Sink};
use crate::error::Result;
use crate::io::{self, CsvSink, Sample};
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// Extra timeseries columns of a moving bowl: CG displacement [m], rotation vector [rad], flow [m/s].
pub const MACHINE_COLUMNS: &str = "cg_dx,cg_dy,cg_dz,rot_x,rot_y,rot_z,circulation,rollover";

/// `timeseries.csv`: a row at the start, at every look at the fill, and every `output.timeseries_every`
/// of the spin (energies, contacts; the machine's pose and the flow; surface powers; free parts' poses).
pub struct TimeseriesSink {
    csv: CsvSink,
    moving: bool,
    surfaces: bool,
    /// The surface totals at the last row, for the next row's powers.
    last_row: (f64, Vec<(f64, f64)>),
}

impl TimeseriesSink {
    /// The file's header for `scene`.
    pub fn header(scene: &Scene, moving: bool) -> String {
        let mut header = if moving { format!("{},{}", io::TIMESERIES_HEADER, MACHINE_COLUMNS) } else { io::TIMESERIES_HEADER.to_string() };
        if scene.output.surfaces {
            for i in &scene.surface_infos() {
                header.push_str(&format!(",{0}_impact_power,{0}_sliding_power", i.name));
            }
        }
        // a free part's centre of mass [m] and orientation (unit quaternion, world from body)
        for b in &scene.bodies {
            header.push_str(&format!(",{0}_x,{0}_y,{0}_z,{0}_qw,{0}_qx,{0}_qy,{0}_qz", scene.walls[b.wall].name));
        }
        header
    }

    /// A new file in `dir` for `run`, or with `resume` the file cut back to the checkpoint's marks.
    pub fn open(dir: &Path, run: &Run, resume: Option<&Marks>) -> Result<Self> {
        let path = dir.join("timeseries.csv");
        let moving = run.moving();
        let (csv, last_row) = match resume {
            None => (CsvSink::create(&path, &Self::header(run.scene(), moving))?, Default::default()),
            Some(m) => (CsvSink::append(&path, m.timeseries_bytes)?, m.surface_rows.clone()),
        };
        Ok(TimeseriesSink { csv, moving, surfaces: run.scene().output.surfaces, last_row })
    }

    fn row(&mut self, run: &Run, stage: &str) -> Result<()> {
        let s = run.stepper();
        let row = Sample::of(s.world(), s.stats());
        let mut extra = String::new();
        if self.moving {
            let m = run.machine_sample();
            let c = m.coords;
            extra =
                format!(",{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.6e},{:.6e}", c[0], c[1], c[2], c[3], c[4], c[5], m.flow.circulation, m.flow.rollover);
        }
        if self.surfaces {
            extra.push_str(&surface_powers(s, &mut self.last_row));
        }
        for b in &s.world().bodies {
            let (p, q) = (b.position, b.rotation);
            extra.push_str(&format!(",{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e}", p.x, p.y, p.z, q.w, q.x, q.y, q.z));
        }
        row.write_with(&mut self.csv, stage, &extra)
    }
}

impl Sink for TimeseriesSink {
    fn name(&self) -> &'static str {
        "timeseries.csv"
    }
    fn begin(&mut self, run: &Run) -> Result<()> {
        if run.resumed() { Ok(()) } else { self.row(run, "start") }
    }
    fn observe(&mut self, run: &Run, at: &Moments, _: &Marks) -> Result<()> {
        if !at.sample {
            return Ok(());
        }
        self.row(run, if run.spin_done().is_some() { "run" } else { "settle" })
    }
    fn mark(&self, marks: &mut Marks) {
        marks.timeseries_bytes = self.csv.written();
        marks.surface_rows = self.last_row.clone();
    }
}

/// The surfaces' impact and sliding power since the last row [W], as CSV columns (`,P_imp,P_slide` a
/// surface); `last` holds the time and totals of the last row and is moved on.
fn surface_powers(s: &dyn crate::step::Stepper, last: &mut (f64, Vec<(f64, f64)>)) -> String {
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

/// Every `every` seconds of the spin, from its start (a frame output's clock).
#[derive(Debug, Clone, Copy)]
struct SpinClock {
    every: f64,
}

impl SpinClock {
    fn next_due(&self, run: &Run) -> Option<u64> {
        run.next_in_spin(run.steps_of(self.every))
    }
    /// At the spin's start (not a resumed run's), or on the clock.
    fn due(&self, run: &Run, at: &Moments) -> bool {
        at.spin_started || run.spin_done().is_some_and(|d| d > 0 && d % run.steps_of(self.every) == 0)
    }
}

/// `particles.csv`: every particle, in id order, at the spin's start and every `output.particles_every`.
pub struct ParticlesSink {
    csv: CsvSink,
    clock: SpinClock,
    order: Vec<u32>,
}

impl ParticlesSink {
    pub fn open(dir: &Path, every: f64, resume: Option<&Marks>) -> Result<Self> {
        let path = dir.join("particles.csv");
        let csv = match resume.and_then(|m| m.particles_bytes) {
            Some(len) => CsvSink::append(&path, len)?,
            None => CsvSink::create(&path, io::PARTICLES_HEADER)?,
        };
        Ok(ParticlesSink { csv, clock: SpinClock { every }, order: Vec::new() })
    }
}

impl Sink for ParticlesSink {
    fn name(&self) -> &'static str {
        "particles.csv"
    }
    fn next_due(&self, run: &Run) -> Option<u64> {
        self.clock.next_due(run)
    }
    fn observe(&mut self, run: &Run, at: &Moments, _: &Marks) -> Result<()> {
        if self.clock.due(run, at) { io::write_particles(&mut self.csv, run.world(), &mut self.order) } else { Ok(()) }
    }
    fn mark(&self, marks: &mut Marks) {
        marks.particles_bytes = Some(self.csv.written());
    }
}

/// The surfaces' wear constants, wall by wall (what the surface files report as wear volume).
fn wear_of(scene: &Scene) -> Vec<Option<crate::surface::WearModel>> {
    scene.surface_infos().iter().map(|i| i.wear).collect()
}

/// ParaView frames (`vtk/`, `particles.pvd`, `walls.pvd`; with surface accounts, each mesh surface's
/// totals so far) at the spin's start and every `--vtk-every` seconds.
pub struct VtkSink {
    dir: PathBuf,
    clock: SpinClock,
    frames: Vec<(f64, String)>,
    wear: Vec<Option<crate::surface::WearModel>>,
}

impl VtkSink {
    pub fn new(dir: &Path, scene: &Scene, every: f64, resume: Option<&Marks>) -> Self {
        let frames = resume.map(|m| m.vtk_frames.clone()).unwrap_or_default();
        VtkSink { dir: dir.to_path_buf(), clock: SpinClock { every }, frames, wear: wear_of(scene) }
    }
}

impl Sink for VtkSink {
    fn name(&self) -> &'static str {
        "vtk"
    }
    fn next_due(&self, run: &Run) -> Option<u64> {
        self.clock.next_due(run)
    }
    fn observe(&mut self, run: &Run, at: &Moments, _: &Marks) -> Result<()> {
        if !self.clock.due(run, at) {
            return Ok(());
        }
        io::vtk::write_frame(&self.dir, run.world(), &mut self.frames)?;
        match run.stepper().surfaces() {
            Some(acc) => io::vtk::write_surfaces(&self.dir, run.world(), acc, &self.wear, Some(self.frames.len() - 1)),
            None => Ok(()),
        }
    }
    fn mark(&self, marks: &mut Marks) {
        marks.vtk_frames = self.frames.clone();
    }
}

/// `surfaces/NAME.vtp`: each accounted mesh surface's totals at the end of the run (however it ended).
pub struct SurfaceFilesSink {
    dir: PathBuf,
    wear: Vec<Option<crate::surface::WearModel>>,
}

impl SurfaceFilesSink {
    pub fn new(dir: &Path, scene: &Scene) -> Self {
        SurfaceFilesSink { dir: dir.to_path_buf(), wear: wear_of(scene) }
    }
}

impl Sink for SurfaceFilesSink {
    fn name(&self) -> &'static str {
        "surfaces"
    }
    fn observe(&mut self, _: &Run, _: &Moments, _: &Marks) -> Result<()> {
        Ok(())
    }
    fn finish(&mut self, run: &Run, _ended: &Result<()>) -> Result<()> {
        match run.stepper().surfaces() {
            Some(acc) => io::vtk::write_surfaces(&self.dir, run.world(), acc, &self.wear, None),
            None => Ok(()),
        }
    }
}

/// `settled.json`: the bed where the fill settled it, before any part drops in (`--start-from` reads it).
pub struct SettledBedSink {
    path: PathBuf,
}

impl SettledBedSink {
    pub fn new(dir: &Path) -> Self {
        SettledBedSink { path: dir.join("settled.json") }
    }
    fn write(&self, run: &Run) -> Result<()> {
        super::state::SettledState::of(run.world()).write(&self.path)
    }
}

impl Sink for SettledBedSink {
    fn name(&self) -> &'static str {
        "settled.json"
    }
    /// A fill that needs no settle lies settled from the start.
    fn begin(&mut self, run: &Run) -> Result<()> {
        if run.settles_a_fill() && run.stage() == super::Stage::Settled { self.write(run) } else { Ok(()) }
    }
    fn observe(&mut self, run: &Run, at: &Moments, _: &Marks) -> Result<()> {
        if at.settled && run.settles_a_fill() { self.write(run) } else { Ok(()) }
    }
}

/// `checkpoint.vbck` every `--checkpoint-every` seconds of the spin (not at its last step): the engine,
/// the run's own state and where every other sink stands.
pub struct CheckpointSink {
    path: PathBuf,
    clock: SpinClock,
    scene_keys: Vec<(String, String)>,
}

impl CheckpointSink {
    pub fn new(dir: &Path, scene: &Scene, every: f64) -> Self {
        CheckpointSink { path: dir.join("checkpoint.vbck"), clock: SpinClock { every }, scene_keys: scene.resolved_keys() }
    }
}

impl Sink for CheckpointSink {
    fn name(&self) -> &'static str {
        "checkpoint.vbck"
    }
    fn next_due(&self, run: &Run) -> Option<u64> {
        self.clock.next_due(run)
    }
    fn needs_marks(&self, run: &Run, at: &Moments) -> bool {
        !at.spin_started && !at.finished && self.clock.due(run, at)
    }
    fn observe(&mut self, run: &Run, at: &Moments, marks: &Marks) -> Result<()> {
        if !self.needs_marks(run, at) {
            return Ok(());
        }
        let Some((first, Some(steps))) = run.spin_span() else { return Ok(()) };
        let ck = Checkpoint {
            scene_keys: self.scene_keys.clone(),
            scene_name: run.scene().name.clone(),
            run_first_step: first,
            run_steps: steps,
            done: run.step() - first,
            timeseries_bytes: marks.timeseries_bytes,
            particles_bytes: marks.particles_bytes,
            vtk_frames: marks.vtk_frames.clone(),
            engine: run.stepper().save_state(),
            periods: run.periods().clone(),
            surface_rows: marks.surface_rows.clone(),
            settle: run.settle_report(),
            neighbour_builds: run.neighbour_builds(),
            media_removed_for_parts: run.media_removed_for_parts(),
        };
        checkpoint::write(&self.path, &ck)
    }
}
