//! A campaign flight's physics and autopilots, per backend: each [`Simulator`] starts its
//! processes in the flight's process group and says where each vehicle's daemon links to its
//! autopilot. Real firmware is started from the binary it is given by path, never built.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use stencil::config::GeoPoint;

use super::plan::Backend;
use super::CampaignError;
use crate::autopilot::Flavour;
use crate::demo::processes::Children;
use crate::demo::{sim_config, Options};
use crate::json_physics::config::JsonPhysicsConfig;
use crate::sim::config::{TruthConfig, WindConfig};

/// Where the real firmware binaries are.
#[derive(Clone, Debug, Default)]
pub struct Firmware {
    /// ArduPilot SITL's `build/sitl/bin/arducopter`.
    pub arducopter: Option<PathBuf>,
    /// Its `Tools/autotest/default_params/copter.parm` (default: found from the binary's tree).
    pub arducopter_defaults: Option<PathBuf>,
    /// PX4's `build/px4_sitl_default/bin/px4`.
    pub px4: Option<PathBuf>,
}

/// What one flight's simulator needs to know.
pub struct Setup<'a> {
    pub dir: &'a Path,
    pub vehicles: usize,
    /// Spawn grid spacing, m.
    pub spacing: f64,
    pub wind: WindConfig,
    /// Seeds the sensor noise.
    pub seed: u64,
    /// The `stencil-sim` binary (the physics).
    pub sim: &'a Path,
    /// Free loopback UDP ports, one per vehicle, for links the firmware connects out to
    /// (reserved with the mesh's in one call, so that the two sets cannot meet).
    pub link_ports: &'a [u16],
}

/// What a started simulator serves.
pub struct Started {
    /// Each vehicle's `--fcu-link` for its daemon, in slot order.
    pub links: Vec<String>,
    /// The common origin every autopilot's GPS is relative to (the swarm file's).
    pub origin: GeoPoint,
    /// How many firmware processes follow the physics in the flight's children.
    pub firmware_processes: usize,
}

