//! The command line end to end: a headless run and its outputs, `check`, refusal of a too-large dt, a
//! caught blow-up that leaves readable outputs, and a corpus of bad scenes that each get a named error.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::path::Path;
use std::process::Command;

fn vibrobowl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vibrobowl"))
}

fn preset(name: &str) -> String {
    format!("{}/presets/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Every data row of a CSV file has as many fields as the header, and parses as numbers where numeric.
fn check_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(String::from).collect()).collect();
    for r in &rows {
        assert_eq!(r.len(), header.len(), "incomplete row in {}: {r:?}", path.display());
        for (h, v) in header.iter().zip(r) {
            if h != "stage" {
                let x: f64 = v.parse().unwrap_or_else(|_| panic!("{h} = {v} is not a number"));
                assert!(x.is_finite(), "{h} = {v} written out");
            }
        }
    }
    assert!(text.ends_with('\n'));
    (header, rows)
}

#[test]
fn headless_run_writes_summary_timeseries_and_particle_frames() {
    let out = tempfile::tempdir().unwrap();
    let st = vibrobowl()
        .args(["run", &preset("box-settle.toml"), "--headless", "--quiet", "--duration", "0.02"])
        .args(["--set", "fill.count=120", "--set", "output.particles_every=0.01", "--threads", "2"])
        .arg("--out")
        .arg(out.path())
        .status()
        .unwrap();
    assert!(st.success());
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.path().join("summary.json")).unwrap()).unwrap();
    for key in ["particles", "steps", "dt", "sim_time", "wall_seconds", "particle_steps_per_second", "kinetic_energy", "contact_law"] {
        assert!(summary.get(key).is_some(), "summary lacks {key}");
    }
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["particles"], 120);
    assert_eq!(summary["threads"], 2);
    let (_, ts) = check_csv(&out.path().join("timeseries.csv"));
    assert!(ts.iter().any(|r| r[1] == "run") && ts.iter().any(|r| r[1] == "settle"));
    let (h, rows) = check_csv(&out.path().join("particles.csv"));
    assert_eq!(h.join(","), "t,id,x,y,z,vx,vy,vz,wx,wy,wz,radius");
    // frames at the start of the run, +0.01 s and +0.02 s, each with every particle once, by id
    assert_eq!(rows.len(), 3 * 120);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[1], (k % 120).to_string());
    }
}

#[test]
fn check_prints_the_derived_values() {
    let o = vibrobowl().args(["check", &preset("box-settle.toml")]).output().unwrap();
    assert!(o.status.success());
    let s = String::from_utf8(o.stdout).unwrap();
    for want in ["E* =", "Rayleigh time", "contact time", "stability limit", "dt:", "memory estimate"] {
        assert!(s.contains(want), "check output lacks {want}:\n{s}");
    }
}

#[test]
fn explicit_dt_above_the_limit_is_refused_naming_both_times() {
    let o = vibrobowl().args(["check", &preset("box-settle.toml"), "--set", "time_step.dt=1e-3"]).output().unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8(o.stderr).unwrap();
    assert!(e.contains("time_step.dt") && e.contains("Rayleigh time") && e.contains("contact time"), "{e}");
    assert!(e.contains("allow_unstable"), "{e}");
}

