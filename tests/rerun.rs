//! The Rerun sink: a short run of a small scene recorded to .rrd and read back with Rerun's own decoder
//! (the rerun crate's re_log_encoding and re_chunk), checking the entity paths, the number of frames on
//! the simulated-time timeline and the particle count of each frame; and a run that blows up leaves a
//! recording that decodes up to its last frame.
#![cfg(feature = "rerun")]
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use rerun::external::re_log_encoding::Decoder;
use rerun::external::re_log_types::StoreKind;
use rerun::log::{Chunk, LogMsg};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

/// (entity path -> chunks), and for world/media: sim_time [ns] -> particle count of that frame.
fn read(path: &Path) -> (BTreeSet<String>, BTreeMap<i64, usize>) {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut paths = BTreeSet::new();
    let mut media = BTreeMap::new();
    for msg in Decoder::<LogMsg>::decode_lazy(file) {
        let msg = msg.unwrap_or_else(|e| panic!("{} does not decode: {e}", path.display()));
        let LogMsg::ArrowMsg(store, arrow) = msg else { continue };
        if store.kind() != StoreKind::Recording {
            continue; // the blueprint
        }
        let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
        let entity = chunk.entity_path().to_string();
        paths.insert(entity.clone());
        if entity == "/world/media" {
            let desc = chunk.components().component_descriptors().find(|d| d.component.as_str().ends_with("positions")).expect("positions");
            let list = chunk.components().get_array(desc.component).unwrap();
            let times = chunk.timelines().get(&"sim_time".into()).expect("sim_time timeline").times_raw().to_vec();
            for (row, t) in times.iter().enumerate() {
                media.insert(*t, list.value_length(row) as usize);
            }
        }
    }
    (paths, media)
}

/// Runs `vibrobowl run SCENE --headless --quiet ARGS --out DIR/out --rerun save=DIR/NAME`.
fn record(dir: &Path, scene: &str, name: &str, args: &[&str]) -> (std::process::Output, std::path::PathBuf) {
    let rrd = dir.join(name);
    let o = Command::new(env!("CARGO_BIN_EXE_vibrobowl"))
        .args(["run", scene, "--headless", "--quiet"])
        .args(args)
        .arg("--out")
        .arg(dir.join("out"))
        .arg("--rerun")
        .arg(format!("save={}", rrd.display()))
        .output()
        .unwrap();
    (o, rrd)
}