/// A backend's physics and autopilots.
pub trait Simulator {
    /// Starts them into `children` (the physics first); the ground truth goes to
    /// `setup.dir/truth.jsonl` at 10 Hz.
    fn start(&self, setup: &Setup<'_>, children: &mut Children) -> Result<Started, CampaignError>;
}

/// The simulator of `backend`, with the firmware of `fw`.
pub fn simulator(backend: Backend, fw: &Firmware) -> Result<Box<dyn Simulator>, CampaignError> {
    let missing = |what: &str, flag: &str| CampaignError::Firmware(format!("{what}: give its binary with {flag}"));
    Ok(match backend {
        Backend::Emulated { flavour, guid_options } => Box::new(Emulated { flavour, guid_options }),
        Backend::Arducopter { guid_options } => {
            let binary = fw.arducopter.clone().ok_or_else(|| missing("real ArduCopter", "--arducopter PATH"))?;
            let defaults = match &fw.arducopter_defaults {
                Some(d) => d.clone(),
                // build/sitl/bin/arducopter → the tree's Tools/autotest/default_params.
                None => binary.ancestors().nth(4).unwrap_or(Path::new("/")).join(COPTER_DEFAULTS),
            };
            if !binary.is_file() || !defaults.is_file() {
                return Err(CampaignError::Firmware(format!(
                    "{} or {} not found (build ArduCopter SITL outside the repository, docs/deploy.md)",
                    binary.display(),
                    defaults.display()
                )));
            }
            // Absolute: each SITL runs in its own folder.
            let abs =
                |p: &Path| p.canonicalize().map_err(|e| CampaignError::Io { what: p.display().to_string(), source: e });
            Box::new(Arducopter { binary: abs(&binary)?, defaults: abs(&defaults)?, guid_options })
        }
        Backend::Px4 => {
            let _ = fw.px4.as_ref().ok_or_else(|| missing("real PX4", "--px4 PATH"))?;
            return Err(CampaignError::Firmware("real PX4 over px4-hil: not yet flown by the campaign".into()));
        }
    })
}

/// ArduPilot's default parameters for Copter SITL, in its tree.
const COPTER_DEFAULTS: &str = "Tools/autotest/default_params/copter.parm";

/// The SITLs' common `--home` (ArduPilot's Canberra test field) and the swarm's origin.
pub const HOME: GeoPoint = GeoPoint { lat: -35.363261, lon: 149.165230, alt: 584.0 };

/// Reads the first stdout line of a just-started backend (`{"endpoints": [...]}`).
fn endpoints(child: &mut std::process::Child, what: &str) -> Result<Vec<serde_json::Value>, CampaignError> {
    let stdout = child.stdout.take().ok_or_else(|| CampaignError::Flight(format!("{what}: no stdout")))?;
    let mut line = String::new();
    BufReader::new(stdout)
        .read_line(&mut line)
        .map_err(|e| CampaignError::Io { what: format!("{what}'s endpoints line"), source: e })?;
    let v: serde_json::Value = serde_json::from_str(&line)
        .map_err(|_| CampaignError::Flight(format!("{what} did not start: {:?}", line.trim())))?;
    v["endpoints"].as_array().cloned().ok_or_else(|| CampaignError::Flight(format!("{what}: {line}")))
}

fn log(path: PathBuf) -> Result<std::fs::File, CampaignError> {
    std::fs::File::create(&path)
        .map_err(|e| CampaignError::Io { what: format!("creating {}", path.display()), source: e })
}

/// The emulated autopilots and point-mass plants of `stencil-sim run`.
struct Emulated {
    flavour: Flavour,
    guid_options: u32,
}

impl Simulator for Emulated {
    fn start(&self, s: &Setup<'_>, children: &mut Children) -> Result<Started, CampaignError> {
        let a = Options { vehicles: s.vehicles, spacing: s.spacing, autopilot: self.flavour, ..Options::default() };
        let mut cfg = sim_config::sim_config(&a, &s.dir.join("truth.jsonl"))?;
        cfg.wind = s.wind.clone();
        cfg.seed = s.seed;
        if self.flavour == Flavour::Ardupilot {
            cfg.autopilot.params.insert("GUID_OPTIONS".into(), self.guid_options as f64);
        }
        cfg.validate()?;
        let path = s.dir.join("sim.toml");
        std::fs::write(&path, toml::to_string(&cfg)?)
            .map_err(|e| CampaignError::Io { what: format!("writing {}", path.display()), source: e })?;
        let mut cmd = Command::new(s.sim);
        cmd.args(["run", "--config"]).arg(&path).stdout(Stdio::piped()).stderr(log(s.dir.join("sim.log"))?);
        let child = children.spawn(cmd, "stencil-sim run")?;
        let eps = endpoints(child, "stencil-sim run")?;
        let links: Vec<String> = eps
            .iter()
            .filter_map(|e| e["onboard"].as_str()?.rsplit(':').next()?.parse::<u16>().ok())
            .map(|p| format!("udpout:127.0.0.1:{p}"))
            .collect();
        if links.len() != s.vehicles {
            return Err(CampaignError::Flight(format!(
                "stencil-sim run served {} of {} vehicles",
                links.len(),
                s.vehicles
            )));
        }
        let h = cfg.autopilot.home;
        Ok(Started { links, origin: GeoPoint { lat: h.lat, lon: h.lon, alt: h.alt }, firmware_processes: 0 })
    }
}

/// Real ArduCopter SITL on `stencil-sim json-physics` (docs/deploy.md).
struct Arducopter {
    binary: PathBuf,
    defaults: PathBuf,
    guid_options: u32,
}

impl Arducopter {
    /// Instance `i`'s parameters: its system id, quad-X, MAVLink on SERIAL2, GUIDED timeouts,
    /// no disarm on the ground while the others wait for their EKFs.
    fn params(&self, i: usize) -> String {
        format!(
            "MAV_SYSID {}\nFRAME_CLASS 1\nFRAME_TYPE 1\nSERIAL2_PROTOCOL 2\nGUID_TIMEOUT 1\nDISARM_DELAY 0\nGUID_OPTIONS {}\n",
            i + 1,
            self.guid_options
        )
    }
}

impl Simulator for Arducopter {
    fn start(&self, s: &Setup<'_>, children: &mut Children) -> Result<Started, CampaignError> {
        let cfg = JsonPhysicsConfig {
            vehicles: s.vehicles,
            spacing: s.spacing,
            seed: s.seed,
            wind: s.wind.clone(),
            truth: TruthConfig { path: Some(s.dir.join("truth.jsonl")), rate_hz: 10.0 },
            ..JsonPhysicsConfig::default()
        };
        cfg.validate()?;
        let path = s.dir.join("physics.toml");
        std::fs::write(&path, toml::to_string(&cfg)?)
            .map_err(|e| CampaignError::Io { what: format!("writing {}", path.display()), source: e })?;
        let mut cmd = Command::new(s.sim);
        cmd.args(["json-physics", "--config"])
            .arg(&path)
            .stdout(Stdio::piped())
            .stderr(log(s.dir.join("physics.log"))?);
        let child = children.spawn(cmd, "stencil-sim json-physics")?;
        let eps = endpoints(child, "stencil-sim json-physics")?;
        if eps.len() != s.vehicles {
            return Err(CampaignError::Flight(format!(
                "json-physics served {} of {} instances",
                eps.len(),
                s.vehicles
            )));
        }
        let ports = s.link_ports;
        let home = format!("{},{},{},0", HOME.lat, HOME.lon, HOME.alt);
        for (i, port) in ports.iter().enumerate() {
            let dir = s.dir.join(format!("arducopter-{i}"));
            std::fs::create_dir_all(&dir)
                .map_err(|e| CampaignError::Io { what: format!("creating {}", dir.display()), source: e })?;
            let parm = dir.join("id.parm");
            std::fs::write(&parm, self.params(i))
                .map_err(|e| CampaignError::Io { what: format!("writing {}", parm.display()), source: e })?;
            let mut cmd = Command::new(&self.binary);
            cmd.current_dir(&dir)
                .args(["-w", "--model", "JSON:127.0.0.1", "--speedup", "1", "-I", &i.to_string(), "--serial0", "tcp:0"])
                .arg("--defaults")
                .arg(format!("{},{}", self.defaults.display(), parm.display()))
                .args(["--home", &home, "--serial2", &format!("udpclient:127.0.0.1:{port}")])
                .stdin(Stdio::null())
                .stdout(log(dir.join("sitl.log"))?)
                .stderr(log(dir.join("sitl.err"))?);
            children.spawn(cmd, "arducopter")?;
        }
        let links = ports.iter().map(|p| format!("udpin:127.0.0.1:{p}")).collect();
        Ok(Started { links, origin: HOME, firmware_processes: s.vehicles })
    }
}
