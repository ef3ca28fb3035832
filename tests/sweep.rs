//! Sweeps end to end: a small local grid, a killed sweep that resumes without redoing finished points, a
//! failing point that is reported while the others complete, and a job array on a real Slurm (the
//! one-node cluster `.ci/run` starts with scripts/slurm-local.sh).
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn vibrobowl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vibrobowl"))
}

/// A sweep file over the small bowl with 40 media, a short fill and 0.15 s of spin at full speed.
fn sweep_file(dir: &Path, vary: &str, extra: &str) -> PathBuf {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/bowl-small.toml");
    let text = format!(
        "base = \"{}\"\nduration = 0.15\nset = [\"fill.count=40\", \"fill.settle_time=0.05\", \"drive.ramp_time=0.0\"{extra}]\nworkers = 2\n{vary}",
        base.display()
    );
    let path = dir.join("sweep.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn results(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    text.lines().skip(1).map(|l| l.split(',').map(str::to_string).collect()).collect()
}

#[test]
fn a_small_grid_runs_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let file = sweep_file(
        tmp.path(),
        "[[vary]]\nkey = \"drive.phase_deg\"\nvalues = [0, 90]\n[[vary]]\nkey = \"drive.omega\"\nrange = { from = 120.0, to = 160.0, steps = 2 }\n",
        "",
    );
    let out = tmp.path().join("out");
    let o = vibrobowl().arg("sweep").arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = results(&out);
    assert_eq!(rows.len(), 4);
    // the full grid, in order: phase outer, omega inner
    let inputs: Vec<(String, String)> = rows.iter().map(|r| (r[2].clone(), r[3].clone())).collect();
    assert_eq!(inputs, [("0", "120"), ("0", "160"), ("90", "120"), ("90", "160")].map(|(a, b)| (a.to_string(), b.to_string())));
    for r in &rows {
        assert_eq!(r[4], "completed", "{r:?}");
        // one whole period in the second half of 0.15 s at >= 120 rad/s: a finite, nonzero circulation
        let circulation: f64 = r[5].parse().unwrap();
        assert!(circulation.is_finite() && circulation != 0.0, "{r:?}");
    }
    // each point's inputs reached its scene
    let scene = std::fs::read_to_string(out.join("points/p0003/summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&scene).unwrap();
    assert!((v["machine"]["omega"].as_f64().unwrap() - 160.0).abs() < 1e-9);
    assert!(out.join("results.md").exists());
    if cfg!(feature = "plots") {
        assert!(std::fs::read(out.join("results.png")).unwrap().starts_with(b"\x89PNG"));
    }
}

#[test]
fn a_killed_sweep_resumes_without_redoing_finished_points() {
    let tmp = tempfile::tempdir().unwrap();
    let file = sweep_file(tmp.path(), "workers = 1\n[[vary]]\nkey = \"drive.phase_deg\"\nvalues = [0, 45, 90, 135]\n", "").to_path_buf();
    // one worker, so the points finish one after another
    // 0.6 s of spin a point (~0.5 s of work each), so there is time to kill after the first
    let text = std::fs::read_to_string(&file).unwrap().replace("workers = 2\n", "").replace("duration = 0.15", "duration = 0.6");
    std::fs::write(&file, text).unwrap();
    let out = tmp.path().join("out");
    let mut child = vibrobowl().arg("sweep").arg(&file).arg("--out").arg(&out).stderr(std::process::Stdio::null()).process_group(0).spawn().unwrap();
    let first = out.join("points/p0000/summary.json");
    let start = Instant::now();
    while !first.exists() {
        assert!(start.elapsed() < Duration::from_secs(120), "the first point never finished");
        std::thread::sleep(Duration::from_millis(10));
    }
    // kill the sweep and its worker at once
    Command::new("kill").args(["-KILL", "--", &format!("-{}", child.id())]).status().unwrap();
    let _ = child.wait();
    let before = std::fs::metadata(&first).unwrap().modified().unwrap();
    let finished_before = (0..4).filter(|k| out.join(format!("points/p000{k}/summary.json")).exists()).count();
    assert!(finished_before < 4, "the sweep finished before it could be killed");
    let o = vibrobowl().arg("sweep").arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(log.contains(&format!("skipped {finished_before} finished before")), "{log}");
    assert_eq!(std::fs::metadata(&first).unwrap().modified().unwrap(), before, "a finished point was run again");
    assert!(results(&out).iter().all(|r| r[3] == "completed"), "{:?}", results(&out));
}

#[test]
fn a_failing_point_is_reported_and_the_others_complete() {
    let tmp = tempfile::tempdir().unwrap();
    // dt 30x the limit (allowed on purpose) blows up; "auto" runs
    let file = sweep_file(tmp.path(), "[[vary]]\nkey = \"time_step.dt\"\nvalues = [\"auto\", 4e-4]\n", ", \"time_step.allow_unstable=true\"");
    let out = tmp.path().join("out");
    let o = vibrobowl().arg("sweep").arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "a failing point must not fail the sweep: {}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let rows = results(&out);
    assert_eq!(rows[0][3], "completed", "{text}");
    assert_eq!(rows[1][3], "blew_up", "{text}");
    assert!(text.contains("blew up"), "the cause is in the table: {text}");
}

#[test]
fn a_job_array_runs_on_slurm_and_is_collected() {
    let up = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).contains("idle") || String::from_utf8_lossy(&o.stdout).contains("mix"))
        .unwrap_or(false);
    if !up {
        assert!(std::env::var_os("VIBROBOWL_REQUIRE_SLURM").is_none(), "VIBROBOWL_REQUIRE_SLURM is set but no Slurm node is up (scripts/slurm-local.sh)");
        eprintln!("skipped: no Slurm cluster (start one with scripts/slurm-local.sh)");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let file = sweep_file(tmp.path(), "[[vary]]\nkey = \"drive.phase_deg\"\nvalues = [0, 90]\n[slurm]\ntime = \"00:10:00\"\n", "");
    let out = tmp.path().join("out");
    let o = vibrobowl().arg("sweep").arg(&file).arg("--out").arg(&out).arg("--slurm").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(said.contains("submitted job array"), "{said}");
    let script = std::fs::read_to_string(out.join("sweep.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0,1") && script.contains("#SBATCH --time=00:10:00"), "{script}");
    let start = Instant::now();
    while !(out.join("points/p0000/summary.json").exists() && out.join("points/p0001/summary.json").exists()) {
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "the job array did not finish: {:?}",
            Command::new("squeue").output().map(|o| String::from_utf8_lossy(&o.stdout).to_string())
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let o = vibrobowl().args(["sweep", "collect"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = results(&out);
    assert_eq!(rows.len(), 2);
    assert!(rows.iter().all(|r| r[3] == "completed"), "{rows:?}");
    // the tasks ran under Slurm: their logs are in DIR/slurm
    assert_eq!(std::fs::read_dir(out.join("slurm")).unwrap().count(), 2);
}

/// A key varied with `also` sets its companions to the same value (every material's modulus), and with
/// `resettle` each point re-settles the shared fill under its own values: its summary reports that settle
/// and its scene has the modulus on both materials. A resettle without a shared fill is refused by name.
#[test]
fn a_linked_modulus_reaches_every_material_and_each_point_resettles_the_shared_fill() {
    let tmp = tempfile::tempdir().unwrap();
    let vary =
        "shared_fill = true\nresettle = true\n[[vary]]\nkey = \"materials[0].young_modulus\"\nalso = [\"materials[1].young_modulus\"]\nvalues = [1e8, 1e10]\n";
    let file = sweep_file(tmp.path(), vary, "");
    let out = tmp.path().join("out");
    let o = vibrobowl().arg("sweep").arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |id: &str, f: &str| std::fs::read_to_string(out.join("points").join(id).join(f)).unwrap();
    // E* of a pair, from the scene report each point wrote
    let e_star = |id: &str, pair: &str| -> f64 {
        let scene = read(id, "scene.txt");
        let line = scene.lines().find(|l| l.trim_start().starts_with(pair)).unwrap_or_else(|| panic!("{pair} in\n{scene}"));
        line.split("E* = ").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap()
    };
    for pair in ["media / media:", "media / bowl:"] {
        let ratio = e_star("p0001", pair) / e_star("p0000", pair);
        assert!((ratio - 100.0).abs() < 1e-6, "{pair} E* ratio {ratio}: the modulus did not reach both materials");
    }
    for id in ["p0000", "p0001"] {
        let s: serde_json::Value = serde_json::from_str(&read(id, "summary.json")).unwrap();
        assert_eq!(s["status"], "completed", "{id}");
        assert!(s["settle"]["steps"].as_u64().unwrap() > 0, "{id} did not re-settle: {}", s["settle"]);
        assert!(out.join("points").join(id).join("settled.json").exists(), "{id}: the re-settled state is written");
    }
    // the stiffer point's dt is a tenth of the softer one's (dt ~ E^-1/2 at a tenth of the Rayleigh time)
    let dt = |id: &str| -> f64 { serde_json::from_str::<serde_json::Value>(&read(id, "summary.json")).unwrap()["dt"].as_f64().unwrap() };
    let ratio = dt("p0000") / dt("p0001");
    assert!((ratio - 10.0).abs() < 0.5, "dt ratio {ratio}");
    // the wall spectra of each set of inputs, fractions summing to one per quantity (no impacts lost)
    let spectra = std::fs::read_to_string(out.join("spectra.csv")).unwrap();
    for q in [",impact_speed_m_s,", ",normal_force_n,"] {
        // each set is labelled by its key's last segment and the value in short form
        for e in ["1e8", "1e10"] {
            let sum: f64 = spectra
                .lines()
                .filter(|l| l.contains(q) && l.contains(&format!("young_modulus={e}\"")))
                .map(|l| l.rsplit(',').next().unwrap().parse::<f64>().unwrap())
                .sum();
            assert!((sum - 1.0).abs() < 1e-9, "{q} at E = {e}: fractions sum to {sum}");
        }
    }
    if cfg!(feature = "plots") {
        assert!(std::fs::read(out.join("spectra.png")).unwrap().starts_with(b"\x89PNG"));
    }
    let lone = sweep_file(tmp.path(), "resettle = true\n[[vary]]\nkey = \"drive.phase_deg\"\nvalues = [0]\n", "");
    let o = vibrobowl().arg("sweep").arg(&lone).arg("--out").arg(tmp.path().join("lone")).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("resettle") && e.contains("shared_fill"), "{e}");
}

#[test]
fn the_phase_sweep_preset_plans_the_phase_study() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/sweeps/phase.toml");
    let (sweep, dir) = vibrobowl::sweep::SweepFile::load(&path).unwrap();
    let plan = sweep.plan(&path, &dir).unwrap();
    // six phases, two seeds each
    let phases: std::collections::BTreeSet<u32> = plan.points.iter().map(|p| p.inputs[0].1.parse().unwrap()).collect();
    assert_eq!(phases.into_iter().collect::<Vec<_>>(), [0, 45, 67, 90, 135, 180]);
    assert_eq!(plan.points.len(), 12);
    assert!(plan.shared_fill && plan.base.ends_with("presets/paper-table1.toml"));
    assert_eq!(plan.duration, Some(2.0));
}

/// A sweep of absurd size (a range of 4e9 steps, or values x repeats past the bound) is refused by name
/// before anything is allocated or run.
#[test]
fn an_absurdly_large_sweep_is_refused_before_it_is_planned() {
    for vary in [
        "[[vary]]\nkey = \"drive.omega\"\nrange = { from = 100.0, to = 200.0, steps = 4000000000 }\n",
        "repeats = 100\n[[vary]]\nkey = \"drive.omega\"\nrange = { from = 100.0, to = 200.0, steps = 2000 }\n",
    ] {
        let dir = tempfile::tempdir().unwrap();
        let file = sweep_file(dir.path(), vary, "");
        let o = vibrobowl().args(["sweep"]).arg(&file).arg("--out").arg(dir.path().join("out")).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && e.contains("too many points") && e.contains("fix"), "{e}");
        // refused before planning: no point folder was made (4e9 of them could not have been)
        assert!(!dir.path().join("out/points").exists());
    }
}

/// A point stopped by a signal (status `interrupted`) is not finished: the sweep run again runs it.
#[test]
fn an_interrupted_point_is_run_again() {
    let tmp = tempfile::tempdir().unwrap();
    let file = sweep_file(tmp.path(), "[[vary]]\nkey = \"drive.phase_deg\"\nvalues = [0, 90]\n", "");
    let out = tmp.path().join("out");
    assert!(vibrobowl().arg("sweep").arg(&file).arg("--out").arg(&out).output().unwrap().status.success());
    // mark the first point as a run that was interrupted
    let summary = out.join("points/p0000/summary.json");
    let text = std::fs::read_to_string(&summary).unwrap().replace("\"status\": \"completed\"", "\"status\": \"interrupted\"");
    std::fs::write(&summary, text).unwrap();
    let o = vibrobowl().arg("sweep").arg(&file).arg("--out").arg(&out).output().unwrap();
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && log.contains("skipped 1 finished before"), "{log}");
    assert!(std::fs::read_to_string(&summary).unwrap().contains("\"status\": \"completed\""));
}

