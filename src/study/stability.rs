//! `vibrobowl study stability`: a matrix of stiff and extreme cases, each run and classified.
//!
//! Two base scenes: a bed of media settling in a fixed box (presets/box-settle.toml with its shaking
//! removed, so energy can only leave it) and the small bowl under its drive (presets/bowl-small.toml).
//! Each case changes one thing: Young's modulus 1e5 to 2e11 Pa, restitution 0 (beta = -1), 0.01 and 1,
//! friction 0 to 10, rolling resistance, a 1:5 size ratio, media started 10 % overlapped, phase angle 0 to
//! 180 degrees, shaft speed up to 2x, and dt at 0.5, 1, 2 and 5 times the stability limit.
//!
//! Outcome of a case: `stable` (ran to the end, every state finite), `caught` (a guard stopped it, with
//! the step, time and named cause) or `corrupt` (a non-finite state got past the guards, or the run failed
//! otherwise): never acceptable. Every physically valid case with auto dt, and dt up to the limit, is
//! expected stable; beyond the limit, stable or caught.
//!
//! Driven cases are measured over the spin (from its start, the drive on): energy rise, largest overlap,
//! and the energy balance of media and container against the drive's and dampers' work and the contacts'
//! dissipation (a stable driven case is one whose balance closes).
//!
//! Reported per case: energy rise (the largest increase of kinetic + gravitational + elastic contact
//! energy above its start, in units of the media's weight times their mean diameter, M g d: a settling
//! bed must not gain energy; the driven bowl does, from its drive), the largest overlap over radius, and
//! for a caught case when and why.

