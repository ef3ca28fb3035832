//! Operating-condition sweeps: a sweep file names a base scene and the keys to vary; each point is an
//! ordinary headless run with `--set` overrides in its own folder. Points run locally in a bounded pool
//! of worker processes, or on Slurm as one job array ([`slurm`]). A point that fails is recorded with
//! its cause and the others go on; a rerun skips the points already finished; `collect` gathers
//! whatever has finished into results.csv, results.md and a PNG plot.
//!
//! Layout of a sweep folder: `plan.json` (the points), `fill/` (the shared fill, when asked),
//! `points/pNNNN/` (each point's run: summary.json, timeseries.csv, ..., log.txt), `results.*`.

pub mod slurm;

use crate::error::{Error, Result};
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A sweep file, as written.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// The base scene, relative to the sweep file.
    pub base: PathBuf,
    /// Simulated seconds of spinning per point (default: the scene's duration).
    pub duration: Option<f64>,
    /// Overrides applied to every point.
    #[serde(default)]
    pub set: Vec<String>,
    /// The keys to vary.
    #[serde(default)]
    pub vary: Vec<Vary>,
    #[serde(default)]
    pub sample: Sample,
    /// Runs of each point with seeds seed, seed + 1, ... (the scene's seed key).
    #[serde(default = "one")]
    pub repeats: u32,
    /// First seed (default: the scene's).
    pub seed: Option<u64>,
    /// Fill once with the base scene, and start every point from that settled state.
    #[serde(default)]
    pub shared_fill: bool,
    /// With `shared_fill`: each point lets the shared bed settle again under its own values before its
    /// spin (`run --resettle`), for varied keys that change the settled bed (stiffness, friction).
    #[serde(default)]
    pub resettle: bool,
    /// Worker processes for local runs.
    #[serde(default = "one")]
    pub workers: u32,
    /// Threads per point.
    #[serde(default = "one")]
    pub threads: u32,
    #[serde(default)]
    pub slurm: slurm::SlurmSpec,
    /// The default plot: an output against the first varied key, one line per value of the second.
    pub plot: Option<String>,
}

fn one() -> u32 {
    1
}

/// One varied key: a list of values, or a range.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Vary {
    pub key: String,
    /// Keys set to the same value as `key` at every point (one modulus for every material).
    #[serde(default)]
    pub also: Vec<String>,
    pub values: Option<Vec<toml::Value>>,
    pub range: Option<Range>,
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    pub from: f64,
    pub to: f64,
    /// Grid points from `from` to `to` inclusive (grid sampling).
    pub steps: Option<u32>,
}

#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sample {
    #[serde(default)]
    pub mode: SampleMode,
    /// Points of a random or Latin-hypercube sample.
    pub points: Option<u32>,
    #[serde(default)]
    pub seed: u64,
}

#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SampleMode {
    #[default]
    Grid,
    Random,
    LatinHypercube,
}

/// One point of the plan.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Point {
    pub id: String,
    /// (key, value as TOML text) of the varied keys.
    pub inputs: Vec<(String, String)>,
    pub seed: Option<u64>,
}

/// The plan of a sweep: what every point runs, written to DIR/plan.json.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plan {
    pub sweep_file: PathBuf,
    /// The base scene (absolute).
    pub base: PathBuf,
    pub duration: Option<f64>,
    pub set: Vec<String>,
    pub shared_fill: bool,
    #[serde(default)]
    pub resettle: bool,
    pub threads: u32,
    pub keys: Vec<String>,
    /// The keys each varied key sets too (`Vary::also`), in the order of `keys`.
    #[serde(default)]
    pub also: Vec<Vec<String>>,
    pub points: Vec<Point>,
    pub plot: Option<String>,
}

fn bad(key: &str, value: impl std::fmt::Display, problem: impl Into<String>, fix: impl Into<String>) -> Error {
    Error::invalid(key, value, problem, fix)
}

fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("\"{s}\""),
        other => other.to_string(),
    }
}

