//! The swarm file (TOML): pattern, models and their h_X. Parsed into typed structs and
//! validated once at start-up; every error names the file and the field.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::formation::swarm::{parse_points, FloppySpec, RigidSpec};
use crate::formation::{FormationError, Model, Pattern, Swarm};
use crate::setpoint::Limits;

pub mod daemon;

pub use daemon::{
    ControlConfig, ControlLaw, Damping, FarRate, FcuClock, FcuConfig, FieldError, GeoPoint, KeyError, MeshConfig,
    ReadError, Roster, RosterError, UnknownMessage,
};

/// Largest |h_X| a swarm file may give, s⁻² per unit mass (kg s⁻²).
pub const MAX_ABS_H_X: f64 = 1e6;
/// Largest swarm file or points file read, bytes (a pattern of 65 536 points fits in ~3 MB).
pub const MAX_FILE_BYTES: u64 = 4 << 20;
/// Largest ring a swarm file may describe (the stencil's set-up is O(N²) in memory and time).
pub const MAX_BOTS: usize = 65_536;

/// What is wrong with a swarm file, naming the file and the field (or section); also what the
/// daemon finds missing in it for its slot ([`crate::daemon::settings::Settings::from_file`]).
#[derive(Debug, Error)]
pub enum ConfigError {
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: field `{field}`: {error}")]
    Invalid { path: PathBuf, field: &'static str, error: FormationError },
    #[error("{path}: field `{field}`: {message}")]
    Field { path: PathBuf, field: &'static str, message: String },
    #[error("{path}: field `roster.system_ids`: {error}")]
    Roster { path: PathBuf, error: RosterError },
    #[error("{path}: the daemon needs {} [{section}] section", article(section))]
    MissingSection { path: PathBuf, section: &'static str },
    #[error("{path}: --slot {slot}: the swarm has {bots} slots")]
    NoSlot { path: PathBuf, slot: usize, bots: usize },
    /// The daemon flies one altitude; the pattern has `dimension` coordinates.
    #[error("the daemon flies 2-D patterns (a formation at one altitude), not {dimension}-D ones")]
    NotPlanar { dimension: usize },
}

/// "an [fcu]", "a [mesh]".
fn article(word: &str) -> &'static str {
    if word.starts_with(['a', 'e', 'f', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    }
}

/// The whole swarm file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwarmFile {
    pub swarm: SwarmSection,
    pub pattern: PatternSpec,
    pub floppy: FloppySpec,
    pub rigid: RigidSpec,
    /// Slot ↔ system id (default: slot i is system id i + 1).
    #[serde(default)]
    pub roster: Option<Roster>,
    /// What a drone may be asked to do (the daemon requires it).
    #[serde(default)]
    pub limits: Option<Limits>,
    #[serde(default)]
    pub mesh: Option<MeshConfig>,
    #[serde(default)]
    pub control: Option<ControlConfig>,
    #[serde(default)]
    pub fcu: Option<FcuConfig>,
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
        let text = daemon::read_small(path, MAX_FILE_BYTES)?;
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
            // h_X < 0 resists non-affine deformation (eq. S9); h_X ≥ 0 amplifies it (a positive
            // h_X tangled every ring it flew), and beyond 1e6 no airframe follows.
            if !(-MAX_ABS_H_X..0.0).contains(&h) {
                return Err(self.field(field, format!("must be negative and at least −{MAX_ABS_H_X:e}, got {h}")));
            }
        }
        if let PatternSpec::Ring { bots, .. } = self.pattern {
            if bots > MAX_BOTS {
                return Err(self.field("pattern.bots", format!("at most {MAX_BOTS} bots, got {bots}")));
            }
        }
        let swarm = self.build_swarm()?;
        self.validate_daemon_sections(swarm.len())?;
        self.validate_separation(&swarm)?;
        self.validate_far(swarm.len())?;
        Ok(swarm)
    }

    /// The mesh's signing key (`mesh.key_hex` or `mesh.key_file`), if the swarm is signed.
    pub fn mesh_key(&self) -> Result<Option<[u8; 32]>, ConfigError> {
        let Some(mesh) = &self.mesh else { return Ok(None) };
        let base = self.path.parent().unwrap_or(Path::new("."));
        mesh.key(base).map_err(|e| self.field(e.field, e.message))
    }

