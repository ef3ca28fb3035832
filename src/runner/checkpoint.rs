//! Checkpoint files: `VIBROBOWL-CKPT\n`, the format version (u32, little endian), the crate version
//! (u16 length + UTF-8), then a postcard body ([`Checkpoint`]) and the FNV-1a 64 checksum of the body (u64,
//! little endian; a flipped bit or a cut file is refused by name instead of resuming with other values). Written to a temporary name and renamed, so
//! a kill during a write never spoils the last good checkpoint.

use crate::error::{Error, Result};
use std::path::Path;

pub const MAGIC: &[u8; 15] = b"VIBROBOWL-CKPT\n";
/// Bump when the body's layout changes; older files are then refused with a clear message.
pub const FORMAT_VERSION: u32 = 3;

/// What a headless run needs to continue: the engine's state and where the run and its outputs stood.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct Checkpoint {
    /// The resolved scene as key paths ([`crate::scene::Scene::resolved_keys`]): a resume with another
    /// scene or other --set values is refused, naming the keys that differ.
    pub scene_keys: Vec<(String, String)>,
    pub scene_name: String,
    /// Step at which the run stage began, its length in steps, and how many are done.
    pub run_first_step: u64,
    pub run_steps: u64,
    pub done: u64,
    /// Lengths of timeseries.csv and particles.csv when the checkpoint was taken (a resume cuts them back
    /// to these, dropping rows written after it, then appends).
    pub timeseries_bytes: u64,
    pub particles_bytes: Option<u64>,
    pub vtk_frames: Vec<(f64, String)>,
    pub engine: Vec<u8>,
    /// Run-stage machine samples so far, as sums per shaft period (for the summary's period averages).
    pub periods: crate::runner::PeriodLog,
    /// The surface totals at the last timeseries row: its time and per wall (impact energy, sliding work)
    /// [s], [J] (the next row's powers are the rates since).
    pub surface_rows: (f64, Vec<(f64, f64)>),
    /// What the summary reports of the stages before the checkpoint: the settle, the neighbour-list
    /// builds so far and the media taken out for parts.
    pub settle: Option<crate::runner::SettleReport>,
    pub neighbour_builds: u64,
    pub media_removed_for_parts: usize,
}

/// FNV-1a, 64 bit, of bytes (it catches every single-bit flip: each byte step is a bijection of the state).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

pub fn write(path: &Path, ck: &Checkpoint) -> Result<()> {
    let mut bytes = Vec::with_capacity(ck.engine.len() + 1024);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    let version = env!("CARGO_PKG_VERSION").as_bytes();
    bytes.extend_from_slice(&(version.len() as u16).to_le_bytes());
    bytes.extend_from_slice(version);
    let body = postcard::to_allocvec(ck).expect("checkpoint serialises");
    bytes.extend_from_slice(&body);
    bytes.extend_from_slice(&fnv1a(&body).to_le_bytes());
    let tmp = path.with_extension("vbck.tmp");
    let written = (|| {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    written.map_err(|source| {
        // a failed write (a full disk) leaves the last good checkpoint and no temporary file
        let _ = std::fs::remove_file(&tmp);
        Error::Output { path: path.to_path_buf(), source }
    })
}

/// Reads and checks a checkpoint; a file over `max_bytes` (more than any checkpoint of the scene could
/// hold) is refused before it is read into memory.
pub fn read(path: &Path, max_bytes: u64) -> Result<Checkpoint> {
    let bad = |problem: String, fix: &str| Error::invalid("--resume", path.display(), problem, fix);
    let size = std::fs::metadata(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?.len();
    if size > max_bytes {
        return Err(bad(
            format!("{size} bytes: more than a checkpoint of this scene can hold ({max_bytes})"),
            "give the checkpoint.vbck of a run of this scene",
        ));
    }
    let bytes = std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    if bytes.len() < MAGIC.len() + 6 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(bad("not a vibrobowl checkpoint (wrong magic)".into(), "give a checkpoint.vbck written by `vibrobowl run --checkpoint-every`"));
    }
    let mut at = MAGIC.len();
    let version = u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    at += 4;
    let len = u16::from_le_bytes([bytes[at], bytes[at + 1]]) as usize;
    at += 2;
    let crate_version = String::from_utf8_lossy(bytes.get(at..at + len).unwrap_or_default()).to_string();
    at += len;
    if version != FORMAT_VERSION {
        return Err(bad(
            format!("checkpoint format version {version} (written by vibrobowl {crate_version}); this build reads version {FORMAT_VERSION}"),
            "resume with the vibrobowl version that wrote it, or start the run again",
        ));
    }
    let rest = bytes.get(at..).unwrap_or_default();
    let damaged = "use the last complete checkpoint, or start the run again";
    let Some(split) = rest.len().checked_sub(8) else {
        return Err(bad("the checkpoint is cut short (no body and checksum)".into(), damaged));
    };
    let (body, sum) = rest.split_at(split);
    let want = u64::from_le_bytes(sum.try_into().expect("8 bytes"));
    if fnv1a(body) != want {
        return Err(bad("the checkpoint's checksum does not match its contents: the file is damaged or cut short".into(), damaged));
    }
    postcard::from_bytes(body).map_err(|e| bad(format!("the checkpoint body does not decode ({e})"), damaged))
}