impl SweepFile {
    pub fn load(path: &Path) -> Result<(SweepFile, PathBuf)> {
        let text = crate::io::read_text(path)?;
        let table: toml::Table = toml::from_str(&text).map_err(|e| Error::Toml { origin: path.display().to_string(), message: e.to_string() })?;
        let sweep: SweepFile = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let key = e.path().to_string();
            bad(&key, "(as written)", e.into_inner().to_string(), "use the keys of a sweep file (presets/sweeps/ has examples)")
        })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok((sweep, dir))
    }

    /// The points, in a fixed order (deterministic for a given file).
    pub fn plan(&self, sweep_path: &Path, dir: &Path) -> Result<Plan> {
        let base = dir.join(&self.base);
        let base = base.canonicalize().map_err(|source| Error::Io { path: base.clone(), source })?;
        if self.repeats == 0 || self.workers == 0 || self.threads == 0 {
            return Err(bad("repeats/workers/threads", 0, "must be at least 1", "remove the key or give 1 or more"));
        }
        if self.resettle && !self.shared_fill {
            return Err(bad(
                "resettle",
                true,
                "re-settles a shared fill, and this sweep fills each point itself",
                "add shared_fill = true, or remove resettle",
            ));
        }
        // each varied key's values as TOML text (grid) or its interval (sampling)
        type Column = (String, Option<Vec<String>>, Option<(f64, f64)>);
        let mut columns: Vec<Column> = Vec::new();
        for (k, v) in self.vary.iter().enumerate() {
            let key = format!("vary[{k}]");
            match (&v.values, &v.range) {
                (Some(values), None) if !values.is_empty() => columns.push((v.key.clone(), Some(values.iter().map(value_text).collect()), None)),
                (None, Some(r)) if r.from.is_finite() && r.to.is_finite() => {
                    let grid = match (self.sample.mode, r.steps) {
                        (SampleMode::Grid, Some(n)) if n as usize > MAX_POINTS => {
                            let fix = format!("give at most {MAX_POINTS} steps (a sweep holds at most {MAX_POINTS} points)");
                            return Err(bad(&format!("{key}.range.steps"), n, "too many points for one sweep", &fix));
                        }
                        (SampleMode::Grid, Some(n)) if n >= 1 => Some(
                            (0..n)
                                .map(|i| if n == 1 { r.from } else { r.from + (r.to - r.from) * i as f64 / (n - 1) as f64 })
                                .map(|x| format!("{x}"))
                                .collect(),
                        ),
                        (SampleMode::Grid, _) => {
                            return Err(bad(
                                &format!("{key}.range.steps"),
                                "(missing)",
                                "a grid over a range needs its number of steps",
                                "give range = { from = .., to = .., steps = N }",
                            ));
                        }
                        _ => None,
                    };
                    columns.push((v.key.clone(), grid, Some((r.from, r.to))));
                }
                _ => {
                    return Err(bad(
                        &key,
                        &v.key,
                        "give either a non-empty values list or a finite range",
                        "write values = [..] or range = { from = .., to = .., steps = N }",
                    ));
                }
            }
        }
        // every point is planned in memory and run as its own process: bounded before anything is made
        let per_row = self.repeats as usize;
        let rows_wanted = match self.sample.mode {
            SampleMode::Grid => columns.iter().try_fold(1usize, |n, c| n.checked_mul(c.1.as_ref().map_or(1, Vec::len))),
            _ => Some(self.sample.points.unwrap_or(0) as usize),
        };
        if rows_wanted.and_then(|n| n.checked_mul(per_row)).is_none_or(|n| n > MAX_POINTS) {
            let fix = format!("sweep at most {MAX_POINTS} points (values x repeats); split a larger study into several sweeps");
            return Err(bad("vary", format!("{rows_wanted:?} x {per_row} repeats"), "too many points for one sweep", &fix));
        }
        let rows: Vec<Vec<String>> = match self.sample.mode {
            SampleMode::Grid => {
                let mut rows = vec![Vec::new()];
                for (_, values, _) in &columns {
                    let values = values.as_ref().expect("grid values");
                    rows = rows.iter().flat_map(|r| values.iter().map(move |v| [r.clone(), vec![v.clone()]].concat())).collect();
                }
                rows
            }
            mode => {
                let n = self.sample.points.filter(|&n| n > 0).ok_or_else(|| {
                    bad("sample.points", "(missing)", "a random or Latin-hypercube sample needs its number of points", "give sample.points = N")
                })? as usize;
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.sample.seed);
                let mut rows = vec![Vec::new(); n];
                for (_, values, interval) in &columns {
                    // u in [0, 1) per point: independent (random) or one per stratum, shuffled (LHS)
                    let mut u: Vec<f64> = match mode {
                        SampleMode::LatinHypercube => (0..n).map(|i| (i as f64 + rng.random_range(0.0..1.0)) / n as f64).collect(),
                        _ => (0..n).map(|_| rng.random_range(0.0..1.0)).collect(),
                    };
                    if mode == SampleMode::LatinHypercube {
                        for i in (1..n).rev() {
                            let j = rng.random_range(0..=i);
                            u.swap(i, j);
                        }
                    }
                    for (row, u) in rows.iter_mut().zip(u) {
                        row.push(match (values, interval) {
                            (_, Some((a, b))) => format!("{}", a + (b - a) * u),
                            (Some(v), None) => v[((u * v.len() as f64) as usize).min(v.len() - 1)].clone(),
                            (None, None) => unreachable!("a column has values or an interval"),
                        });
                    }
                }
                rows
            }
        };
        let keys: Vec<String> = columns.iter().map(|c| c.0.clone()).collect();
        let mut points = Vec::new();
        for row in rows {
            for r in 0..self.repeats {
                let seed = if self.repeats > 1 || self.seed.is_some() { Some(self.seed.unwrap_or(1) + r as u64) } else { None };
                points.push(Point { id: format!("p{:04}", points.len()), inputs: keys.iter().cloned().zip(row.iter().cloned()).collect(), seed });
            }
        }
        let plan = Plan {
            sweep_file: sweep_path.to_path_buf(),
            base,
            duration: self.duration,
            set: self.set.clone(),
            shared_fill: self.shared_fill,
            resettle: self.resettle,
            threads: self.threads,
            keys,
            also: self.vary.iter().map(|v| v.also.clone()).collect(),
            points,
            plot: self.plot.clone(),
        };
        // every point must make a valid scene before anything runs
        for p in &plan.points {
            crate::scene::Scene::load(&plan.base, &plan.overrides(p)).map_err(|e| {
                bad(&format!("point {}", p.id), format!("{:?}", p.inputs), format!("its scene is invalid: {e}"), "fix the varied values in the sweep file")
            })?;
        }
        Ok(plan)
    }
}

