//! Slurm execution of a sweep: one job array whose task K runs point K
//! (`vibrobowl sweep run-point DIR K`), with the resources a point needs. `--dry-run` only writes the
//! script; otherwise it is submitted with `sbatch --parsable` and the job id returned.

use super::{Plan, finished, record_failure};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The resources of one task, from the sweep file's `[slurm]` table.
#[derive(Debug, Clone, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SlurmSpec {
    pub partition: Option<String>,
    /// Wall-time limit per point, Slurm's format (e.g. "01:00:00").
    pub time: Option<String>,
    /// Memory per point (e.g. "2G"); default: the scene's estimate plus 512 MiB.
    pub mem: Option<String>,
    /// More `#SBATCH` lines, as written (e.g. "--account=dem").
    #[serde(default)]
    pub extra: Vec<String>,
    /// Tasks of the array running at once (`%N`).
    pub max_parallel: Option<u32>,
}

/// Writes DIR/sweep.sbatch for the unfinished points.
pub fn write_script(plan: &Plan, spec: &SlurmSpec, dir: &Path, exe: &Path) -> Result<(PathBuf, Vec<usize>)> {
    let todo: Vec<usize> = (0..plan.points.len()).filter(|&k| !finished(dir, &plan.points[k])).collect();
    let dir = dir.canonicalize().map_err(|source| Error::Io { path: dir.to_path_buf(), source })?;
    let logs = dir.join("slurm");
    std::fs::create_dir_all(&logs).map_err(|source| Error::Output { path: logs.clone(), source })?;
    let mem = match &spec.mem {
        Some(m) => m.clone(),
        None => {
            let scene = crate::scene::Scene::load(&plan.base, &plan.set)?;
            format!("{}M", scene.memory_estimate() / (1 << 20) + 512)
        }
    };
    let array = todo.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(",");
    let mut s = String::from("#!/bin/bash\n# Written by `vibrobowl sweep --slurm`: task K runs point K of plan.json.\n");
    s += "#SBATCH --job-name=vibrobowl-sweep\n";
    s += &format!("#SBATCH --array={array}{}\n", spec.max_parallel.map(|n| format!("%{n}")).unwrap_or_default());
    s += "#SBATCH --ntasks=1\n";
    s += &format!("#SBATCH --cpus-per-task={}\n", plan.threads);
    s += &format!("#SBATCH --mem={mem}\n");
    if let Some(t) = &spec.time {
        s += &format!("#SBATCH --time={t}\n");
    }
    if let Some(p) = &spec.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    for e in &spec.extra {
        s += &format!("#SBATCH {e}\n");
    }
    s += &format!("#SBATCH --output={}/%A_%a.out\n", logs.display());
    s += &format!("exec '{}' sweep run-point '{}' \"$SLURM_ARRAY_TASK_ID\"\n", exe.display(), dir.display());
    let path = dir.join("sweep.sbatch");
    std::fs::write(&path, s).map_err(|source| Error::Output { path: path.clone(), source })?;
    Ok((path, todo))
}

/// Submits the script; returns the job id.
pub fn submit(script: &Path) -> Result<String> {
    let out = std::process::Command::new("sbatch").arg("--parsable").arg(script).output().map_err(|e| {
        Error::invalid(
            "--slurm",
            "sbatch",
            format!("sbatch did not start: {e}"),
            "run on a Slurm login node (sbatch on PATH), or use --dry-run to only write the script",
        )
    })?;
    if !out.status.success() {
        return Err(Error::invalid(
            "--slurm",
            script.display(),
            format!("sbatch refused the job: {}", String::from_utf8_lossy(&out.stderr).trim()),
            "check the [slurm] table (partition, time, mem) against `sinfo`",
        ));
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().split(';').next().unwrap_or("").to_string())
}

/// Runs point `k` as a child process (a Slurm array task), recording a failure like a local worker.
pub fn run_point(dir: &Path, k: usize, exe: &Path) -> Result<bool> {
    let plan = Plan::read(dir)?;
    let p = plan.points.get(k).ok_or_else(|| Error::invalid("run-point", k, format!("the plan has {} points", plan.points.len()), "give an index from 0"))?;
    let pd = dir.join("points").join(&p.id);
    std::fs::create_dir_all(&pd).map_err(|source| Error::Output { path: pd.clone(), source })?;
    let log = std::fs::File::create(pd.join("log.txt")).map_err(|source| Error::Output { path: pd.join("log.txt"), source })?;
    let started = std::time::Instant::now();
    let status = std::process::Command::new(exe)
        .args(plan.point_args(dir, k))
        .env(crate::io::claim::PARENT_ENV, std::process::id().to_string())
        .stdout(log.try_clone().map_err(|source| Error::Output { path: pd.join("log.txt"), source })?)
        .stderr(log)
        .status()
        .map_err(|source| Error::Io { path: exe.to_path_buf(), source })?;
    if !status.success() {
        record_failure(dir, p, status.code(), started.elapsed().as_secs_f64())?;
    }
    Ok(status.success())
}
