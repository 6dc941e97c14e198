//! The swarm file (TOML): pattern, models and their h_X. Parsed into typed structs and
//! validated once at start-up; every error names the file and the field.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::formation::swarm::{parse_points, FloppySpec, RigidSpec};
use crate::formation::{FormationError, Model, Pattern, Swarm};

#[derive(Debug, Error)]
pub enum ConfigError {
    #[error("cannot read {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: field `{field}`: {source}")]
    Invalid { path: PathBuf, field: &'static str, source: FormationError },
    #[error("{path}: field `{field}`: {message}")]
    Field { path: PathBuf, field: &'static str, message: String },
}

/// The whole swarm file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwarmFile {
    pub swarm: SwarmSection,
    pub pattern: PatternSpec,
    pub floppy: FloppySpec,
    pub rigid: RigidSpec,
    /// Where the file was read from (for relative paths and messages).
    #[serde(skip)]
    pub path: PathBuf,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwarmSection {
    /// The model the swarm starts in.
    pub model: Model,
    /// Optional human name.
    #[serde(default)]
    pub name: Option<String>,
}

/// The reference pattern: a ring, or a list of points (inline or from another TOML file).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "lowercase", deny_unknown_fields)]
pub enum PatternSpec {
    Ring {
        bots: usize,
        radius: f64,
    },
    Points {
        #[serde(default)]
        points: Option<Vec<Vec<f64>>>,
        /// A TOML file with `points = [[x, y(, z)], …]` (and optional `tags`), relative to this one.
        #[serde(default)]
        file: Option<PathBuf>,
        #[serde(default)]
        tags: Option<Vec<String>>,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PointsFile {
    points: Vec<Vec<f64>>,
    #[serde(default)]
    tags: Option<Vec<String>>,
}

/// Points as read from TOML: one list of coordinates per point.
type Coordinates = Vec<Vec<f64>>;

/// A validated swarm, in its dimension.
#[derive(Clone, Debug)]
pub enum AnySwarm {
    D2(Swarm<2>),
    D3(Swarm<3>),
}

impl AnySwarm {
    pub fn dimension(&self) -> usize {
        match self {
            AnySwarm::D2(_) => 2,
            AnySwarm::D3(_) => 3,
        }
    }

    pub fn len(&self) -> usize {
        match self {
            AnySwarm::D2(s) => s.active().len(),
            AnySwarm::D3(s) => s.active().len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl SwarmFile {
    /// Reads and parses a swarm file (no validation of the physics yet: see [`SwarmFile::build`]).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read { path: path.into(), source })?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let mut f: SwarmFile =
            toml::from_str(text).map_err(|e| ConfigError::Parse { path: path.into(), message: e.to_string() })?;
        f.path = path.to_path_buf();
        Ok(f)
    }

    /// Loads and builds in one go.
    pub fn open(path: &Path) -> Result<(Self, AnySwarm), ConfigError> {
        let f = Self::load(path)?;
        let s = f.build()?;
        Ok((f, s))
    }

    /// Builds the pattern and both models' reference data, validating every field.
    pub fn build(&self) -> Result<AnySwarm, ConfigError> {
        for (field, h) in [("floppy.h_x", self.floppy.h_x), ("rigid.h_x", self.rigid.h_x)] {
            if !h.is_finite() {
                return Err(self.field(field, format!("must be a finite number, got {h}")));
            }
        }
        match &self.pattern {
            PatternSpec::Ring { bots, radius } => {
                let p = Pattern::ring(*bots, *radius).map_err(|e| self.invalid("pattern", e))?;
                self.swarm_of(&p).map(AnySwarm::D2)
            }
            PatternSpec::Points { points, file, tags } => {
                let (points, tags) = self.points(points, file, tags)?;
                match points.first().map(Vec::len) {
                    Some(2) => self.swarm_of(&self.pattern_of::<2>(&points, tags)?).map(AnySwarm::D2),
                    Some(3) => self.swarm_of(&self.pattern_of::<3>(&points, tags)?).map(AnySwarm::D3),
                    other => {
                        Err(self.field("pattern.points", format!("points must have 2 or 3 coordinates, got {other:?}")))
                    }
                }
            }
        }
    }

    fn points(
        &self,
        inline: &Option<Vec<Vec<f64>>>,
        file: &Option<PathBuf>,
        tags: &Option<Vec<String>>,
    ) -> Result<(Coordinates, Option<Vec<String>>), ConfigError> {
        match (inline, file) {
            (Some(p), None) => Ok((p.clone(), tags.clone())),
            (None, Some(rel)) => {
                let path = self.path.parent().unwrap_or(Path::new(".")).join(rel);
                let text = std::fs::read_to_string(&path)
                    .map_err(|source| ConfigError::Read { path: path.clone(), source })?;
                let pf: PointsFile = toml::from_str(&text)
                    .map_err(|e| ConfigError::Parse { path: path.clone(), message: e.to_string() })?;
                Ok((pf.points, tags.clone().or(pf.tags)))
            }
            _ => Err(self.field("pattern", "give exactly one of `points` and `file`".into())),
        }
    }

    fn pattern_of<const D: usize>(
        &self,
        pts: &[Vec<f64>],
        tags: Option<Vec<String>>,
    ) -> Result<Pattern<D>, ConfigError> {
        let p = parse_points::<D>(pts, "pattern.points").map_err(|e| self.invalid("pattern.points", e))?;
        Pattern::from_points(p, tags).map_err(|e| self.invalid("pattern.points", e))
    }

    fn swarm_of<const D: usize>(&self, p: &Pattern<D>) -> Result<Swarm<D>, ConfigError> {
        let floppy = crate::formation::swarm::floppy(p, &self.floppy).map_err(|e| self.invalid("floppy", e))?;
        let rigid = crate::formation::swarm::rigid(p, &self.rigid).map_err(|e| self.invalid("rigid", e))?;
        Ok(Swarm::from_formations(floppy, rigid, self.swarm.model, &self.rigid))
    }

    fn invalid(&self, field: &'static str, source: FormationError) -> ConfigError {
        ConfigError::Invalid { path: self.path.clone(), field, source }
    }

    fn field(&self, field: &'static str, message: String) -> ConfigError {
        ConfigError::Field { path: self.path.clone(), field, message }
    }
}