impl Plan {
    pub fn overrides(&self, p: &Point) -> Vec<String> {
        let mut o = self.set.clone();
        for (k, (key, v)) in p.inputs.iter().enumerate() {
            for key in std::iter::once(key).chain(self.also.get(k).into_iter().flatten()) {
                o.push(format!("{key}={v}"));
            }
        }
        if let Some(s) = p.seed {
            o.push(format!("seed={s}"));
        }
        o
    }

    pub fn read(dir: &Path) -> Result<Plan> {
        let path = dir.join("plan.json");
        let text = std::fs::read_to_string(&path).map_err(|source| Error::Io { path: path.clone(), source })?;
        serde_json::from_str(&text).map_err(|e| bad("plan.json", path.display(), e.to_string(), "run `vibrobowl sweep SWEEP.toml --out DIR` to write the plan"))
    }

    fn write(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir.join("points")).map_err(|source| Error::Output { path: dir.to_path_buf(), source })?;
        crate::io::write_json(&dir.join("plan.json"), self)
    }

    /// The command line that runs point `k` (the same for a local worker and a Slurm task).
    pub fn point_args(&self, dir: &Path, k: usize) -> Vec<String> {
        let p = &self.points[k];
        let mut a = vec![
            "run".to_string(),
            self.base.display().to_string(),
            "--headless".into(),
            "--quiet".into(),
            // a point's folder is the sweep's: an unfinished point runs again from the start
            "--overwrite".into(),
            "--out".into(),
            dir.join("points").join(&p.id).display().to_string(),
            "--threads".into(),
            self.threads.to_string(),
        ];
        if let Some(d) = self.duration {
            a.extend(["--duration".into(), format!("{d}")]);
        }
        if self.shared_fill {
            a.extend(["--start-from".into(), fill_dir(dir, p.seed).join("settled.json").display().to_string()]);
            if self.resettle {
                a.push("--resettle".into());
            }
        }
        for o in self.overrides(p) {
            a.extend(["--set".into(), o]);
        }
        a
    }
}

/// The most points one sweep may hold.
pub const MAX_POINTS: usize = 100_000;

/// Where the shared fill of a seed lives: one fill per seed, so that repeats over seeds start from other
/// beds (one fill for all would make every repeat the same run).
fn fill_dir(dir: &Path, seed: Option<u64>) -> PathBuf {
    match seed {
        Some(s) => dir.join(format!("fill-seed{s}")),
        None => dir.join("fill"),
    }
}

/// Whether a point has finished (completed, blew up or failed): its summary.json or failed.json exists.
pub fn finished(dir: &Path, p: &Point) -> bool {
    let d = dir.join("points").join(&p.id);
    // an interrupted point (Ctrl-C, a signal, its sweep killed) is not finished: it runs again
    let interrupted = || {
        let text = std::fs::read_to_string(d.join("summary.json")).unwrap_or_default();
        serde_json::from_str::<serde_json::Value>(&text).is_ok_and(|v| v["status"] == "interrupted")
    };
    (d.join("summary.json").exists() && !interrupted()) || d.join("failed.json").exists()
}

