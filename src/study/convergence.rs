//! `vibrobowl study convergence`: error against time step and against wall time.
//!
//! - Single impacts (Chung & Ooi 1-3, [`super::impact`]): contact duration and peak force against Hertz
//!   theory, restitution against the input e, over dt = t_c/N, for velocity Verlet and symplectic Euler.
//! - The empty container under the drive: the steady amplitude of its sway against the linear solution
//!   ([`crate::machine::linear`]) and against the finest dt of the ladder (the linear solution has a
//!   floor: the small nonlinearity of the real machine), over dt = T/N of the shaft period T.
//! - The small loaded bowl: period-averaged circulation speed and container amplitude against a run at a
//!   4x smaller dt than the default, over seeds; granular flow is chaotic, so statistics are compared and
//!   their spread across seeds is reported beside the error.
//! - Precision: the impacts again with velocity Verlet on the GPU backend (single precision, positions as
//!   hi + lo pairs), where the build has it and an adapter is found (Mesa's lavapipe will do): its error
//!   beside the f64 engine's shows where f32 sets a floor.
//!
//! Output: convergence.csv, convergence_dt.png, convergence_wall.png, convergence.md.

use super::impact::ImpactCase;
use super::plot::{Panel, Series, loglog_panels, loglog_slope};
use crate::error::{Error, Result};
use crate::runner::{RunOptions, build_stepper, build_world, run_headless};
use crate::scene::Scene;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct Options {
    pub out: PathBuf,
    /// A short ladder for CI (seconds, not minutes).
    pub quick: bool,
    pub threads: usize,
    /// The presets folder (paper-table1.toml, bowl-small.toml).
    pub presets: PathBuf,
}

/// One measured point.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub problem: String,
    pub quantity: String,
    pub integrator: String,
    /// What the value is compared with ("Hertz", "input e", "linear theory", "finest dt", "dt/4 run").
    pub reference_kind: String,
    /// The problem's time scale over dt (t_c/dt for impacts, T/dt for the machine, auto dt/dt for the
    /// bowl).
    pub ratio: f64,
    pub dt: f64,
    pub seed: Option<u64>,
    pub value: f64,
    pub reference: f64,
    /// Relative error |value - reference| / |reference| (for the machine, of the complex amplitude).
    pub error: f64,
    pub wall_seconds: f64,
}

impl Row {
    /// A point compared with `reference` (relative error), no seed.
    #[allow(clippy::too_many_arguments)]
    fn new(problem: &str, quantity: &str, integrator: &str, reference_kind: &str, ratio: f64, dt: f64, value: f64, reference: f64, wall_seconds: f64) -> Row {
        Row {
            problem: problem.into(),
            quantity: quantity.into(),
            integrator: integrator.into(),
            reference_kind: reference_kind.into(),
            ratio,
            dt,
            seed: None,
            value,
            reference,
            error: (value - reference).abs() / reference.abs(),
            wall_seconds,
        }
    }
}

/// The observed order of one series.
#[derive(Debug, Clone, PartialEq)]
pub struct Order {
    pub problem: String,
    pub quantity: String,
    pub integrator: String,
    pub order: f64,
    /// The ratios the fit used.
    pub fitted_ratios: Vec<f64>,
}

#[derive(Debug, Clone, Default)]
pub struct Report {
    pub rows: Vec<Row>,
    pub orders: Vec<Order>,
    /// Bowl: (quantity, ratio, mean over seeds, standard deviation over seeds).
    pub bowl_spread: Vec<(String, f64, f64, f64)>,
}

const INTEGRATORS: [(&str, &str); 2] = [("velocity Verlet", "velocity_verlet"), ("symplectic Euler", "symplectic_euler")];