/// dt at 10x the limit with allow_unstable: the guard stops the run within `guard.check_every` steps of
/// the speed passing its bound, names the cause, and what was written stays complete and finite.
#[test]
fn a_blow_up_is_caught_named_and_leaves_readable_outputs() {
    let out = tempfile::tempdir().unwrap();
    let o = vibrobowl()
        .args(["run", &preset("box-settle.toml"), "--headless", "--quiet"])
        .args(["--set", "time_step.dt=3e-4", "--set", "time_step.allow_unstable=true", "--set", "output.particles_every=0.003"])
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8(o.stderr).unwrap();
    assert!(e.contains("blew up") && e.contains("fix:"), "{e}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "blew_up");
    assert!(summary["error"].as_str().unwrap().contains("blew up"));
    assert!(summary["steps"].as_u64().unwrap() < 1000, "caught late: {}", summary["steps"]);
    check_csv(&out.path().join("timeseries.csv"));
}

#[test]
fn no_arguments_without_a_display_says_so_and_points_to_the_headless_run() {
    // no arguments opens the app; with no display (or a build without `gui`) it must say why not
    let o = vibrobowl().env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY").output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8(o.stderr).unwrap();
    assert!(e.contains("--headless"), "{e}");
    assert!(e.contains(if cfg!(feature = "gui") { "no display" } else { "no interactive app" }), "{e}");
}

/// Each file in tests/bad_scenes/ starts with `# expect: TEXT`; loading it must fail (never panic) with an
/// error that contains TEXT (the key or the problem) and a fix.
#[test]
fn every_bad_scene_gets_an_error_that_names_the_problem() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_scenes");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let expect = text.lines().next().unwrap().strip_prefix("# expect: ").expect("expect line").to_string();
        let o = vibrobowl().arg("check").arg(&path).output().unwrap();
        let e = String::from_utf8(o.stderr).unwrap();
        assert_eq!(o.status.code(), Some(1), "{}: {e}", path.display());
        assert!(e.contains(&expect), "{}: error does not name `{expect}`:\n{e}", path.display());
        assert!(e.contains("fix"), "{}: no fix given:\n{e}", path.display());
        assert!(!e.contains("panicked"), "{}", path.display());
        n += 1;
    }
    assert!(n >= 50, "only {n} bad scenes");
}

/// One fill, two spins: `--start-from` takes particles and container state from settled.json and the
/// drive from the scene (its `--set`), so a different phase angle gives a different container motion.
#[test]
fn start_from_a_settled_state_with_another_phase() {
    let fill = tempfile::tempdir().unwrap();
    let small = preset("bowl-small.toml");
    let st = vibrobowl()
        .args(["run", &small, "--headless", "--quiet", "--duration", "1e-4", "--set", "fill.count=60"])
        .arg("--out")
        .arg(fill.path())
        .status()
        .unwrap();
    assert!(st.success());
    let state = fill.path().join("settled.json");
    let spin = |phase: &str| {
        let out = tempfile::tempdir().unwrap();
        let st = vibrobowl()
            .args(["run", &small, "--headless", "--quiet", "--duration", "0.3", "--set", "fill.count=60"])
            .args(["--set", "drive.ramp_time=0.0", "--set"])
            .arg(format!("drive.phase_deg={phase}"))
            .arg("--start-from")
            .arg(&state)
            .arg("--out")
            .arg(out.path())
            .status()
            .unwrap();
        assert!(st.success());
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.path().join("summary.json")).unwrap()).unwrap();
        assert!(s["settle"].is_null(), "a run from a settled state does not settle again");
        s["machine"]["amplitude"][3].as_f64().unwrap()
    };
    let (tilt_0, tilt_180) = (spin("0"), spin("180"));
    // at 0 deg the weights' moments partly cancel (134 - 261 N m); at 180 deg they add (395 N m), though
    // their forces then nearly cancel and the sway's coupling into tilt is lost: the tilt must grow clearly
    // (had the drive been read from the state file, the two runs would be identical)
    assert!(tilt_180 > 1.3 * tilt_0, "tilt amplitude at 180 deg {tilt_180} vs 0 deg {tilt_0}");
}