/// Writes the plan and, when asked, the shared fill. Returns the plan.
pub fn prepare(sweep_path: &Path, dir: &Path, exe: &Path) -> Result<Plan> {
    let (sweep, sweep_dir) = SweepFile::load(sweep_path)?;
    let plan = sweep.plan(sweep_path, &sweep_dir)?;
    if let Ok(old) = Plan::read(dir)
        && (old.points != plan.points
            || old.base != plan.base
            || old.set != plan.set
            || old.duration != plan.duration
            || old.also != plan.also
            || old.resettle != plan.resettle)
    {
        return Err(bad(
            "--out",
            dir.display(),
            "this folder holds another sweep (its plan.json differs)",
            "use a new --out folder, or the sweep file that wrote this one",
        ));
    }
    plan.write(dir)?;
    let mut seeds: Vec<Option<u64>> = plan.points.iter().map(|p| p.seed).collect();
    seeds.sort();
    seeds.dedup();
    for seed in seeds.into_iter().filter(|_| plan.shared_fill) {
        let fill = fill_dir(dir, seed);
        if fill.join("settled.json").exists() {
            continue;
        }
        let status = std::process::Command::new(exe)
            .args([
                "run",
                &plan.base.display().to_string(),
                "--headless",
                "--quiet",
                "--overwrite",
                "--duration",
                "1e-6",
                "--out",
                &fill.display().to_string(),
                "--threads",
                &plan.threads.to_string(),
            ])
            .args(plan.set.iter().flat_map(|o| ["--set".to_string(), o.clone()]))
            .args(seed.iter().flat_map(|s| ["--set".to_string(), format!("seed={s}")]))
            .status()
            .map_err(|source| Error::Io { path: exe.to_path_buf(), source })?;
        if !status.success() {
            return Err(bad("shared_fill", fill.display(), "the shared fill did not complete", "read its summary.json; run the base scene alone to see why"));
        }
    }
    Ok(plan)
}

/// Runs the unfinished points locally, `workers` at a time, each as its own process
/// (`exe run ...`). Returns (ran, skipped, failed).
pub fn run_local(plan: &Plan, dir: &Path, exe: &Path, workers: usize, mut progress: impl FnMut(&str)) -> Result<(usize, usize, usize)> {
    let todo: Vec<usize> = (0..plan.points.len()).filter(|&k| !finished(dir, &plan.points[k])).collect();
    let skipped = plan.points.len() - todo.len();
    let mut queue = todo.into_iter();
    let mut running: Vec<(usize, std::process::Child, Instant)> = Vec::new();
    let (mut ran, mut failed) = (0, 0);
    loop {
        while running.len() < workers.max(1) {
            let Some(k) = queue.next() else { break };
            let p = &plan.points[k];
            let pd = dir.join("points").join(&p.id);
            std::fs::create_dir_all(&pd).map_err(|source| Error::Output { path: pd.clone(), source })?;
            let log = std::fs::File::create(pd.join("log.txt")).map_err(|source| Error::Output { path: pd.join("log.txt"), source })?;
            let child = std::process::Command::new(exe)
                .args(plan.point_args(dir, k))
                .env(crate::io::claim::PARENT_ENV, std::process::id().to_string())
                .stdout(log.try_clone().map_err(|source| Error::Output { path: pd.join("log.txt"), source })?)
                .stderr(log)
                .spawn()
                .map_err(|source| Error::Io { path: exe.to_path_buf(), source })?;
            running.push((k, child, Instant::now()));
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
        let mut k = 0;
        while k < running.len() {
            let status = running[k].1.try_wait().map_err(|source| Error::Io { path: exe.to_path_buf(), source })?;
            if let Some(status) = status {
                let (i, _, started) = running.swap_remove(k);
                let p = &plan.points[i];
                ran += 1;
                if !status.success() {
                    failed += 1;
                    record_failure(dir, p, status.code(), started.elapsed().as_secs_f64())?;
                }
                progress(&format!("{} {:?}: {}", p.id, p.inputs, if status.success() { "completed".to_string() } else { status_of(dir, p) }));
            } else {
                k += 1;
            }
        }
    }
    Ok((ran, skipped, failed))
}

/// A point whose run ended without a summary (its scene refused, the process killed) gets failed.json
/// with the end of its log as the cause.
fn record_failure(dir: &Path, p: &Point, code: Option<i32>, secs: f64) -> Result<()> {
    let pd = dir.join("points").join(&p.id);
    if pd.join("summary.json").exists() {
        return Ok(()); // a blow-up: the run wrote its own summary with the cause
    }
    let log = std::fs::read_to_string(pd.join("log.txt")).unwrap_or_default();
    let cause: String = log.lines().filter(|l| !l.trim().is_empty()).collect::<Vec<_>>().join("\n");
    let cause = if cause.is_empty() { format!("exited with {code:?} and wrote nothing") } else { cause };
    crate::io::write_json(&pd.join("failed.json"), &serde_json::json!({ "status": "failed", "exit_code": code, "error": cause, "wall_seconds": secs }))
}

fn status_of(dir: &Path, p: &Point) -> String {
    let pd = dir.join("points").join(&p.id);
    for f in ["summary.json", "failed.json"] {
        if let Ok(t) = std::fs::read_to_string(pd.join(f))
            && let Ok(v) = serde_json::from_str::<serde_json::Value>(&t)
        {
            let status = v["status"].as_str().unwrap_or("?").to_string();
            let err = v["error"].as_str().map(|e| format!(": {}", e.lines().next().unwrap_or(""))).unwrap_or_default();
            return format!("{status}{err}");
        }
    }
    "not run".into()
}

/// One row of results.csv.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ResultRow {
    pub id: String,
    pub seed: Option<u64>,
    pub inputs: Vec<(String, String)>,
    pub status: String,
    pub error: String,
    pub circulation: f64,
    pub rollover: f64,
    /// CG displacement amplitude x, y, z [m] and tilt amplitude x, y [rad] (first harmonic).
    pub amplitude: [f64; 5],
    /// Wall impacts counted over the spin, and their mean normal speed [m/s].
    pub wall_impacts: f64,
    pub impact_speed_mean: f64,
    /// Wall impact speed's median and 90th percentile [m/s]; wall contacts' normal force (by contact
    /// time) median, 90th and 99th percentile [N] (`summary.json` machine.wall_impacts).
    pub impact_speed_p50: f64,
    pub impact_speed_p90: f64,
    pub normal_force_p50: f64,
    pub normal_force_p90: f64,
    pub normal_force_p99: f64,
    /// The point's time step [s] and steps (every stage the point ran: fill or re-settle, and spin).
    pub dt: f64,
    pub steps: f64,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    /// Each accounted surface's summary (summary.json `surfaces`), by name.
    pub surfaces: Vec<(String, serde_json::Value)>,
}

