//! `vibrobowl`: picks the app or a headless run; all the work is in the library.

mod cli;

use clap::Parser;
use cli::{Cli, Command};
use std::process::ExitCode;
use vibrobowl::runner::{self, RunOptions};
use vibrobowl::scene::Scene;

#[cfg(not(feature = "gui"))]
const NO_APP: &str = "this build of vibrobowl has no interactive app (cargo feature `gui`).\n\
  Run a scene headless instead:\n    cargo run --release -- run presets/box-settle.toml --headless --out out/box-settle";

#[cfg(feature = "gui")]
fn open_app(scene: Option<std::path::PathBuf>, threads: usize, backend: runner::Backend, measure: Option<f64>) -> ExitCode {
    match vibrobowl::app::run(scene, threads, backend, measure) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(2)
        }
    }
}

#[cfg(not(feature = "gui"))]
fn open_app(_scene: Option<std::path::PathBuf>, _threads: usize, _backend: runner::Backend, _measure: Option<f64>) -> ExitCode {
    eprintln!("{NO_APP}");
    ExitCode::from(2)
}

#[cfg(feature = "rerun")]
fn rerun_sink(target: &str, name: &str, interval: f64, contacts: runner::live::NetworkThreshold) -> vibrobowl::Result<Box<dyn runner::Sink>> {
    use vibrobowl::rerun_sink::{RerunOptions, RerunSink, RerunTarget};
    let target: RerunTarget = target.parse()?;
    Ok(Box::new(RerunSink::new(target, name, RerunOptions { interval, contact_threshold: contacts, ..Default::default() })?))
}

#[cfg(not(feature = "rerun"))]
fn rerun_sink(target: &str, _name: &str, _interval: f64, _contacts: runner::live::NetworkThreshold) -> vibrobowl::Result<Box<dyn runner::Sink>> {
    Err(vibrobowl::Error::invalid(
        "--rerun",
        target,
        "this build has no Rerun sink",
        "build with the `rerun` feature: cargo run --release --features rerun -- run ...",
    ))
}

fn run_sweep(
    action: Option<cli::SweepAction>,
    file: Option<std::path::PathBuf>,
    out: std::path::PathBuf,
    workers: Option<usize>,
    slurm: bool,
    dry_run: bool,
) -> vibrobowl::Result<()> {
    use vibrobowl::sweep;
    let exe = std::env::current_exe().map_err(|source| vibrobowl::Error::Io { path: "vibrobowl".into(), source })?;
    let print = |rows: &[sweep::ResultRow], dir: &std::path::Path| {
        let done = rows.iter().filter(|r| r.status != "not run").count();
        let failed = rows.iter().filter(|r| r.status != "completed" && r.status != "not run").count();
        println!("{done} of {} points finished ({failed} failed or blew up); results in {}", rows.len(), dir.join("results.md").display());
    };
    match (action, file) {
        (Some(cli::SweepAction::Collect { dir, plots }), _) => {
            let rows = sweep::collect_plotting(&dir, &plots)?;
            print(&rows, &dir);
            Ok(())
        }
        (Some(cli::SweepAction::RunPoint { dir, index }), _) => {
            sweep::slurm::run_point(&dir, index, &exe)?;
            Ok(())
        }
        (None, Some(file)) => {
            let plan = sweep::prepare(&file, &out, &exe)?;
            if slurm {
                let (sweep_file, _) = sweep::SweepFile::load(&file)?;
                let (script, todo) = sweep::slurm::write_script(&plan, &sweep_file.slurm, &out, &exe)?;
                if todo.is_empty() {
                    println!("every point has finished; collect with: vibrobowl sweep collect {}", out.display());
                } else if dry_run {
                    println!("wrote {} ({} tasks); submit with: sbatch {}", script.display(), todo.len(), script.display());
                } else {
                    let job = sweep::slurm::submit(&script)?;
                    println!("submitted job array {job} ({} tasks); collect with: vibrobowl sweep collect {}", todo.len(), out.display());
                }
                return Ok(());
            }
            let (sweep_file, _) = sweep::SweepFile::load(&file)?;
            let workers = workers.unwrap_or(sweep_file.workers as usize).clamp(1, 256);
            let (ran, skipped, failed) = sweep::run_local(&plan, &out, &exe, workers, |line| eprintln!("{line}"))?;
            eprintln!("ran {ran} points ({failed} failed), skipped {skipped} finished before");
            let rows = sweep::collect(&out)?;
            print(&rows, &out);
            Ok(())
        }
        (None, None) => Err(vibrobowl::Error::invalid(
            "sweep",
            "(nothing)",
            "no sweep file and no action",
            "run `vibrobowl sweep SWEEP.toml --out DIR` or `vibrobowl sweep collect DIR`",
        )),
    }
}