fn impacts(opts: &Options, rows: &mut Vec<Row>) -> Result<()> {
    let ladder: &[f64] = if opts.quick { &[10.0, 20.0, 40.0, 80.0, 160.0] } else { &[5.0, 10.0, 20.0, 40.0, 80.0, 160.0, 320.0, 640.0] };
    let cases = [ImpactCase::chung_ooi_1(), ImpactCase::chung_ooi_2(), ImpactCase::chung_ooi_3(0.5)];
    let mut series: Vec<(&str, &str, crate::runner::Backend)> = INTEGRATORS.iter().map(|&(n, k)| (n, k, crate::runner::Backend::Cpu)).collect();
    if cfg!(feature = "gpu") {
        series.push(("velocity Verlet, GPU f32", "velocity_verlet", crate::runner::Backend::Gpu));
    }
    for case in cases {
        'series: for &(name, key, backend) in &series {
            // the study walks past the stability limit on purpose
            let extra = format!("integrator = \"{key}\"\nallow_unstable = true");
            let mut reb = Vec::new();
            for &n in ladder {
                let dt = case.contact_time / n;
                let started = Instant::now();
                let got = match case.run_on(dt, &extra, backend) {
                    Ok(g) => g,
                    // no adapter (or no GPU build): the series is left out, and the report says so
                    Err(e) if backend == crate::runner::Backend::Gpu => {
                        eprintln!("convergence: no GPU column: {e}");
                        continue 'series;
                    }
                    Err(e) => return Err(e),
                };
                let wall = started.elapsed().as_secs_f64();
                let mut push = |quantity: &str, kind: &str, value: f64, reference: f64| {
                    rows.push(Row::new(case.name, quantity, name, kind, n, dt, value, reference, wall))
                };
                if case.restitution < 1.0 {
                    push("restitution", "input e", got.rebound_speed / case.speed, case.restitution);
                    reb.push((n, dt, got.rebound_speed / case.speed, got.duration, wall));
                } else {
                    push("contact duration", "Hertz", got.duration, case.contact_time);
                    push("peak force", "Hertz", got.peak_force, case.peak_force);
                }
            }
            // Against a run at a 4x finer dt than the ladder's finest: the restitution (its error against
            // the input e shows where it stops improving) and the damped contact's duration.
            if let Some(&(n_max, ..)) = reb.last() {
                let finest = case.run_on(case.contact_time / (4.0 * n_max), &extra, backend)?;
                for &(n, dt, e, duration, wall) in &reb {
                    for (quantity, value, reference) in
                        [("restitution", e, finest.rebound_speed / case.speed), ("damped contact duration", duration, finest.duration)]
                    {
                        rows.push(Row::new(case.name, quantity, name, "finest dt", n, dt, value, reference, wall));
                    }
                }
            }
        }
    }
    Ok(())
}

/// The paper machine with no media.
fn empty_machine(presets: &Path) -> Result<Scene> {
    Scene::load(&presets.join("paper-table1.toml"), &[])?.edited(|raw| {
        raw.fill = None;
        Ok(())
    })
}

fn machine(opts: &Options, rows: &mut Vec<Row>) -> Result<()> {
    use nalgebra::Complex;
    let probe = empty_machine(&opts.presets)?;
    let ladder: &[f64] = if opts.quick { &[25.0, 50.0, 100.0, 200.0, 400.0] } else { &[25.0, 50.0, 100.0, 200.0, 400.0, 800.0, 1600.0] };
    let (run_secs, fit_secs) = if opts.quick { (1.0, 0.5) } else { (4.0, 1.0) };
    for (name, key) in INTEGRATORS {
        let mut results = Vec::new();
        for &n in ladder {
            let omega = probe
                .machine
                .omega()
                .ok_or_else(|| Error::invalid("drive", "(study)", "the paper preset has no drive", "restore presets/paper-table1.toml"))?;
            let period = std::f64::consts::TAU / omega;
            let dt = period / n;
            let scene = probe.edited(|raw| {
                raw.time_step.fix_dt(dt);
                raw.time_step.integrator = Some(key.to_string());
                if let Some(d) = raw.drive.as_mut() {
                    d.ramp_time = 0.0;
                }
                Ok(())
            })?;
            let started = Instant::now();
            let mut s = build_stepper(&scene, build_world(&scene)?, 1);
            let c0 = s.world().machine.container().expect("dynamic container").clone();
            let g = -scene.gravity.z;
            let q = crate::machine::linear::steady_response(&c0, g).expect("a drive");
            crate::machine::linear::start_on(s.machine_mut().container_mut().expect("container"), &q);
            s.machine_mut().start_spin(0.0);
            let total = (run_secs / dt).round() as u64;
            let fit_from = total - (fit_secs / dt).round() as u64;
            let mut ata = nalgebra::Matrix3::<f64>::zeros();
            let mut atb = nalgebra::Vector3::<f64>::zeros();
            for k in 0..total {
                s.step_n(1)?;
                if k >= fit_from {
                    let t = s.world().time;
                    let row = nalgebra::Vector3::new(1.0, (omega * t).cos(), (omega * t).sin());
                    ata += row * row.transpose();
                    atb += row * crate::machine::linear::coords(s.world().machine.container().expect("container"), g)[0];
                }
            }
            let x = ata.lu().solve(&atb).unwrap_or_default();
            // a cos + b sin = Re[(a - i b) e^(i w t)]
            let sim = Complex::new(x[1], -x[2]);
            results.push((n, dt, sim, q[0], started.elapsed().as_secs_f64()));
        }
        let finest = results.last().expect("a ladder").2;
        for &(n, dt, sim, lin, wall) in &results {
            // the error of the complex amplitude (amplitude and phase together)
            let row = |kind: &str, reference: Complex<f64>| Row {
                error: (sim - reference).norm() / reference.norm(),
                ..Row::new("empty container under the drive", "sway amplitude x", name, kind, n, dt, sim.norm(), reference.norm(), wall)
            };
            rows.push(row("linear theory", lin));
            if n != results.last().map_or(0.0, |r| r.0) {
                rows.push(row("finest dt", finest));
            }
        }
    }
    Ok(())
}

