//! An output folder belongs to one run: a lock file while it writes (a second run into the same folder at
//! once is refused, naming the first's process), and a folder holding another run's outputs is refused
//! unless the user asks for them to be replaced (`--overwrite`: the known outputs are removed first, so no
//! file of the old run is left beside the new ones). Only vibrobowl's own outputs are ever removed.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Set by a sweep on the runs it starts: the sweep's process id.
pub const PARENT_ENV: &str = "VIBROBOWL_PARENT_PID";

/// The lock's name in the output folder (holds the writing process's id).
pub const LOCK: &str = ".vibrobowl.lock";

/// What a run writes into its folder (files and folders).
pub const OUTPUTS: [&str; 10] =
    ["summary.json", "timeseries.csv", "particles.csv", "settled.json", "checkpoint.vbck", "particles.pvd", "walls.pvd", "scene.txt", "vtk", "surfaces"];

/// Held while a run writes into its folder; the lock goes when it is dropped.
#[derive(Debug)]
pub struct OutputClaim {
    lock: PathBuf,
}

impl Drop for OutputClaim {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.lock);
    }
}

/// Whether a process with this id runs now (Linux: /proc; a zombie, dead but not yet reaped, does not).
fn alive(pid: u32) -> bool {
    let Ok(stat) = std::fs::read_to_string(Path::new("/proc").join(pid.to_string()).join("stat")) else { return false };
    // "pid (name) S ...": the state follows the last ')'
    let state = stat.rsplit_once(')').and_then(|(_, rest)| rest.trim_start().chars().next());
    !matches!(state, Some('Z' | 'X') | None)
}

/// Takes `dir` for a run: creates it, locks it, and (unless the run resumes there) refuses or, with
/// `overwrite`, clears another run's outputs.
pub fn claim(dir: &Path, overwrite: bool, resume: bool) -> Result<OutputClaim> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| Error::Output { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let lock = dir.join(LOCK);
    let me = std::process::id();
    // a run a sweep starts waits a while for a run that still holds its point's folder: the orphan of a
    // killed sweep, which stops at its next step boundary when it sees its parent gone
    let patience = if std::env::var_os(PARENT_ENV).is_some() { 30.0 } else { 0.0 };
    let started = std::time::Instant::now();
    loop {
        match std::fs::OpenOptions::new().write(true).create_new(true).open(&lock) {
            Ok(mut f) => {
                use std::io::Write;
                write!(f, "{me}").map_err(io(&lock))?;
                break;
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let holder = std::fs::read_to_string(&lock).ok().and_then(|t| t.trim().parse::<u32>().ok());
                match holder {
                    Some(pid) if pid != me && alive(pid) && started.elapsed().as_secs_f64() < patience => {
                        std::thread::sleep(std::time::Duration::from_millis(50));
                    }
                    Some(pid) if pid != me && alive(pid) => {
                        return Err(Error::invalid(
                            "--out",
                            dir.display(),
                            format!("another run (process {pid}) is writing into this folder"),
                            "wait for it to end, or give this run another --out folder",
                        ));
                    }
                    // a lock left by a run that died (or by this process): taken over
                    _ => std::fs::remove_file(&lock).map_err(io(&lock))?,
                }
            }
            Err(e) => return Err(io(&lock)(e)),
        }
    }
    let claim = OutputClaim { lock };
    if resume {
        return Ok(claim);
    }
    let present: Vec<&str> = OUTPUTS.iter().copied().filter(|f| dir.join(f).exists()).collect();
    if !present.is_empty() {
        if !overwrite {
            return Err(Error::invalid(
                "--out",
                dir.display(),
                format!("the folder holds another run's outputs ({})", present.join(", ")),
                "give a new --out folder, --overwrite to replace them, or --resume CHECKPOINT to continue that run",
            ));
        }
        for f in present {
            let p = dir.join(f);
            let removed = if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
            removed.map_err(io(&p))?;
        }
    }
    Ok(claim)
}