fn run_study(study: cli::StudyKind) -> vibrobowl::Result<()> {
    use vibrobowl::study;
    match study {
        cli::StudyKind::Convergence { out, quick, threads, presets } => {
            let r = study::convergence::run(&study::convergence::Options { out: out.clone(), quick, threads: threads.clamp(1, 256), presets })?;
            for o in &r.orders {
                println!("{}: {}, {}: observed order {:.2}", o.problem, o.quantity, o.integrator, o.order);
            }
            println!("{} points; report in {}", r.rows.len(), out.join("convergence.md").display());
            Ok(())
        }
        cli::StudyKind::Stability { out, quick, presets } => {
            let r = study::stability::run(&study::stability::Options { out: out.clone(), quick, presets })?;
            let bad = r.cases.iter().filter(|c| !c.as_expected()).count();
            for c in &r.cases {
                println!("{:<48} {:<8} {}", c.name, c.outcome.label(), if c.as_expected() { "as expected" } else { "NOT AS EXPECTED" });
            }
            println!("{} cases, {} not as expected; report in {}", r.cases.len(), bad, out.join("stability.md").display());
            if bad > 0 {
                return Err(vibrobowl::Error::invalid(
                    "study stability",
                    bad,
                    "cases did not behave as expected",
                    "read stability.md and harden the time step or the guards",
                ));
            }
            Ok(())
        }
    }
}

