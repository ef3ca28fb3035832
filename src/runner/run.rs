//! One run of a scene as a state machine that every driver steps: the headless loop (which feeds its
//! sinks) and the live thread (which takes commands between steps). The stages, in order:
//!
//! 1. [`Stage::Filling`]: the fill falls and settles under gravity, its energy looked at on a clock of
//!    whole steps ([`super::settle`]).
//! 2. [`Stage::Settled`]: the bed lies at rest; the next [`Run::advance`] drops the free parts that wait
//!    for it in (`placement = "after_settle"`) and starts the shaft, taking no step.
//! 3. [`Stage::RampingUp`]: the drive ramps up to its speed (`drive.ramp_time`).
//! 4. [`Stage::Steady`]: from the end of the ramp the spin counts as steady; surface accounting runs from
//!    here (`output.surfaces`), in the app as in the headless run.
//! 5. [`Stage::Done`]: the spin's steps are done (a headless run; the live one spins on).
//!
//! Every stop the run makes (a look at the settle, a sample, a stage's start, the last step) lies on a
//! step fixed by the scene alone, whatever batches a driver asks for, so the headless run and the app
//! step the same states bit for bit.

use super::settle::{SettleReport, Settling};
use super::state::SettledState;
use super::{Backend, PeriodLog};
use crate::error::{Error, Result};
use crate::geometry::WallShape;
use crate::machine::Machine;
use crate::scene::Scene;
use crate::step::Stepper;
use crate::world::{Particles, World};

/// Where a run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// The media fall into the bowl under gravity (paper sec. 3) and settle.
    Filling,
    /// The bed lies settled; the parts drop in and the shaft starts at the next advance.
    Settled,
    /// The shaft spins, its drive still ramping up.
    RampingUp,
    /// The shaft spins at its speed: the steady spin, accounted.
    Steady,
    /// The spin's steps are done.
    Done,
}

impl Stage {
    /// Whether the shaft spins (or has spun: `Done`).
    pub fn spinning(self) -> bool {
        matches!(self, Stage::RampingUp | Stage::Steady | Stage::Done)
    }

    /// The stage in words, for readouts.
    pub fn describe(self) -> &'static str {
        match self {
            Stage::Filling => "filling under gravity",
            Stage::Settled => "settled",
            Stage::RampingUp => "shaft ramping up",
            Stage::Steady => "shaft spinning (steady)",
            Stage::Done => "done",
        }
    }
}

/// What happened at the step an [`Run::advance`] stopped at; sinks read it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Moments {
    /// A sample step: a look at the settle, or every `output.timeseries_every` of the spin, and its last
    /// step (a timeseries row, a machine sample).
    pub sample: bool,
    /// The fill ended here ([`Run::settle_report`]); the parts are not yet in.
    pub settled: bool,
    /// The parts dropped in and the shaft started (no step was taken).
    pub spin_started: bool,
    /// The steady spin (and its accounting) started.
    pub steady: bool,
    /// The spin's last step.
    pub finished: bool,
}

/// The engine a run builds (again, where parts drop in): on which backend, with how many threads.
#[derive(Debug, Clone, Default)]
pub struct EngineChoice {
    pub threads: usize,
    pub backend: Backend,
    /// A device shared with a viewer, for the GPU engine.
    #[cfg(feature = "gpu")]
    pub device: Option<crate::gpu::SharedDevice>,
}

impl EngineChoice {
    pub fn new(threads: usize, backend: Backend) -> Self {
        EngineChoice { threads: threads.max(1), backend, ..Default::default() }
    }

    fn build(&self, scene: &Scene, world: World) -> (Box<dyn Stepper>, Option<String>) {
        #[cfg(feature = "gpu")]
        let device = self.device.as_ref();
        #[cfg(not(feature = "gpu"))]
        let device = None;
        super::build_stepper_on_device(scene, world, self.threads, self.backend, device)
    }
}

/// What a run starts from.
pub enum Start {
    /// The scene's own start: its fill placed, then settled (a scene without a fill spins at once).
    Fill,
    /// A settled bed (`--start-from`), settled again under this scene with `resettle`.
    Settled { state: SettledState, resettle: bool },
    /// A checkpoint's state, in its spin.
    Resume(Resumed),
}