/// A sweep killed alone (SIGKILL to the parent only) leaves its running point's process without its
/// parent: that process stops at its next step boundary (status `interrupted`), and the sweep started
/// again runs the point once more, after it, to completion.
#[test]
fn a_killed_sweeps_orphan_stops_and_its_point_runs_again() {
    let tmp = tempfile::tempdir().unwrap();
    let file = sweep_file(tmp.path(), "workers = 1\n[[vary]]\nkey = \"drive.phase_deg\"\nvalues = [0, 90]\n", "");
    let text = std::fs::read_to_string(&file).unwrap().replace("workers = 2\n", "").replace("duration = 0.15", "duration = 20.0");
    std::fs::write(&file, text).unwrap();
    let out = tmp.path().join("out");
    let mut sweep = vibrobowl().arg("sweep").arg(&file).arg("--out").arg(&out).stderr(std::process::Stdio::null()).spawn().unwrap();
    let rows = out.join("points/p0000/timeseries.csv");
    let start = Instant::now();
    while std::fs::read_to_string(&rows).map_or(true, |t| t.lines().count() < 5) {
        assert!(start.elapsed() < Duration::from_secs(120), "the first point never started");
        std::thread::sleep(Duration::from_millis(10));
    }
    let orphan: u32 = std::fs::read_to_string(out.join("points/p0000/.vibrobowl.lock")).unwrap().trim().parse().unwrap();
    sweep.kill().unwrap();
    let _ = sweep.wait();
    // the orphan sees its parent gone and stops at its next batch: the event is its summary, which says
    // it was interrupted short of its 20 s of spin (the wait's bound only guards against a hang)
    let start = Instant::now();
    while Path::new(&format!("/proc/{orphan}")).exists() && !std::fs::read_to_string(format!("/proc/{orphan}/stat")).unwrap_or_default().contains(") Z") {
        assert!(start.elapsed() < Duration::from_secs(600), "the orphaned point process never stopped");
        std::thread::sleep(Duration::from_millis(20));
    }
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("points/p0000/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "interrupted", "{summary}");
    assert!(summary["sim_time"].as_f64().unwrap() < 20.0, "the orphan ran its whole spin: {summary}");
    let o = vibrobowl().arg("sweep").arg(&file).arg("--out").arg(&out).arg("--workers").arg("2").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(results(&out).iter().all(|r| r[3] == "completed"), "{:?}", results(&out));
}
