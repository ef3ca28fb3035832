//! Running a scene: the one place where the contact-law combination is picked ([`build_stepper`]), the
//! fill-and-settle stage, and the headless loop with its outputs and progress.

pub mod bench;

use crate::contact::{
    ConstantDirectionalTorque, ContactLaw, Epsd, Hertz, LinearSpring, MindlinHistory, NormalModel,
    RollingModel, RollingOff, TabularCurve, TangentialModel, TangentialOff,
};
use crate::error::{Error, Result};
use crate::io::{self, CsvSink, Sample};
use crate::scene::{NormalSpec, RollingKind, Scene, TangentialKind};
use crate::step::{Engine, StageTimes, Stepper};
use crate::world::{fill, Particles, World};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The world at the start of a scene: walls at rest, explicit particles, and the fill placed (not settled).
pub fn build_world(scene: &Scene) -> Result<World> {
    let mut particles = Particles::default();
    for p in &scene.particles {
        particles.push(p);
    }
    let mut walls = scene.walls.clone();
    for w in &mut walls {
        w.rest_translation = w.translation;
    }
    if let Some(f) = &scene.fill {
        let density = scene.materials[f.material as usize].density;
        for p in fill::place(f, density, &walls, &scene.particles, scene.seed)? {
            particles.push(&p);
        }
    }
    Ok(World {
        particles,
        walls,
        gravity: scene.gravity,
        time: 0.0,
        step: 0,
    })
}

fn engine<N: NormalModel, T: TangentialModel, R: RollingModel>(
    scene: &Scene,
    world: World,
    threads: usize,
    normal: N,
    tangential: T,
    rolling: R,
) -> Box<dyn Stepper> {
    let law = ContactLaw {
        normal,
        tangential,
        rolling,
        attractive: scene.contact.attractive,
    };
    Box::new(Engine::new(
        law,
        world,
        scene.pairs.clone(),
        scene.time_step.dt,
        scene.time_step.integrator,
        scene.skin,
        scene.guard,
        threads,
    ))
}

/// Picks the monomorphised engine for the scene's contact law (the supported combinations).
pub fn build_stepper(scene: &Scene, world: World, threads: usize) -> Box<dyn Stepper> {
    fn with_normal<N: NormalModel>(scene: &Scene, world: World, threads: usize, n: N) -> Box<dyn Stepper> {
        match (scene.contact.tangential, scene.contact.rolling) {
            (TangentialKind::Off, _) => engine(scene, world, threads, n, TangentialOff, RollingOff),
            (TangentialKind::History, RollingKind::Off) => {
                engine(scene, world, threads, n, MindlinHistory, RollingOff)
            }
            (TangentialKind::History, RollingKind::Cdt) => {
                engine(scene, world, threads, n, MindlinHistory, ConstantDirectionalTorque)
            }
            (TangentialKind::History, RollingKind::Epsd) => {
                let epsd = Epsd { damping_ratio: scene.contact.rolling_damping };
                engine(scene, world, threads, n, MindlinHistory, epsd)
            }
        }
    }
    match &scene.contact.normal {
        NormalSpec::Hertz => with_normal(scene, world, threads, Hertz),
        NormalSpec::Linear { stiffness } => with_normal(
            scene,
            world,
            threads,
            LinearSpring {
                stiffness: *stiffness,
            },
        ),
        NormalSpec::Tabular { points } => with_normal(scene, world, threads, TabularCurve::new(points)),
    }
}

/// How a run ended.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Summary {
    pub scene: String,
    pub status: String,
    pub error: Option<String>,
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
    pub seed: u64,
    pub neighbour_builds: u64,
    pub settle: Option<SettleReport>,
    pub stage_seconds: StageTimes,
}

#[derive(Debug, Clone, Copy, serde::Serialize)]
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
    /// Overrides the scene's duration [s].
    pub duration: Option<f64>,
    pub threads: usize,
    /// Progress bar on a terminal, plain lines otherwise; `false`: silent.
    pub progress: bool,
}

