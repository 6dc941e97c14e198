//! The flight log: what the ground station heard of the mesh, as JSON lines (docs/view.md,
//! "The flight log"). The first line is `start` (the swarm file, without its `[mesh]` section,
//! so that no key is ever written); then one `status` line per sample (every daemon's status
//! row as `stencil status --json` prints it, with the UNIX time of the sample); `command` lines
//! for what the view sent.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::SwarmFile;
use crate::ground::Row;

/// The format's name and version, in the `start` line.
pub const FORMAT: &str = "stencil-flight-log/1";

/// One line of the log.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Line {
    Start {
        format: String,
        unix: f64,
        roster: Vec<u8>,
        signed: bool,
        /// The swarm file (TOML) without `[mesh]`.
        swarm: String,
    },
    Status {
        unix: f64,
        rows: Vec<Row>,
    },
    Command {
        unix: f64,
        command: String,
        ok: bool,
        detail: serde_json::Value,
    },
}

/// Errors reading or writing a log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("{0}: {1}")]
    Io(PathBuf, std::io::Error),
    #[error("{0}:{1}: {2}")]
    Parse(PathBuf, usize, serde_json::Error),
    #[error("{0}: the first line is not a `start` line of {FORMAT}")]
    NoStart(PathBuf),
    #[error("{0}: the swarm file in the start line: {1}")]
    Swarm(PathBuf, crate::config::ConfigError),
    #[error("cannot write the swarm file into the log: {0}")]
    Toml(#[from] toml::ser::Error),
}

/// Writes a log line by line (flushed, so a log cut short by Ctrl-C is still read).
pub struct Writer {
    path: PathBuf,
    w: std::io::BufWriter<std::fs::File>,
}

impl Writer {
    pub fn create(path: &Path, file: &SwarmFile, roster: &[u8], signed: bool, unix: f64) -> Result<Self, LogError> {
        let f = std::fs::File::create(path).map_err(|e| LogError::Io(path.into(), e))?;
        let mut w = Self { path: path.into(), w: std::io::BufWriter::new(f) };
        let mut public = file.clone();
        public.mesh = None;
        let swarm = toml::to_string(&public)?;
        w.line(&Line::Start { format: FORMAT.into(), unix, roster: roster.to_vec(), signed, swarm })?;
        Ok(w)
    }

    pub fn line(&mut self, l: &Line) -> Result<(), LogError> {
        let s = serde_json::to_string(l).map_err(|e| LogError::Parse(self.path.clone(), 0, e))?;
        writeln!(self.w, "{s}").and_then(|_| self.w.flush()).map_err(|e| LogError::Io(self.path.clone(), e))
    }
}

/// A log read back: its swarm file and its lines after `start`.
pub struct Log {
    pub unix0: f64,
    pub roster: Vec<u8>,
    pub swarm: SwarmFile,
    pub lines: Vec<Line>,
}

pub fn read(path: &Path) -> Result<Log, LogError> {
    let text = std::fs::read_to_string(path).map_err(|e| LogError::Io(path.into(), e))?;
    let mut lines = Vec::new();
    for (k, l) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        match serde_json::from_str::<Line>(l) {
            Ok(line) => lines.push(line),
            // The last line of a log cut short may be half written.
            Err(_) if k + 1 == text.lines().count() && k > 0 => {}
            Err(e) => return Err(LogError::Parse(path.into(), k + 1, e)),
        }
    }
    let mut it = lines.into_iter();
    let Some(Line::Start { format, unix, roster, swarm, .. }) = it.next() else {
        return Err(LogError::NoStart(path.into()));
    };
    if format != FORMAT {
        return Err(LogError::NoStart(path.into()));
    }
    let swarm = SwarmFile::parse(&swarm, path).map_err(|e| LogError::Swarm(path.into(), e))?;
    Ok(Log { unix0: unix, roster, swarm, lines: it.collect() })
}
