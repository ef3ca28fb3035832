//! The headless run: a [`Run`] stepped to its end, its outputs as [`Sink`]s, and `summary.json`.

use super::checkpoint;
use super::outputs::{CheckpointSink, ParticlesSink, SettledBedSink, SurfaceFilesSink, TimeseriesSink, VtkSink};
use super::run::{EngineChoice, Resumed, Run, Stage, Start};
use super::settle::SettleReport;
use super::sink::{Marks, Sink, Sinks};
use super::{Backend, Program, interrupted, periods};
use crate::error::{Error, Result};
use crate::io;
use crate::scene::Scene;
use crate::step::StageTimes;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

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
    /// Where the run's stages began, in simulated seconds (`null`: not reached in this run).
    pub stages: StageTimesSim,
    /// The machine's response and the media's flow, when the bowl moves.
    pub machine: Option<MachineSummary>,
    /// Wall seconds the run's thread spent in its outputs, all together.
    pub sink_seconds: f64,
    /// The same, output by output.
    pub sink_seconds_by_output: std::collections::BTreeMap<&'static str, f64>,
    /// What the media did to each wall and workpiece during the steady spin (empty without
    /// `output.surfaces`).
    pub surfaces: Vec<crate::surface::SurfaceSummary>,
    /// Media taken out where free parts were dropped in after the settle (`placement = "after_settle"`).
    pub media_removed_for_parts: usize,
    /// With surface accounting: the media-media contacts' damping and tangential work over the accounted
    /// time [J] (the walls' share is in `surfaces`).
    pub media_contact_work_j: Option<f64>,
}

/// Where a run's stages began [s of simulated time].
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct StageTimesSim {
    /// The shaft started (after the fill settled and the parts dropped in).
    pub spin: Option<f64>,
    /// The drive's ramp ended: the steady spin, over which the surfaces are accounted.
    pub steady: Option<f64>,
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
    run_headless_with(scene, opts, Vec::new())
}

/// What `opts` asks of the output folder and the start, refused before the folder is claimed or written.
fn check_options(scene: &Scene, opts: &RunOptions) -> Result<()> {
    let out = &opts.out_dir;
    // what the run starts from must not be among what --overwrite clears
    let inside = |p: &Option<PathBuf>| p.as_ref().is_some_and(|p| p.parent().is_some_and(|d| d.canonicalize().ok() == out.canonicalize().ok()));
    if opts.overwrite && inside(&opts.start_from) {
        return Err(Error::invalid(
            "--start-from",
            opts.start_from.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
            "it lies in the --out folder that --overwrite clears",
            "copy it elsewhere first, or give another --out folder",
        ));
    }
    if opts.resettle && scene.fill.is_none_or(|f| f.settle_time <= 0.0) {
        return Err(Error::invalid(
            "--resettle",
            "(given)",
            "the scene has no [fill] with a settle_time, whose settle criterion (settle_time, settle_rms_speed) a re-settle uses",
            "give the scene a [fill] with settle_time > 0, or drop --resettle",
        ));
    }
    Ok(())
}

/// The checkpoint `opts.resume` names, refused where another scene wrote it.
fn read_resume(scene: &Scene, opts: &RunOptions) -> Result<Option<checkpoint::Checkpoint>> {
    let Some(path) = &opts.resume else { return Ok(None) };
    let ck = checkpoint::read(path, checkpoint_bound(scene))?;
    let differ = crate::scene::differences(&ck.scene_keys, &scene.resolved_keys(), 4);
    if !differ.is_empty() {
        return Err(Error::invalid(
            "--resume",
            path.display(),
            format!("the checkpoint was written by a run of another scene (or other --set values) than `{}`: {}", scene.name, differ.join("; ")),
            format!("resume with the scene and --set values of the run that wrote it (scene `{}`)", ck.scene_name),
        ));
    }
    Ok(Some(ck))
}