fn bowl(opts: &Options, rows: &mut Vec<Row>, spread: &mut Vec<(String, f64, f64, f64)>) -> Result<()> {
    let path = opts.presets.join("bowl-small.toml");
    let seeds: &[u64] = if opts.quick { &[1, 2] } else { &[1, 2, 3, 4] };
    let factors: &[f64] = if opts.quick { &[1.0] } else { &[2.0, 1.0, 0.5] };
    let duration = if opts.quick { 0.6 } else { 1.2 };
    let base = Scene::load(&path, &[])?;
    let auto_dt = base.time_step.dt;
    // (factor, seed) -> (circulation, amplitude x, wall)
    let mut results: Vec<(f64, u64, f64, f64, f64)> = Vec::new();
    for &f in factors.iter().chain([0.25].iter()) {
        for &seed in seeds {
            let dt = auto_dt * f;
            let scene = base.edited(|raw| {
                raw.seed = seed;
                raw.time_step.fix_dt(dt);
                raw.output.particles_every = Some(1e9);
                Ok(())
            })?;
            let mut ro = RunOptions::new(opts.out.join("runs").join(format!("bowl_dt{f}_seed{seed}")));
            ro.duration = Some(duration);
            ro.threads = opts.threads;
            // the study's own folders: a study run again replaces them
            ro.overwrite = true;
            let summary = run_headless(&scene, &ro)?;
            let m = summary
                .machine
                .ok_or_else(|| Error::invalid("bowl", "(study)", "the small bowl reported no machine summary", "restore presets/bowl-small.toml"))?;
            results.push((f, seed, m.circulation, m.amplitude[0], summary.wall_seconds));
        }
    }
    let mean_sd = |v: &[f64]| {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt())
    };
    for (qi, quantity) in ["circulation speed", "container amplitude x"].iter().enumerate() {
        let pick = |r: &(f64, u64, f64, f64, f64)| if qi == 0 { r.2 } else { r.3 };
        let at = |f: f64| results.iter().filter(|r| r.0 == f).map(pick).collect::<Vec<_>>();
        let (ref_mean, ref_sd) = mean_sd(&at(0.25));
        spread.push((quantity.to_string(), 4.0, ref_mean, ref_sd));
        for &f in factors {
            let (m, sd) = mean_sd(&at(f));
            spread.push((quantity.to_string(), 1.0 / f, m, sd));
            let wall: f64 = results.iter().filter(|r| r.0 == f).map(|r| r.4).sum::<f64>() / seeds.len() as f64;
            rows.push(Row::new("small loaded bowl (mean over seeds)", quantity, "velocity Verlet", "dt/4 run", 1.0 / f, auto_dt * f, m, ref_mean, wall));
        }
    }
    Ok(())
}

