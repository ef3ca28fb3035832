//! Operating-condition sweeps: a sweep file names a base scene and the keys to vary; each point is an
//! ordinary headless run with `--set` overrides in its own folder. Points run locally in a bounded pool
//! of worker processes, or on Slurm as one job array ([`slurm`]). A point that fails is recorded with
//! its cause and the others go on; a rerun skips the points already finished; `collect` gathers
//! whatever has finished into results.csv, results.md and a PNG plot.
//!
//! Layout of a sweep folder: `plan.json` (the points), `fill/` (the shared fill, when asked),
//! `points/pNNNN/` (each point's run: summary.json, timeseries.csv, ..., log.txt), `results.*`.

mod results;
pub mod slurm;
pub use results::*;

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