    /// The roster, explicit or the default slot i ↔ system id i + 1.
    pub fn roster(&self, bots: usize) -> Roster {
        self.roster.clone().unwrap_or_else(|| Roster::sequential(bots))
    }

    /// Whether the file configures daemons (then every vehicle needs a MAVLink system id).
    pub fn has_daemon_sections(&self) -> bool {
        self.roster.is_some()
            || self.limits.is_some()
            || self.mesh.is_some()
            || self.control.is_some()
            || self.fcu.is_some()
    }

    fn validate_daemon_sections(&self, bots: usize) -> Result<(), ConfigError> {
        if self.has_daemon_sections() {
            let ground = self.mesh.as_ref().map_or(vec![255], |m| m.ground_ids.clone());
            self.roster(bots)
                .validate(bots, &ground)
                .map_err(|error| ConfigError::Roster { path: self.path.clone(), error })?;
        }
        if let Some(l) = &self.limits {
            l.validate().map_err(|e| self.field("limits", e.to_string()))?;
        }
        let checks = [
            self.mesh.as_ref().map(MeshConfig::validate),
            self.control.as_ref().map(ControlConfig::validate),
            self.fcu.as_ref().map(FcuConfig::validate),
        ];
        if let Some(e) = checks.into_iter().flatten().find_map(Result::err) {
            return Err(self.field(e.field, e.message));
        }
        self.mesh_key().map(|_| ())
    }

    /// The separation filter acts within 1.5 × `limits.min_separation`: a pattern tighter than
    /// that would fight its own neighbours (only checked for daemon files: ≤ 254 vehicles).
    fn validate_separation(&self, swarm: &AnySwarm) -> Result<(), ConfigError> {
        let Some(l) = self.limits.as_ref().filter(|l| l.min_separation > 0.0) else { return Ok(()) };
        let spacing = match (&self.pattern, swarm) {
            (PatternSpec::Ring { bots, radius }, _) => 2.0 * radius * (std::f64::consts::PI / *bots as f64).sin(),
            (_, AnySwarm::D2(s)) => min_distance(s.formation(Model::Floppy).reference()),
            (_, AnySwarm::D3(s)) => min_distance(s.formation(Model::Floppy).reference()),
        };
        let needed = crate::separation::safety_distance(l.min_separation);
        if spacing < needed {
            return Err(self.field(
                "limits.min_separation",
                format!(
                    "{} m needs slots at least {needed} m apart (1.5×), but the pattern's closest slots are {spacing:.3} m apart: space the pattern out or lower it (0 turns the filter off)",
                    l.min_separation
                ),
            ));
        }
        Ok(())
    }

    /// `mesh.far` sends each slot's reports to its own address, and must ask for the full rate
    /// before a far vehicle can reach the separation filter's range.
    fn validate_far(&self, bots: usize) -> Result<(), ConfigError> {
        let Some((mesh, far)) = self.mesh.as_ref().and_then(|m| m.far.map(|f| (m, f))) else { return Ok(()) };
        if mesh.send_to.len() != bots {
            return Err(self.field(
                "mesh.far",
                format!(
                    "needs mesh.send_to to list one address per slot, in slot order ({bots}), got {}",
                    mesh.send_to.len()
                ),
            ));
        }
        if let Some(l) = &self.limits {
            let min = far.min_near(mesh.stale_after_s, l.min_separation, l.max_horizontal_accel);
            if far.near_m < min {
                return Err(self.field(
                    "mesh.far.near_m",
                    format!(
                        "{} m is too close: a far vehicle could reach the separation filter's range before its full-rate reports arrive; at least {min:.2} m (1.5 × limits.min_separation + limits.max_horizontal_accel × ({} s + mesh.stale_after_s)²)",
                        far.near_m,
                        1.0 / far.rate_hz
                    ),
                ));
            }
        }
        Ok(())
    }