/// `--resettle`: a box bed settled at 5e7 Pa and spun (the box at rest) at 5e9 Pa starts with overlaps
/// that hold 100 times the elastic energy the stiffer contacts would (Hertz: energy ~ E* delta^5/2 at a
/// given overlap); released in the first steps they throw the media about: the bed's kinetic energy
/// rises to 5.7 times its settled value within 10 ms. Re-settled under the new modulus first, the bed
/// starts its run settled and stays within its own jitter (1.6 times at most, measured; bound 2, against
/// 3 for the pop). Without --start-from the flag is refused by clap.
#[test]
fn resettle_lets_a_bed_from_a_softer_modulus_settle_before_the_spin() {
    let box_bed = preset("box-settle.toml");
    let quiet = ["--set", "fill.count=200", "--set", "fill.settle_time=1.0", "--set", "walls[0].motion.amplitude=[0.0,0.0,0.0]"];
    let fill = tempfile::tempdir().unwrap();
    let st = vibrobowl().args(["run", &box_bed, "--headless", "--quiet", "--duration", "1e-4"]).args(quiet).arg("--out").arg(fill.path()).status().unwrap();
    assert!(st.success());
    let spin = |resettle: bool| -> (serde_json::Value, f64, f64) {
        let out = tempfile::tempdir().unwrap();
        let mut c = vibrobowl();
        c.args(["run", &box_bed, "--headless", "--quiet", "--duration", "0.01"]).args(quiet);
        c.args(["--set", "materials[0].young_modulus=5e9", "--set", "materials[1].young_modulus=5e9", "--start-from"]).arg(fill.path().join("settled.json"));
        if resettle {
            c.arg("--resettle");
        }
        assert!(c.arg("--out").arg(out.path()).status().unwrap().success());
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.path().join("summary.json")).unwrap()).unwrap();
        let ts = std::fs::read_to_string(out.path().join("timeseries.csv")).unwrap();
        // (stage, kinetic energy) of each row
        let rows: Vec<(String, f64)> =
            ts.lines().skip(1).map(|l| (l.split(',').nth(1).unwrap().to_string(), l.split(',').nth(3).unwrap().parse().unwrap())).collect();
        let settled = rows.iter().find(|r| r.0 == "start").unwrap().1;
        (s, settled, rows.iter().filter(|r| r.0 == "run").map(|r| r.1).fold(0.0, f64::max))
    };
    let (plain, settled, popped) = spin(false);
    assert!(plain["settle"].is_null(), "a plain --start-from does not settle");
    assert!(popped > 3.0 * settled, "no pop without --resettle: {popped} J against {settled} J settled");
    let (again, settled, kept) = spin(true);
    assert_eq!(again["settle"]["settled"], true, "{}", again["settle"]);
    assert!(kept < 2.0 * settled, "re-settled, the run's kinetic energy reaches {kept} J against {settled} J settled");
    let o = vibrobowl().args(["run", &box_bed, "--headless", "--quiet", "--resettle"]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--start-from"));
    // a scene without a fill has no settle criterion to re-settle by: refused by name, nothing run
    let out = tempfile::tempdir().unwrap();
    let o = vibrobowl()
        .args(["run", &preset("single-impact.toml"), "--headless", "--quiet", "--resettle", "--start-from"])
        .arg(fill.path().join("settled.json"))
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(1) && e.contains("--resettle") && e.contains("[fill]") && e.contains("fix"), "{e}");
    assert!(!out.path().join("scene.txt").exists(), "a refused run writes nothing into its folder");
}

/// A bed started into a scene whose mesh walls were built for smaller spheres (their contact grid's cells
/// are inflated by the scene's largest radius) would miss contacts: refused by name, before the run.
#[test]
fn a_state_with_spheres_larger_than_the_meshes_were_built_for_is_refused() {
    let box_bed = preset("box-settle.toml");
    let fill = tempfile::tempdir().unwrap();
    let st = vibrobowl()
        .args(["run", &box_bed, "--headless", "--quiet", "--duration", "1e-4", "--set", "fill.count=50", "--set", "fill.settle_time=0.01", "--out"])
        .arg(fill.path())
        .status()
        .unwrap();
    assert!(st.success());
    let out = tempfile::tempdir().unwrap();
    let o = vibrobowl()
        .args(["run", &box_bed, "--headless", "--quiet", "--set", "fill.radius_min=0.001", "--set", "fill.radius_max=0.002", "--start-from"])
        .arg(fill.path().join("settled.json"))
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("larger than the scene's mesh walls were built for"), "{err}");
}

