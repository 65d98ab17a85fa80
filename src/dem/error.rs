//! Errors of the engine: bad configuration (naming the field and its allowed range), state files,
//! and numerical failure detected at run time.

use std::path::PathBuf;

/// Everything the engine can refuse or fail at.
#[derive(Debug, thiserror::Error)]
pub enum DemError {
    /// A configuration value outside its allowed range.
    #[error("invalid config: `{field}` = {value}; allowed: {allowed}")]
    Config {
        /// The field, as written in the config (e.g. `width`, `contact.k_n`).
        field: String,
        /// The offending value, printed.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
    /// A config file that does not parse (unknown key, wrong type).
    #[error("cannot read config {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, which names the key.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A state file that is not one this version can load.
    #[error("state file {path}: {message}")]
    State {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The simulation produced a non-finite value (a time step too large, an unstable contact).
    #[error("simulation blew up at t = {t}: {message}")]
    Unstable {
        /// Simulated time [sqrt(d/g)].
        t: f64,
        /// What went non-finite.
        message: String,
    },
}

impl DemError {
    /// A [`DemError::Config`] for `field` with `value` and an `allowed` range.
    pub fn config(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        DemError::Config {
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }

    /// A [`DemError::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        DemError::Io {
            path: path.into(),
            source,
        }
    }
}