/// `vibrobowl part`: the surface of a generated workpiece, checked as the scene will check it, to STL.
fn write_part(kind: cli::PartKind, size: &[f64], segments: usize, out: &std::path::Path) -> vibrobowl::Result<()> {
    use vibrobowl::geometry::parts;
    let bad = |why: &str| {
        vibrobowl::Error::invalid(
            "size",
            format!("{size:?}"),
            why.to_string(),
            "give the part's dimensions in metres, e.g. `vibrobowl part ring 0.02 0.035 0.01 --out ring.stl`",
        )
    };
    if size.iter().any(|x| !(x.is_finite() && *x > 0.0 && *x < 100.0)) {
        return Err(bad("every dimension is a length in m, above 0 and below 100"));
    }
    if !(3..=4096).contains(&segments) {
        return Err(vibrobowl::Error::invalid("--segments", segments, "between 3 and 4096 segments", "use e.g. --segments 48"));
    }
    let surface = match (kind, size) {
        (cli::PartKind::Ring, &[ri, ro, h]) if ri < ro => parts::ring(ri, ro, h, segments),
        (cli::PartKind::Ring, _) => return Err(bad("a ring takes INNER OUTER HEIGHT, inner < outer")),
        (cli::PartKind::Bar, &[l, w, h]) => parts::closed_box(glam::DVec3::ZERO, glam::DVec3::new(l, w, h)),
        (cli::PartKind::Cylinder, &[r, h]) => parts::prism(r, h, segments),
        (cli::PartKind::Plate, &[x, y]) => parts::plate(x, y, segments, segments),
        (cli::PartKind::Bowl, &[ri, ro]) if ri < ro => parts::bowl_trough(ri, ro, 0.0, segments),
        _ => return Err(bad("a bar takes LENGTH WIDTH HEIGHT, a cylinder RADIUS HEIGHT, a plate SIDE_X SIDE_Y, a bowl INNER OUTER (inner < outer)")),
    };
    let mesh = vibrobowl::geometry::TriangleMesh::new(surface.0.clone(), surface.1.clone(), 0.001).map_err(|e| bad(&e.to_string()))?;
    parts::write_stl(out, &surface).map_err(|source| vibrobowl::Error::Output { path: out.to_path_buf(), source })?;
    let closed = if mesh.open_edges() == 0 { "closed" } else { "open" };
    println!(
        "wrote {} ({} triangles, {closed}, area {:.4e} m^2)",
        out.display(),
        mesh.triangles.len(),
        (0..mesh.triangles.len()).map(|t| mesh.triangle_area(t)).sum::<f64>()
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None | Some(Command::Gui { .. }) => {
            let (scene, threads, backend, measure) = match cli.command {
                Some(Command::Gui { scene, threads, backend, measure }) => (scene, threads.clamp(1, 256), backend, measure),
                _ => (None, runner::every_core(), runner::Backend::Auto, None),
            };
            return open_app(scene, threads, backend, measure);
        }
        Some(Command::Check { scene, set }) => Scene::load(&scene, &set).and_then(|s| {
            // placing the fill is part of the check: a fill that cannot fit is refused here
            let world = runner::build_world(&s)?;
            // a closed pipe (`check | head -1`) ends the output quietly: the reader wanted no more
            use std::io::Write;
            let mut out = std::io::stdout().lock();
            let written = write!(out, "{}", s.report())
                .and_then(|_| writeln!(out, "placed: {} particles without overlap", world.particles.len()))
                .and_then(|_| out.flush());
            match written {
                Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(vibrobowl::Error::Output { path: "(standard output)".into(), source: e }),
                _ => Ok(()),
            }
        }),
        Some(Command::SceneReference) => {
            use std::io::Write;
            match std::io::stdout().lock().write_all(vibrobowl::scene::reference::markdown().as_bytes()) {
                Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(vibrobowl::Error::Output { path: "(standard output)".into(), source: e }),
                _ => Ok(()),
            }
        }
        Some(Command::Part { kind, size, segments, out }) => write_part(kind, &size, segments, &out),
        Some(Command::Run { threads, .. }) if threads > 256 => {
            eprintln!("error: --threads {threads}: at most 256 worker threads\n  fix: use the number of cores, e.g. --threads 2");
            return ExitCode::FAILURE;
        }
        Some(Command::Run { headless: false, scene, threads, backend, .. }) if cfg!(feature = "gui") => return open_app(Some(scene), threads, backend, None),
        Some(run @ Command::Run { .. }) => run_command(run),
        Some(Command::Study { study }) => run_study(study),
        Some(Command::Sweep { action, file, out, workers, slurm, dry_run }) => run_sweep(action, file, out, workers, slurm, dry_run),
        Some(Command::Bench { slider: true, scene, repeats, .. }) => {
            runner::bench::slider(scene.as_deref().unwrap_or(std::path::Path::new("presets/paper-part-fixtured.toml")), repeats.max(5))
        }
        Some(Command::Bench {
            particles,
            threads,
            settle_steps,
            warm_steps,
            timed_steps,
            frictionless,
            repeats,
            pair_ceiling,
            scene,
            backend,
            sort_every,
            shuffle,
            slider: false,
        }) => runner::bench::run(&runner::bench::BenchOptions {
            particles,
            threads,
            settle_steps,
            warm_steps,
            timed_steps,
            frictionless,
            repeats,
            pair_ceiling,
            scene,
            backend,
            gpu_sort_every: sort_every,
            gpu_shuffle: shuffle,
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `vibrobowl run SCENE --headless ...` (without the app in this build, `run` without `--headless` too).
fn run_command(run: Command) -> vibrobowl::Result<()> {
    let Command::Run {
        scene,
        headless,
        out,
        duration,
        threads,
        backend,
        set,
        quiet,
        overwrite,
        start_from,
        resettle,
        checkpoint_every,
        resume,
        vtk_every,
        rerun,
        rerun_every,
        rerun_every_steps,
        rerun_contacts,
    } = run
    else {
        unreachable!("called with a run command")
    };
    if !headless {
        eprintln!("note: no app in this build (feature `gui`); running headless");
    }
    Scene::load(&scene, &set).and_then(|s| {
        for (name, v) in [("--checkpoint-every", checkpoint_every), ("--vtk-every", vtk_every), ("--duration", duration)] {
            if let Some(x) = v.filter(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(vibrobowl::Error::invalid(name, x, "must be a positive number of seconds", "give e.g. 0.1"));
            }
        }
        if !(rerun_every.is_finite() && rerun_every > 0.0) {
            return Err(vibrobowl::Error::invalid("--rerun-every", rerun_every, "must be a positive number of seconds", "give e.g. 0.0333"));
        }
        let opts = RunOptions {
            out_dir: out.clone(),
            overwrite,
            duration,
            threads: threads.max(1),
            progress: !quiet,
            start_from,
            resettle,
            checkpoint_every,
            resume,
            vtk_every,
            backend,
        };
        // Ctrl-C stops between steps with the outputs (and a recording) complete; twice, at once
        let _ = ctrlc::set_handler(|| {
            if runner::INTERRUPTED.swap(true, std::sync::atomic::Ordering::Relaxed) {
                std::process::exit(130);
            }
        });
        let interval = match rerun_every_steps {
            Some(0) => return Err(vibrobowl::Error::invalid("--rerun-every-steps", 0, "must be at least 1", "give e.g. 100")),
            Some(k) => k as f64 * s.time_step.dt,
            None => rerun_every,
        };
        let contacts: runner::live::NetworkThreshold = rerun_contacts.parse()?;
        let sinks = match rerun.as_deref() {
            None => Vec::new(),
            Some(target) => vec![rerun_sink(target, &s.name, interval, contacts)?],
        };
        runner::run_headless_with(&s, &opts, sinks).map(|sum| {
            println!(
                "{}: {} particles, {} steps of {:.3e} s, {:.3} s simulated in {:.2} s wall, {:.3e} particle-steps/s; output in {}",
                sum.status,
                sum.particles,
                sum.steps,
                sum.dt,
                sum.sim_time,
                sum.wall_seconds,
                sum.particle_steps_per_second,
                out.display()
            )
        })
    })
}
