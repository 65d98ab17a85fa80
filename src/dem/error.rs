//! Errors of the engine: bad configuration (naming the file, the field, the value and its allowed
//! range), state files (saying whether a file is foreign, of another version, truncated or
//! corrupted), and numerical failure detected at run time (with a diagnostic).
//!
//! [`DemError::exit_code`] is what the command line returns for each: 2 for bad input (a config
//! or a state file refused), 3 for a run stopped by a guard, 1 for a failed read or write, 128 +
//! the signal for a run stopped by SIGTERM or SIGINT.

use std::path::{Path, PathBuf};

/// Everything the engine can refuse or fail at.
#[derive(Debug, thiserror::Error)]
pub enum DemError {
    /// A configuration value outside its allowed range.
    #[error("{}invalid config: `{field}` = {value}; allowed: {allowed}", in_file(.file))]
    Config {
        /// The config file, when known.
        file: Option<PathBuf>,
        /// The field, as written in the config (e.g. `width`, `contact.k_n`).
        field: String,
        /// The offending value, printed.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
    /// A config file that does not parse (TOML syntax, unknown key, wrong type, missing key).
    #[error("{}: {message}", .path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The field concerned (dotted path, e.g. `pile.fill_angle_deg`), when known.
        field: Option<String>,
        /// One line: what is wrong, the value, and what is allowed.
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
    /// Writing an output file failed.
    #[error("cannot write {path}: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        message: String,
    },
    /// A state file that is not one this version can load: foreign, of another version,
    /// truncated, corrupted, or inconsistent.
    #[error("state file {path}: {message}")]
    State {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A run-time guard stopped the simulation: a non-finite value, or an overlap beyond
    /// [`crate::dem::integrate::MAX_OVERLAP_FRACTION`] of a radius (a time step too large for the
    /// collisions, or an impact too fast for the contact stiffness).
    #[error("simulation stopped at t = {t:.6}: {message}")]
    Unstable {
        /// Simulated time [sqrt(d/g)].
        t: f64,
        /// The diagnostic: grain, overlap, speed, dt and the dt that would resolve it.
        message: String,
    },
    /// A stop was requested (SIGTERM, SIGINT: see [`crate::interrupt`]); a run with a checkpoint
    /// folder wrote its checkpoint first, so the same command resumes it.
    #[error("stopped by signal {signal} at t = {t:.3}{}", if *.checkpointed { " after writing a checkpoint" } else { "" })]
    Interrupted {
        /// The signal's number (15 SIGTERM, 2 SIGINT).
        signal: i32,
        /// Simulated time [sqrt(d/g)] of the stop.
        t: f64,
        /// Whether a checkpoint was written.
        checkpointed: bool,
    },
}

fn in_file(file: &Option<PathBuf>) -> String {
    match file {
        Some(f) => format!("{}: ", f.display()),
        None => String::new(),
    }
}

impl DemError {
    /// A [`DemError::Config`] for `field` with `value` and an `allowed` range.
    pub fn config(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        DemError::Config {
            file: None,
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

    /// A [`DemError::State`] for `path`.
    pub fn state(path: &Path, message: impl Into<String>) -> Self {
        DemError::State {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// The same error, naming `path` as the config file if it is a [`DemError::Config`] without
    /// one.
    pub fn in_file(self, path: &Path) -> Self {
        match self {
            DemError::Config {
                file: None,
                field,
                value,
                allowed,
            } => DemError::Config {
                file: Some(path.to_path_buf()),
                field,
                value,
                allowed,
            },
            other => other,
        }
    }

    /// The field a config error names, if any.
    pub fn field(&self) -> Option<&str> {
        match self {
            DemError::Config { field, .. } => Some(field),
            DemError::Parse { field, .. } => field.as_deref(),
            _ => None,
        }
    }

    /// The process exit code of the command line for this error: 2 bad input (config, state
    /// file), 3 a run stopped by a guard, 1 a failed read or write.
    pub fn exit_code(&self) -> u8 {
        match self {
            DemError::Config { .. } | DemError::Parse { .. } | DemError::State { .. } => 2,
            DemError::Unstable { .. } => 3,
            DemError::Io { .. } | DemError::Write { .. } => 1,
            DemError::Interrupted { signal, .. } => (128 + signal).clamp(1, 255) as u8,
        }
    }
}
