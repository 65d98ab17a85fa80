//! The one error type of the experiment framework, [`ExperimentError`].
//!
//! Every failure an experiment run can meet is a variant here, and every variant names what the
//! user must look at: the config file, profile and field of a bad config; the path of a failed
//! read or write; the column and row of a bad table value; the key of the task that failed. Engine
//! and analysis errors are wrapped, not flattened: [`ExperimentError::TaskFailed`] and
//! [`ExperimentError::Wrapped`] keep the inner error as a boxed `source`, so `{:#}`-style error
//! chains still show it.

use std::path::PathBuf;

/// A boxed error from another module (engine, analysis), kept as the `source` of a variant.
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Everything that can go wrong while configuring, running, verifying or reporting an experiment.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A config file is malformed, lacks a profile, has an unknown key or a value of the wrong
    /// type. `message` says what is allowed.
    #[error("config {file}, profile [{profile}], field `{field}`: {message}")]
    Config {
        /// The config file, as given to the loader.
        file: PathBuf,
        /// The profile table that was being read (`ci`, `quick`, `paper`, or a top-level table).
        profile: String,
        /// The offending key (`-` when the error concerns the whole file).
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },

    /// A file-system operation failed.
    #[error("I/O error at {path}: {source}")]
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// A CSV file could not be read or written, or holds a value that is not a finite number.
    #[error("CSV error in {path}: {message}")]
    Csv {
        /// The CSV file (or `<memory>` for an in-memory table).
        path: PathBuf,
        /// What is wrong, naming the column and row where known.
        message: String,
    },

    /// A table is inconsistent (ragged columns, duplicate or missing column, a NaN or infinity).
    #[error("table error: {0}")]
    Table(String),

    /// `verify` found missing or changed files.
    #[error("verification of {dir} failed: {summary}")]
    Verify {
        /// The experiment output directory that was verified.
        dir: PathBuf,
        /// A one-line summary, e.g. `1 missing, 2 changed`, followed by the paths.
        summary: String,
    },

    /// A task of `RunContext::run_tasks` returned an error; `key` names the task.
    #[error("task `{key}` failed: {source}")]
    TaskFailed {
        /// The task's key, e.g. `T=2/rep=3`.
        key: String,
        /// The task's own error (engine, analysis or framework).
        #[source]
        source: BoxError,
    },

    /// Another error (engine, analysis) raised outside a task, with what was being done.
    #[error("{context}: {source}")]
    Wrapped {
        /// What was being done, e.g. `fitting the spectrum of x_top`.
        context: String,
        /// The inner error.
        #[source]
        source: BoxError,
    },

    /// No experiment in the registry has this name or make target.
    #[error("unknown experiment `{name}`; known names and targets: {known}")]
    UnknownExperiment {
        /// What was asked for.
        name: String,
        /// Comma-separated list of valid names and targets.
        known: String,
    },

    /// An experiment reads the outputs of another that has not been run (or not completed). The
    /// message says how to get them where they are read: `--with-deps`, or a run of the
    /// dependency into that directory, or `--deps-dir` pointing at one done elsewhere.
    #[error(
        "experiment `{experiment}` needs `{path}` from `{dependency}` (profile {profile}), \
         which is missing or incomplete: {reason}. Add `--with-deps` to this command to run \
         `{dependency}` first, or run `sandpile run {dependency} --profile {profile} --out {}` \
         (where it is read from), or point `--deps-dir DIR` at the folder holding a complete \
         `{dependency}` run (read from DIR/{dependency})",
        dependency_dir(.path, .dependency).display()
    )]
    MissingDependency {
        /// The experiment that reads.
        experiment: String,
        /// The experiment whose output is missing.
        dependency: String,
        /// The profile of both.
        profile: String,
        /// The file that was looked for.
        path: PathBuf,
        /// Why it does not count (absent, no manifest, modified, other profile).
        reason: String,
    },

    /// An output path given to the run context is not a plain relative path, or is reserved.
    #[error("invalid output path `{path}`: {reason}")]
    InvalidPath {
        /// The path as given.
        path: String,
        /// Why it is refused.
        reason: String,
    },

    /// A plot could not be drawn.
    #[error("plot `{plot}`: {message}")]
    Plot {
        /// The plot's title.
        plot: String,
        /// The drawing error.
        message: String,
    },

    /// A value could not be (de)serialised (TOML, JSON).
    #[error("cannot {action} {what}: {message}")]
    Serde {
        /// `serialise` or `parse`.
        action: &'static str,
        /// What was being (de)serialised, usually a path.
        what: String,
        /// The serde error.
        message: String,
    },

    /// A sharded run (`--shard I/N`) computed its share of tasks and stopped before the
    /// experiment's outputs; the run is completed by a run without `--shard`.
    #[error(
        "shard {index}/{count} of `{experiment}` done: computed {computed} task(s), {remaining} \
         task(s) belong to other shards; run without --shard once every shard is done"
    )]
    ShardDone {
        /// The experiment.
        experiment: String,
        /// This shard's index (0-based).
        index: usize,
        /// The number of shards.
        count: usize,
        /// Tasks this shard computed or found cached.
        computed: usize,
        /// Tasks left to the other shards and not yet cached.
        remaining: usize,
    },

    /// A stop was requested (SIGTERM, SIGINT; see [`crate::interrupt`]): no task was started
    /// after it, the tasks in flight wrote their checkpoints where they keep one, and every
    /// finished task is cached, so the same command resumes.
    #[error(
        "`{experiment}` stopped by signal {signal}: finished tasks are cached and the tasks in \
         flight checkpointed where they keep checkpoints; run the same command to resume"
    )]
    Interrupted {
        /// The experiment.
        experiment: String,
        /// The signal's number (15 SIGTERM, 2 SIGINT).
        signal: i32,
    },

    /// A rule of the framework was broken by the caller (e.g. duplicate task keys).
    #[error("{0}")]
    Usage(String),
}