/// The surface metrics results.csv carries per surface (summary.json's names; any numeric one of those
/// can be plotted as `plot = "NAME.METRIC"`).
const SURFACE_COLUMNS: [&str; 8] = [
    "impact_energy_per_area_j_m2",
    "sliding_work_per_area_j_m2",
    "mean_pressure_pa",
    "energy_per_area_cov",
    "low_intensity_area_fraction",
    "wear_volume_m3",
    "impact_power_w",
    "sliding_power_w",
];

impl ResultRow {
    /// A surface metric, `NAME.METRIC` (NaN where the point has none).
    fn surface_metric(&self, name_metric: &str) -> f64 {
        let Some((name, metric)) = name_metric.split_once('.') else { return f64::NAN };
        self.surfaces.iter().find(|(n, _)| n == name).and_then(|(_, v)| v[metric].as_f64()).unwrap_or(f64::NAN)
    }
}

/// Gathers every finished point into results.csv, results.md and (feature `plots`) results.png.
pub fn collect(dir: &Path) -> Result<Vec<ResultRow>> {
    collect_plotting(dir, &[])
}

/// [`collect`], and each of `plots` (an output as the sweep file's `plot` names it) to
/// `results_OUTPUT.png`.
pub fn collect_plotting(dir: &Path, plots: &[String]) -> Result<Vec<ResultRow>> {
    let rows = collect_rows(dir)?;
    let plan = Plan::read(dir)?;
    if let Some(x_key) = plan.keys.first() {
        for output in plots {
            let file = format!("results_{}.png", output.replace(|c: char| !c.is_ascii_alphanumeric() && c != '_', "-"));
            plot(&dir.join(file), &plan, &rows, x_key, plan.keys.get(1), output)?;
        }
    }
    Ok(rows)
}