/// The run's files as sinks, in the order they see each stop (a checkpoint, which records where the
/// others stand, sees it last), then `extra` (a Rerun stream).
fn file_sinks(run: &Run, opts: &RunOptions, resume: Option<&Marks>, extra: Vec<Box<dyn Sink>>) -> Result<Sinks> {
    let (out, scene) = (&opts.out_dir, run.scene());
    let mut sinks = Sinks::new();
    sinks.push(Box::new(TimeseriesSink::open(out, run, resume)?));
    if let Some(every) = scene.output.particles_every {
        sinks.push(Box::new(ParticlesSink::open(out, every, resume)?));
    }
    if let Some(every) = opts.vtk_every {
        sinks.push(Box::new(VtkSink::new(out, scene, every, resume)));
    }
    sinks.push(Box::new(SettledBedSink::new(out)));
    if scene.output.surfaces {
        sinks.push(Box::new(SurfaceFilesSink::new(out, scene)));
    }
    for s in extra {
        sinks.push(s);
    }
    if let Some(every) = opts.checkpoint_every {
        sinks.push(Box::new(CheckpointSink::new(out, scene, every)));
    }
    Ok(sinks)
}

/// [`run_headless`] with more sinks (a Rerun stream), which see every stop the run makes and are finished
/// however the run ends.
pub fn run_headless_with(scene: &Scene, opts: &RunOptions, extra: Vec<Box<dyn Sink>>) -> Result<Summary> {
    check_options(scene, opts)?;
    let out = &opts.out_dir;
    // the folder is this run's while it writes (released however the run ends)
    let _claim = io::claim::claim(out, opts.overwrite, opts.resume.is_some())?;
    std::fs::write(out.join("scene.txt"), scene.report()).map_err(|source| Error::Output { path: out.join("scene.txt"), source })?;
    let resume = read_resume(scene, opts)?;
    let start = match (&resume, &opts.start_from) {
        (Some(ck), _) => Start::Resume(Resumed {
            engine: ck.engine.clone(),
            spin_first_step: ck.run_first_step,
            spin_steps: ck.run_steps,
            periods: ck.periods.clone(),
            settle: ck.settle,
            neighbour_builds: ck.neighbour_builds,
            media_removed_for_parts: ck.media_removed_for_parts,
        }),
        (None, Some(path)) => Start::Settled { state: super::state::SettledState::read(path)?, resettle: opts.resettle },
        (None, None) => Start::Fill,
    };
    let mut run = Run::new(scene.clone(), start, EngineChoice::new(opts.threads, opts.backend), Some(opts.duration.unwrap_or(scene.duration)))?;
    if let Some(why) = run.fallback() {
        eprintln!("{why}");
    }
    let marks = resume.as_ref().map(|ck| Marks {
        timeseries_bytes: ck.timeseries_bytes,
        surface_rows: ck.surface_rows.clone(),
        particles_bytes: ck.particles_bytes,
        vtk_frames: ck.vtk_frames.clone(),
    });
    let mut sinks = file_sinks(&run, opts, marks.as_ref(), extra)?;
    let mut summary = begin_summary(&run, opts);
    let started = Instant::now();
    let first_step = run.step();
    let mut stages = StageTimesSim::default();
    let result = drive(&mut run, &mut sinks, opts.progress, &mut stages);
    let wall = started.elapsed().as_secs_f64();
    end_summary(&mut summary, &mut run, wall, first_step);
    summary.stages = stages;
    // the sinks are closed however the run ended, so that every file is readable up to its last record
    let closed = sinks.finish(&run, &result);
    summary.sink_seconds_by_output = sinks.seconds().into_iter().collect();
    summary.sink_seconds = summary.sink_seconds_by_output.values().sum();
    let result = result.and(closed);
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

/// Steps the run to its end, its sinks seeing each stop, with progress over the spin.
fn drive(run: &mut Run, sinks: &mut Sinks, progress: bool, stages: &mut StageTimesSim) -> Result<()> {
    sinks.begin(run)?;
    let mut bar: Option<Progress> = None;
    while run.stage() != Stage::Done {
        interrupted()?;
        // the batch: to the next step a sink asks for, and no more than 5000 steps between looks at Ctrl-C
        let max = sinks.next_due(run).map_or(5000, |due| due.saturating_sub(run.step()).clamp(1, 5000));
        let at = run.advance(max)?;
        if at.spin_started {
            stages.spin = Some(run.world().time);
        }
        if at.steady {
            stages.steady = Some(run.world().time);
        }
        sinks.observe(run, &at)?;
        if let (Some(done), Some((_, Some(total)))) = (run.spin_done(), run.spin_span()) {
            bar.get_or_insert_with(|| Progress::new(progress, total, run.world().particles.len())).update(done, run.world().time);
        }
    }
    if let Some(b) = &bar {
        b.finish();
    }
    Ok(())
}

fn begin_summary(run: &Run, opts: &RunOptions) -> Summary {
    let (scene, s) = (run.scene(), run.stepper());
    Summary {
        scene: scene.name.clone(),
        status: "running".into(),
        error: None,
        program: Program::THIS,
        origin: scene.origin.clone(),
        scene_resolved: scene.resolved(),
        particles: s.world().particles.len(),
        steps: 0,
        dt: s.dt(),
        sim_time: 0.0,
        wall_seconds: 0.0,
        particle_steps_per_second: 0.0,
        kinetic_energy: 0.0,
        rotational_energy: 0.0,
        contacts: 0,
        contact_law: s.law_name(),
        integrator: format!("{:?}", scene.time_step.integrator),
        threads: opts.threads,
        backend: s.backend(),
        seed: scene.seed,
        neighbour_builds: 0,
        settle: None,
        stage_seconds: StageTimes::default(),
        stages: StageTimesSim::default(),
        machine: None,
        sink_seconds: 0.0,
        sink_seconds_by_output: Default::default(),
        surfaces: Vec::new(),
        media_removed_for_parts: 0,
        media_contact_work_j: None,
    }
}

/// The summary's figures from where the run stands; `first_step`: this invocation's first (a resumed
/// run counts its rate from its checkpoint).
fn end_summary(summary: &mut Summary, run: &mut Run, wall: f64, first_step: u64) {
    let w = run.world();
    let (ke, re) = w.particles.kinetic_energy();
    summary.particles = w.particles.len();
    summary.steps = w.step;
    summary.sim_time = w.time;
    summary.wall_seconds = wall;
    summary.particle_steps_per_second = w.particles.len() as f64 * (w.step - first_step) as f64 / wall.max(1e-9);
    summary.kinetic_energy = ke;
    summary.rotational_energy = re;
    summary.contacts = run.stepper().stats().contacts;
    summary.neighbour_builds = run.neighbour_builds();
    summary.stage_seconds = run.stepper().stage_times();
    summary.settle = run.settle_report();
    summary.media_removed_for_parts = run.media_removed_for_parts();
    if run.moving() {
        summary.machine = Some(machine_summary(run));
    }
    if let Some(acc) = run.stepper().surfaces() {
        let infos = run.scene().surface_infos();
        summary.surfaces = infos.iter().zip(&acc.walls).map(|(i, c)| crate::surface::SurfaceSummary::of(i, c, acc.seconds)).collect();
        summary.media_contact_work_j = Some(acc.media_contact_work);
    }
}

fn machine_summary(run: &mut Run) -> MachineSummary {
    let omega = run.world().machine.omega().unwrap_or(0.0);
    let mut m = MachineSummary { omega, ..Default::default() };
    if let Some(c) = run.world().machine.container() {
        m.drive_work = c.drive_work;
        m.damper_work = c.damper_work;
    }
    let impacts = run.take_impacts();
    m.wall_impacts = (impacts.speed_count > 0 || impacts.force_count > 0).then(|| impacts.summary());
    // whole periods counted back from the end, at most the second half of the run (past the ramp)
    if let Some(periods::PeriodFit { periods: n, amplitude, phase, circulation, rollover }) = run.periods().fit() {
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
            let eta = self.total.saturating_sub(done) as f64 / sps;
            eprintln!("step {done}/{}  {msg}  ETA {eta:.0} s", self.total);
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}