/// The GPU engine's memory-order flags on the CPU bench are refused by name, with the fix.
#[test]
fn bench_refuses_the_gpu_order_flags_on_the_cpu_engine() {
    for flag in [&["--shuffle"][..], &["--sort-every", "100"][..]] {
        let o = vibrobowl().args(["bench", "--particles", "300", "--threads", "1"]).args(flag).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains("--shuffle") && err.contains("add --backend gpu"), "{flag:?}: {err}");
    }
}

/// The benchmark runs and prints its figures and ratios (a smoke test: speed is not asserted).
#[test]
fn bench_runs_and_prints_its_figures() {
    let o = vibrobowl()
        .args(["bench", "--particles", "300", "--settle-steps", "300", "--warm-steps", "50", "--timed-steps", "300", "--threads", "1"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let s = String::from_utf8(o.stdout).unwrap();
    for law in ["hertz+history mu=0.35", "hertz+history mu=0", "hertz, tangential off"] {
        assert!(s.lines().any(|l| l.contains(&format!("law=\"{law}\"")) && l.contains("particle_steps_per_s=")), "{law}:\n{s}");
    }
    assert!(s.contains("ratio box-bed N=300: tangential off / history with mu=0"));
    // the stage shares (five stages) add up to 100 % within the rounding of each to a whole percent, and
    // the memory breakdown is printed
    for l in s.lines().filter(|l| l.starts_with("bench ")) {
        let stages = l.split("stages:").nth(1).unwrap();
        let total: f64 = stages.split('%').filter_map(|x| x.split_whitespace().last()?.parse::<f64>().ok()).sum();
        assert!((total - 100.0).abs() <= 3.0, "stage shares sum to {total}: {l}");
        assert!(l.contains("(state ") && l.contains("contact history "), "{l}");
        // and, on Linux, the CPU time the host took from the machine over the timed steps
        #[cfg(target_os = "linux")]
        assert!(l.contains(" host_steal_ms=") && l.contains("% of the machine's CPU time)"), "{l}");
    }
}

/// The bowl bench fills a preset's bowl with the asked number of media and spins it.
#[test]
fn bench_times_a_bowl_preset() {
    let o = vibrobowl()
        .args([
            "bench",
            "--scene",
            &preset("bowl-small.toml"),
            "--particles",
            "500",
            "--settle-steps",
            "200",
            "--warm-steps",
            "20",
            "--timed-steps",
            "100",
            "--threads",
            "1,2",
        ])
        .output()
        .unwrap();
    let s = String::from_utf8(o.stdout).unwrap();
    assert!(o.status.success(), "{s}{}", String::from_utf8_lossy(&o.stderr));
    for t in [1, 2] {
        assert!(s.lines().any(|l| l.contains("bowl-small.toml N=500 ") && l.contains(&format!("threads={t} ")) && l.contains("particle_steps_per_s=")), "{s}");
    }
}

/// `--pair-ceiling` times two independent one-thread engines at once and sets the 2 / 1 thread ratio
/// beside it; the printed ratios are those of the printed rates (each rate printed to 4 digits, each
/// ratio to 2 decimals: within 0.006 of the quotient).
#[test]
fn bench_pair_ceiling_prints_the_machine_ceiling_beside_the_thread_ratio() {
    let o = vibrobowl()
        .args([
            "bench",
            "--particles",
            "300",
            "--settle-steps",
            "300",
            "--warm-steps",
            "20",
            "--timed-steps",
            "200",
            "--threads",
            "1,2",
            "--frictionless",
            "false",
            "--pair-ceiling",
        ])
        .output()
        .unwrap();
    let s = String::from_utf8(o.stdout).unwrap();
    assert!(o.status.success(), "{s}{}", String::from_utf8_lossy(&o.stderr));
    let rate = |l: &str| -> f64 { l.split("particle_steps_per_s=").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap() };
    let line = |pat: &str| s.lines().find(|l| l.contains(pat)).unwrap_or_else(|| panic!("no line with {pat:?}:\n{s}"));
    let one = rate(line("threads=1 "));
    let two = rate(line("threads=2 "));
    let pair = rate(line("pair-ceiling"));
    assert!(one > 0.0 && two > 0.0 && pair > 0.0, "{s}");
    let ratio = |pat: &str| -> f64 { line(pat).split(" = ").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap() };
    assert!((ratio("pair ceiling / 1 thread") - pair / one).abs() < 0.006, "{s}");
    assert!((ratio("2 threads / pair ceiling") - two / pair).abs() < 0.006, "{s}");
}

/// SIGTERM (what `kill`, systemd and Slurm time limits send) and SIGHUP stop a run as Ctrl-C does: status
/// `interrupted` in summary.json, whole rows, exit code non-zero.
#[test]
fn sigterm_and_sighup_stop_a_run_with_its_summary() {
    for signal in ["TERM", "HUP"] {
        let dir = tempfile::tempdir().unwrap();
        let mut child =
            vibrobowl().args(["run", "--headless", "--quiet", &preset("bowl-small.toml"), "--duration", "30", "--out"]).arg(dir.path()).spawn().unwrap();
        // until the run has started writing rows
        let ts = dir.path().join("timeseries.csv");
        let t0 = std::time::Instant::now();
        while std::fs::read_to_string(&ts).map_or(true, |t| t.lines().count() < 3) && t0.elapsed().as_secs() < 60 {
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        let st = Command::new("kill").arg(format!("-{signal}")).arg(child.id().to_string()).status().unwrap();
        assert!(st.success());
        let status = child.wait().unwrap();
        assert!(!status.success(), "SIG{signal}: the run reported success");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap_or_else(|e| panic!("SIG{signal}: no summary.json ({e})")))
                .unwrap();
        assert_eq!(summary["status"], "interrupted", "SIG{signal}");
        check_csv(&ts);
    }
}

/// `check` into a pipe whose reader has gone (`| true`, `| head -1`) ends quietly, without a panic.
#[test]
fn check_into_a_closed_pipe_does_not_panic() {
    let exe = env!("CARGO_BIN_EXE_vibrobowl");
    let o = Command::new("sh").arg("-c").arg(format!("'{exe}' check '{}' | true", preset("paper-table1.toml"))).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{err}");
}

/// A negative interval is refused by the program's own check, naming the option (not clap's `-- -1`
/// tip, which would be wrong here).
#[test]
fn a_negative_interval_is_refused_by_name() {
    for opt in ["--checkpoint-every", "--vtk-every", "--duration"] {
        let dir = tempfile::tempdir().unwrap();
        let o = vibrobowl().args(["run", "--headless", "--quiet", &preset("bowl-small.toml"), opt, "-1", "--out"]).arg(dir.path()).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(opt) && err.contains("positive") && !err.contains("-- -1"), "{opt}: {err}");
    }
}

/// An output folder is one run's: a second run into a folder holding another run's outputs is refused
/// (nothing of the first is lost), `--overwrite` replaces them (no old file is left beside the new ones),
/// and a second run while the first still writes there is refused, naming the first's process.
#[test]
fn an_output_folder_belongs_to_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = |extra: &[&str]| {
        vibrobowl().args(["run", "--headless", "--quiet", &preset("box-settle.toml"), "--duration", "0.001", "--out"]).arg(&out).args(extra).output().unwrap()
    };
    assert!(run(&["--vtk-every", "0.0005"]).status.success());
    assert!(out.join("vtk").exists());
    let first = std::fs::read(out.join("summary.json")).unwrap();
    let o = run(&[]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("another run's outputs") && e.contains("--overwrite"), "{e}");
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), first, "the refused run touched the first's outputs");
    // replaced: the first run's ParaView frames (this one writes none) are gone
    assert!(run(&["--overwrite"]).status.success());
    assert!(!out.join("vtk").exists() && !out.join("particles.pvd").exists(), "an old output was left beside the new ones");
    assert!(!out.join(".vibrobowl.lock").exists(), "the lock outlived its run");
    // a live run holds the folder
    let busy = dir.path().join("busy");
    let mut child = vibrobowl().args(["run", "--headless", "--quiet", &preset("bowl-small.toml"), "--duration", "30", "--out"]).arg(&busy).spawn().unwrap();
    let t0 = std::time::Instant::now();
    while !busy.join(".vibrobowl.lock").exists() && t0.elapsed().as_secs() < 30 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let o = vibrobowl().args(["run", "--headless", "--quiet", &preset("box-settle.toml"), "--overwrite", "--out"]).arg(&busy).output().unwrap();
    let _ = child.kill();
    let _ = child.wait();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains(&format!("process {}", child.id())), "{e}");
}

