//! What can stop a demo before its verdict.

use std::error::Error;
use std::fmt;

/// A demo that could not be flown or judged (a failed verdict is not an error: see
/// [`super::run`]).
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// Options out of range, or a combination the demo does not fly.
    #[error("{0}")]
    Options(String),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A file or resource the demo needed, named.
    #[error("{what}")]
    At {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Toml(#[from] toml::ser::Error),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A configuration the demo built or was given (swarm file, simulator, wind, key) that the
    /// libraries refused.
    #[error("{what}")]
    Config {
        what: String,
        #[source]
        source: Box<dyn Error + Send + Sync>,
    },
    /// A library's error, as it is (the swarm file, the simulator's configuration, the wind,
    /// the flight's key).
    #[error(transparent)]
    Library(Box<dyn Error + Send + Sync>),
    /// The flight's processes: a binary missing, no free port, a child or ground tool that
    /// failed.
    #[error("{0}")]
    Process(String),
    /// The flight did not go as scripted.
    #[error("{0}")]
    Flight(String),
}

impl DemoError {
    /// A library's refusal of `what` (its error, typed or a message).
    pub fn config(what: impl Into<String>, source: impl Into<Box<dyn Error + Send + Sync>>) -> Self {
        Self::Config { what: what.into(), source: source.into() }
    }

    /// A library's error, as it is (typed, or a message).
    pub fn lib(source: impl Into<Box<dyn Error + Send + Sync>>) -> Self {
        Self::Library(source.into())
    }

    /// An I/O failure on `what`.
    pub fn at(what: impl Into<String>, source: std::io::Error) -> Self {
        Self::At { what: what.into(), source }
    }
}

pub type Result<T> = std::result::Result<T, DemoError>;

/// An error and its causes, as the binaries print errors (`{:#}` of anyhow): "what: why: why".
pub struct Chain<'a>(pub &'a (dyn Error + 'static));

impl fmt::Display for Chain<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)?;
        let mut cause = self.0.source();
        while let Some(c) = cause {
            write!(f, ": {c}")?;
            cause = c.source();
        }
        Ok(())
    }
}