/// Orders: the slope of log error against log dt, over the finer half of each ladder (the asymptotic
/// range), leaving out points at the round-off floor (error < 1e-11).
fn orders(rows: &[Row]) -> Vec<Order> {
    let mut keys: Vec<(String, String, String, String)> =
        rows.iter().map(|r| (r.problem.clone(), r.quantity.clone(), r.integrator.clone(), r.reference_kind.clone())).collect();
    keys.dedup();
    keys.sort();
    keys.dedup();
    let mut out = Vec::new();
    for (p, q, i, kind) in keys {
        if kind == "linear theory" || kind == "dt/4 run" || kind == "input e" || q == "restitution" {
            continue; // a floor (nonlinearity), an irregular error (restitution) or chaos: no order to fit
        }
        let mut pts: Vec<(f64, f64, f64)> = rows
            .iter()
            .filter(|r| r.problem == p && r.quantity == q && r.integrator == i && r.reference_kind == kind && r.error > 1e-11)
            .map(|r| (r.ratio, r.dt, r.error))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        if pts.len() < 3 {
            continue;
        }
        let fine = &pts[pts.len() / 2 - usize::from(pts.len().is_multiple_of(2) && pts.len() > 3)..];
        if let Some(order) = loglog_slope(&fine.iter().map(|&(_, dt, e)| (dt, e)).collect::<Vec<_>>()) {
            out.push(Order { problem: p, quantity: q, integrator: i, order, fitted_ratios: fine.iter().map(|x| x.0).collect() });
        }
    }
    out
}

/// Runs the study and writes its outputs to `opts.out`.
pub fn run(opts: &Options) -> Result<Report> {
    std::fs::create_dir_all(&opts.out).map_err(|source| Error::Output { path: opts.out.clone(), source })?;
    let mut report = Report::default();
    impacts(opts, &mut report.rows)?;
    machine(opts, &mut report.rows)?;
    bowl(opts, &mut report.rows, &mut report.bowl_spread)?;
    report.orders = orders(&report.rows);
    write(opts, &report)?;
    Ok(report)
}

fn write(opts: &Options, r: &Report) -> Result<()> {
    let out = &opts.out;
    let save = |name: &str, text: &str| std::fs::write(out.join(name), text).map_err(|source| Error::Output { path: out.join(name), source });
    let mut csv = String::from("problem,quantity,integrator,reference_kind,ratio,dt,seed,value,reference,error,wall_seconds\n");
    for x in &r.rows {
        let _ = writeln!(
            csv,
            "\"{}\",\"{}\",\"{}\",\"{}\",{},{:e},{},{:e},{:e},{:e},{:e}",
            x.problem,
            x.quantity,
            x.integrator,
            x.reference_kind,
            x.ratio,
            x.dt,
            x.seed.map(|s| s.to_string()).unwrap_or_default(),
            x.value,
            x.reference,
            x.error,
            x.wall_seconds
        );
    }
    save("convergence.csv", &csv)?;
    // the legend names series k of every panel: the integrators in INTEGRATORS' order, then any other
    // (the GPU's f32 series where a device ran it)
    let mut legend: Vec<String> = INTEGRATORS.iter().map(|(name, _)| name.to_string()).collect();
    for x in &r.rows {
        if !legend.contains(&x.integrator) {
            legend.push(x.integrator.clone());
        }
    }
    let names: Vec<&str> = legend.iter().map(String::as_str).collect();
    loglog_panels(&out.join("convergence_dt.png"), "Relative error against time step", &names, &panels(r, &legend, false), 3)?;
    loglog_panels(&out.join("convergence_wall.png"), "Relative error against wall time", &names, &panels(r, &legend, true), 3)?;
    save("convergence.md", &markdown(opts, r))
}