/// A full disk, made here by a file-size limit (`ulimit -f`, with SIGXFSZ ignored so a write past the
/// limit fails with EFBIG as it fails with ENOSPC on a full disk): the run fails naming the CSV file that
/// failed first (not summary.json), that file ends in whole rows (a particle file in whole frames), and
/// no temporary file is left. Both files are made to fail in turn.
#[test]
fn a_full_disk_names_the_failing_file_and_leaves_whole_rows_and_no_temporary_files() {
    let small = preset("bowl-small.toml");
    // KiB limits: timeseries.csv is the first to pass 64 KiB; with frames every 2 ms of 40 spheres
    // (~7 KiB each) particles.csv passes 48 KiB first
    for (limit, every, failing) in [("64", "1.0", "timeseries.csv"), ("48", "0.002", "particles.csv")] {
        let dir = tempfile::tempdir().unwrap();
        let script = format!(
            "trap '' XFSZ; ulimit -f {limit}; exec \"$0\" run --headless --quiet {small} --set fill.count=40 --set output.particles_every={every} --duration 0.5 --out \"$1\""
        );
        let o = Command::new("bash").args(["-c", &script, env!("CARGO_BIN_EXE_vibrobowl")]).arg(dir.path()).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{failing}: the run reported success");
        let first = e.lines().find(|l| l.contains("writing output")).unwrap_or_default();
        assert!(first.contains(failing) && e.contains("fix:"), "{failing}: {e}");
        check_csv(&dir.path().join("timeseries.csv"));
        let (_, rows) = check_csv(&dir.path().join("particles.csv"));
        assert_eq!(rows.len() % 40, 0, "{failing}: particles.csv holds a part of a frame ({} rows)", rows.len());
        let names: Vec<String> = std::fs::read_dir(dir.path()).unwrap().map(|d| d.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert!(!names.iter().any(|n| n.ends_with(".tmp")), "{failing}: temporary files left: {names:?}");
    }
}

/// A preset saved as UTF-16 (with or without a byte-order mark) or a binary file is refused saying what
/// the file is and how to save it as UTF-8 (it was "stream did not contain valid UTF-8", no fix).
#[test]
fn a_utf16_or_binary_scene_file_is_refused_with_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(preset("box-settle.toml")).unwrap();
    let utf16 = |bom: bool| -> Vec<u8> { bom.then_some([0xFF, 0xFE]).into_iter().flatten().chain(text.encode_utf16().flat_map(u16::to_le_bytes)).collect() };
    let binary: Vec<u8> = (0..4096u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
    for (name, bytes, says) in [("bom.toml", utf16(true), "UTF-16"), ("nobom.toml", utf16(false), "NUL bytes"), ("binary.toml", binary, "not text")] {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let o = vibrobowl().arg("check").arg(&path).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {e}");
        assert!(e.contains(says) && e.contains("fix: save it as UTF-8"), "{name}: {e}");
    }
}

/// A fill placed at rest is not settled before it has moved: with timeseries rows every 0.5 ms (the
/// settle looks at the energy at each), the small bowl's media, dropped from up to 0.12 m, settle after
/// their fall (free fall over the fill's height takes 0.16 s), not at the first look (it was 1 ms).
#[test]
fn a_fill_is_not_called_settled_before_it_has_fallen() {
    let out = tempfile::tempdir().unwrap();
    let st = vibrobowl()
        .args(["run", "--headless", "--quiet", &preset("bowl-small.toml"), "--duration", "0.01", "--set", "output.timeseries_every=0.0005"])
        .arg("--out")
        .arg(out.path())
        .status()
        .unwrap();
    assert!(st.success());
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.path().join("summary.json")).unwrap()).unwrap();
    let t = s["settle"]["time"].as_f64().unwrap();
    assert!(t > 0.15, "called settled at {t} s");
}

