//! Checkpoints resume exactly; a killed run leaves readable outputs; ParaView files parse back.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use quick_xml::events::Event;
use std::path::{Path, PathBuf};
use std::process::Command;

fn vibrobowl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vibrobowl"))
}

fn preset(name: &str) -> String {
    format!("{}/presets/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn run(args: &[&str], out: &Path) {
    let st = vibrobowl().args(["run", "--headless", "--quiet"]).args(args).arg("--out").arg(out).status().unwrap();
    assert!(st.success(), "{args:?}");
}

/// 2T straight against T, checkpoint, resume for T: particles.csv and timeseries.csv the same bit for bit,
/// on the machine preset (container, drive, friction and wall histories all in the state), on 1 and on
/// 2 threads.
#[test]
fn a_resumed_run_repeats_the_straight_run_bit_for_bit() {
    for threads in ["1", "2"] {
        let dir = tempfile::tempdir().unwrap();
        let (straight, split) = (dir.path().join("straight"), dir.path().join("split"));
        let small = preset("bowl-small.toml");
        let common = ["--set", "output.particles_every=0.02", "--set", "fill.count=150", "--threads", threads];
        run(&[&[small.as_str(), "--duration", "0.2"], &common[..]].concat(), &straight);
        run(&[&[small.as_str(), "--duration", "0.1", "--checkpoint-every", "0.05"], &common[..]].concat(), &split);
        let ck = split.join("checkpoint.vbck");
        run(&[&[small.as_str(), "--duration", "0.2", "--resume", ck.to_str().unwrap()], &common[..]].concat(), &split);
        for f in ["particles.csv", "timeseries.csv"] {
            let (a, b) = (std::fs::read(straight.join(f)).unwrap(), std::fs::read(split.join(f)).unwrap());
            assert!(a == b, "{f} differs ({threads} threads): {} vs {} bytes", a.len(), b.len());
        }
    }
}

#[test]
fn a_checkpoint_of_another_format_version_or_scene_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let small = preset("bowl-small.toml");
    run(&[small.as_str(), "--duration", "0.02", "--checkpoint-every", "0.01", "--set", "fill.count=40"], dir.path());
    let ck = dir.path().join("checkpoint.vbck");
    // another scene (other --set values)
    let o = vibrobowl()
        .args(["run", "--headless", "--quiet", &small, "--set", "fill.count=41", "--resume"])
        .arg(&ck)
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("another scene"), "{}", String::from_utf8_lossy(&o.stderr));
    // another format version
    let mut bytes = std::fs::read(&ck).unwrap();
    bytes[15..19].copy_from_slice(&99u32.to_le_bytes());
    let bad = dir.path().join("v99.vbck");
    std::fs::write(&bad, bytes).unwrap();
    let o = vibrobowl()
        .args(["run", "--headless", "--quiet", &small, "--set", "fill.count=40", "--resume"])
        .arg(&bad)
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("format version 99") && e.contains("fix:"), "{e}");
}

/// The fingerprint covers the whole resolved scene: gravity, the guard and a drive value (none of which the
/// `check` report, the former fingerprint, showed) each refuse the resume, naming the key that differs and
/// both values.
#[test]
fn a_resume_with_any_other_scene_value_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let small = preset("bowl-small.toml");
    run(&[small.as_str(), "--duration", "0.02", "--checkpoint-every", "0.01", "--set", "fill.count=40"], dir.path());
    let ck = dir.path().join("checkpoint.vbck");
    for (set, key) in [
        ("gravity=[0.0, 0.0, -9.0]", "`gravity[2]` was -9.81"),
        ("guard.max_speed=50.0", "`guard.max_speed` was 100.0"),
        ("drive.ramp_time=0.2", "ramp_time` was 0.3"),
    ] {
        let o = vibrobowl()
            .args(["run", "--headless", "--quiet", &small, "--set", "fill.count=40", "--set", set, "--resume"])
            .arg(&ck)
            .arg("--out")
            .arg(dir.path())
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && e.contains(key) && e.contains("fix:"), "--set {set}: {e}");
    }
}