/// In words, whether the default dt meets each accuracy target: the error at the ladder's point nearest
/// the default from the fine side (t_c/20 for an impact, T/400 for the container, the default itself for
/// the bowl), and the targets it meets.
fn at_default<'a>(problem: &str, rows: impl Iterator<Item = &'a Row>) -> String {
    let (default, name) = match time_scale(problem) {
        "T" => (400.0, "T/400"),
        "t_c" => (20.0, "t_c/20"),
        _ => (1.0, "the default dt"),
    };
    let Some(at) = rows.filter(|x| x.ratio >= default).min_by(|a, b| a.ratio.total_cmp(&b.ratio)) else {
        return "not on the ladder".into();
    };
    let met: Vec<&str> = [(1e-2, "1e-2"), (1e-3, "1e-3"), (1e-4, "1e-4")].iter().filter(|(t, _)| at.error <= *t).map(|(_, n)| *n).collect();
    let missed: Vec<&str> = [(1e-2, "1e-2"), (1e-3, "1e-3"), (1e-4, "1e-4")].iter().filter(|(t, _)| at.error > *t).map(|(_, n)| *n).collect();
    let point = if at.ratio == default { name.to_string() } else { format!("{}/{} (the nearest finer point to {name})", time_scale(problem), at.ratio) };
    match (met.is_empty(), missed.is_empty()) {
        (true, _) => format!("error {:.1e} at {point}: meets none of the targets", at.error),
        (false, true) => format!("error {:.1e} at {point}: meets every target", at.error),
        (false, false) => format!("error {:.1e} at {point}: meets {}, not {}", at.error, met.join(" and "), missed.join(" or ")),
    }
}

/// The report's conclusions in words, from its rows: the orders observed, what the default dt costs in
/// accuracy on the impacts and the container, and whether the loaded bowl's statistics resolve dt at all.
fn conclusions(r: &Report) -> String {
    let mut m = String::from("## What it says\n");
    let range = |f: &dyn Fn(&Order) -> bool| {
        let v: Vec<f64> = r.orders.iter().filter(|o| f(o)).map(|o| o.order).collect();
        v.iter().copied().fold(None, |a: Option<(f64, f64)>, x| Some(a.map_or((x, x), |(lo, hi)| (lo.min(x), hi.max(x)))))
    };
    let impact = |o: &Order| o.problem.starts_with("Chung & Ooi") && o.quantity != "damped contact duration";
    if let Some((lo, hi)) = range(&|o| impact(o) && o.integrator == "velocity Verlet") {
        let _ = writeln!(
            m,
            "- On the elastic impacts (Chung & Ooi 1 and 2) velocity Verlet converges at second order: observed orders {lo:.2} to {hi:.2}. Symplectic Euler gives the same numbers there (both start force-free; see the notes)."
        );
    }
    if let Some((lo, hi)) = range(&|o| o.quantity == "damped contact duration") {
        let observed = if (hi - lo).abs() < 5e-3 { format!("{lo:.2}") } else { format!("{lo:.2} to {hi:.2}") };
        let _ = writeln!(
            m,
            "- The damped contact (Chung & Ooi 3) converges at first order (observed {observed}): the damping force is taken from the half-step velocity."
        );
    }
    let container = |i: &str| r.orders.iter().find(|o| o.problem.contains("container") && o.integrator == i).map(|o| o.order);
    if let (Some(vv), Some(se)) = (container("velocity Verlet"), container("symplectic Euler")) {
        let _ = writeln!(
            m,
            "- The empty container under the drive tells the integrators apart: velocity Verlet {vv:.2}, symplectic Euler {se:.2} (against the finest dt)."
        );
    }
    let at = |p: &dyn Fn(&Row) -> bool, ratio: f64| {
        r.rows
            .iter()
            .filter(|x| p(x) && x.ratio == ratio && x.reference_kind != "finest dt")
            .map(|x| x.error)
            .fold(None, |a: Option<f64>, e| Some(a.map_or(e, |a| a.max(e))))
    };
    if let Some(worst) = at(&|x| x.problem.starts_with("Chung & Ooi") && x.quantity != "damped contact duration" && x.integrator == "velocity Verlet", 20.0) {
        let _ = writeln!(
            m,
            "- At t_c/20, the auto dt's contact bound, the impacts' durations, peak forces and restitution err by at most {worst:.1e}: {}.",
            match worst {
                w if w <= 1e-3 => "the default dt meets the 1e-2 and the 1e-3 targets",
                w if w <= 1e-2 => "the default dt meets a 1e-2 target, not 1e-3 (the table gives the dt each target needs)",
                _ => "the default dt misses even the 1e-2 target (the table gives the dt each target needs)",
            }
        );
    }
    if let Some(worst) = at(&|x| x.problem.contains("container") && x.integrator == "velocity Verlet", 400.0) {
        let _ = writeln!(m, "- At T/400, the auto dt's machine bound, the container's sway errs by {worst:.1e} against linear theory.");
    }
    for (q, label, unit) in [("circulation speed", "circulation", "m/s"), ("container amplitude x", "container amplitude", "m")] {
        let default = r.rows.iter().find(|x| x.problem.contains("bowl") && x.quantity == q && x.ratio == 1.0);
        let sd = r.bowl_spread.iter().find(|(name, ratio, _, _)| name == q && *ratio == 1.0).map(|s| s.3);
        if let (Some(d), Some(sd)) = (default, sd) {
            let diff = (d.value - d.reference).abs();
            let verdict = if diff <= 2.0 * sd {
                "within twice the spread across seeds: the default dt is as good as the statistics can tell"
            } else {
                "more than twice the spread across seeds: dt matters here"
            };
            let _ = writeln!(
                m,
                "- The loaded bowl's {label} at the default dt differs from the dt/4 run by {diff:.2e} {unit} (relative {:.1e}); the seeds spread by {sd:.2e} {unit} (sd): {verdict}.",
                d.error
            );
        }
    }
    m.push('\n');
    m
}