/// `--start-from` a settled state with no particles is refused by name (it ran, with nothing to run).
#[test]
fn a_start_from_an_empty_settled_state_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let small = preset("bowl-small.toml");
    let st = vibrobowl()
        .args(["run", "--headless", "--quiet", &small, "--set", "fill.count=20", "--set", "fill.settle_time=0.01", "--duration", "0.001"])
        .arg("--out")
        .arg(dir.path().join("fill"))
        .status()
        .unwrap();
    assert!(st.success());
    let mut state: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("fill/settled.json")).unwrap()).unwrap();
    state["particles"] = serde_json::json!([]);
    let empty = dir.path().join("empty.json");
    std::fs::write(&empty, state.to_string()).unwrap();
    let o = vibrobowl().args(["run", "--headless", "--quiet", &small, "--start-from"]).arg(&empty).arg("--out").arg(dir.path().join("run")).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("holds no particles") && e.contains("fix:"), "{e}");
}

/// A mesh file larger than any bowl or part needs (a sparse 2 GiB file here, no disk used) is refused
/// by name and size before it is read into memory.
#[test]
fn an_oversized_stl_is_refused_before_it_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let stl = std::fs::File::create(dir.path().join("huge.stl")).unwrap();
    stl.set_len(2 << 30).unwrap();
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_scenes/missing_stl.toml")).unwrap();
    std::fs::write(dir.path().join("scene.toml"), text.replace("no-such-file.stl", "huge.stl")).unwrap();
    let o = vibrobowl().arg("check").arg(dir.path().join("scene.toml")).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("walls[0].file") && e.contains("byte limit of a mesh file"), "{e}");
}