/// Lets the fill settle under gravity until its kinetic energy is below 1/2 M v_s^2 or the time limit.
pub fn settle(scene: &Scene, stepper: &mut dyn Stepper, on_sample: &mut dyn FnMut(&dyn Stepper) -> Result<()>) -> Result<Option<SettleReport>> {
    let Some(f) = scene.fill.filter(|f| f.settle_time > 0.0) else {
        return Ok(None);
    };
    let dt = stepper.dt();
    let total = (f.settle_time / dt).ceil() as u64;
    let threshold = 0.5 * stepper.world().particles.total_mass() * f.settle_rms_speed.powi(2);
    let check = ((scene.output.timeseries_every / dt).round() as u64).clamp(1, 1000);
    let start = stepper.world().step;
    let mut settled = false;
    while stepper.world().step - start < total {
        let n = check.min(total - (stepper.world().step - start));
        stepper.step_n(n)?;
        on_sample(stepper)?;
        let (ke, _) = stepper.world().particles.kinetic_energy();
        if ke < threshold && stepper.world().step - start > 10 {
            settled = true;
            break;
        }
    }
    let w = stepper.world();
    Ok(Some(SettleReport {
        time: w.time,
        steps: w.step - start,
        settled,
        kinetic_energy: w.particles.kinetic_energy().0,
    }))
}

/// Runs a scene headless, writing `timeseries.csv`, `particles.csv` (when asked) and `summary.json` to
/// `opts.out_dir`. On a blow-up the outputs so far stay complete and the summary names the cause.
pub fn run_headless(scene: &Scene, opts: &RunOptions) -> Result<Summary> {
    let out = &opts.out_dir;
    std::fs::create_dir_all(out).map_err(|source| Error::Output { path: out.clone(), source })?;
    std::fs::write(out.join("scene.txt"), scene.report()).map_err(|source| Error::Output { path: out.join("scene.txt"), source })?;
    let world = build_world(scene)?;
    let mut stepper = build_stepper(scene, world, opts.threads);
    let mut ts = CsvSink::create(&out.join("timeseries.csv"), io::TIMESERIES_HEADER)?;
    let mut frames = match scene.output.particles_every {
        Some(_) => Some(CsvSink::create(&out.join("particles.csv"), io::PARTICLES_HEADER)?),
        None => None,
    };
    let started = Instant::now();
    let dt = stepper.dt();
    let n = stepper.world().particles.len();
    let mut summary = Summary {
        scene: scene.name.clone(),
        status: "running".into(),
        error: None,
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
        seed: scene.seed,
        neighbour_builds: 0,
        settle: None,
        stage_seconds: StageTimes::default(),
    };
    let result = (|| -> Result<()> {
        Sample::of(stepper.world(), stepper.stats()).write(&mut ts, "start")?;
        summary.settle = settle(scene, stepper.as_mut(), &mut |s| Sample::of(s.world(), s.stats()).write(&mut ts, "settle"))?;
        let duration = opts.duration.unwrap_or(scene.duration);
        let run_steps = (duration / dt).round().max(1.0) as u64;
        let every_ts = ((scene.output.timeseries_every / dt).round() as u64).max(1);
        let every_frame = scene.output.particles_every.map(|e| ((e / dt).round() as u64).max(1));
        let mut order = Vec::new();
        if let Some(f) = frames.as_mut() {
            io::write_particles(f, stepper.world(), &mut order)?;
        }
        let mut progress = Progress::new(opts.progress, run_steps, n);
        let first = stepper.world().step;
        let mut done = 0;
        while done < run_steps {
            let to_ts = every_ts - done % every_ts;
            let to_frame = every_frame.map(|e| e - done % e).unwrap_or(u64::MAX);
            let batch = to_ts.min(to_frame).min(run_steps - done).min(5000);
            stepper.step_n(batch)?;
            done = stepper.world().step - first;
            if done % every_ts == 0 || done == run_steps {
                Sample::of(stepper.world(), stepper.stats()).write(&mut ts, "run")?;
            }
            if let (Some(f), Some(e)) = (frames.as_mut(), every_frame) {
                if done % e == 0 {
                    io::write_particles(f, stepper.world(), &mut order)?;
                }
            }
            progress.update(done, stepper.world().time);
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
    summary.particle_steps_per_second = n as f64 * w.step as f64 / wall.max(1e-9);
    summary.kinetic_energy = ke;
    summary.rotational_energy = re;
    summary.contacts = stepper.stats().contacts;
    summary.neighbour_builds = stepper.neighbour_builds();
    summary.stage_seconds = stepper.stage_times();
    match &result {
        Ok(()) => summary.status = "completed".into(),
        Err(e) => {
            summary.status = if matches!(e, Error::BlowUp { .. }) { "blew_up".into() } else { "failed".into() };
            summary.error = Some(e.to_string());
        }
    }
    io::write_json(&out.join("summary.json"), &summary)?;
    result.map(|_| summary)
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
            b.set_style(
                indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {msg}  ETA {eta}")
                    .expect("valid template"),
            );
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

/// Loads a scene with overrides (for the CLI and tests).
pub fn load_scene(path: &Path, overrides: &[String]) -> Result<Scene> {
    Scene::load(path, overrides)
}