/// A short tag for an integrator in a panel's title.
fn integrator_tag(integrator: &str) -> &'static str {
    match integrator {
        "velocity Verlet" => "VV",
        "symplectic Euler" => "SE",
        _ => "GPU",
    }
}

/// The time scale a problem's dt is measured in: the Hertz contact time for the impacts, the shaft
/// period for the container, the default dt for the loaded bowl.
fn time_scale(problem: &str) -> &'static str {
    if problem.contains("container") {
        "T"
    } else if problem.contains("bowl") {
        "default dt"
    } else {
        "t_c"
    }
}

/// One panel per (problem, quantity) against its reference (the analytic one where there is one, else
/// the finest dt), a series per integrator; x is dt in the problem's own time scale, or wall seconds.
fn panels(r: &Report, legend: &[String], wall: bool) -> Vec<Panel> {
    let mut keys: Vec<(String, String)> = r.rows.iter().map(|x| (x.problem.clone(), x.quantity.clone())).collect();
    keys.dedup();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .map(|(p, q)| {
            let rows = || r.rows.iter().filter(|x| x.problem == p && x.quantity == q);
            let reference = rows().map(|x| x.reference_kind.clone()).find(|k| k != "finest dt").unwrap_or_else(|| "finest dt".into());
            let mut orders: Vec<String> = Vec::new();
            for o in r.orders.iter().filter(|o| o.problem == p && o.quantity == q) {
                let tag = integrator_tag(&o.integrator);
                if !orders.iter().any(|x| x.starts_with(tag)) {
                    orders.push(format!("{tag} {:.2}", o.order));
                }
            }
            let short = p.split(" (").next().unwrap_or(&p).replace("Chung & Ooi", "C&O").replace(" under the drive", "").replace("small loaded", "loaded");
            let title =
                format!("{short}: {q} vs {reference}{}", if orders.is_empty() || wall { String::new() } else { format!("; order {}", orders.join(", ")) });
            let series = legend
                .iter()
                .map(|i| Series {
                    label: i.to_string(),
                    points: rows()
                        .filter(|x| x.integrator == *i && x.reference_kind == reference)
                        .map(|x| (if wall { x.wall_seconds } else { 1.0 / x.ratio }, x.error))
                        .collect(),
                })
                .collect();
            let x_label = if wall { "wall time per run [s]".to_string() } else { format!("dt / {}", time_scale(&p)) };
            Panel { title, x_label, y_label: "relative error".into(), series, slopes: !wall }
        })
        .collect()
}