fn collect_rows(dir: &Path) -> Result<Vec<ResultRow>> {
    let plan = Plan::read(dir)?;
    let mut rows = Vec::new();
    for p in &plan.points {
        let pd = dir.join("points").join(&p.id);
        let mut r = ResultRow { id: p.id.clone(), seed: p.seed, inputs: p.inputs.clone(), status: "not run".into(), ..Default::default() };
        if let Ok(t) = std::fs::read_to_string(pd.join("summary.json")) {
            let v: serde_json::Value =
                serde_json::from_str(&t).map_err(|e| bad("summary.json", pd.display(), e.to_string(), "rerun the point (delete its folder)"))?;
            r.status = v["status"].as_str().unwrap_or("?").into();
            r.error = v["error"].as_str().unwrap_or("").lines().next().unwrap_or("").into();
            r.wall_seconds = v["wall_seconds"].as_f64().unwrap_or(0.0);
            r.particle_steps_per_second = v["particle_steps_per_second"].as_f64().unwrap_or(0.0);
            let m = &v["machine"];
            // period averages exist only when the run's second half held a whole shaft period
            let averaged = m["periods_averaged"].as_u64().unwrap_or(0) > 0;
            let get = |x: &serde_json::Value| x.as_f64().filter(|_| averaged).unwrap_or(f64::NAN);
            r.circulation = get(&m["circulation"]);
            r.rollover = get(&m["rollover"]);
            for k in 0..5 {
                r.amplitude[k] = get(&m["amplitude"][k]);
            }
            r.wall_impacts = m["wall_impacts"]["impacts"].as_f64().unwrap_or(f64::NAN);
            r.impact_speed_mean = m["wall_impacts"]["impact_speed_mean"].as_f64().unwrap_or(f64::NAN);
            let impacts = |k: &str| m["wall_impacts"][k].as_f64().unwrap_or(f64::NAN);
            (r.impact_speed_p50, r.impact_speed_p90) = (impacts("impact_speed_p50"), impacts("impact_speed_p90"));
            (r.normal_force_p50, r.normal_force_p90, r.normal_force_p99) =
                (impacts("normal_force_p50"), impacts("normal_force_p90"), impacts("normal_force_p99"));
            r.dt = v["dt"].as_f64().unwrap_or(f64::NAN);
            r.steps = v["steps"].as_f64().unwrap_or(f64::NAN);
            if let Some(list) = v["surfaces"].as_array() {
                r.surfaces = list.iter().map(|x| (x["name"].as_str().unwrap_or("?").to_string(), x.clone())).collect();
            }
        } else if let Ok(t) = std::fs::read_to_string(pd.join("failed.json")) {
            let v: serde_json::Value = serde_json::from_str(&t).unwrap_or_default();
            r.status = "failed".into();
            r.error = v["error"].as_str().unwrap_or("").lines().last().unwrap_or("").into();
            r.wall_seconds = v["wall_seconds"].as_f64().unwrap_or(0.0);
        }
        rows.push(r);
    }
    write_results(dir, &plan, &rows)?;
    write_spectra(dir, &plan)?;
    Ok(rows)
}

/// One histogram of `summary.json`'s machine.wall_impacts.spectra: its lowest edge and counts.
fn spectrum(v: &serde_json::Value, edge: &str, counts: &str) -> Option<(f64, Vec<u64>)> {
    let s = &v["machine"]["wall_impacts"]["spectra"];
    Some((s[edge].as_f64()?, s[counts].as_array()?.iter().map(|c| c.as_u64().unwrap_or(0)).collect()))
}

/// The wall's impact-speed and normal-force spectra of every completed point, the seeds of one set of
/// inputs pooled: `spectra.csv` (each bin's edges, count and fraction of the set's total) and, with the
/// `plots` feature, `spectra.png` (the fractions on log axes, a line per set of inputs).
fn write_spectra(dir: &Path, plan: &Plan) -> Result<()> {
    const QUANTITIES: [(&str, &str, &str, &str); 2] = [
        ("impact_speed_m_s", "impact_speed_lowest_edge_m_s", "impact_speed_counts", "wall impact speed [m/s]"),
        ("normal_force_n", "normal_force_lowest_edge_n", "normal_force_counts", "wall contact normal force [N]"),
    ];
    // per set of inputs, per quantity: (lowest edge, pooled counts)
    type Spectra = Vec<(f64, Vec<u64>)>;
    let mut sets: Vec<(Vec<(String, String)>, Spectra)> = Vec::new();
    for p in &plan.points {
        let Ok(text) = std::fs::read_to_string(dir.join("points").join(&p.id).join("summary.json")) else { continue };
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { continue };
        let Some(found) = QUANTITIES.iter().map(|q| spectrum(&v, q.1, q.2)).collect::<Option<Vec<_>>>() else { continue };
        if v["status"] != "completed" {
            continue;
        }
        match sets.iter_mut().find(|s| s.0 == p.inputs) {
            Some(set) => {
                for ((_, pooled), (_, counts)) in set.1.iter_mut().zip(&found) {
                    pooled.iter_mut().zip(counts).for_each(|(a, b)| *a += b);
                }
            }
            None => sets.push((p.inputs.clone(), found)),
        }
    }
    let mut csv = String::from("inputs,quantity,bin_low,bin_high,count,fraction\n");
    let per_decade = 10.0;
    let mut panels: Vec<crate::study::plot::Panel> = QUANTITIES
        .iter()
        .map(|q| crate::study::plot::Panel {
            title: q.3.to_string(),
            x_label: q.3.to_string(),
            y_label: if q.0.starts_with("impact") { "fraction of impacts per bin".into() } else { "fraction of contact time per bin".into() },
            series: Vec::new(),
            slopes: false,
        })
        .collect();
    // a key by its last segment where that names it alone ("young_modulus"), a number in short form
    let short = |k: &str| {
        let last = k.rsplit('.').next().unwrap_or(k);
        if plan.keys.iter().filter(|o| o.rsplit('.').next() == Some(last)).count() == 1 { last.to_string() } else { k.to_string() }
    };
    let number = |v: &str| match v.parse::<f64>() {
        Ok(x) if x != 0.0 && !(1e-3..1e4).contains(&x.abs()) => format!("{x:e}"),
        Ok(x) => format!("{x}"),
        Err(_) => v.to_string(),
    };
    let label = |inputs: &[(String, String)]| inputs.iter().map(|(k, v)| format!("{}={}", short(k), number(v))).collect::<Vec<_>>().join(" ");
    for (inputs, found) in &sets {
        for (q, ((lo, counts), panel)) in QUANTITIES.iter().zip(found.iter().zip(&mut panels)) {
            let total: u64 = counts.iter().sum();
            let mut points = Vec::new();
            for (k, &c) in counts.iter().enumerate() {
                let (a, b) = (lo * 10f64.powf(k as f64 / per_decade), lo * 10f64.powf((k + 1) as f64 / per_decade));
                let fraction = if total > 0 { c as f64 / total as f64 } else { 0.0 };
                let _ = writeln!(csv, "\"{}\",{},{a:e},{b:e},{c},{fraction:e}", label(inputs), q.0);
                if c > 0 {
                    points.push(((a * b).sqrt(), fraction));
                }
            }
            panel.series.push(crate::study::plot::Series { label: label(inputs), points });
        }
    }
    let path = dir.join("spectra.csv");
    std::fs::write(&path, csv).map_err(|source| Error::Output { path, source })?;
    let names: Vec<String> = sets.iter().map(|s| label(&s.0)).collect();
    let legend: Vec<&str> = names.iter().map(String::as_str).collect();
    if !sets.is_empty() {
        crate::study::plot::loglog_panels(&dir.join("spectra.png"), "wall spectra (seeds pooled)", &legend, &panels, 2)?;
    }
    Ok(())
}