/// Explicit particles are checked for overlaps through a grid, not pair by pair: a lattice of 8000
/// touching-free spheres passes `check`, and one more placed into it is named with the sphere it overlaps
/// (the lowest-numbered one), as the pairwise check named them.
#[test]
fn overlapping_explicit_particles_are_found_in_a_large_list() {
    let dir = tempfile::tempdir().unwrap();
    let head = "format_version = 1\nduration = 0.001\n[[materials]]\nname = \"m\"\nyoung_modulus = 5e7\npoisson_ratio = 0.3\ndensity = 2500.0\nrestitution = 0.5\nfriction = 0.3\n";
    let mut text = head.to_string();
    for k in 0..8000 {
        let (i, j, l) = (k % 20, k / 20 % 20, k / 400);
        text.push_str(&format!(
            "[[particles]]\nposition = [{}, {}, {}]\nradius = 0.005\nmaterial = \"m\"\n",
            i as f64 * 0.0101,
            j as f64 * 0.0101,
            l as f64 * 0.0101
        ));
    }
    std::fs::write(dir.path().join("lattice.toml"), &text).unwrap();
    let o = vibrobowl().arg("check").arg(dir.path().join("lattice.toml")).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // a sphere between particles 0 and 1 (x = 0 and 0.0101): it overlaps both, and 0 is named
    text.push_str("[[particles]]\nposition = [0.005, 0.0, 0.0]\nradius = 0.005\nmaterial = \"m\"\n");
    std::fs::write(dir.path().join("overlap.toml"), &text).unwrap();
    let o = vibrobowl().arg("check").arg(dir.path().join("overlap.toml")).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("particles[8000].position") && e.contains("overlaps particles[0] "), "{e}");
}