impl ExperimentError {
    /// An [`ExperimentError::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ExperimentError::Io {
            path: path.into(),
            source,
        }
    }

    /// Wraps an engine or analysis error with what was being done.
    pub fn wrap(context: impl Into<String>, source: impl Into<BoxError>) -> Self {
        ExperimentError::Wrapped {
            context: context.into(),
            source: source.into(),
        }
    }

    /// The process exit code the CLI uses for this error: 2 for bad config or usage, 3 for a
    /// failed verification, 4 for a missing dependency, 128 + the signal for a stop request, 1
    /// otherwise. A finished shard is 0.
    pub fn exit_code(&self) -> u8 {
        match self {
            ExperimentError::Config { .. }
            | ExperimentError::UnknownExperiment { .. }
            | ExperimentError::Usage(_)
            | ExperimentError::InvalidPath { .. } => 2,
            ExperimentError::Verify { .. } => 3,
            ExperimentError::MissingDependency { .. } => 4,
            ExperimentError::ShardDone { .. } => 0,
            ExperimentError::Interrupted { signal, .. } => (128 + signal).clamp(1, 255) as u8,
            _ => 1,
        }
    }
}

/// The directory of dependency `dependency` that `path` (a file looked for in it) lies in: its
/// nearest ancestor named after the dependency (dependencies are read from
/// `<deps dir>/<name>/`), else its parent.
fn dependency_dir<'a>(path: &'a std::path::Path, dependency: &str) -> &'a std::path::Path {
    path.ancestors()
        .skip(1)
        .find(|a| a.file_name().is_some_and(|n| n == dependency))
        .or_else(|| path.parent())
        .unwrap_or(path)
}

/// Shorthand for results of this module.
pub type Result<T, E = ExperimentError> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_failed_keeps_source_and_names_key() {
        let inner: BoxError = "overlap too large".into();
        let e = ExperimentError::TaskFailed {
            key: "T=2/rep=3".into(),
            source: inner,
        };
        let text = e.to_string();
        assert!(text.contains("T=2/rep=3"), "{text}");
        assert!(text.contains("overlap too large"), "{text}");
        let src = std::error::Error::source(&e).expect("source kept");
        assert_eq!(src.to_string(), "overlap too large");
        assert_eq!(e.exit_code(), 1);
    }

    #[test]
    fn config_error_names_file_profile_field() {
        let e = ExperimentError::Config {
            file: "experiments/fig10.toml".into(),
            profile: "ci".into(),
            field: "n_stepz".into(),
            message: "unknown field".into(),
        };
        let text = e.to_string();
        for part in [
            "experiments/fig10.toml",
            "[ci]",
            "`n_stepz`",
            "unknown field",
        ] {
            assert!(text.contains(part), "{text} lacks {part}");
        }
        assert_eq!(e.exit_code(), 2);
    }
}