fn write_results(dir: &Path, plan: &Plan, rows: &[ResultRow]) -> Result<()> {
    let mut csv = String::from("id,seed");
    for k in &plan.keys {
        let _ = write!(csv, ",{k}");
    }
    csv.push_str(",status,circulation_m_s,rollover_m_s,amp_x_m,amp_y_m,amp_z_m,tilt_x_rad,tilt_y_rad,wall_impacts,impact_speed_mean_m_s,wall_seconds,particle_steps_per_second");
    csv.push_str(",impact_speed_p50_m_s,impact_speed_p90_m_s,normal_force_p50_n,normal_force_p90_n,normal_force_p99_n,dt_s,steps");
    // the surfaces of the first point that has any (every point runs the same scene's walls)
    let surface_names: Vec<String> = rows.iter().find(|r| !r.surfaces.is_empty()).map(|r| r.surfaces.iter().map(|s| s.0.clone()).collect()).unwrap_or_default();
    for n in &surface_names {
        for m in SURFACE_COLUMNS {
            let _ = write!(csv, ",{n}.{m}");
        }
    }
    csv.push_str(",error\n");
    let mut md = format!(
        "# Sweep results\n\n`{}` over `{}`; {} points. Circulation and roll-over: averages over the whole shaft periods of the run's second half [mm/s] (NaN when it holds none); amplitudes: first harmonic at the shaft speed.\n\n| id | seed |",
        plan.sweep_file.display(),
        plan.base.display(),
        rows.len()
    );
    for k in &plan.keys {
        let _ = write!(md, " {k} |");
    }
    md.push_str(" status | circulation [mm/s] | roll-over [mm/s] | CG x, y, z [mm] | tilt x, y [mrad] | wall s | error |\n|---|---|");
    for _ in &plan.keys {
        md.push_str("---|");
    }
    md.push_str("---|---|---|---|---|---|---|\n");
    for r in rows {
        let seed = r.seed.map(|s| s.to_string()).unwrap_or_default();
        let _ = write!(csv, "{},{}", r.id, seed);
        let _ = write!(md, "| {} | {} |", r.id, seed);
        for (_, v) in &r.inputs {
            let _ = write!(csv, ",{}", v.replace(',', ";"));
            let _ = write!(md, " {v} |");
        }
        let a = r.amplitude;
        let _ = write!(
            csv,
            ",{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:.3},{:e}",
            r.status, r.circulation, r.rollover, a[0], a[1], a[2], a[3], a[4], r.wall_impacts, r.impact_speed_mean, r.wall_seconds, r.particle_steps_per_second
        );
        let _ = write!(
            csv,
            ",{:e},{:e},{:e},{:e},{:e},{:e},{}",
            r.impact_speed_p50, r.impact_speed_p90, r.normal_force_p50, r.normal_force_p90, r.normal_force_p99, r.dt, r.steps
        );
        for n in &surface_names {
            for m in SURFACE_COLUMNS {
                let _ = write!(csv, ",{:e}", r.surface_metric(&format!("{n}.{m}")));
            }
        }
        let _ = writeln!(csv, ",\"{}\"", r.error.replace('"', "'"));
        let _ = writeln!(
            md,
            " {} | {:.1} | {:.1} | {:.3}, {:.3}, {:.3} | {:.2}, {:.2} | {:.1} | {} |",
            r.status,
            r.circulation * 1e3,
            r.rollover * 1e3,
            a[0] * 1e3,
            a[1] * 1e3,
            a[2] * 1e3,
            a[3] * 1e3,
            a[4] * 1e3,
            r.wall_seconds,
            r.error
        );
    }
    let save = |name: &str, text: &str| std::fs::write(dir.join(name), text).map_err(|source| Error::Output { path: dir.join(name), source });
    save("results.csv", &csv)?;
    save("results.md", &md)?;
    if let Some(x_key) = plan.keys.first() {
        let output = plan.plot.clone().unwrap_or_else(|| "circulation".into());
        plot(&dir.join("results.png"), plan, rows, x_key, plan.keys.get(1), &output)?;
    }
    Ok(())
}