/// A resumed run's summary reports the whole run: the settle (which happened before the checkpoint) as
/// the straight run's, and the neighbour-list builds of both parts (within the few rebuilds a resume
/// adds: the engine builds its list afresh from the loaded state, and the skin's trigger restarts there).
/// It also names the program and carries the resolved scene.
#[test]
fn a_resumed_summary_keeps_the_settle_and_counts_every_build() {
    let dir = tempfile::tempdir().unwrap();
    let (straight, split) = (dir.path().join("straight"), dir.path().join("split"));
    let small = preset("bowl-small.toml");
    let common = ["--set", "fill.count=80"];
    run(&[&[small.as_str(), "--duration", "0.1"], &common[..]].concat(), &straight);
    run(&[&[small.as_str(), "--duration", "0.05", "--checkpoint-every", "0.04"], &common[..]].concat(), &split);
    let ck = split.join("checkpoint.vbck");
    run(&[&[small.as_str(), "--duration", "0.1", "--resume", ck.to_str().unwrap()], &common[..]].concat(), &split);
    let read = |d: &Path| -> serde_json::Value { serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap() };
    let (a, b) = (read(&straight), read(&split));
    assert!(a["settle"].is_object() && a["settle"] == b["settle"], "settle: {} vs {}", a["settle"], b["settle"]);
    let (na, nb) = (a["neighbour_builds"].as_u64().unwrap(), b["neighbour_builds"].as_u64().unwrap());
    assert!(na > 20 && nb.abs_diff(na) <= 3, "neighbour builds: straight {na}, resumed {nb}");
    assert_eq!(b["program"]["version"], env!("CARGO_PKG_VERSION"));
    assert!(b["program"]["commit"].as_str().is_some_and(|c| !c.is_empty()));
    assert_eq!(b["scene_resolved"]["gravity"], serde_json::json!([0.0, 0.0, -9.81]));
    assert_eq!(b["scene_resolved"]["fill"]["count"], 80);
    assert_eq!(b["origin"]["set"], serde_json::json!(["fill.count=80"]));
}

/// Single-bit flips anywhere in a checkpoint's body or checksum (40 spread over the file) are refused by
/// name (the checksum), never resumed with other values; a file cut short is refused the same way.
#[test]
fn a_damaged_checkpoint_is_refused_by_its_checksum() {
    let dir = tempfile::tempdir().unwrap();
    let small = preset("bowl-small.toml");
    run(&[small.as_str(), "--duration", "0.02", "--checkpoint-every", "0.01", "--set", "fill.count=40"], dir.path());
    let good = std::fs::read(dir.path().join("checkpoint.vbck")).unwrap();
    // the body starts after the magic, the format version and the crate version string
    let header = 15 + 4 + 2 + u16::from_le_bytes([good[19], good[20]]) as usize;
    let bad = dir.path().join("bad.vbck");
    let resume = |bytes: &[u8]| {
        std::fs::write(&bad, bytes).unwrap();
        let o = vibrobowl()
            .args(["run", "--headless", "--quiet", &small, "--set", "fill.count=40", "--resume"])
            .arg(&bad)
            .arg("--out")
            .arg(dir.path())
            .output()
            .unwrap();
        (o.status.success(), String::from_utf8_lossy(&o.stderr).to_string())
    };
    for k in 0..40 {
        let bit = header * 8 + k * (good.len() - header) * 8 / 40 + k % 8;
        let mut bytes = good.clone();
        bytes[bit / 8] ^= 1 << (bit % 8);
        let (ok, e) = resume(&bytes);
        assert!(!ok && e.contains("checksum"), "bit {bit} of {}: {e}", good.len() * 8);
    }
    let (ok, e) = resume(&good[..good.len() - 100]);
    assert!(!ok && e.contains("checksum"), "cut file: {e}");
}

/// Resuming into an `--out` whose CSV is shorter than the checkpoint's offset is refused, naming the file,
/// and leaves it as it was (it is not padded with zero bytes).
#[test]
fn a_resume_into_cut_outputs_is_refused_and_pads_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let small = preset("bowl-small.toml");
    run(&[small.as_str(), "--duration", "0.02", "--checkpoint-every", "0.01", "--set", "fill.count=40"], dir.path());
    let ts = dir.path().join("timeseries.csv");
    let cut = std::fs::read(&ts).unwrap()[..40].to_vec();
    std::fs::write(&ts, &cut).unwrap();
    let ck = dir.path().join("checkpoint.vbck");
    let o = vibrobowl()
        .args(["run", "--headless", "--quiet", &small, "--set", "fill.count=40", "--duration", "0.03", "--resume"])
        .arg(&ck)
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("timeseries.csv") && e.contains("fewer than"), "{e}");
    assert_eq!(std::fs::read(&ts).unwrap(), cut, "the cut file was changed");
}