/// A run's state in its spin, as a checkpoint keeps it.
pub struct Resumed {
    pub engine: Vec<u8>,
    pub spin_first_step: u64,
    pub spin_steps: u64,
    pub periods: PeriodLog,
    pub settle: Option<SettleReport>,
    pub neighbour_builds: u64,
    pub media_removed_for_parts: usize,
}

/// One run: the scene, its engine and where it stands.
pub struct Run {
    scene: Scene,
    stepper: Box<dyn Stepper>,
    engine: EngineChoice,
    /// Why the engine is not the one asked for.
    fallback: Option<String>,
    stage: Stage,
    settling: Option<Settling>,
    settle: Option<SettleReport>,
    /// Whether this run placed or re-settled a fill (whose settled bed is an output).
    settles_a_fill: bool,
    resumed: bool,
    /// The spin's length [s] (`None`: it spins until the driver stops).
    spin_duration: Option<f64>,
    spin: Option<Spin>,
    /// Samples between timeseries rows in the spin [steps].
    sample_every: u64,
    periods: PeriodLog,
    keep_periods: bool,
    /// The wall the flow is measured about.
    bowl: Option<usize>,
    /// Neighbour-list builds of earlier engines, and the present engine's count when it took over.
    builds_before: u64,
    builds_at_start: u64,
    media_removed_for_parts: usize,
    /// The engine's particles live on a device and come back only when synced.
    deferred: bool,
}

/// The spin's clock, in steps from its first.
#[derive(Debug, Clone, Copy)]
struct Spin {
    first_step: u64,
    /// Its length (`None`: open-ended).
    steps: Option<u64>,
    /// Where the ramp ends and the steady spin starts.
    steady_from: u64,
}

impl Run {
    /// The run of `scene` from `start`, on the engine `engine`; the spin lasts `spin_duration` seconds
    /// (`None`: until the driver stops).
    pub fn new(scene: Scene, start: Start, engine: EngineChoice, spin_duration: Option<f64>) -> Result<Run> {
        let mut world = super::build_world(&scene)?;
        let (settles_a_fill, from_rest) = match &start {
            Start::Fill => (scene.fill.is_some(), false),
            Start::Settled { state, resettle } => {
                state.apply(&mut world, scene.materials.len())?;
                (*resettle && scene.fill.is_some(), true)
            }
            Start::Resume(_) => (false, false),
        };
        let bowl = flow_wall(&world);
        let (stepper, fallback) = engine.build(&scene, world);
        let sample_every = steps_of(scene.output.timeseries_every, stepper.dt());
        let periods = PeriodLog::new(stepper.world().machine.omega());
        let builds_at_start = stepper.neighbour_builds();
        let mut run = Run {
            scene,
            stepper,
            engine,
            fallback,
            stage: Stage::Settled,
            settling: None,
            settle: None,
            settles_a_fill,
            resumed: false,
            spin_duration,
            spin: None,
            sample_every,
            periods,
            keep_periods: true,
            bowl,
            builds_before: 0,
            builds_at_start,
            media_removed_for_parts: 0,
            deferred: false,
        };
        match start {
            Start::Fill => run.begin_settle(false),
            Start::Settled { resettle, .. } => {
                if resettle {
                    run.begin_settle(from_rest)
                }
            }
            Start::Resume(r) => run.resume(r)?,
        }
        Ok(run)
    }

    fn begin_settle(&mut self, from_rest: bool) {
        self.settling = Settling::new(&self.scene, self.stepper.as_ref(), from_rest);
        if self.settling.is_some() {
            self.stage = Stage::Filling;
        }
    }

