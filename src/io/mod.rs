//! Output sinks of a headless run: `timeseries.csv`, `particles.csv` and `summary.json`.
//!
//! Every row is flushed when written, so a run that is interrupted or blows up leaves complete rows; the
//! summary is written at the end, whatever the end was.

pub mod checkpoint;
pub mod claim;
#[cfg(feature = "rerun")]
pub mod rerun_sink;
pub mod vtk;

use crate::error::{Error, Result};
use crate::world::World;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A CSV file written row by row, flushed after each write.
pub struct CsvSink {
    path: PathBuf,
    out: BufWriter<File>,
}

impl CsvSink {
    pub fn create(path: &Path, header: &str) -> Result<Self> {
        let file = File::create(path).map_err(|source| Error::Output { path: path.to_path_buf(), source })?;
        let mut s = CsvSink { path: path.to_path_buf(), out: BufWriter::new(file) };
        s.write_flushed(|w| writeln!(w, "{header}"))?;
        Ok(s)
    }

    /// Opens an existing CSV file for appending after cutting it back to `len` bytes (a resume drops the
    /// rows written after its checkpoint).
    pub fn append(path: &Path, len: u64) -> Result<Self> {
        let err = |source| Error::Output { path: path.to_path_buf(), source };
        let file = std::fs::OpenOptions::new().write(true).open(path).map_err(err)?;
        // shorter than the checkpoint's offset: not (or no longer) the file the run wrote; cutting it
        // "back" would pad it with zero bytes
        let have = file.metadata().map_err(err)?.len();
        if have < len {
            return Err(Error::invalid(
                "--resume",
                path.display(),
                format!("it holds {have} bytes, fewer than the {len} the checkpoint was taken after"),
                "resume into the --out folder of the run that wrote the checkpoint, with its CSV files whole",
            ));
        }
        file.set_len(len).map_err(err)?;
        drop(file);
        let file = std::fs::OpenOptions::new().append(true).open(path).map_err(err)?;
        Ok(CsvSink { path: path.to_path_buf(), out: BufWriter::new(file) })
    }

    /// Bytes written so far (everything is flushed after each write).
    pub fn len(&self) -> Result<u64> {
        self.out.get_ref().metadata().map(|m| m.len()).map_err(|source| Error::Output { path: self.path.clone(), source })
    }

    /// Writes with `f` and flushes, mapping I/O errors to [`Error::Output`].
    pub fn write_flushed(&mut self, f: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>) -> Result<()> {
        f(&mut self.out).and_then(|_| self.out.flush()).map_err(|source| Error::Output { path: self.path.clone(), source })
    }
}

pub const TIMESERIES_HEADER: &str = "t,stage,step,kinetic_energy,rotational_energy,potential_energy,contacts,wall_contacts,max_overlap_ratio,max_speed";
pub const PARTICLES_HEADER: &str = "t,id,x,y,z,vx,vy,vz,wx,wy,wz,radius";

/// One row of timeseries.csv.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Sample {
    pub t: f64,
    pub step: u64,
    pub kinetic_energy: f64,
    pub rotational_energy: f64,
    pub potential_energy: f64,
    pub contacts: usize,
    pub wall_contacts: usize,
    pub max_overlap_ratio: f64,
    pub max_speed: f64,
}

impl Sample {
    pub fn of(world: &World, stats: crate::diagnostics::StepStats) -> Self {
        let p = &world.particles;
        let (kinetic_energy, rotational_energy) = p.kinetic_energy();
        Sample {
            t: world.time,
            step: world.step,
            kinetic_energy,
            rotational_energy,
            potential_energy: p.potential_energy(world.gravity),
            contacts: stats.contacts,
            wall_contacts: stats.wall_contacts,
            max_overlap_ratio: stats.max_overlap_ratio,
            max_speed: p.vel.iter().map(|v| v.length()).fold(0.0, f64::max),
        }
    }

    pub fn write(&self, sink: &mut CsvSink, stage: &str) -> Result<()> {
        self.write_with(sink, stage, "")
    }

    /// Writes the row with `extra` (already formatted, starting with a comma) appended.
    pub fn write_with(&self, sink: &mut CsvSink, stage: &str, extra: &str) -> Result<()> {
        sink.write_flushed(|w| {
            writeln!(
                w,
                "{:.9e},{stage},{},{:.9e},{:.9e},{:.9e},{},{},{:.6e},{:.6e}{extra}",
                self.t,
                self.step,
                self.kinetic_energy,
                self.rotational_energy,
                self.potential_energy,
                self.contacts,
                self.wall_contacts,
                self.max_overlap_ratio,
                self.max_speed
            )
        })
    }
}

/// Appends one frame of all particles, in id order. `order` is a reused buffer.
pub fn write_particles(sink: &mut CsvSink, world: &World, order: &mut Vec<u32>) -> Result<()> {
    use std::fmt::Write as _;
    let p = &world.particles;
    p.by_id(order);
    let t = world.time;
    // the whole frame in one buffer and one write: a kill leaves whole frames, never half a row
    let mut text = String::with_capacity(p.len() * 190);
    for &k in order.iter() {
        let k = k as usize;
        let (x, v, o) = (p.pos[k], p.vel[k], p.omega[k]);
        let _ = writeln!(
            text,
            "{t:.9e},{},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e}",
            p.id[k], x.x, x.y, x.z, v.x, v.y, v.z, o.x, o.y, o.z, p.radius[k]
        );
    }
    sink.write_flushed(|w| w.write_all(text.as_bytes()))
}

/// Writes `value` as pretty JSON to `path` through a temporary file and a rename, so a reader never sees
/// half a file.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let tmp = path.with_extension("json.tmp");
    let text = serde_json::to_string_pretty(value).expect("summary serialises");
    std::fs::write(&tmp, text + "\n").and_then(|_| std::fs::rename(&tmp, path)).map_err(|source| Error::Output { path: path.to_path_buf(), source })
}

/// A perceptually ordered colour map (viridis control points, linearly interpolated), t in [0, 1] ->
/// sRGB in [0, 1]. Shared by the app and the Rerun sink.
pub fn viridis(t: f32) -> [f32; 3] {
    const STOPS: [[f32; 3]; 5] = [[0.267, 0.005, 0.329], [0.229, 0.322, 0.546], [0.128, 0.567, 0.551], [0.369, 0.789, 0.383], [0.993, 0.906, 0.144]];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) * 4.0 } else { 0.0 };
    let k = (t.floor() as usize).min(3);
    let f = t - k as f32;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, a[2] + (b[2] - a[2]) * f]
}