    fn build_swarm(&self) -> Result<AnySwarm, ConfigError> {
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
                let text =
                    daemon::read_small(&path, MAX_FILE_BYTES).map_err(|e| self.field("pattern.file", e.to_string()))?;
                // The message only, never the file's text: `file` may name any file.
                let pf: PointsFile = toml::from_str(&text).map_err(|e| {
                    let line = e.span().map(|s| text[..s.start].lines().count().max(1));
                    let at = line.map_or(String::new(), |l| format!(" at line {l}"));
                    self.field(
                        "pattern.file",
                        format!(
                            "{}: not a points file{at} (expected `points = [[x, y], …]` and optional `tags`)",
                            path.display()
                        ),
                    )
                })?;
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

    fn invalid(&self, field: &'static str, error: FormationError) -> ConfigError {
        ConfigError::Invalid { path: self.path.clone(), field, error }
    }

    fn field(&self, field: &'static str, message: String) -> ConfigError {
        ConfigError::Field { path: self.path.clone(), field, message }
    }
}

fn min_distance<const D: usize>(p: &[crate::formation::Point<D>]) -> f64 {
    let mut best = f64::INFINITY;
    for (a, pa) in p.iter().enumerate() {
        for pb in &p[a + 1..] {
            best = best.min((pa - pb).norm());
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "[swarm]\nmodel = \"rigid\"\n[pattern]\nshape = \"ring\"\nbots = 8\nradius = 5.0\n[floppy]\nh_x = -1.0\nneighbours = 4\n[rigid]\nh_x = -1.0\n";
    const DAEMON: &str = "[roster]\nsystem_ids = [1, 2, 3, 4, 5, 6, 7, 8]\n[limits]\nmax_horizontal_accel = 3.0\naltitude = 10.0\ngeofence_radius = 100.0\n[mesh]\nbind = \"127.0.0.1:15000\"\nsend_to = [\"127.0.0.1:15001\"]\n[control]\nmass_kg = 1.5\n[fcu]\nlink = \"udpin:0.0.0.0:14540\"\n";

    fn build(text: &str) -> Result<AnySwarm, ConfigError> {
        SwarmFile::parse(text, Path::new("test.toml"))?.build()
    }

    fn error_of(extra: &str, replace: (&str, &str)) -> String {
        let text = format!("{BASE}{DAEMON}{extra}").replace(replace.0, replace.1);
        build(&text).unwrap_err().to_string()
    }

    #[test]
    fn a_full_daemon_file_builds() {
        let s = build(&format!("{BASE}{DAEMON}")).unwrap();
        assert_eq!((s.len(), s.dimension()), (8, 2));
    }

    #[test]
    fn every_invalid_field_is_named() {
        let cases = [
            (("system_ids = [1, 2, 3, 4,", "system_ids = [1, 2, 2, 4,"), "roster.system_ids"),
            (("system_ids = [1, 2, 3, 4, 5, 6, 7, 8]", "system_ids = [1, 2, 3]"), "roster.system_ids"),
            (("max_horizontal_accel = 3.0", "max_horizontal_accel = -3.0"), "max_horizontal_accel"),
            (("send_to = [\"127.0.0.1:15001\"]", "send_to = []"), "mesh.send_to"),
            (("send_to = [\"127.0.0.1:15001\"]", "send_to = [\"127.0.0.1:0\"]"), "mesh.send_to"),
            (("link = \"udpin:0.0.0.0:14540\"", "link = \"tcpout:\""), "fcu.link"),
            (("link = \"udpin:0.0.0.0:14540\"", "link = \"udpout:127.0.0.1:99999\""), "fcu.link"),
            (("link = \"udpin:0.0.0.0:14540\"", "link = \"serial:/dev/ttyUSB0\""), "fcu.link"),
            (("bind = \"127.0.0.1:15000\"", "bind = \"127.0.0.1:15000\"\nkey_hex = \"xyz\""), "mesh.key_hex"),
            (("mass_kg = 1.5", "mass_kg = 0.0"), "control.mass_kg"),
            (("link = \"udpin:0.0.0.0:14540\"", "link = \"/dev/ttyUSB0\""), "fcu.link"),
            (("h_x = -1.0\nneighbours", "h_x = nan\nneighbours"), "floppy.h_x"),
            (("h_x = -1.0\nneighbours", "h_x = 0.5\nneighbours"), "floppy.h_x"),
            (("h_x = -1.0\nneighbours", "h_x = 0.0\nneighbours"), "floppy.h_x"),
            (("h_x = -1.0\nneighbours", "h_x = -1e300\nneighbours"), "floppy.h_x"),
            (("bots = 8", "bots = 1000000000000"), "pattern.bots"),
            (("system_ids = [1, 2, 3, 4, 5, 6, 7, 8]", "system_ids = [1, 2, 3, 4, 5, 6, 7, 255]"), "roster.system_ids"),
            (
                ("send_to = [\"127.0.0.1:15001\"]", "send_to = [\"127.0.0.1:15001\"]\nground_ids = []"),
                "mesh.ground_ids",
            ),
            (
                ("send_to = [\"127.0.0.1:15001\"]", "send_to = [\"127.0.0.1:15001\"]\nground_ids = [3]"),
                "roster.system_ids",
            ),
            (("max_horizontal_accel = 3.0", "max_horizontal_accel = 1e300"), "max_horizontal_accel"),
            (("geofence_radius = 100.0", "geofence_radius = 100.0\nmin_separation = 3.0"), "limits.min_separation"),
            (("geofence_radius = 100.0", "geofence_radius = 100.0\nmin_separation = -1.0"), "min_separation"),
            (("mass_kg = 1.5", "mass_kg = 1.5\nreslot_after_s = 0.1"), "control.reslot_after_s"),
            (("altitude = 10.0", "altitude = 1e40"), "altitude"),
            (("bind = \"127.0.0.1:15000\"", "bind = \"not an address\""), "bind"),
            (("mass_kg = 1.5", "mass_kg = 1.5\nmas_kg = 2"), "mas_kg"),
            (("mass_kg = 1.5", "mass_kg = 1.5\nlaw = \"hover\""), "law"),
            (("mass_kg = 1.5", "mass_kg = 1.5\ndamping = { rigid = -1.0 }"), "control.damping.rigid"),
            (
                ("link = \"udpin:0.0.0.0:14540\"", "link = \"udpin:0.0.0.0:14540\"\nunused_streams = [\"ATTITUD\"]"),
                "fcu.unused_streams",
            ),
            (
                (
                    "link = \"udpin:0.0.0.0:14540\"",
                    "link = \"udpin:0.0.0.0:14540\"\nunused_streams = [\"LOCAL_POSITION_NED\"]",
                ),
                "fcu.unused_streams",
            ),
            (("link = \"udpin:0.0.0.0:14540\"", "link = \"udpin:0.0.0.0:14540\"\nclock = \"gps\""), "clock"),
        ];
        for ((from, to), field) in cases {
            let e = error_of("", (from, to));
            assert!(e.contains(field), "{from} → {to}: {e}");
        }
    }

    #[test]
    fn the_daemons_clock_is_the_hosts_unless_the_autopilots_is_asked_for() {
        let clock = |text: &str| SwarmFile::parse(text, Path::new("t")).unwrap().fcu.unwrap().clock;
        let file = format!("{BASE}{DAEMON}");
        assert_eq!(clock(&file), FcuClock::Host);
        let link = "link = \"udpin:0.0.0.0:14540\"";
        let autopilot = file.replace(link, &format!("{link}\nclock = \"autopilot\""));
        assert_eq!(clock(&autopilot), FcuClock::Autopilot);
    }

    #[test]
    fn the_far_rate_is_checked_against_the_mesh_and_the_limits() {
        let eight: Vec<String> = (0..8).map(|i| format!("\"127.0.0.1:{}\"", 15000 + i)).collect();
        let fan_out = ("send_to = [\"127.0.0.1:15001\"]", format!("send_to = [{}]", eight.join(", ")));
        let far = |extra: &str| format!("{BASE}{DAEMON}[mesh.far]\n{extra}").replace(fan_out.0, &fan_out.1);
        let f = SwarmFile::parse(&far(""), Path::new("t")).unwrap();
        f.build().unwrap();
        assert_eq!(f.mesh.as_ref().unwrap().far, Some(FarRate::default()));
        let cases = [
            ("rate_hz = 3.0", "mesh.far.rate_hz"),
            ("rate_hz = 15.0", "mesh.far.rate_hz"),
            ("stale_after_s = 0.5", "mesh.far.stale_after_s"),
            ("near_m = 5.0", "mesh.far.near_m"),
            ("lease_s = 0.1", "mesh.far.lease_s"),
            ("heartbeat_hz = 0.3", "mesh.far.heartbeat_hz"),
            ("heartbeat_hz = 4.0", "mesh.far.heartbeat_hz"),
            ("rate = 2.0", "rate"),
        ];
        for (extra, field) in cases {
            let e = build(&far(extra)).unwrap_err().to_string();
            assert!(e.contains(field), "{extra}: {e}");
        }
        let one = format!("{BASE}{DAEMON}[mesh.far]\n");
        assert!(build(&one).unwrap_err().to_string().contains("one address per slot"));
        let twice = far("").replace("\"127.0.0.1:15007\"", "\"127.0.0.1:15006\"");
        assert!(build(&twice).unwrap_err().to_string().contains("twice"));
        let multicast = far("").replace("127.0.0.1:15003", "239.255.42.1:15003");
        assert!(build(&multicast).unwrap_err().to_string().contains("fan-out"));
    }

    #[test]
    fn a_points_file_is_size_limited_and_never_echoed() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("secret.txt"), "root:$6$hunter2:19000:0:99999:7:::\n").unwrap();
        let swarm = |file: &str| {
            BASE.to_string()
                .replace("shape = \"ring\"\nbots = 8\nradius = 5.0", &format!("shape = \"points\"\nfile = \"{file}\""))
        };
        let path = dir.path().join("swarm.toml");
        let e = SwarmFile::parse(&swarm("secret.txt"), &path).unwrap().build().unwrap_err().to_string();
        assert!(e.contains("pattern.file") && e.contains("line 1") && !e.contains("hunter2"), "{e}");
        let e = SwarmFile::parse(&swarm("/dev/zero"), &path).unwrap().build().unwrap_err().to_string();
        assert!(e.contains("larger than"), "{e}");
    }

    #[test]
    fn a_big_ring_without_daemon_sections_needs_no_system_ids() {
        let text = BASE.replace("bots = 8", "bots = 300");
        assert_eq!(build(&text).unwrap().len(), 300);
        let e = build(&format!("{text}{DAEMON}").replace("[roster]\nsystem_ids = [1, 2, 3, 4, 5, 6, 7, 8]\n", ""))
            .unwrap_err();
        assert!(e.to_string().contains("at most 254 vehicles"), "{e}");
    }

    #[test]
    fn the_signing_key_decodes_from_hex() {
        let key = "00112233445566778899aabbccddeeff0f1e2d3c4b5a69788796a5b4c3d2e1ff";
        let f = SwarmFile::parse(
            &format!("{BASE}{DAEMON}").replace("send_to", &format!("key_hex = \"{key}\"\nsend_to")),
            Path::new("t"),
        )
        .unwrap();
        let k = f.mesh_key().unwrap().unwrap();
        assert_eq!((k[0], k[1], k[15], k[31]), (0x00, 0x11, 0xff, 0xff));
    }

    fn with_key(hex: &str) -> Result<Option<[u8; 32]>, ConfigError> {
        let text = format!("{BASE}{DAEMON}").replace("send_to", &format!("key_hex = \"{hex}\"\nsend_to"));
        SwarmFile::parse(&text, Path::new("t")).and_then(|f| f.mesh_key())
    }

    #[test]
    fn weak_keys_are_refused_naming_the_field() {
        for (hex, why) in [
            ("00".repeat(32), "all zeros"),
            ("a5".repeat(32), "distinct byte"),
            ("0102".repeat(16), "distinct byte"),
            ("0123456789abcdef".repeat(4), "8-byte block"),
            ("00112233445566778899aabbccddeeff".repeat(2), "16-byte block"),
            ("00".repeat(16), "64 hexadecimal digits"),
        ] {
            let e = with_key(&hex).unwrap_err().to_string();
            assert!(e.contains("mesh.key_hex") && e.contains(why), "{hex}: {e}");
        }
    }

    proptest::proptest! {
        /// Random keys (what `stencil keygen` makes) are never refused as weak.
        #[test]
        fn random_keys_are_taken(bytes in proptest::array::uniform32(proptest::num::u8::ANY)) {
            let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
            proptest::prop_assert_eq!(with_key(&hex).unwrap(), Some(bytes));
        }
    }
}
