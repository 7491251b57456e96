//! What can stop a study: a file, a request, the engine, a figure, a check that cannot be
//! evaluated, or runs that failed. One type, so `ptc-brake study` reports them one way.

use crate::api::RequestError;
use crate::engine::EngineError;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why a study (or one of its runs) did not complete.
#[derive(Clone, Debug, thiserror::Error)]
pub enum StudyError {
    /// A file or directory could not be read, created or written.
    #[error("{action} {}: {source}", path.display())]
    Io {
        /// `reading`, `creating`, `writing`.
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// What the system said (shared: a run's outcome is kept and cloned).
        #[source]
        source: Arc<std::io::Error>,
    },
    /// JSON that does not parse into what the study needs, or a value that does not serialize.
    #[error("{what}: {source}")]
    Json {
        /// What was being parsed or written.
        what: String,
        /// What serde_json said.
        #[source]
        source: Arc<serde_json::Error>,
    },
    /// A study's request is not valid.
    #[error("invalid request: {0}")]
    Invalid(#[from] RequestError),
    /// The engine could not make the prediction.
    #[error("engine: {0}")]
    Engine(#[from] EngineError),
    /// A figure could not be drawn (the plotting backend's error, in its words).
    #[error("figure: {0}")]
    Plot(String),
    /// A case's check cannot be evaluated on its runs (why, in words).
    #[error("{0}")]
    Check(String),
    /// A named part of a study failed (a case's role, a variant).
    #[error("{context}: {source}")]
    In {
        /// The part.
        context: String,
        /// Why.
        #[source]
        source: Box<StudyError>,
    },
    /// Some of a study's runs failed; the others' results were written.
    #[error("{} run(s) failed: {}", .0.len(), .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
    Runs(Vec<StudyError>),
}

impl StudyError {
    /// An I/O error on `path` while `action` (`reading`, `creating`, `writing`) it.
    pub fn io<'a>(action: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> StudyError + 'a {
        move |e| StudyError::Io { action, path: path.to_path_buf(), source: Arc::new(e) }
    }

    /// A JSON error while handling `what`.
    pub fn json(what: impl Into<String>) -> impl FnOnce(serde_json::Error) -> StudyError {
        let what = what.into();
        move |e| StudyError::Json { what, source: Arc::new(e) }
    }

    /// This error, as the failure of the named part.
    pub fn within(self, context: impl Into<String>) -> StudyError {
        StudyError::In { context: context.into(), source: Box::new(self) }
    }
}

/// A check's reason it cannot be evaluated.
impl From<String> for StudyError {
    fn from(why: String) -> Self {
        StudyError::Check(why)
    }
}

/// A check's reason it cannot be evaluated.
impl From<&str> for StudyError {
    fn from(why: &str) -> Self {
        StudyError::Check(why.to_string())
    }
}
