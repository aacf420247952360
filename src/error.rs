//! The app's error: a message that says what to fix. Every command
//! returns it; `run`, `checkpoint`, `serve`, `post` and `bench` share it
//! from here, so that none of them imports another for its error type.

use crate::scene::SceneError;
use std::fmt;
use std::path::Path;

/// An error of the command line program: a message that says what to fix.
#[derive(Debug)]
pub struct Error(pub String);

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

impl From<floe_core::Unstable> for Error {
    fn from(e: floe_core::Unstable) -> Self {
        Error(e.to_string())
    }
}

impl From<SceneError> for Error {
    fn from(e: SceneError) -> Self {
        Error(e.to_string())
    }
}

/// The error of a file `what` at `path` that could not be written.
pub(crate) fn io_error(what: &str, path: &Path, e: std::io::Error) -> Error {
    Error(format!(
        "cannot write {what} {}: {e} (choose a writable folder with --out)",
        path.display()
    ))
}