/// Parses a .vtp file fully (well-formed XML) and returns NumberOfPoints and the names and value counts of
/// its DataArrays.
fn parse_vtp(path: &Path) -> (usize, Vec<(String, usize)>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut reader = quick_xml::Reader::from_str(&text);
    let mut points = 0;
    let mut arrays = Vec::new();
    let mut current: Option<String> = None;
    loop {
        match reader.read_event().unwrap() {
            Event::Start(e) => {
                let name = e.name().as_ref().to_string();
                let attr = |key: &str| e.attributes().flatten().find(|a| a.key.as_ref() == key).map(|a| a.value.to_string());
                if name == "Piece" {
                    points = attr("NumberOfPoints").unwrap().parse().unwrap();
                }
                if name == "DataArray" {
                    current = attr("Name");
                }
            }
            Event::Text(t) => {
                if let Some(n) = current.take() {
                    let body = t.to_string();
                    for v in body.split_whitespace() {
                        assert!(v.parse::<f64>().is_ok(), "{n}: {v} is not a number");
                    }
                    arrays.push((n, body.split_whitespace().count()));
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    (points, arrays)
}

/// A run killed with SIGKILL part way leaves complete CSV rows, a checkpoint that resumes, and VTP files
/// that parse with the right point count and arrays.
#[test]
fn a_killed_run_leaves_readable_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let out: PathBuf = dir.path().join("killed");
    let mut child = vibrobowl()
        .args(["run", "--headless", "--quiet", &preset("box-settle.toml"), "--duration", "50"])
        .args(["--set", "output.particles_every=0.002", "--checkpoint-every", "0.01", "--vtk-every", "0.005"])
        .arg("--out")
        .arg(&out)
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while !(out.join("checkpoint.vbck").exists() && out.join("vtk/particles_000003.vtp").exists()) {
        assert!(started.elapsed().as_secs() < 120, "no checkpoint after 2 minutes");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    // Complete rows, but for the last line: a kill can stop a write part way (Linux checks for a fatal
    // signal between the pages a write copies), which no writer can prevent; a run stopped any other way
    // (Ctrl-C, an error, a blow-up) ends with whole rows, and `--resume` cuts the file back to its
    // checkpoint. Each frame is one write, so only the last frame can be cut.
    let complete_part = |f: &str| {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        let end = text.rfind('\n').map_or(0, |e| e + 1);
        text[..end].to_string()
    };
    for f in ["timeseries.csv", "particles.csv"] {
        let text = complete_part(f);
        let width = text.lines().next().unwrap().split(',').count();
        assert!(text.lines().all(|l| l.split(',').count() == width), "{f} has an incomplete row");
    }
    // the particle frames before the last are whole frames of 500 (rows of one frame share their t)
    let text = complete_part("particles.csv");
    let mut frames: Vec<(String, usize)> = Vec::new();
    for line in text.lines().skip(1) {
        let t = line.split(',').next().unwrap();
        match frames.last_mut() {
            Some((last, n)) if last == t => *n += 1,
            _ => frames.push((t.to_string(), 1)),
        }
    }
    assert!(frames.len() >= 2, "{} particle frames", frames.len());
    let (last, whole) = frames.split_last().unwrap();
    assert!(whole.iter().all(|(_, n)| *n == 500), "frames of {:?} rows", whole.iter().map(|f| f.1).collect::<Vec<_>>());
    assert!(last.1 <= 500, "last frame of {} rows", last.1);
    // VTP files parse, with every array the right length
    let mut n_frames = 0;
    for entry in std::fs::read_dir(out.join("vtk")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "vtp") && path.file_name().unwrap().to_str().unwrap().starts_with("particles") {
            let (points, arrays) = parse_vtp(&path);
            assert_eq!(points, 500);
            let names: Vec<&str> = arrays.iter().map(|(n, _)| n.as_str()).collect();
            for want in ["Points", "radius", "velocity", "angular_velocity", "force", "material", "id"] {
                assert!(names.contains(&want), "{} lacks {want}", path.display());
            }
            for (name, count) in &arrays {
                let comps = match name.as_str() {
                    "Points" | "velocity" | "angular_velocity" | "force" => 3,
                    _ => 1,
                };
                assert_eq!(*count, comps * points, "{name} in {}", path.display());
            }
            n_frames += 1;
        }
    }
    assert!(n_frames >= 4);
    let (wall_points, wall_arrays) = parse_vtp(&out.join("vtk/walls_000000.vtp"));
    assert!(wall_points >= 8 && wall_arrays.iter().any(|(n, _)| n == "connectivity"));
    // the last checkpoint resumes and runs on (0.5 s of run stage: past any point the killed run reached)
    let st = vibrobowl()
        .args(["run", "--headless", "--quiet", &preset("box-settle.toml"), "--duration", "0.5"])
        .args(["--set", "output.particles_every=0.002", "--resume"])
        .arg(out.join("checkpoint.vbck"))
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
    assert!(summary["sim_time"].as_f64().unwrap() > 0.79, "resumed run ended at {}", summary["sim_time"]);
}
