//! Files: bounded text reads, atomic writes, an output folder's claim, and the sinks of a headless run
//! (`timeseries.csv`, `particles.csv`, VTK).
//!
//! Every row is flushed when written, so a run that is interrupted or blows up leaves complete rows; the
//! summary is written at the end, whatever the end was.

pub mod claim;
pub mod vtk;

use crate::error::{Error, Result};
use crate::world::World;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A CSV file written a record at a time (a row, or a whole frame of rows): each record is built in
/// memory and written with one call, and a write that fails (a full disk) is cut back to the last whole
/// record, so the file never ends in half a row.
pub struct CsvSink {
    path: PathBuf,
    out: File,
    /// Bytes of whole records in the file.
    len: u64,
    record: Vec<u8>,
}

impl CsvSink {
    pub fn create(path: &Path, header: &str) -> Result<Self> {
        let file = File::create(path).map_err(|source| Error::Output { path: path.to_path_buf(), source })?;
        let mut s = CsvSink { path: path.to_path_buf(), out: file, len: 0, record: Vec::new() };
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
        Ok(CsvSink { path: path.to_path_buf(), out: file, len, record: Vec::new() })
    }

    /// Bytes written so far (every record is in the file once its write returns).
    pub fn written(&self) -> u64 {
        self.len
    }

    /// Builds one record with `f` and writes it whole; on a failed write the file is cut back to the
    /// records before it and the error names the file.
    pub fn write_flushed(&mut self, f: impl FnOnce(&mut Vec<u8>) -> std::io::Result<()>) -> Result<()> {
        self.record.clear();
        let written = f(&mut self.record).and_then(|_| self.out.write_all(&self.record));
        match written {
            Ok(()) => {
                self.len += self.record.len() as u64;
                Ok(())
            }
            Err(source) => {
                // best effort: a disk too full to write can still shrink a file
                let _ = self.out.set_len(self.len);
                Err(Error::Output { path: self.path.clone(), source })
            }
        }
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

/// The largest text input read whole (a preset or sweep file is a few KiB) [bytes].
pub const MAX_TEXT_INPUT: u64 = 64 << 20;

/// Reads a UTF-8 text file (a preset, a sweep) whole: a file over [`MAX_TEXT_INPUT`], UTF-16 or binary is
/// refused saying what it is and how to save it as UTF-8.
pub fn read_text(path: &Path) -> Result<String> {
    let io = |source| Error::Io { path: path.to_path_buf(), source };
    let size = std::fs::metadata(path).map_err(io)?.len();
    let unreadable = |problem: String, fix: &str| Error::Unreadable { path: path.to_path_buf(), problem, fix: fix.into() };
    if size > MAX_TEXT_INPUT {
        return Err(unreadable(
            format!("{size} bytes: over the {MAX_TEXT_INPUT}-byte limit of a text input"),
            "give the preset (a TOML text file of a few KiB)",
        ));
    }
    let bytes = std::fs::read(path).map_err(io)?;
    // UTF-16 without a byte-order mark is valid UTF-8 with a NUL beside each ASCII character
    let fix = "save it as UTF-8 plain text (an editor's \"UTF-8\" encoding, or `iconv -f UTF-16 -t UTF-8 FILE > NEW.toml`)";
    if std::str::from_utf8(&bytes).is_ok_and(|t| t.contains('\0')) {
        return Err(unreadable("not text: it holds NUL bytes (a binary file, or UTF-16 without a byte-order mark)".into(), fix));
    }
    String::from_utf8(bytes).map_err(|e| {
        let b = e.as_bytes();
        let what = if b.starts_with(&[0xFF, 0xFE]) || b.starts_with(&[0xFE, 0xFF]) {
            "UTF-16 text (it begins with a UTF-16 byte-order mark); presets are UTF-8".to_string()
        } else if b.contains(&0) {
            "not text: it holds NUL bytes (a binary file, or UTF-16 without a byte-order mark)".to_string()
        } else {
            format!("not UTF-8 text (an invalid byte at offset {})", e.utf8_error().valid_up_to())
        };
        unreadable(what, fix)
    })
}

/// Writes `value` as pretty JSON to `path` through [`write_atomic`].
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value).expect("summary serialises");
    write_atomic(path, (text + "\n").as_bytes())
}

/// Writes `bytes` to `path` through a temporary file beside it (`NAME.tmp`) and a rename, so a reader
/// never sees half a file and a failed write (a full disk) leaves the old file and no temporary one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let written = std::fs::write(&tmp, bytes).and_then(|_| std::fs::rename(&tmp, path));
    written.map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        Error::Output { path: path.to_path_buf(), source }
    })
}

/// A perceptually ordered colour map (viridis control points, linearly interpolated), t in [0, 1] ->
/// sRGB in [0, 1]. Shared by the app and the Rerun sink.
pub fn viridis(t: f32) -> [f32; 3] {
    ramp(&[[0.267, 0.005, 0.329], [0.229, 0.322, 0.546], [0.128, 0.567, 0.551], [0.369, 0.789, 0.383], [0.993, 0.906, 0.144]], t)
}

/// Colours linearly interpolated between equally spaced stops, t in [0, 1] (clamped; not finite: 0).
fn ramp(stops: &[[f32; 3]], t: f32) -> [f32; 3] {
    let last = stops.len() - 1;
    let t = if t.is_finite() { t.clamp(0.0, 1.0) * last as f32 } else { 0.0 };
    let k = (t.floor() as usize).min(last - 1);
    let f = t - k as f32;
    let (a, b) = (stops[k], stops[k + 1]);
    [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, a[2] + (b[2] - a[2]) * f]
}

/// The media's colour map on a dark background: viridis without its darkest 30 % (its low end,
/// near-black purple, vanishes on a black view), t in [0, 1] -> sRGB.
pub fn media_colour(t: f32) -> [f32; 3] {
    viridis(0.3 + 0.7 * if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 })
}

/// The force network's colour map: orange for the weakest drawn contact through red to pale yellow for
/// the strongest (bright on a dark background, apart from the media's blue-green-yellow), t in [0, 1]
/// -> sRGB.
pub fn force_colour(t: f32) -> [f32; 3] {
    ramp(&[[0.95, 0.45, 0.10], [0.95, 0.15, 0.12], [1.0, 0.95, 0.70]], t)
}
