//! Errors of the engine: each names what went wrong and how to fix it.

use std::path::PathBuf;

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    /// A file that is there but cannot be taken as what it should be (not text, far too large).
    #[error("cannot read {path}: {problem}\n  fix: {fix}")]
    Unreadable { path: PathBuf, problem: String, fix: String },

    #[error("{origin}: not valid TOML: {message}\n  fix: correct the syntax at the place shown")]
    Toml { origin: String, message: String },

    /// A scene value that is malformed or physically invalid.
    #[error("scene key `{key}` = {value}: {problem}\n  fix: {fix}")]
    Invalid { key: String, value: String, problem: String, fix: String },

    /// A `--set key=value` that cannot be applied.
    #[error("--set {assignment}: {problem}\n  fix: {fix}")]
    Override { assignment: String, problem: String, fix: String },

    /// The simulation became unphysical; everything written before stays readable.
    #[error("simulation blew up at t = {time:.6e} s (step {step}): {cause}\n  fix: {fix}")]
    BlowUp { time: f64, step: u64, cause: String, fix: String },

    /// Stopped by Ctrl-C, SIGTERM or SIGHUP between two steps; the outputs are complete up to there.
    #[error(
        "interrupted (Ctrl-C, SIGTERM or SIGHUP); the outputs are complete up to the last step taken\n  fix: run again, or resume from a checkpoint (--checkpoint-every, --resume)"
    )]
    Interrupted,

    /// An output of a run that failed (its own error inside); the run stops with it.
    #[error("output `{sink}`: {source}")]
    Sink {
        sink: &'static str,
        #[source]
        source: Box<Error>,
    },

    #[error("writing output {path}: {source}{}", full_disk_fix(source))]
    Output {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl Error {
    /// An invalid scene value, with the key path, the offending value, why, and the fix.
    pub fn invalid(key: impl Into<String>, value: impl std::fmt::Display, problem: impl Into<String>, fix: impl Into<String>) -> Self {
        Error::Invalid { key: key.into(), value: value.to_string(), problem: problem.into(), fix: fix.into() }
    }
}

/// The fix line for a write that failed for want of space.
fn full_disk_fix(e: &std::io::Error) -> &'static str {
    match e.kind() {
        std::io::ErrorKind::StorageFull | std::io::ErrorKind::QuotaExceeded | std::io::ErrorKind::FileTooLarge => {
            "\n  fix: free space on that disk (or raise the file-size limit), or give --out on another; the outputs hold whole rows up to the failure"
        }
        _ => "",
    }
}
