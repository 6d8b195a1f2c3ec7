//! Typed errors of the library. Every error that comes from a file names the file.

use std::path::PathBuf;

/// Everything that can go wrong in the library. The CLI turns these into messages
/// and a non-zero exit code; nothing in the library panics on bad input.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An I/O error while reading or writing `path`.
    #[error("{path}: {err}")]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The underlying error, shown in the message (not also as its `source()`, which
        /// `{:#}` would print a second time).
        err: std::io::Error,
    },
    /// A file whose content is malformed or unsupported.
    #[error("{path}: {msg}")]
    Format {
        /// The file involved.
        path: PathBuf,
        /// What is wrong with it.
        msg: String,
    },
    /// A file or request that is larger than a documented limit.
    #[error("{path}: {msg} (limit: {limit}; raise it with {flag})")]
    Limit {
        /// The file involved.
        path: PathBuf,
        /// What exceeds the limit.
        msg: String,
        /// The limit in force.
        limit: u64,
        /// The flag or variable that overrides the limit.
        flag: &'static str,
    },
    /// A bad argument from the user (not tied to a file).
    #[error("{0}")]
    Invalid(String),
}

/// Result type of the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// A format error for `path`.
    pub fn format(path: impl Into<PathBuf>, msg: impl Into<String>) -> Self {
        Error::Format { path: path.into(), msg: msg.into() }
    }
    /// An I/O error for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), err: source }
    }
}