/// An output [mm/s or mm, or a surface metric's unit] against the first varied key, one line per value
/// of the second: the mean over seeds, with a bar from the lowest to the highest seed.
fn plot(path: &Path, plan: &Plan, rows: &[ResultRow], x_key: &str, series_key: Option<&String>, output: &str) -> Result<()> {
    let value = |r: &ResultRow| -> Option<f64> {
        let v = match output {
            "circulation" => r.circulation * 1e3,
            "rollover" => r.rollover * 1e3,
            "amp_x" => r.amplitude[0] * 1e3,
            "amp_z" => r.amplitude[2] * 1e3,
            "tilt_x" => r.amplitude[3] * 1e3,
            "impact_speed_mean" => r.impact_speed_mean,
            "impact_speed_p50" => r.impact_speed_p50,
            "impact_speed_p90" => r.impact_speed_p90,
            "normal_force_p50" => r.normal_force_p50,
            "normal_force_p90" => r.normal_force_p90,
            "normal_force_p99" => r.normal_force_p99,
            o if o.contains('.') => r.surface_metric(o),
            _ => return None,
        };
        v.is_finite().then_some(v)
    };
    let input = |r: &ResultRow, k: &str| r.inputs.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone());
    let mut groups: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    let mut ranges: Vec<Vec<(f64, f64, f64)>> = Vec::new();
    for r in rows.iter().filter(|r| r.status == "completed") {
        let (Some(x), Some(y)) = (input(r, x_key).and_then(|v| v.parse::<f64>().ok()), value(r)) else { continue };
        let label = series_key.and_then(|k| input(r, k).map(|v| format!("{k} = {v}"))).unwrap_or_else(|| output.to_string());
        match groups.iter_mut().find(|g| g.0 == label) {
            Some(g) => g.1.push((x, y)),
            None => groups.push((label, vec![(x, y)])),
        }
    }
    for g in &mut groups {
        g.1.sort_by(|a, b| a.0.total_cmp(&b.0));
        // repeats over seeds: the mean at each x, and the range
        let mut merged: Vec<(f64, f64, usize, f64, f64)> = Vec::new();
        for &(x, y) in &g.1 {
            match merged.last_mut() {
                Some(m) if m.0 == x => {
                    m.1 += y;
                    m.2 += 1;
                    m.3 = m.3.min(y);
                    m.4 = m.4.max(y);
                }
                _ => merged.push((x, y, 1, y, y)),
            }
        }
        g.1 = merged.iter().map(|&(x, y, n, _, _)| (x, y / n as f64)).collect();
        ranges.push(merged.iter().map(|&(x, _, _, lo, hi)| (x, lo, hi)).collect());
    }
    let unit = if output.contains('.') {
        // a surface metric's unit is its name's suffix
        match output.rsplit('_').next().unwrap_or("") {
            "m2" => "J/m^2",
            "pa" => "Pa",
            "w" => "W",
            "m3" => "m^3",
            "j" => "J",
            _ => "-",
        }
    } else if output.starts_with("tilt") {
        "mrad"
    } else if output.starts_with("amp") {
        "mm"
    } else if output.starts_with("impact_speed") {
        "m/s"
    } else if output.starts_with("normal_force") {
        "N"
    } else {
        "mm/s"
    };
    crate::study::plot::lines_with_ranges(
        path,
        &format!("{output} against {x_key} ({})", plan.base.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()),
        x_key,
        &format!("{output} [{unit}]"),
        &groups.into_iter().map(|(label, points)| crate::study::plot::Series { label, points }).collect::<Vec<_>>(),
        &ranges,
    )
}
