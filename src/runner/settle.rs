//! The fill's settle: when the media placed by a fill count as at rest, looked at on a clock of whole
//! steps so that every driver (headless, live, a test's loop) looks at the same steps.

use crate::error::Result;
use crate::scene::{FillSpec, Scene};
use crate::step::Stepper;
use crate::world::World;

/// How a fill's settle ended.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SettleReport {
    pub time: f64,
    pub steps: u64,
    pub settled: bool,
    pub kinetic_energy: f64,
}

/// The kinetic energy below which a fill counts as settled: 1/2 M v_s^2 (v_s = fill.settle_rms_speed).
pub(crate) fn settle_energy(w: &World, f: &FillSpec) -> f64 {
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
    pub(crate) fn new(scene: &Scene, w: &World, f: &FillSpec) -> Self {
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
fn fill_height(scene: &Scene, f: &FillSpec) -> f64 {
    match f.region {
        crate::scene::FillRegion::Box { min, max } => (max - min).dot(scene.gravity.normalize_or_zero()).abs(),
        crate::scene::FillRegion::Bowl { wall, z_max } => match &scene.walls[wall].shape {
            crate::geometry::WallShape::Bowl(b) => (z_max - b.floor_z).max(0.0),
            _ => 0.0,
        },
    }
}

/// A settle under way: the watch, and the clock of its looks. The energy is looked at every output
/// interval (`output.timeseries_every`, 1 to 1000 steps), counted in steps from the settle's first step,
/// and once more at `fill.settle_time`, where the settle ends settled or not.
pub(crate) struct Settling {
    watch: SettleWatch,
    first_step: u64,
    /// The most steps the settle takes (ceil(settle_time / dt)).
    total: u64,
    look_every: u64,
    dt: f64,
}

impl Settling {
    /// The settle of `scene`'s fill from the stepper's state (`None`: no fill, or `settle_time = 0`).
    /// `from_rest`: the media lie settled already (a `--resettle` start), so the watch does not wait for
    /// them to fall first: the bed is settled as soon as its energy is under the threshold.
    pub(crate) fn new(scene: &Scene, stepper: &dyn Stepper, from_rest: bool) -> Option<Self> {
        let f = scene.fill.filter(|f| f.settle_time > 0.0)?;
        let dt = stepper.dt();
        let mut watch = SettleWatch::new(scene, stepper.world(), &f);
        watch.moved |= from_rest;
        let look_every = ((scene.output.timeseries_every / dt).round() as u64).clamp(1, 1000);
        Some(Settling { watch, first_step: stepper.world().step, total: (f.settle_time / dt).ceil() as u64, look_every, dt })
    }

    /// The step of the next look after `step`.
    pub(crate) fn next_look(&self, step: u64) -> u64 {
        let done = step.saturating_sub(self.first_step);
        self.first_step + ((done / self.look_every + 1) * self.look_every).min(self.total.max(1))
    }

    /// A look at the world at one of the clock's steps: the settle's report where it ends here (settled,
    /// or out of time), else `None`.
    pub(crate) fn look(&mut self, w: &World) -> Option<SettleReport> {
        let done = w.step - self.first_step;
        let ke = w.particles.kinetic_energy().0;
        let settled = self.watch.settled(ke, done as f64 * self.dt) && done > 10;
        (settled || done >= self.total).then_some(SettleReport { time: w.time, steps: done, settled, kinetic_energy: ke })
    }
}

/// Lets the fill settle under gravity until its kinetic energy is below 1/2 M v_s^2 or the time limit,
/// with `on_sample` called at each look (`None`: the scene has no fill to settle). The same clock and
/// criterion as a run's fill stage ([`super::Run`]).
pub fn settle(scene: &Scene, stepper: &mut dyn Stepper, on_sample: &mut dyn FnMut(&dyn Stepper) -> Result<()>) -> Result<Option<SettleReport>> {
    let Some(mut settling) = Settling::new(scene, stepper, false) else {
        return Ok(None);
    };
    loop {
        let step = stepper.world().step;
        stepper.step_n(settling.next_look(step) - step)?;
        on_sample(stepper)?;
        if let Some(report) = settling.look(stepper.world()) {
            return Ok(Some(report));
        }
    }
}
