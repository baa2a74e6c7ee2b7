//! The library's one error type.
//!
//! Every variant that concerns a file names it, so the binary can print a single line such as
//! `error: mesh.ply: vertex 12 has a non-finite coordinate` and exit non-zero.

use std::path::PathBuf;

/// What went wrong, and where.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be opened or read (missing, a directory, permissions, I/O failure).
    #[error("{path}: {message}")]
    Io {
        /// The file that could not be read or written.
        path: PathBuf,
        /// A human description of the failure (includes the OS error).
        message: String,
    },
    /// The file was read but its contents are not a valid mesh of the format it claims.
    #[error("{path}: {message}")]
    Parse {
        /// The file being parsed.
        path: PathBuf,
        /// What is wrong, with a line number or byte offset where known.
        message: String,
    },
    /// The file's extension names no format we read.
    #[error("{path}: unknown mesh format (expected .obj, .gltf, .glb, .ply, .stl, .off or .fbx)")]
    UnknownFormat {
        /// The file whose extension was not recognised.
        path: PathBuf,
    },
    /// The mesh parsed but cannot be processed (no triangles left after cleaning, say).
    #[error("{path}: {message}")]
    InvalidMesh {
        /// The file the mesh came from.
        path: PathBuf,
        /// Why the mesh cannot be used.
        message: String,
    },
    /// A numerical stage could not produce its result (factorisation failure, too few vertices).
    #[error("{0}")]
    Numerical(String),
    /// No GPU adapter, a device request failure, a shader or validation error, or a lost device.
    #[error("GPU: {0}")]
    Gpu(String),
    /// The command line asks for something that cannot be done (an option out of range, an
    /// output that would overwrite the input); the message says which option.
    #[error("{0}")]
    Argument(String),
}

impl Error {
    /// An I/O error on `path`, in words a user reads (no such file, permission denied, …).
    pub fn io(path: impl Into<PathBuf>, err: &std::io::Error) -> Self {
        let path = path.into();
        let message = match err.kind() {
            std::io::ErrorKind::NotFound => "no such file".to_string(),
            std::io::ErrorKind::PermissionDenied => "permission denied".to_string(),
            std::io::ErrorKind::IsADirectory => "is a directory, not a mesh file".to_string(),
            _ => format!("cannot read: {err}"),
        };
        Error::Io { path, message }
    }

    /// A parse error naming `path`.
    pub fn parse(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Parse {
            path: path.into(),
            message: message.into(),
        }
    }

    /// A numerical failure (a solve that broke down, a result out of range).
    pub fn numerical(message: impl Into<String>) -> Self {
        Error::Numerical(message.into())
    }

    /// A GPU error with the multi-line wgpu report folded into one line.
    pub(crate) fn gpu(message: impl std::fmt::Display) -> Self {
        let text = message.to_string();
        let parts: Vec<&str> = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.chars().all(|c| "│┌─·^ ".contains(c)))
            .collect();
        Error::Gpu(parts.join(" | "))
    }

    /// A command-line error (exit code 2, like clap's own usage errors).
    pub fn argument(message: impl Into<String>) -> Self {
        Error::Argument(message.into())
    }

    /// The process exit code this error maps to: 1 internal failure (a numerical stage could
    /// not finish on a mesh that passed the checks), 2 bad input (the file, the command line, or
    /// a mesh the stages refuse: too small, not a humanoid, an eigen-solve that fails on it),
    /// 3 GPU failure.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Gpu(_) => 3,
            Error::Numerical(_) => 1,
            _ => 2,
        }
    }
}

thread_local! {
    static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f`, turning a panic into `Err` without the panic message the default hook would print
/// (for the places that contain a third-party panic or a device failure raised as one, and
/// report it as a one-line error instead). Panics elsewhere, and on other threads, print as
/// usual.
pub fn quiet_catch<T>(f: impl FnOnce() -> T) -> std::thread::Result<T> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(|q| q.get()) {
                default(info);
            }
        }));
    });
    let was = QUIET.with(|q| q.replace(true));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(was));
    r
}

/// The library's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
