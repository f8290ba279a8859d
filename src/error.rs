//! The crate-wide error type and its mapping to exit statuses (docs/formats.md §7).
//!
//! Every area has its own `thiserror` enum; this one gathers them so the CLI can map an
//! error to an exit status: [`Error::CheckFailed`] → 1, everything else (bad input,
//! usage, I/O on a named file) → 2. Messages name the file and, where it applies, the
//! row, column or C3D section, and what was expected.

use std::path::PathBuf;

/// Result alias for the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Every error the library reports.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a named file failed.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file's contents are not what was expected (parse error, schema, range).
    #[error("{path}: {message}")]
    BadInput { path: PathBuf, message: String },
    /// Inconsistent or invalid arguments or settings not tied to one file.
    #[error("{0}")]
    Usage(String),
    /// A file format's own error (e.g. [`C3dError`](crate::formats::c3d::C3dError)), converted by
    /// `From` in the module that owns the format; its message already names the file and
    /// the place in it.
    #[error(transparent)]
    Format(Box<dyn std::error::Error + Send + Sync + 'static>),
    /// The work ran but a check it performs failed (exit status 1).
    #[error("check failed: {0}")]
    CheckFailed(String),
}

impl Error {
    /// A bad-input error about `path`.
    pub fn bad_input(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::BadInput { path: path.into(), message: message.into() }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }

    /// The process exit status for this error: 1 for a failed check, 2 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::CheckFailed(_) => 1,
            _ => 2,
        }
    }
}