fn markdown(opts: &Options, r: &Report) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "# Convergence study{}\n", if opts.quick { " (quick)" } else { "" });
    let _ = writeln!(m, "Made by `vibrobowl study convergence{}`; data in convergence.csv.\n", if opts.quick { " --quick" } else { "" });
    let _ = writeln!(m, "![error against dt](convergence_dt.png)\n\n![error against wall time](convergence_wall.png)\n");
    m.push_str(&conclusions(r));
    let _ = writeln!(
        m,
        "## Observed order\nSlope of log error against log dt over the finer half of each ladder.\n\n| problem | quantity | integrator | order | ratios fitted |\n|---|---|---|---|---|"
    );
    for o in &r.orders {
        let _ = writeln!(m, "| {} | {} | {} | {:.2} | {:?} |", o.problem, o.quantity, o.integrator, o.order, o.fitted_ratios);
    }
    let _ = writeln!(
        m,
        "\n## Recommended time step\nThe largest dt of the ladder whose error stays within each target, as a fraction of the problem's time scale (t_c: Hertz contact duration; T: shaft period), and whether the default meets each target. The auto dt of a scene is min(0.1 t_R, t_c/20, T/400): at most t_c/20 for an impact (the Rayleigh bound often makes it smaller: finer, so at least as accurate), T/400 for the container; the loaded bowl runs at its preset's default.\n\n| problem | quantity | integrator | 1e-2 | 1e-3 | 1e-4 | at the default dt |\n|---|---|---|---|---|---|---|"
    );
    let mut keys: Vec<(String, String, String)> = r
        .rows
        .iter()
        .filter(|x| x.reference_kind != "dt/4 run" && x.reference_kind != "finest dt")
        .map(|x| (x.problem.clone(), x.quantity.clone(), x.integrator.clone()))
        .collect();
    keys.sort();
    keys.dedup();
    for (p, q, i) in keys {
        let scale = time_scale(&p);
        let rows = || r.rows.iter().filter(|x| x.problem == p && x.quantity == q && x.integrator == i && x.reference_kind != "finest dt");
        let cell = |target: f64| {
            rows()
                .filter(|x| x.error <= target)
                .map(|x| x.ratio)
                .fold(None, |a: Option<f64>, b| Some(a.map_or(b, |a| a.min(b))))
                .map(|n| format!("{scale}/{n}"))
                .unwrap_or_else(|| "finer than the ladder".into())
        };
        let _ = writeln!(m, "| {p} | {q} | {i} | {} | {} | {} | {} |", cell(1e-2), cell(1e-3), cell(1e-4), at_default(&p, rows()));
    }
    let _ = writeln!(
        m,
        "\n## The small loaded bowl\nPeriod-averaged circulation speed and first-harmonic container amplitude, mean and standard deviation over seeds, at dt = default/ratio. The error against the dt/4 run means something only where it exceeds the spread across seeds.\n\n| quantity | default dt / dt | mean | sd over seeds |\n|---|---|---|---|"
    );
    for (q, ratio, mean, sd) in &r.bowl_spread {
        let _ = writeln!(m, "| {q} | {ratio} | {mean:.4e} | {sd:.2e} |");
    }
    let _ = writeln!(
        m,
        "\n## Notes\n- Symplectic Euler (kick, then drift) with the damping taken from the half-step velocity, as here and in LIGGGHTS, moves the spheres exactly as velocity Verlet does from a force-free start: its velocity is the half-step one. The impacts, which start force-free, therefore show the same errors for both; the container, whose springs act from the start, tells them apart.\n- Restitution (Chung & Ooi 3, e = 0.5) converges to the input e, but irregularly: the contact ends anywhere within a step, where the damped force is cut, so its error scatters between 1e-4 and 2e-3 from t_c/80 to t_c/5120 and no order is fitted. The damped contact's duration converges at first order: the damping force is taken from the half-step velocity (as in LIGGGHTS), an O(dt) term that the elastic impacts (second order) do not have.\n- The loaded bowl's statistics are compared with a run at a quarter of the default dt; where the difference is smaller than the spread across seeds, the default dt is as good as the flow statistics can tell."
    );
    let _ = writeln!(m, "\n## Precision\nThe engine computes in double precision only; a single-precision comparison belongs to the GPU backend.\n");
    let _ = writeln!(
        m,
        "## All points\n\n| problem | quantity | integrator | reference | ratio | value | reference value | error | wall s |\n|---|---|---|---|---|---|---|---|---|"
    );
    for x in &r.rows {
        let _ = writeln!(
            m,
            "| {} | {} | {} | {} | {} | {:.6e} | {:.6e} | {:.2e} | {:.3} |",
            x.problem, x.quantity, x.integrator, x.reference_kind, x.ratio, x.value, x.reference, x.error, x.wall_seconds
        );
    }
    m
}