#[test]
fn a_recording_reads_back_with_every_frame_and_particle() {
    let dir = tempfile::tempdir().unwrap();
    let (o, rrd) = record(
        dir.path(),
        "presets/bowl-small.toml",
        "bowl.rrd",
        &["--duration", "0.1", "--rerun-every", "0.01", "--set", "fill.count=60", "--set", "fill.settle_time=0.05"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (paths, media) = read(&rrd);
    for p in [
        "/world/media",
        "/world/contacts",
        "/world/walls/0",
        "/world/walls/0/mesh",
        "/world/springs",
        "/plots/displacement/x",
        "/plots/tilt/x",
        "/plots/flow/circulation",
        "/plots/kinetic_energy",
        "/plots/contacts",
        "/plots/dt",
    ] {
        assert!(paths.contains(p), "no entity {p} in {paths:?}");
    }
    eprintln!("{} frames, entities {paths:?}", media.len());
    // every frame holds all 60 media
    assert!(media.values().all(|&n| n == 60), "{media:?}");
    // frames of the run stage: one every round(0.01/dt) steps over round(0.1/dt) steps after the fill
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/summary.json")).unwrap()).unwrap();
    let dt = summary["dt"].as_f64().unwrap();
    let t_spin = summary["settle"]["time"].as_f64().unwrap();
    let every = (0.01 / dt).round() as u64;
    let expect = (0.1 / dt).round() as u64 / every;
    let run_steps = (0.1 / dt).round() as u64;
    let run_frames: Vec<i64> = media.keys().copied().filter(|&t| t as f64 * 1e-9 > t_spin + 0.5 * dt).collect();
    // and the last state, where the run does not end on a frame
    let last = u64::from(!run_steps.is_multiple_of(every));
    assert_eq!(run_frames.len() as u64, expect + last, "run-stage frames at {run_frames:?}");
    // spaced by the interval (to within a step), but for that last one
    for w in run_frames[..run_frames.len() - last as usize].windows(2) {
        let gap = (w[1] - w[0]) as f64 * 1e-9;
        assert!((gap - every as f64 * dt).abs() < 1e-9 + 1e-6 * gap, "gap {gap}");
    }
    // and the fill was recorded too (the first frame at t = 0)
    assert_eq!(media.keys().next().copied(), Some(0));
}

#[test]
fn a_run_that_blows_up_leaves_a_readable_recording() {
    let dir = tempfile::tempdir().unwrap();
    let (o, rrd) = record(
        dir.path(),
        "presets/box-settle.toml",
        "blow.rrd",
        &["--rerun-every", "0.002", "--set", "time_step.dt=1e-3", "--set", "time_step.allow_unstable=true"],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("blew up"));
    let (paths, media) = read(&rrd);
    assert!(paths.contains("/world/media"));
    assert!(!media.is_empty(), "no frame before the blow-up");
    assert!(media.values().all(|&n| n == 500));
}

#[test]
fn decimation_by_steps_logs_every_kth_step() {
    let dir = tempfile::tempdir().unwrap();
    let (o, rrd) = record(
        dir.path(),
        "presets/bowl-small.toml",
        "k.rrd",
        &["--duration", "0.02", "--rerun-every-steps", "50", "--set", "fill.count=30", "--set", "fill.settle_time=0.0"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, media) = read(&rrd);
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/summary.json")).unwrap()).unwrap();
    let steps = summary["steps"].as_u64().unwrap();
    // the start frame, then one every 50 steps, and the last state where the run does not end on one
    let last = u64::from(!steps.is_multiple_of(50));
    assert_eq!(media.len() as u64, 1 + steps / 50 + last, "{media:?}");
    let dt = summary["dt"].as_f64().unwrap();
    let times: Vec<i64> = media.keys().copied().collect();
    for w in times[..times.len() - last as usize].windows(2) {
        assert!(((w[1] - w[0]) as f64 * 1e-9 - 50.0 * dt).abs() < 1e-9, "{times:?}");
    }
}

/// Instance i of `world/media` is sphere i in every frame: each instance keeps its radius through the
/// settle of a polydisperse bed (radii 4-5 mm, drawn at random; the engine re-sorts its spheres by cell
/// at every neighbour rebuild, which reshuffled the instances), and moves between frames no farther than
/// the fastest sphere can (max_speed from the timeseries times the frame interval, doubled). The recording
/// names the program and its scene.
#[test]
fn a_recordings_instances_are_the_same_spheres_in_every_frame() {
    use rerun::external::arrow::array::AsArray;
    use rerun::external::arrow::datatypes::Float32Type;
    let dir = tempfile::tempdir().unwrap();
    let (o, rrd) = record(dir.path(), "presets/box-settle.toml", "ids.rrd", &["--duration", "0.02", "--rerun-every", "0.01", "--set", "fill.count=120"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let file = std::io::BufReader::new(std::fs::File::open(&rrd).unwrap());
    // sim_time [ns] -> (radii, positions) of that frame
    type Frames = BTreeMap<i64, (Vec<f32>, Vec<[f32; 3]>)>;
    let (mut frames, mut paths): (Frames, BTreeSet<String>) = Default::default();
    for msg in Decoder::<LogMsg>::decode_lazy(file) {
        let LogMsg::ArrowMsg(store, arrow) = msg.unwrap() else { continue };
        if store.kind() != StoreKind::Recording {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
        paths.insert(chunk.entity_path().to_string());
        if chunk.entity_path().to_string() != "/world/media" {
            continue;
        }
        let list = |name: &str| {
            let d = chunk.components().component_descriptors().find(|d| d.component.as_str().ends_with(name)).unwrap();
            chunk.components().get_array(d.component).unwrap().clone()
        };
        let (radii, positions, ids) = (list("radii"), list("positions"), list("particle_id"));
        let times = chunk.timelines().get(&"sim_time".into()).unwrap().times_raw().to_vec();
        for (row, t) in times.iter().enumerate() {
            let r = radii.value(row).as_primitive::<Float32Type>().values().to_vec();
            let p = positions.value(row);
            let xyz = p.as_fixed_size_list().values().as_primitive::<Float32Type>().values().to_vec();
            frames.insert(*t, (r, xyz.chunks(3).map(|c| [c[0], c[1], c[2]]).collect()));
            // the selection panel's particle_id beside each instance: instance i is particle i
            let id = ids.value(row).as_primitive::<rerun::external::arrow::datatypes::UInt32Type>().values().to_vec();
            assert_eq!(id, (0..id.len() as u32).collect::<Vec<_>>(), "instances are not in id order at {t} ns");
        }
    }
    assert!(paths.iter().any(|p| p.contains("properties") && p.ends_with("program")), "no program property in {paths:?}");
    assert!(paths.contains("/scene"), "no scene document in {paths:?}");
    let ts = std::fs::read_to_string(dir.path().join("out/timeseries.csv")).unwrap();
    let vmax = ts.lines().skip(1).map(|l| l.rsplit(',').next().unwrap().parse::<f64>().unwrap()).fold(0.0, f64::max);
    let frames: Vec<_> = frames.into_iter().collect();
    assert!(frames.len() > 10, "{} frames", frames.len());
    let radii = &frames[0].1.0;
    assert!(radii.iter().any(|&r| (r - radii[0]).abs() > 1e-4), "the bed is not polydisperse");
    for w in frames.windows(2) {
        let ((t0, (r0, p0)), (t1, (r1, p1))) = (&w[0], &w[1]);
        assert_eq!(r0, r1, "instances changed spheres between {t0} and {t1} ns");
        let reach = 2.0 * vmax * (t1 - t0) as f64 * 1e-9 + 1e-6;
        for (a, b) in p0.iter().zip(p1) {
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt() as f64;
            assert!(d <= reach, "an instance moved {d} m between frames {t0} and {t1} ns (reach {reach} m)");
        }
    }
}

/// The container's plots are sampled from the step (every timeseries row: 20 or more a shaft period by
/// default), not at the 30 Hz frame rate, which at 23.4 Hz of shaft drew an aliased wave; the world is
/// z up and the springs are drawn as coils.
#[test]
fn the_container_plots_have_twenty_samples_a_shaft_period() {
    let dir = tempfile::tempdir().unwrap();
    let (o, rrd) =
        record(dir.path(), "presets/bowl-small.toml", "plots.rrd", &["--duration", "0.2", "--set", "fill.count=60", "--set", "fill.settle_time=0.05"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let file = std::io::BufReader::new(std::fs::File::open(&rrd).unwrap());
    let (mut times, mut z_up, mut coils) = (BTreeSet::new(), false, Vec::new());
    for msg in Decoder::<LogMsg>::decode_lazy(file) {
        let LogMsg::ArrowMsg(store, arrow) = msg.unwrap() else { continue };
        if store.kind() != StoreKind::Recording {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
        match chunk.entity_path().to_string().as_str() {
            "/plots/displacement/x" => times.extend(chunk.timelines().get(&"sim_time".into()).unwrap().times_raw().iter().copied()),
            "/world" => z_up |= chunk.components().component_descriptors().any(|d| format!("{d:?}").contains("ViewCoordinates")),
            "/world/springs" => {
                let d = chunk.components().component_descriptors().find(|d| d.component.as_str().ends_with("strips")).unwrap();
                let strips = chunk.components().get_array(d.component).unwrap();
                use rerun::external::arrow::array::{Array, AsArray};
                coils.extend((0..strips.len()).flat_map(|row| {
                    let frame = strips.value(row);
                    let frame = frame.as_list::<i32>().clone();
                    (0..frame.len()).map(move |k| frame.value_length(k) as usize).collect::<Vec<_>>()
                }));
            }
            _ => {}
        }
    }
    // the viewer's up is z (its default eye then looks at the bowl from above the rim), and the springs
    // are coils (7 turns of 12 points and the two leads), not single strokes
    assert!(z_up, "no ViewCoordinates on /world");
    assert!(!coils.is_empty() && coils.iter().all(|&n| n == 7 * 12 + 3), "spring strips of {coils:?} points");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/summary.json")).unwrap()).unwrap();
    let t_spin = summary["settle"]["time"].as_f64().unwrap();
    let period = std::f64::consts::TAU / 146.9;
    let spin: Vec<f64> = times.iter().map(|&t| t as f64 * 1e-9).filter(|&t| t > t_spin).collect();
    let per_period = spin.len() as f64 / (0.2 / period);
    assert!(per_period >= 19.5, "{per_period:.1} samples a shaft period ({} in the spin)", spin.len());
}

/// The app's record toggle: a Rerun sink attached to the live run (as the app attaches it) records frames
/// of every sphere on the live run's clock, and closing it leaves a recording that reads back.
#[test]
fn a_recording_attached_to_the_live_run_reads_back() {
    use std::time::Duration;
    use vibrobowl::rerun_sink::{RerunOptions, RerunSink, RerunTarget};
    use vibrobowl::runner::live::{AttachedSink, Command, LiveHandle, LiveOptions, SceneSource};
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("live.rrd");
    let source = SceneSource { base_dir: "presets".into(), ..SceneSource::from_file(Path::new("presets/bowl-small.toml")).unwrap() };
    let sim = LiveHandle::spawn(source, LiveOptions { autoplay: false, count: Some(40), ..Default::default() });
    sim.wait_for(Duration::from_secs(60), |s| s.positions.len() == 40).expect("the live run did not start");
    let sink = RerunSink::new(RerunTarget::Save(rrd.clone()), "live", RerunOptions { interval: 0.01, ..Default::default() }).unwrap();
    assert!(sim.send(Command::Attach(AttachedSink(Box::new(sink)))));
    // 0.05 s of the fill at its dt: about five frames 0.01 s apart, taken at the fill's looks
    let dt = sim.latest().dt;
    let steps = (0.05 / dt).round() as u64;
    assert!(sim.send(Command::Step(steps)));
    sim.wait_for(Duration::from_secs(120), |s| s.step >= steps && !s.running).expect("the live run did not step");
    assert!(sim.send(Command::DetachAll));
    let closed =
        sim.wait_for(Duration::from_secs(60), |s| s.notice.as_deref().is_some_and(|n| n.contains("closed rerun"))).expect("the recording was not closed");
    assert!(closed.error.is_none(), "{:?}", closed.error);
    let (paths, media) = read(&rrd);
    assert!(paths.contains("/world/media"), "{paths:?}");
    assert!(media.len() >= 4 && media.values().all(|&n| n == 40), "{media:?}");
}