use crate::error::{Error, Result};
use crate::runner::{build_stepper, build_world};
use crate::scene::Scene;
use crate::scene::raw::RawWall;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct Options {
    pub out: PathBuf,
    pub quick: bool,
    pub presets: PathBuf,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Expect {
    Stable,
    StableOrCaught,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Stable,
    Caught { step: u64, time: f64, steps_run: u64, cause: String },
    Corrupt(String),
}

impl Outcome {
    pub fn label(&self) -> &'static str {
        match self {
            Outcome::Stable => "stable",
            Outcome::Caught { .. } => "caught",
            Outcome::Corrupt(_) => "CORRUPT",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub name: String,
    pub group: &'static str,
    pub expect: Expect,
    pub outcome: Outcome,
    pub dt: f64,
    pub dt_limit: f64,
    pub steps: u64,
    /// Largest rise of the total energy above its start, over M g d (see the module header).
    pub energy_rise: f64,
    pub max_overlap_ratio: f64,
    /// Change of the media's energy (as in `energy_rise`) from the start of the measure to the end, over
    /// M g d: what the bed lost settling (friction and damping at work), or the driven bed's gain.
    pub energy_change: f64,
    /// Whether the scene is driven (the energy rise then comes from the drive).
    pub driven: bool,
    /// A driven case's energy balance over the spin: the change of the media's and the container's
    /// mechanical energy minus the drive's and dampers' work plus what the contacts dissipated, over the
    /// drive's work (0: the balance closes). `None` for an undriven case or one stopped early.
    pub balance_error: Option<f64>,
    /// Work the drive did over the spin [J] (0 undriven).
    pub drive_work: f64,
    pub wall_seconds: f64,
}

impl Case {
    pub fn as_expected(&self) -> bool {
        matches!((&self.outcome, self.expect), (Outcome::Stable, _) | (Outcome::Caught { .. }, Expect::StableOrCaught))
    }
}

#[derive(Debug, Clone, Default)]
pub struct Report {
    pub cases: Vec<Case>,
}

#[derive(Clone, Copy)]
enum Base {
    Bed,
    Bowl,
}

struct Spec {
    name: String,
    group: &'static str,
    base: Base,
    set: Vec<String>,
    /// dt as a multiple of the stability limit (with allow_unstable).
    dt_multiple: Option<f64>,
    /// Start with neighbours overlapping by this fraction of the radius.
    overlap: Option<f64>,
    expect: Expect,
}

fn spec(name: impl Into<String>, group: &'static str, base: Base, set: &[&str]) -> Spec {
    Spec { name: name.into(), group, base, set: set.iter().map(|s| s.to_string()).collect(), dt_multiple: None, overlap: None, expect: Expect::Stable }
}

fn specs(quick: bool) -> Vec<Spec> {
    let mut v = Vec::new();
    let moduli: &[f64] = if quick { &[1e5, 1e7, 1e9, 2e11] } else { &[1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 2e11] };
    for &e in moduli {
        let a = format!("materials[0].young_modulus={e:e}");
        let b = format!("materials[1].young_modulus={e:e}");
        v.push(spec(format!("Young's modulus {e:.0e} Pa"), "stiffness", Base::Bed, &[&a, &b]));
    }
    for e in [0.0, 0.01, 1.0] {
        let a = format!("materials[0].restitution={e}");
        let b = format!("materials[1].restitution={e}");
        v.push(spec(format!("restitution {e}"), "restitution", Base::Bed, &[&a, &b]));
    }
    for mu in [0.0, 0.35, 1.0, 10.0] {
        let a = format!("materials[0].friction={mu}");
        let b = format!("materials[1].friction={mu}");
        v.push(spec(format!("friction {mu}"), "friction", Base::Bed, &[&a, &b]));
    }
    v.push(spec(
        "rolling resistance (EPSD, 0.1)",
        "rolling",
        Base::Bed,
        &["contact.rolling=\"epsd\"", "materials[0].rolling_friction=0.1", "materials[1].rolling_friction=0.1"],
    ));
    v.push(spec(
        "rolling resistance (CDT, 0.1)",
        "rolling",
        Base::Bed,
        &["contact.rolling=\"cdt\"", "materials[0].rolling_friction=0.1", "materials[1].rolling_friction=0.1"],
    ));
    v.push(spec("size ratio 1:5 (1-5 mm)", "sizes", Base::Bed, &["fill.radius_min=0.001", "fill.radius_max=0.005"]));
    let mut s = spec("media started 10 % overlapped", "start", Base::Bed, &["fill.radius_min=0.005", "fill.radius_max=0.005", "fill.lattice_jitter=0.0"]);
    s.overlap = Some(0.1);
    v.push(s);
    let phases: &[f64] = if quick { &[0.0, 90.0, 180.0] } else { &[0.0, 45.0, 67.0, 90.0, 135.0, 180.0] };
    for &p in phases {
        let a = format!("drive.phase_deg={p}");
        v.push(spec(format!("phase angle {p} deg"), "phase", Base::Bowl, &[&a]));
    }
    let speeds: &[f64] = if quick { &[2.0, 3.0] } else { &[1.5, 2.0, 3.0] };
    for &k in speeds {
        let a = format!("drive.omega={}", 146.9 * k);
        v.push(spec(format!("shaft speed {k}x"), "speed", Base::Bowl, &[&a]));
    }
    // the extremes again with the drive on: what the operating point does to them
    for e in [0.0, 1.0] {
        let a = format!("materials[0].restitution={e}");
        let b = format!("materials[1].restitution={e}");
        v.push(spec(format!("restitution {e}, driven"), "driven extremes", Base::Bowl, &[&a, &b]));
    }
    v.push(spec(
        "friction 10, driven",
        "driven extremes",
        Base::Bowl,
        &["materials[0].friction=10.0", "materials[1].friction=10.0", "material_pairs[0].friction=10.0"],
    ));
    if !quick {
        v.push(spec("Young's modulus 2e11 Pa, driven", "driven extremes", Base::Bowl, &["materials[0].young_modulus=2e11", "materials[1].young_modulus=2e11"]));
    }
    for k in [0.5, 0.9, 1.0, 1.1, 2.0, 5.0, 20.0, 50.0] {
        let mut s = spec(format!("dt {k} x the limit"), "dt", Base::Bed, &[]);
        s.dt_multiple = Some(k);
        if k > 1.0 {
            s.expect = Expect::StableOrCaught;
        }
        v.push(s);
    }
    v
}

/// A case's scene: its base preset shorter when quick and the case's own `--set` values (so a case can be
/// rerun from the command line), the bed without its shaking (energy can only leave it), and the case's dt.
fn case_scene(opts: &Options, s: &Spec) -> Result<Scene> {
    let (file, mut set): (&str, Vec<String>) = match (s.base, opts.quick) {
        (Base::Bed, true) => ("box-settle.toml", vec!["fill.count=150".into(), "fill.settle_time=0.08".into(), "duration=0.02".into()]),
        (Base::Bed, false) => ("box-settle.toml", vec!["fill.count=400".into(), "fill.settle_time=0.3".into(), "duration=0.1".into()]),
        (Base::Bowl, true) => {
            ("bowl-small.toml", vec!["fill.count=150".into(), "fill.settle_time=0.1".into(), "duration=0.1".into(), "drive.ramp_time=0.02".into()])
        }
        (Base::Bowl, false) => ("bowl-small.toml", vec!["fill.settle_time=0.3".into(), "duration=0.5".into(), "drive.ramp_time=0.1".into()]),
    };
    set.extend(s.set.iter().cloned());
    let bed = matches!(s.base, Base::Bed);
    let scene = Scene::load(&opts.presets.join(file), &set)?.edited(|raw| {
        if let (true, Some(RawWall::BoxMesh { motion, .. } | RawWall::Plane { motion, .. } | RawWall::Bowl { motion, .. } | RawWall::Mesh { motion, .. })) =
            (bed, raw.walls.first_mut())
        {
            *motion = None;
        }
        Ok(())
    })?;
    match s.dt_multiple {
        Some(k) => scene.edited(|raw| {
            raw.time_step.fix_dt(k * scene.time_step.limit);
            Ok(())
        }),
        None => Ok(scene),
    }
}

fn run_case(opts: &Options, s: &Spec) -> Result<Case> {
    let started = Instant::now();
    let scene = case_scene(opts, s)?;
    let mut world = build_world(&scene)?;
    if let Some(f) = s.overlap {
        // squeeze the lattice about its lowest layer until neighbours overlap by f of the radius
        let p = &mut world.particles;
        let r = p.radius[0];
        let spacing = scene.fill.map(|f| f.lattice_spacing).unwrap_or(2.2 * r);
        let k = (2.0 * r - f * r) / spacing;
        let z0 = p.pos.iter().map(|x| x.z).fold(f64::MAX, f64::min);
        let c = p.pos.iter().fold(glam::DVec3::ZERO, |a, &b| a + b) / p.len() as f64;
        for x in &mut p.pos {
            *x = glam::DVec3::new(c.x + (x.x - c.x) * k, c.y + (x.y - c.y) * k, z0 + (x.z - z0) * k);
        }
    }
    let driven = !matches!(scene.machine, crate::machine::Machine::Fixed);
    let mut st = build_stepper(&scene, world, 1);
    let mut balance = Balance::default();
    let dt = st.dt();
    let settle = scene.fill.map(|f| f.settle_time).unwrap_or(0.0);
    let total = ((settle + scene.duration) / dt).round() as u64;
    let spin_at = (settle / dt).round() as u64;
    let chunk = (total / 200).max(scene.guard.check_every);
    let w = st.world();
    let scale = w.particles.total_mass() * scene.gravity.length() * 2.0 * w.particles.radius.iter().sum::<f64>() / w.particles.len().max(1) as f64;
    let energy = |st: &dyn crate::step::Stepper| {
        let w = st.world();
        let (t, r) = w.particles.kinetic_energy();
        t + r + w.particles.potential_energy(w.gravity) + st.contact_elastic_energy()
    };
    // the reference energy after one step: before it the neighbour list is empty, and the elastic
    // energy of contacts present at the start (the overlapped case) would be missed
    let mut outcome = Outcome::Stable;
    if let Err(e) = st.step_n(1) {
        outcome = Outcome::Corrupt(format!("the first step failed: {e}"));
    }
    let e0 = energy(st.as_ref());
    let (mut rise, mut overlap) = (0.0f64, 0.0f64);
    let mut done = if outcome == Outcome::Stable { 1 } else { total };
    let mut spun = spin_at == 0;
    // a driven case is about its operating point: measured over the spin, from its start
    let (mut e_from, mut measured) = (e0, !driven);
    if spun {
        st.machine_mut().start_spin(0.0);
        (e_from, measured) = (energy(st.as_ref()), true);
        balance.start(st.as_mut());
    }
    while done < total {
        let n = chunk.min(total - done).min(if spun { u64::MAX } else { spin_at - done }).max(1);
        match st.step_n(n) {
            Ok(()) => {}
            Err(Error::BlowUp { time, step, cause, .. }) => {
                outcome = Outcome::Caught { step, time, steps_run: step, cause };
                break;
            }
            Err(e) => {
                outcome = Outcome::Corrupt(format!("{e}"));
                break;
            }
        }
        done += n;
        let w = st.world();
        let finite = w.particles.pos.iter().chain(&w.particles.vel).chain(&w.particles.omega).all(|v| v.is_finite());
        if !finite {
            outcome = Outcome::Corrupt(format!("a non-finite state at step {} got past the guards", w.step));
            break;
        }
        if measured {
            overlap = overlap.max(st.stats().max_overlap_ratio);
            rise = rise.max((energy(st.as_ref()) - e_from) / scale);
        }
        if !spun && done >= spin_at {
            let t = st.world().time;
            st.machine_mut().start_spin(t);
            spun = true;
            if driven {
                (e_from, measured) = (energy(st.as_ref()), true);
                balance.start(st.as_mut());
            }
        }
    }
    let balance_error = (driven && outcome == Outcome::Stable).then(|| balance.error(st.as_ref())).flatten();
    let energy_change = (energy(st.as_ref()) - e_from) / scale;
    Ok(Case {
        name: s.name.clone(),
        group: s.group,
        expect: s.expect,
        outcome,
        dt,
        dt_limit: scene.time_step.limit,
        steps: st.world().step,
        energy_rise: rise,
        max_overlap_ratio: overlap,
        energy_change,
        driven,
        balance_error,
        drive_work: balance.drive_work(st.as_ref()),
        wall_seconds: started.elapsed().as_secs_f64(),
    })
}

/// The energy balance of a driven run over its spin: media and container mechanical energy, drive and
/// damper work (the container's own sums), and the contacts' dissipation (the surface accounts: the
/// walls' damping and tangential work, and the media-media contacts').
#[derive(Default)]
struct Balance {
    /// Mechanical energy, drive work and damper work at the spin's start [J].
    at_start: Option<(f64, f64, f64)>,
}

impl Balance {
    /// Everything's mechanical energy: the media's kinetic, gravitational and elastic contact energy, and
    /// the container's kinetic, spring and gravitational energy [J].
    fn mechanical(st: &dyn crate::step::Stepper) -> f64 {
        let w = st.world();
        let (t, r) = w.particles.kinetic_energy();
        let media = t + r + w.particles.potential_energy(w.gravity) + st.contact_elastic_energy();
        let container = w.machine.container().map_or(0.0, |c| c.kinetic_energy() + c.spring_energy() - c.mass * w.gravity.dot(c.position));
        media + container
    }

    fn works(st: &dyn crate::step::Stepper) -> (f64, f64) {
        st.world().machine.container().map_or((0.0, 0.0), |c| (c.drive_work, c.damper_work))
    }

    fn start(&mut self, st: &mut dyn crate::step::Stepper) {
        st.record_surfaces(true);
        let (drive, damper) = Self::works(st);
        self.at_start = Some((Self::mechanical(st), drive, damper));
    }

    fn drive_work(&self, st: &dyn crate::step::Stepper) -> f64 {
        self.at_start.map_or(0.0, |(_, d0, _)| Self::works(st).0 - d0)
    }

    /// (change of mechanical energy - drive work - damper work + dissipation) / |drive work|.
    fn error(&self, st: &dyn crate::step::Stepper) -> Option<f64> {
        let (e0, d0, p0) = self.at_start?;
        let acc = st.surfaces()?;
        let walls: f64 = (0..acc.walls.len()).map(|w| acc.wall_total(w)).map(|c| c.dissipated_normal_work + c.tangential_work).sum();
        let dissipated = walls + acc.media_contact_work;
        let (drive, damper) = Self::works(st);
        let (drive, damper) = (drive - d0, damper - p0);
        (drive.abs() > 0.0).then(|| (Self::mechanical(st) - e0 - drive - damper + dissipated) / drive.abs())
    }
}

/// The report's conclusions in words, from the cases: how many came out as expected (and which did
/// not), which the guards caught and why, how closely the driven energy balances closed, and the largest
/// overlap a stable case reached.
fn conclusions(cases: &[Case]) -> String {
    let mut m = String::from("\n## What it says\n");
    let count = |f: &dyn Fn(&Case) -> bool| cases.iter().filter(|c| f(c)).count();
    let (stable, caught, corrupt) = (
        count(&|c| c.outcome == Outcome::Stable),
        count(&|c| matches!(c.outcome, Outcome::Caught { .. })),
        count(&|c| matches!(c.outcome, Outcome::Corrupt(_))),
    );
    let unexpected: Vec<&str> = cases.iter().filter(|c| !c.as_expected()).map(|c| c.name.as_str()).collect();
    let _ = writeln!(
        m,
        "- {} cases: {stable} stable, {caught} caught by a guard, {corrupt} corrupt; {}.",
        cases.len(),
        if unexpected.is_empty() { "every one as expected".to_string() } else { format!("not as expected: {}", unexpected.join(", ")) }
    );
    for c in cases {
        if let Outcome::Caught { step, cause, .. } = &c.outcome {
            let _ = writeln!(m, "- {} was caught at step {step}: {}.", c.name, cause.split(['\n', ':']).next().unwrap_or(cause));
        }
    }
    let balances: Vec<(f64, &str)> =
        cases.iter().filter(|c| c.outcome == Outcome::Stable).filter_map(|c| c.balance_error.map(|b| (b.abs(), c.name.as_str()))).collect();
    if let Some((worst, name)) = balances.iter().copied().fold(None, |a: Option<(f64, &str)>, b| Some(a.map_or(b, |a| if b.0 > a.0 { b } else { a }))) {
        // a balance that closes to 1 % is the study's criterion for a driven case that gained nothing
        let verdict = if worst <= 0.01 { "none gains energy it was not given" } else { "one does not close: read its row" };
        let _ = writeln!(
            m,
            "- Every stable driven case's energy balance (drive and damper work against the change of mechanical energy and the contacts' dissipation) closes within {:.2} % of the drive's work ({} cases; the loosest: {name}): {verdict}.",
            100.0 * worst,
            balances.len()
        );
    }
    if let Some(c) = cases.iter().filter(|c| c.outcome == Outcome::Stable).max_by(|a, b| a.max_overlap_ratio.total_cmp(&b.max_overlap_ratio)) {
        let _ = writeln!(m, "- The largest overlap in a stable case is {:.3} R ({}), under the overlap guard's 0.5 R.", c.max_overlap_ratio, c.name);
    }
    m
}

/// Runs every case and writes stability.csv and stability.md to `opts.out`.
pub fn run(opts: &Options) -> Result<Report> {
    std::fs::create_dir_all(&opts.out).map_err(|source| Error::Output { path: opts.out.clone(), source })?;
    let mut report = Report::default();
    for s in specs(opts.quick) {
        let case = match run_case(opts, &s) {
            Ok(c) => c,
            // a scene that does not build is a finding too: recorded, not fatal to the study
            Err(e) => Case {
                name: s.name.clone(),
                group: s.group,
                expect: s.expect,
                outcome: Outcome::Corrupt(format!("the case did not build: {e}")),
                dt: 0.0,
                dt_limit: 0.0,
                steps: 0,
                energy_rise: 0.0,
                max_overlap_ratio: 0.0,
                energy_change: 0.0,
                driven: false,
                balance_error: None,
                drive_work: 0.0,
                wall_seconds: 0.0,
            },
        };
        report.cases.push(case);
    }
    let mut csv = String::from(
        "case,group,expected,outcome,dt,dt_limit,steps,energy_rise_mgd,max_overlap_ratio,driven,caught_step,caught_time,cause,wall_seconds,balance_error,drive_work_j,energy_change_mgd\n",
    );
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Stability study{}\n\nMade by `vibrobowl study stability{}`; data in stability.csv. See src/study/stability.rs for the cases and the measures.\n",
        if opts.quick { " (quick)" } else { "" },
        if opts.quick { " --quick" } else { "" }
    );
    let _ = writeln!(
        md,
        "Driven cases (the small bowl under its drive) are measured over the spin, from its start; their energy balance is the change of\n\
         the media's and the container's mechanical energy, minus the drive's and the dampers' work, plus the contacts' dissipation, over the drive's work.\n\n\
         | case | expected | outcome | dt [s] | dt / limit | steps | energy rise [M g d] | energy change [M g d] | max overlap / R | energy balance error | when and why caught |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for c in &report.cases {
        let expected = match c.expect {
            Expect::Stable => "stable",
            Expect::StableOrCaught => "stable or caught",
        };
        let (step, time, cause) = match &c.outcome {
            Outcome::Caught { step, time, cause, .. } => (step.to_string(), format!("{time:.4e}"), cause.clone()),
            Outcome::Corrupt(e) => (String::new(), String::new(), e.clone()),
            Outcome::Stable => (String::new(), String::new(), String::new()),
        };
        let _ = writeln!(
            csv,
            "\"{}\",{},{},{},{:e},{:e},{},{:e},{:e},{},{},{},\"{}\",{:.3},{},{:e},{:e}",
            c.name.replace('"', "'"),
            c.group,
            expected,
            c.outcome.label(),
            c.dt,
            c.dt_limit,
            c.steps,
            c.energy_rise,
            c.max_overlap_ratio,
            c.driven,
            step,
            time,
            cause.replace('"', "'"),
            c.wall_seconds,
            c.balance_error.map(|b| format!("{b:e}")).unwrap_or_default(),
            c.drive_work,
            c.energy_change
        );
        let why = if step.is_empty() { cause.clone() } else { format!("step {step}, t = {time} s: {cause}") };
        let rise = if c.driven { format!("{:.3} (driven)", c.energy_rise) } else { format!("{:.2e}", c.energy_rise) };
        let _ = writeln!(
            md,
            "| {} | {} | {}{} | {:.3e} | {:.2} | {} | {} | {:.3e} | {:.3} | {} | {} |",
            c.name,
            expected,
            c.outcome.label(),
            if c.as_expected() { "" } else { " (NOT AS EXPECTED)" },
            c.dt,
            c.dt / c.dt_limit.max(1e-300),
            c.steps,
            rise,
            c.energy_change,
            c.max_overlap_ratio,
            c.balance_error.map(|b| format!("{:.2} %", 100.0 * b)).unwrap_or_else(|| "-".into()),
            why
        );
    }
    md.push_str(&conclusions(&report.cases));
    let save = |name: &str, text: &str| std::fs::write(opts.out.join(name), text).map_err(|source| Error::Output { path: opts.out.join(name), source });
    save("stability.csv", &csv)?;
    save("stability.md", &md)?;
    Ok(report)
}
