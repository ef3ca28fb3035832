//! The Rerun sink: a short run of a small scene recorded to .rrd and read back with Rerun's own decoder
//! (the rerun crate's re_log_encoding and re_chunk), checking the entity paths, the number of frames on
//! the simulated-time timeline and the particle count of each frame; and a run that blows up leaves a
//! recording that decodes up to its last frame.
#![cfg(feature = "rerun")]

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
    let run_frames: Vec<i64> = media.keys().copied().filter(|&t| t as f64 * 1e-9 > t_spin + 0.5 * dt).collect();
    assert_eq!(run_frames.len() as u64, expect, "run-stage frames at {run_frames:?}");
    // spaced by the interval (to within a step)
    for w in run_frames.windows(2) {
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
    // the start frame, then one every 50 steps
    assert_eq!(media.len() as u64, 1 + steps / 50, "{media:?}");
    let dt = summary["dt"].as_f64().unwrap();
    let times: Vec<i64> = media.keys().copied().collect();
    for w in times.windows(2) {
        assert!(((w[1] - w[0]) as f64 * 1e-9 - 50.0 * dt).abs() < 1e-9, "{times:?}");
    }
}
