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

    #[error("writing output {path}: {source}")]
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
