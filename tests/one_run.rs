//! One run, two drivers: the live thread (the app's) and the headless loop step the same `Run`, so the
//! same scene stepped the same number of steps by either gives the same state bit for bit and the same
//! surface accounts, whatever batches each takes and on any thread count. Outputs are sinks: a failing one
//! stops the run with its name.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use vibrobowl::runner::live::{Command, Inspection, LiveHandle, LiveOptions, SceneSource};
use vibrobowl::runner::{Marks, Moments, Run, RunOptions, Sink, Stage, run_headless_with};
use vibrobowl::scene::Scene;

/// The small bowl with a short fill, ramp and spin, its walls accounted: every stage of a run (fill,
/// settle, spin, ramp, steady spin with accounts) in a few thousand steps.
const SETS: [&str; 5] = ["fill.count=60", "fill.settle_time=0.12", "drive.ramp_time=0.01", "output.surfaces=true", "duration=0.03"];

fn text() -> String {
    std::fs::read_to_string("presets/bowl-small.toml").unwrap()
}

fn scene() -> Scene {
    let sets: Vec<String> = SETS.iter().map(|s| s.to_string()).collect();
    Scene::from_toml(&text(), "presets/bowl-small.toml", Path::new("presets"), &sets).unwrap()
}

/// Keeps the run's last state (at `finish`): a sink sees what every other output sees.
struct LastState(Arc<Mutex<Option<Inspection>>>);

impl Sink for LastState {
    fn name(&self) -> &'static str {
        "last state"
    }
    fn observe(&mut self, _: &Run, _: &Moments, _: &Marks) -> vibrobowl::Result<()> {
        Ok(())
    }
    fn finish(&mut self, run: &Run, _: &vibrobowl::Result<()>) -> vibrobowl::Result<()> {
        let surfaces = run.stepper().surfaces().cloned();
        *self.0.lock().unwrap() = Some(Inspection { world: run.world().clone(), stage: run.stage(), surfaces });
        Ok(())
    }
}

/// The particles' state as bits, in id order.
fn bits(i: &Inspection) -> Vec<[u64; 9]> {
    let p = &i.world.particles;
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by_key(|&k| p.id[k]);
    order
        .iter()
        .map(|&k| {
            let (x, v, w) = (p.pos[k], p.vel[k], p.omega[k]);
            [x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z].map(f64::to_bits)
        })
        .collect()
}

#[test]
fn the_live_and_the_headless_driver_step_the_same_run_bit_for_bit() {
    // headless, two threads, its batches cut by its outputs (rows, particle frames)
    let dir = tempfile::tempdir().unwrap();
    let last = Arc::new(Mutex::new(None));
    let opts = RunOptions { threads: 2, ..RunOptions::new(dir.path().join("run")) };
    let sc = scene().edited(|raw| {
        raw.output.particles_every = Some(0.004);
        Ok(())
    });
    let summary = run_headless_with(&sc.unwrap(), &opts, vec![Box::new(LastState(last.clone()))]).unwrap();
    let headless = last.lock().unwrap().take().unwrap();
    assert_eq!(headless.stage, Stage::Done);
    assert!(summary.settle.is_some() && summary.stages.steady.is_some(), "the run did not reach the steady spin: {:?}", summary.stages);
    let accounts = headless.surfaces.as_ref().unwrap();
    assert!(accounts.seconds > 0.0 && accounts.wall_total(0).impacts > 0, "nothing was accounted: the test would compare zeros");

    // live, one thread, stepped in uneven pieces with commands between them
    let source = SceneSource { base_dir: "presets".into(), ..SceneSource::from_text(apply_sets(&text(), &SETS), "presets/bowl-small.toml") };
    let sim = LiveHandle::spawn(source, LiveOptions { autoplay: false, threads: 1, ..Default::default() });
    let total = summary.steps;
    let mut done = 0;
    for piece in [1, 7, 333, 2048].into_iter().cycle() {
        let n = piece.min(total - done);
        assert!(sim.send(Command::Step(n)));
        done += n;
        sim.wait_for(Duration::from_secs(300), |s| s.step == done && !s.running).unwrap_or_else(|| panic!("the live run did not reach step {done}"));
        if done == total {
            break;
        }
    }
    let (tx, rx) = std::sync::mpsc::sync_channel(1);
    assert!(sim.send(Command::Inspect(tx)));
    let live = rx.recv_timeout(Duration::from_secs(60)).unwrap();
    assert_eq!(live.world.step, headless.world.step);
    assert!(live.stage.spinning(), "{:?}", live.stage);
    assert!(bits(&live) == bits(&headless), "the live run's particles differ from the headless run's");
    assert_eq!(live.surfaces, headless.surfaces, "the surface accounts differ");
    let (a, b) = (live.world.machine.container().unwrap(), headless.world.machine.container().unwrap());
    assert_eq!(format!("{:?}", a.displacement()), format!("{:?}", b.displacement()));
}

/// The preset text with `key=value` assignments written in (the live thread reads the preset text).
fn apply_sets(text: &str, sets: &[&str]) -> String {
    let mut table: toml::Table = toml::from_str(text).unwrap();
    for s in sets {
        vibrobowl::scene::apply_override(&mut table, s).unwrap();
    }
    toml::to_string(&table).unwrap()
}

/// Fails at its third stop, as a full disk would.
struct Failing(usize);

impl Sink for Failing {
    fn name(&self) -> &'static str {
        "failing output"
    }
    fn observe(&mut self, _: &Run, _: &Moments, _: &Marks) -> vibrobowl::Result<()> {
        self.0 += 1;
        if self.0 == 3 {
            return Err(vibrobowl::Error::Output { path: "nowhere.csv".into(), source: std::io::Error::other("no space left on device") });
        }
        Ok(())
    }
}

#[test]
fn a_failing_sink_stops_the_run_with_its_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let e = run_headless_with(&scene(), &RunOptions::new(&out), vec![Box::new(Failing(0))]).unwrap_err().to_string();
    assert!(e.contains("failing output") && e.contains("nowhere.csv"), "{e}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "failed");
    assert!(summary["error"].as_str().unwrap().contains("failing output"), "{summary}");
    // the run stopped there: a few steps of the fill, not the run
    assert!(summary["steps"].as_u64().unwrap() < 1000, "{}", summary["steps"]);
}

/// A slider's change re-validates the scene from its stored schema: the preset is not parsed again and
/// no mesh file is read again (the fixtured-part preset reads one STL).
#[test]
fn a_changed_operating_point_reads_no_file_again() {
    let sc = Scene::load(Path::new("presets/paper-part-fixtured.toml"), &[]).unwrap();
    assert_eq!(sc.mesh_file_reads(), 1);
    let mut op = vibrobowl::scene::OperatingPoint::of(&sc);
    for phase in [30.0, 90.0, 150.0] {
        op.phase_deg = Some(phase);
        let changed = sc.with_operating_point(&op).unwrap();
        assert_eq!(changed.machine.phase().map(f64::to_degrees).map(|p| (p - phase).abs() < 1e-9), Some(true));
        assert_eq!(changed.mesh_file_reads(), 1, "a change read the part's STL again");
    }
}