    fn resume(&mut self, r: Resumed) -> Result<()> {
        self.stepper.load_state(&r.engine)?;
        self.resumed = true;
        self.settle = r.settle;
        self.periods = r.periods;
        self.builds_before = r.neighbour_builds;
        self.media_removed_for_parts = r.media_removed_for_parts;
        let steps = self.spin_duration.map_or(r.spin_steps, |d| steps_of(d, self.stepper.dt()));
        let spin = Spin { first_step: r.spin_first_step, steps: Some(steps), steady_from: self.steady_from(steps) };
        let done = self.step() - spin.first_step;
        self.stage = if done >= steps {
            Stage::Done
        } else if done >= spin.steady_from {
            Stage::Steady
        } else {
            Stage::RampingUp
        };
        self.spin = Some(spin);
        Ok(())
    }

    /// Where the steady spin starts, in steps of a spin `steps` long: the end of the drive's ramp.
    fn steady_from(&self, steps: u64) -> u64 {
        let ramp = self.stepper.world().machine.ramp_time();
        if ramp > 0.0 { steps_of(ramp, self.stepper.dt()).min(steps) } else { 0 }
    }

    /// Keep (default) or not the per-period machine sums of the spin (a live run spins without end and
    /// keeps none).
    pub fn keep_periods(&mut self, on: bool) {
        self.keep_periods = on;
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    pub fn stepper(&self) -> &dyn Stepper {
        self.stepper.as_ref()
    }
    /// The engine, between steps (a viewer's device buffers, a live change of contact parameters).
    pub fn stepper_mut(&mut self) -> &mut dyn Stepper {
        self.stepper.as_mut()
    }
    pub fn world(&self) -> &World {
        self.stepper.world()
    }
    pub fn step(&self) -> u64 {
        self.stepper.world().step
    }
    pub fn stage(&self) -> Stage {
        self.stage
    }
    /// Why the engine is not the one asked for (for the user).
    pub fn fallback(&self) -> Option<&str> {
        self.fallback.as_deref()
    }
    /// Whether this run continues a checkpoint.
    pub fn resumed(&self) -> bool {
        self.resumed
    }
    /// Whether this run settles a fill (placed or re-settled), whose bed is then an output.
    pub fn settles_a_fill(&self) -> bool {
        self.settles_a_fill
    }
    pub fn settle_report(&self) -> Option<SettleReport> {
        self.settle
    }
    pub fn periods(&self) -> &PeriodLog {
        &self.periods
    }
    pub fn media_removed_for_parts(&self) -> usize {
        self.media_removed_for_parts
    }
    /// Neighbour-list builds of every engine this run has had.
    pub fn neighbour_builds(&self) -> u64 {
        self.builds_before + self.stepper.neighbour_builds() - self.builds_at_start
    }
    /// Whether the container moves (a dynamic or prescribed machine).
    pub fn moving(&self) -> bool {
        !matches!(self.world().machine, Machine::Fixed)
    }
    /// The steps of the spin so far (`None` before it starts).
    pub fn spin_done(&self) -> Option<u64> {
        self.spin.map(|s| self.step() - s.first_step)
    }
    /// The step the spin started at and its length in steps (`None`: open-ended).
    pub fn spin_span(&self) -> Option<(u64, Option<u64>)> {
        self.spin.map(|s| (s.first_step, s.steps))
    }
    /// Steps of `secs` seconds at the engine's time step (at least one).
    pub fn steps_of(&self, secs: f64) -> u64 {
        steps_of(secs, self.stepper.dt())
    }
    /// The next step of the spin's clock of period `every` steps after now (`None` before the spin).
    pub fn next_in_spin(&self, every: u64) -> Option<u64> {
        let s = self.spin?;
        let done = self.step() - s.first_step;
        Some(s.first_step + (done / every + 1) * every)
    }

    /// The machine's pose and the media's flow now.
    pub fn machine_sample(&self) -> MachineSample {
        machine_sample(self.stepper.as_ref(), self.bowl)
    }

    /// The engine's particles on its device come back only when synced (a viewer draws them there).
    pub fn defer_world(&mut self, on: bool) {
        if let Some(d) = self.stepper.on_device() {
            d.defer_world(on);
            self.deferred = on;
        }
    }

    /// Brings a deferred world up to date.
    pub fn sync_world(&mut self) {
        if self.deferred
            && let Some(d) = self.stepper.on_device()
        {
            d.sync_world();
        }
    }

    /// Takes a new scene of the same run (another operating point, validated by [`Scene::edited`]): the
    /// engine takes its pair table and time step, the drive its speed and phase; positions, velocities
    /// and contact histories are kept. Returns the old and the new time step.
    pub fn retune(&mut self, scene: Scene) -> (f64, f64) {
        let old = self.stepper.dt();
        let new = scene.time_step.dt;
        self.stepper.retune(scene.pairs.clone(), new);
        let t = self.stepper.world().time;
        self.stepper.machine_mut().take_operating_point(&scene.machine, t);
        self.scene = scene;
        (old, new)
    }

    /// The step the run next stops at on its own: the next look at the settle, sample, stage start or
    /// the spin's end. `None` where it takes no step (settled, or done).
    pub fn next_stop(&self) -> Option<u64> {
        let step = self.step();
        match self.stage {
            Stage::Filling => self.settling.as_ref().map(|s| s.next_look(step)),
            Stage::Settled | Stage::Done => None,
            Stage::RampingUp | Stage::Steady => {
                let s = self.spin?;
                let done = step - s.first_step;
                let mut next = s.first_step + (done / self.sample_every + 1) * self.sample_every;
                if done < s.steady_from {
                    next = next.min(s.first_step + s.steady_from);
                }
                if let Some(n) = s.steps {
                    next = next.min(s.first_step + n);
                }
                Some(next)
            }
        }
    }

    /// Steps on, at most `max_steps` and no further than the run's next stop; says what happened there.
    /// From [`Stage::Settled`] it starts the spin instead (no step); at [`Stage::Done`] it does nothing.
    pub fn advance(&mut self, max_steps: u64) -> Result<Moments> {
        let mut at = Moments::default();
        match self.stage {
            Stage::Done => {
                at.finished = true;
                return Ok(at);
            }
            Stage::Settled => {
                self.start_spin(&mut at)?;
                return Ok(at);
            }
            _ => {}
        }
        let Some(stop) = self.next_stop() else { return Ok(at) };
        let n = max_steps.max(1).min(stop - self.step());
        self.stepper.step_n(n)?;
        if self.step() == stop {
            self.reached(&mut at);
        }
        Ok(at)
    }

    /// At one of the run's own stops.
    fn reached(&mut self, at: &mut Moments) {
        if self.stage == Stage::Filling {
            at.sample = true;
            self.sync_world();
            if let Some(report) = self.settling.as_mut().and_then(|s| s.look(self.stepper.world())) {
                self.settle = Some(report);
                self.settling = None;
                self.stage = Stage::Settled;
                at.settled = true;
            }
            return;
        }
        let Some(s) = self.spin else { return };
        let done = self.step() - s.first_step;
        let last = s.steps == Some(done);
        at.sample = done.is_multiple_of(self.sample_every) || last;
        if at.sample && self.keep_periods && self.moving() {
            let m = self.machine_sample();
            self.periods.push(m.t, m.shaft, &m.coords, m.flow.circulation, m.flow.rollover);
        }
        if done == s.steady_from && self.stage == Stage::RampingUp {
            self.begin_steady(at);
        }
        if last {
            self.stage = Stage::Done;
            at.finished = true;
        }
    }

    fn begin_steady(&mut self, at: &mut Moments) {
        if self.scene.output.surfaces {
            self.stepper.record_surfaces(true);
        }
        self.stage = Stage::Steady;
        at.steady = true;
    }

    /// The parts in, the shaft on.
    fn start_spin(&mut self, at: &mut Moments) -> Result<()> {
        self.sync_world();
        if self.stepper.world().bodies.iter().any(|b| b.parked) {
            let builds_so_far = self.stepper.neighbour_builds() - self.builds_at_start;
            let (stepper, removed) = drop_parts(&self.scene, self.stepper.world(), &self.engine)?;
            self.stepper = stepper;
            self.builds_before += builds_so_far;
            self.builds_at_start = self.stepper.neighbour_builds();
            self.media_removed_for_parts = removed;
            if self.deferred {
                self.defer_world(true);
            }
        }
        let t = self.stepper.world().time;
        self.stepper.machine_mut().start_spin(t);
        self.stepper.record_impacts(true);
        let steps = self.spin_duration.map(|d| steps_of(d, self.stepper.dt()));
        let spin = Spin { first_step: self.step(), steps, steady_from: self.steady_from(steps.unwrap_or(u64::MAX)) };
        self.spin = Some(spin);
        self.stage = Stage::RampingUp;
        at.spin_started = true;
        if spin.steady_from == 0 {
            self.begin_steady(at);
        }
        if spin.steps == Some(0) {
            self.stage = Stage::Done;
            at.finished = true;
        }
        Ok(())
    }

    /// Stops gathering wall-impact statistics; what was gathered (for the summary).
    pub fn take_impacts(&mut self) -> crate::diagnostics::ImpactHistogram {
        self.stepper.record_impacts(false)
    }

    /// Sets the surface accounts back to zero (a new operating point in the app).
    pub fn reset_surfaces(&mut self) {
        self.stepper.reset_surfaces();
    }
}

/// Steps of `secs` seconds at `dt` (at least one).
fn steps_of(secs: f64, dt: f64) -> u64 {
    ((secs / dt).round() as u64).max(1)
}

/// The wall the flow is measured about: the analytic bowl, else the first wall the container carries (a
/// meshed bowl).
fn flow_wall(world: &World) -> Option<usize> {
    let carried = match &world.machine {
        Machine::Dynamic { carried, .. } | Machine::Prescribed { carried, .. } => carried.first().copied(),
        Machine::Fixed => None,
    };
    world.walls.iter().position(|w| matches!(w.shape, WallShape::Bowl(_))).or(carried)
}

/// One sample of the machine.
#[derive(Debug, Clone, Copy)]
pub struct MachineSample {
    pub t: f64,
    /// Shaft angle [rad] (0 before the spin).
    pub shaft: f64,
    /// CG displacement x, y, z [m] and rotation vector x, y, z [rad] from rest.
    pub coords: [f64; 6],
    pub flow: crate::diagnostics::BowlFlow,
}

/// The machine's pose and the media's flow about wall `bowl` now.
pub fn machine_sample(s: &dyn Stepper, bowl: Option<usize>) -> MachineSample {
    let w = s.world();
    let (coords, shaft) = match &w.machine {
        Machine::Dynamic { container, .. } => {
            let (d, r) = container.displacement();
            let shaft = container.drive.as_ref().filter(|_| container.drive_on).map(|d| d.shaft(w.time).0).unwrap_or(0.0);
            ([d.x, d.y, d.z, r.x, r.y, r.z], shaft)
        }
        Machine::Prescribed { motion, carried, rest, running } => {
            let wall = &w.walls[carried[0]];
            let d = wall.state.translation - rest[0].1;
            let r = (wall.state.rotation * rest[0].0.inverse()).to_scaled_axis();
            let shaft = if *running { motion.omega * (w.time - motion.start_time) } else { 0.0 };
            ([d.x, d.y, d.z, r.x, r.y, r.z], shaft)
        }
        Machine::Fixed => ([0.0; 6], 0.0),
    };
    let flow = bowl.map(|b| crate::diagnostics::bowl_flow(&w.particles, &w.walls[b])).unwrap_or_default();
    MachineSample { t: w.time, shaft, coords, flow }
}

/// Drops the free parts that wait for the end of the settle (`placement = "after_settle"`) in at their
/// pose: the media they would overlap (touching or inside the part) are taken out, the others keep their
/// state and are numbered again in id order, and the engine is built afresh from that state (contact
/// histories start anew). Returns the new engine and how many media were taken out.
fn drop_parts(scene: &Scene, world: &World, engine: &EngineChoice) -> Result<(Box<dyn Stepper>, usize)> {
    let mut world = world.clone();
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
            !buf.is_empty() || matches!(&wall.shape, WallShape::Mesh(m) if m.contains(local))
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
    Ok((engine.build(scene, world).0, removed))
}
