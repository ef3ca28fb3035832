//! Outputs as sinks: whatever a run writes or shows (CSV files, VTK frames, surface files, checkpoints,
//! a Rerun stream, the app's snapshots) sees the run through one trait, [`Sink`], at the steps it asks
//! for and at every stop the run makes on its own. [`Sinks`] is the multi-sink a driver holds; a new
//! output is a new sink, and no driver changes for it.

use super::run::{Moments, Run};
use crate::error::{Error, Result};
use std::time::Instant;

/// Where the sinks a checkpoint restores stood when it was taken (each sink writes its own part).
#[derive(Debug, Clone, Default)]
pub struct Marks {
    /// Bytes of whole rows in timeseries.csv, and the surface totals at its last row (its time [s] and
    /// per wall the impact energy and sliding work [J]), from which the next row's powers are taken.
    pub timeseries_bytes: u64,
    pub surface_rows: (f64, Vec<(f64, f64)>),
    /// Bytes of whole frames in particles.csv (`None`: no particle frames).
    pub particles_bytes: Option<u64>,
    /// The VTK frames written: simulated time and file name.
    pub vtk_frames: Vec<(f64, String)>,
}

/// An output of a run.
pub trait Sink: Send {
    /// What it writes, for messages (a failing sink stops the run with its name).
    fn name(&self) -> &'static str;
    /// The next step after now at which it wants to see the run (`None`: none of its own; it sees every
    /// stop the run makes anyway).
    fn next_due(&self, _run: &Run) -> Option<u64> {
        None
    }
    /// Before the first step this driver takes (a resumed run too).
    fn begin(&mut self, _run: &Run) -> Result<()> {
        Ok(())
    }
    /// After a stop: `at` says what happened there; `marks`, gathered from every sink where one asked
    /// for them ([`Sink::needs_marks`]), where the others stand.
    fn observe(&mut self, run: &Run, at: &Moments, marks: &Marks) -> Result<()>;
    /// Whether it needs the other sinks' marks at this stop (a checkpoint).
    fn needs_marks(&self, _run: &Run, _at: &Moments) -> bool {
        false
    }
    /// Writes where it stands into `marks`.
    fn mark(&self, _marks: &mut Marks) {}
    /// Flushes and closes, however the run ended (`ended`), so that what was written stays readable.
    fn finish(&mut self, _run: &Run, _ended: &Result<()>) -> Result<()> {
        Ok(())
    }
}

/// The sinks of a run, seen in the order they were added; each one's wall time is counted.
#[derive(Default)]
pub struct Sinks {
    sinks: Vec<(Box<dyn Sink>, f64)>,
}

/// A sink's error, named.
fn named(name: &'static str, e: Error) -> Error {
    match e {
        e @ (Error::Sink { .. } | Error::Interrupted) => e,
        e => Error::Sink { sink: name, source: Box::new(e) },
    }
}

impl Sinks {
    pub fn new() -> Self {
        Sinks::default()
    }

    pub fn push(&mut self, sink: Box<dyn Sink>) {
        self.sinks.push((sink, 0.0));
    }

    pub fn names(&self) -> Vec<&'static str> {
        self.sinks.iter().map(|(s, _)| s.name()).collect()
    }

    /// The wall seconds each sink has taken so far, by name.
    pub fn seconds(&self) -> Vec<(&'static str, f64)> {
        self.sinks.iter().map(|(s, t)| (s.name(), *t)).collect()
    }

    /// The earliest step any sink wants to see next.
    pub fn next_due(&self, run: &Run) -> Option<u64> {
        self.sinks.iter().filter_map(|(s, _)| s.next_due(run)).min()
    }

    fn each(&mut self, f: impl FnMut(&mut dyn Sink) -> Result<()>) -> Result<()> {
        self.each_where(|_| true, f)
    }

    fn each_where(&mut self, pick: impl Fn(&dyn Sink) -> bool, mut f: impl FnMut(&mut dyn Sink) -> Result<()>) -> Result<()> {
        for (s, secs) in self.sinks.iter_mut().filter(|(s, _)| pick(s.as_ref())) {
            let t = Instant::now();
            let r = f(s.as_mut());
            *secs += t.elapsed().as_secs_f64();
            r.map_err(|e| named(s.name(), e))?;
        }
        Ok(())
    }

    pub fn begin(&mut self, run: &Run) -> Result<()> {
        self.each(|s| s.begin(run))
    }

    /// Every sink sees the stop; those that need the others' marks (a checkpoint) see it last, with the
    /// marks taken after the others have written what falls on this step.
    pub fn observe(&mut self, run: &Run, at: &Moments) -> Result<()> {
        let none = Marks::default();
        self.each_where(|s| !s.needs_marks(run, at), |s| s.observe(run, at, &none))?;
        if !self.sinks.iter().any(|(s, _)| s.needs_marks(run, at)) {
            return Ok(());
        }
        let mut marks = Marks::default();
        for (s, _) in &self.sinks {
            s.mark(&mut marks);
        }
        self.each_where(|s| s.needs_marks(run, at), |s| s.observe(run, at, &marks))
    }

    /// Finishes every sink, also after one fails; the first failure is returned.
    pub fn finish(&mut self, run: &Run, ended: &Result<()>) -> Result<()> {
        let mut first = Ok(());
        for (s, secs) in &mut self.sinks {
            let t = Instant::now();
            let r = s.finish(run, ended).map_err(|e| named(s.name(), e));
            *secs += t.elapsed().as_secs_f64();
            if first.is_ok() {
                first = r;
            }
        }
        first
    }
}

/// When a frame sink (a Rerun stream) takes a frame, every `interval` simulated seconds: at the start, at
/// looks of the fill at least `interval` apart, every `interval` (in whole steps) of the spin, and at the
/// spin's last step where that is not a frame already.
#[derive(Debug, Clone)]
pub struct FrameClock {
    interval: f64,
    /// Time of the next frame in the fill [s].
    next_time: f64,
}

impl FrameClock {
    pub fn new(interval: f64) -> Self {
        FrameClock { interval, next_time: f64::NEG_INFINITY }
    }

    /// The next step a frame falls on in the spin.
    pub fn next_due(&self, run: &Run) -> Option<u64> {
        run.next_in_spin(run.steps_of(self.interval))
    }

    /// Whether a frame is taken at the start of a driver's run (not of a resumed one, which has its
    /// frames up to its checkpoint).
    pub fn at_begin(&mut self, run: &Run) -> bool {
        if run.resumed() {
            return false;
        }
        self.next_time = run.world().time + self.interval;
        true
    }

    /// Whether a frame is taken at this stop.
    pub fn due(&mut self, run: &Run, at: &Moments) -> bool {
        match run.spin_done() {
            None => {
                let t = run.world().time;
                let due = at.sample && t >= self.next_time - 1e-12;
                if due {
                    self.next_time = t + self.interval;
                }
                due
            }
            Some(done) => {
                let every = run.steps_of(self.interval);
                let on_clock = done > 0 && done % every == 0;
                on_clock || (at.finished && done % every != 0)
            }
        }
    }
}
