//! The daemon's sections of the swarm file: roster, limits, mesh, control loop, FCU link.
//! Optional for `stencil forces` and `stencil check`; the daemon requires what it uses.

use std::net::SocketAddr;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A field of the daemon's sections out of range, and why (the swarm file's path is added by
/// [`crate::config::SwarmFile`]).
#[derive(Clone, Debug, Error, PartialEq, Eq)]
#[error("field `{field}`: {message}")]
pub struct FieldError {
    pub field: &'static str,
    pub message: String,
}

impl FieldError {
    fn new(field: &'static str, message: String) -> Self {
        Self { field, message }
    }
}

/// Slot ↔ MAVLink system id. Default: slot i is system id i + 1 (as `stencil-sim run`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Roster {
    pub system_ids: Vec<u8>,
}

impl Roster {
    pub fn sequential(n: usize) -> Self {
        Self { system_ids: (1..=n).map(|i| i as u8).collect() }
    }

    /// `ground`: the ground stations' ids, which no vehicle may use.
    pub fn validate(&self, bots: usize, ground: &[u8]) -> Result<(), RosterError> {
        if bots > 254 {
            return Err(RosterError::TooMany(bots));
        }
        if self.system_ids.len() != bots {
            return Err(RosterError::Count { ids: self.system_ids.len(), bots });
        }
        if let Some(&id) = self.system_ids.iter().find(|&&id| id == 0) {
            return Err(RosterError::Broadcast(id));
        }
        if let Some(&id) = self.system_ids.iter().find(|id| ground.contains(id)) {
            return Err(RosterError::Ground(id));
        }
        let mut seen = self.system_ids.clone();
        seen.sort_unstable();
        if let Some(w) = seen.windows(2).find(|w| w[0] == w[1]) {
            return Err(RosterError::Twice(w[0]));
        }
        Ok(())
    }
}

/// Why a roster cannot name the swarm's vehicles (`roster.system_ids`).
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum RosterError {
    #[error(
        "a MAVLink swarm has at most 254 vehicles (system ids 1–254; 0 is the broadcast id, 255 the ground's), got {0}"
    )]
    TooMany(usize),
    #[error("lists {ids} system ids for {bots} slots")]
    Count { ids: usize, bots: usize },
    #[error("system id {0} is the broadcast id, not a vehicle")]
    Broadcast(u8),
    #[error("system id {0} is a ground station's (mesh.ground_ids), not a vehicle")]
    Ground(u8),
    #[error("system id {0} appears twice")]
    Twice(u8),
}

/// How daemons hear each other.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshConfig {
    /// Where this daemon listens, e.g. "0.0.0.0:15000"; `{slot}` in the port is not expanded:
    /// on one machine give each daemon its own file or `--mesh-bind`.
    pub bind: SocketAddr,
    /// Where this daemon sends: peers' addresses (fan-out) or one broadcast address.
    pub send_to: Vec<SocketAddr>,
    /// Position reports per second.
    #[serde(default = "default_mesh_rate")]
    pub rate_hz: f64,
    /// A peer's report older than this is treated as missing, s.
    #[serde(default = "default_stale")]
    pub stale_after_s: f64,
    /// The swarm's MAVLink 2 signing key, 64 hex digits. Without it (and without `key_file`)
    /// frames are unsigned: anyone on the network can command the swarm (docs/security.md).
    #[serde(default)]
    pub key_hex: Option<String>,
    /// A file holding the key as 64 hex digits (`stencil keygen`), relative to the swarm file.
    #[serde(default)]
    pub key_file: Option<std::path::PathBuf>,
    /// A new signing stream is taken only with a timestamp this close to our own clock, s.
    #[serde(default = "default_signing_window")]
    pub signing_window_s: f64,
    /// Signed frames a stream may be overtaken by and still be taken (the anti-replay window
    /// of docs/security.md, "Reordering"); 0: timestamps must strictly grow, as the standard.
    #[serde(default = "default_reorder_frames")]
    pub reorder_frames: usize,
    /// How far (s) below a stream's newest timestamp an overtaken frame is still taken.
    #[serde(default = "default_reorder_window")]
    pub reorder_window_s: f64,
    /// Where a daemon keeps the signing timestamps it accepted, so that a restart refuses
    /// replays (`--state-dir` overrides).
    #[serde(default = "default_state_dir")]
    pub state_dir: std::path::PathBuf,
    /// System ids of ground stations whose commands (mode switch, flight sequence) and status
    /// subscriptions are taken (`stencil mode/status/swarm` use 255, as MAVProxy and QGC do).
    #[serde(default = "default_ground_ids")]
    pub ground_ids: Vec<u8>,
    /// Several daemons on one host bind the same port (SO_REUSEADDR) and all hear the
    /// multicast or broadcast frames sent to it: one send per report whatever the swarm size.
    /// Only with multicast or broadcast `send_to` (unicast would reach just one of them).
    #[serde(default)]
    pub shared_port: bool,
    /// Report at a lower rate to the peers that do not need every report (large swarms on a
    /// fan-out mesh; docs/protocol.md, "Report rates"). Absent: every peer gets every report.
    #[serde(default)]
    pub far: Option<FarRate>,
    /// The radio's capacity shared by the whole swarm, kbit/s (e.g. 250 for a SiK radio):
    /// `stencil check` warns when the mesh's computed load exceeds it ([`Self::air_kbps`]).
    #[serde(default)]
    pub link_kbps: Option<f64>,
}

/// On-air sizes (MAVLink 2 signed + IPv4/UDP headers) of a position report and a heartbeat, B.
const REPORT_AIR_BYTES: f64 = 10.0 + 28.0 + 2.0 + 13.0 + 28.0;
const HEARTBEAT_AIR_BYTES: f64 = 10.0 + 9.0 + 2.0 + 13.0 + 28.0;
/// Heartbeats per second to a full-rate peer (the status tick).
const HEARTBEAT_HZ: f64 = 2.0;
/// Peers a daemon asks for the full rate under `mesh.far`, as counted by docs/deploy.md
/// ("Radio budget"): Model A's four stencil neighbours and two near peers.
const FULL_RATE_PEERS: usize = 6;

/// `mesh.far`: every daemon asks the peers it needs (its force's stencil support in either model,
/// and any vehicle near enough to matter for separation) for the full `mesh.rate_hz`; the others
/// hear it at `rate_hz`. Each peer's staleness follows the rate it is sent at.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FarRate {
    /// Reports per second to a peer that has not asked for the full rate, Hz; `mesh.rate_hz`
    /// must be a whole multiple of it.
    #[serde(default = "default_far_rate")]
    pub rate_hz: f64,
    /// A peer this daemon does not need at the full rate is stale after this, s (a needed one
    /// after `mesh.stale_after_s`, as without `far`).
    #[serde(default = "default_far_stale")]
    pub stale_after_s: f64,
    /// A peer closer than this, or closing to it within the horizon (a far period plus
    /// `mesh.stale_after_s`), is asked for the full rate, m.
    #[serde(default = "default_near")]
    pub near_m: f64,
    /// A request for the full rate holds this long; the asking daemon renews it every quarter
    /// of it while it needs the peer, s.
    #[serde(default = "default_lease")]
    pub lease_s: f64,
    /// HEARTBEATs per second to a peer that has not asked for the full rate, Hz (the others get
    /// all of them, 2 Hz): a far peer learns this daemon's phase and model within 1/this s.
    #[serde(default = "default_far_heartbeat")]
    pub heartbeat_hz: f64,
}

impl Default for FarRate {
    fn default() -> Self {
        Self {
            rate_hz: default_far_rate(),
            stale_after_s: default_far_stale(),
            near_m: default_near(),
            lease_s: default_lease(),
            heartbeat_hz: default_far_heartbeat(),
        }
    }
}

fn default_far_rate() -> f64 {
    2.0
}
fn default_far_stale() -> f64 {
    2.0
}
fn default_near() -> f64 {
    10.0
}
fn default_lease() -> f64 {
    2.0
}
fn default_far_heartbeat() -> f64 {
    0.5
}

impl FarRate {
    /// Every how many reports a far peer gets one.
    pub fn every(&self, mesh_rate_hz: f64) -> u32 {
        (mesh_rate_hz / self.rate_hz).round().max(1.0) as u32
    }

    /// Every how many HEARTBEATs (at the status rate) a far peer gets one.
    pub fn beat_every(&self) -> u32 {
        (crate::mesh::protocol::STATUS_HZ / self.heartbeat_hz).round().max(1.0) as u32
    }

    /// How far ahead a peer's approach is judged: it may have reported a far period ago, and a
    /// new request takes up to `mesh.stale_after_s` before the peer's staleness tightens.
    pub fn horizon(&self, near_stale_s: f64) -> f64 {
        1.0 / self.rate_hz + near_stale_s
    }

    /// The closest `near_m` that keeps a far peer out of the separation filter's range until its
    /// full-rate reports arrive: the filter's safety distance plus what two vehicles at the
    /// acceleration limit close in the horizon (a_max H², each a_max H²/2).
    pub fn min_near(&self, near_stale_s: f64, min_separation: f64, max_accel: f64) -> f64 {
        let h = self.horizon(near_stale_s);
        crate::separation::safety_distance(min_separation) + max_accel * h * h
    }

    fn validate(&self, mesh: &MeshConfig) -> Result<(), FieldError> {
        rate("mesh.far.rate_hz", self.rate_hz, 0.1, mesh.rate_hz / 2.0)?;
        let ratio = mesh.rate_hz / self.rate_hz;
        if (ratio - ratio.round()).abs() > 1e-6 {
            return Err(FieldError::new(
                "mesh.far.rate_hz",
                format!("mesh.rate_hz ({}) must be a whole multiple of it, got {}", mesh.rate_hz, self.rate_hz),
            ));
        }
        let two_periods = 2.0 / self.rate_hz;
        rate("mesh.far.stale_after_s", self.stale_after_s, two_periods.max(mesh.stale_after_s), 60.0)?;
        rate("mesh.far.near_m", self.near_m, 0.0, 10_000.0)?;
        rate("mesh.far.lease_s", self.lease_s, 4.0 / mesh.rate_hz, 60.0)?;
        let status = crate::mesh::protocol::STATUS_HZ;
        rate("mesh.far.heartbeat_hz", self.heartbeat_hz, 0.1, status)?;
        let ratio = status / self.heartbeat_hz;
        if (ratio - ratio.round()).abs() > 1e-6 {
            return Err(FieldError::new(
                "mesh.far.heartbeat_hz",
                format!("the status rate ({status} Hz) must be a whole multiple of it, got {}", self.heartbeat_hz),
            ));
        }
        if mesh.shared_port || mesh.send_to.iter().any(is_group) {
            return Err(FieldError::new(
                "mesh.far",
                "needs a fan-out mesh (one unicast address per slot in mesh.send_to): on a multicast or broadcast mesh every daemon hears every report anyway".into(),
            ));
        }
        let mut seen = mesh.send_to.clone();
        seen.sort_unstable();
        if let Some(w) = seen.windows(2).find(|w| w[0] == w[1]) {
            return Err(FieldError::new(
                "mesh.far",
                format!("mesh.send_to lists {} twice: it must list each slot's address once", w[0]),
            ));
        }
        Ok(())
    }
}

/// A multicast or (directed or limited) broadcast IPv4 address.
pub fn is_group(a: &SocketAddr) -> bool {
    match a.ip() {
        std::net::IpAddr::V4(ip) => ip.is_multicast() || ip.is_broadcast() || ip.octets()[3] == 255,
        std::net::IpAddr::V6(ip) => ip.is_multicast(),
    }
}

fn default_signing_window() -> f64 {
    crate::mesh::signing::DEFAULT_WINDOW_S
}

fn default_state_dir() -> std::path::PathBuf {
    "/var/lib/stencil".into()
}

fn default_ground_ids() -> Vec<u8> {
    vec![255]
}

fn default_reorder_frames() -> usize {
    crate::mesh::signing::Reorder::default().frames
}
fn default_reorder_window() -> f64 {
    crate::mesh::signing::Reorder::default().span_s
}
fn default_mesh_rate() -> f64 {
    20.0
}
fn default_stale() -> f64 {
    0.5
}

impl MeshConfig {
    /// The whole swarm's mesh load on the air, kbit/s, computed from the frame sizes (signed,
    /// with IPv4/UDP headers; docs/deploy.md, "Radio budget"): each of `bots` daemons sends
    /// its reports and heartbeats once (broadcast or multicast `send_to`) or once per peer.
    pub fn air_kbps(&self, bots: usize) -> f64 {
        let per_peer = |report_hz: f64, beat_hz: f64| report_hz * REPORT_AIR_BYTES + beat_hz * HEARTBEAT_AIR_BYTES;
        let full = per_peer(self.rate_hz, HEARTBEAT_HZ);
        let peers = bots.saturating_sub(1);
        let per_drone = if self.send_to.iter().all(is_group) {
            full
        } else {
            match &self.far {
                None => peers as f64 * full,
                Some(f) => {
                    let near = peers.min(FULL_RATE_PEERS);
                    near as f64 * full + (peers - near) as f64 * per_peer(f.rate_hz, f.heartbeat_hz)
                }
            }
        };
        bots as f64 * per_drone * 8.0 / 1e3
    }

    /// The signed mesh's reorder window.
    pub fn reorder(&self) -> crate::mesh::signing::Reorder {
        crate::mesh::signing::Reorder { frames: self.reorder_frames, span_s: self.reorder_window_s }
    }

    /// A mesh on `bind` sending to `send_to`, every other field at its default (unsigned).
    pub fn new(bind: SocketAddr, send_to: Vec<SocketAddr>) -> Self {
        Self {
            bind,
            send_to,
            rate_hz: default_mesh_rate(),
            stale_after_s: default_stale(),
            key_hex: None,
            key_file: None,
            signing_window_s: default_signing_window(),
            reorder_frames: default_reorder_frames(),
            reorder_window_s: default_reorder_window(),
            state_dir: default_state_dir(),
            ground_ids: default_ground_ids(),
            shared_port: false,
            far: None,
            link_kbps: None,
        }
    }

    pub fn validate(&self) -> Result<(), FieldError> {
        rate("mesh.rate_hz", self.rate_hz, 1.0, 200.0)?;
        rate("mesh.stale_after_s", self.stale_after_s, 0.01, 60.0)?;
        if self.send_to.is_empty() || self.send_to.len() > 256 {
            return Err(FieldError::new(
                "mesh.send_to",
                format!("needs 1 … 256 addresses, got {}", self.send_to.len()),
            ));
        }
        if let Some(a) = self.send_to.iter().find(|a| a.port() == 0 || a.ip().is_unspecified()) {
            return Err(FieldError::new(
                "mesh.send_to",
                format!("{a} is not an address a peer listens on (port 0 or 0.0.0.0)"),
            ));
        }
        if self.shared_port && !self.send_to.iter().all(is_group) {
            return Err(FieldError::new(
                "mesh.shared_port",
                "needs multicast or broadcast addresses in mesh.send_to".into(),
            ));
        }
        rate("mesh.signing_window_s", self.signing_window_s, 0.5, 600.0)?;
        if self.reorder_frames > 4096 {
            return Err(FieldError::new(
                "mesh.reorder_frames",
                format!("at most 4096 frames, got {}", self.reorder_frames),
            ));
        }
        if !(0.0..=self.signing_window_s).contains(&self.reorder_window_s) {
            return Err(FieldError::new(
                "mesh.reorder_window_s",
                format!(
                    "must be within 0 … mesh.signing_window_s ({} s), got {}",
                    self.signing_window_s, self.reorder_window_s
                ),
            ));
        }
        if self.ground_ids.is_empty() {
            return Err(FieldError::new("mesh.ground_ids", "is empty: no ground station could land the swarm".into()));
        }
        if self.ground_ids.contains(&0) {
            return Err(FieldError::new("mesh.ground_ids", "0 is the broadcast id, not a ground station".into()));
        }
        if self.key_hex.is_some() && self.key_file.is_some() {
            return Err(FieldError::new("mesh.key_file", "give `key_hex` or `key_file`, not both".into()));
        }
        if let Some(far) = &self.far {
            far.validate(self)?;
        }
        if let Some(k) = self.link_kbps.filter(|k| !(k.is_finite() && *k > 0.0)) {
            return Err(FieldError::new("mesh.link_kbps", format!("must be a positive number of kbit/s, got {k}")));
        }
        Ok(())
    }

    /// The decoded signing key: `key_hex`, or the contents of `key_file` (relative to `base`,
    /// the swarm file's folder).
    pub fn key(&self, base: &std::path::Path) -> Result<Option<[u8; 32]>, FieldError> {
        match (&self.key_hex, &self.key_file) {
            (Some(_), Some(_)) => {
                Err(FieldError::new("mesh.key_file", "give `key_hex` or `key_file`, not both".into()))
            }
            (Some(hex), None) => parse_key(hex).map(Some).map_err(|e| FieldError::new("mesh.key_hex", e.to_string())),
            (None, Some(rel)) => {
                let path = base.join(rel);
                let text = read_small(&path, 256).map_err(|e| FieldError::new("mesh.key_file", e.to_string()))?;
                parse_key(text.trim())
                    .map(Some)
                    .map_err(|m| FieldError::new("mesh.key_file", format!("{}: {m}", path.display())))
            }
            (None, None) => Ok(None),
        }
    }
}

/// A small text file, refused (without echoing it) if it is larger than `max` bytes.
pub fn read_small(path: &std::path::Path, max: u64) -> Result<String, ReadError> {
    use std::io::Read;
    let io = |error| ReadError::Io { path: path.into(), error };
    let f = std::fs::File::open(path).map_err(io)?;
    let mut text = String::new();
    f.take(max + 1).read_to_string(&mut text).map_err(io)?;
    if text.len() as u64 > max {
        return Err(ReadError::TooLarge { path: path.into(), max });
    }
    Ok(text)
}

/// Why [`read_small`] read nothing.
#[derive(Debug, Error)]
pub enum ReadError {
    #[error("cannot read {path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{path} is larger than {max} bytes")]
    TooLarge { path: PathBuf, max: u64 },
}

/// 64 hexadecimal digits → 32 bytes, refused if the key is weak ([`key_weakness`]).
pub fn parse_key(hex: &str) -> Result<[u8; 32], KeyError> {
    if hex.len() != 64 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(KeyError::NotHex);
    }
    let mut key = [0u8; 32];
    for (i, k) in key.iter_mut().enumerate() {
        *k = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).map_err(|_| KeyError::NotHex)?;
    }
    match key_weakness(&key) {
        Some(why) => Err(KeyError::Weak(why)),
        None => Ok(key),
    }
}

/// Why a signing key is refused.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum KeyError {
    #[error("must be 64 hexadecimal digits (32 bytes)")]
    NotHex,
    /// The key is one `stencil keygen` would never make (the reason).
    #[error("is a weak key ({0}): make a random one with `stencil keygen`")]
    Weak(String),
}

/// Why a 32-byte key is not one `stencil keygen` would make: all zeros (MAVLink's unset key),
/// fewer than 8 distinct byte values, or a block of ≤ 16 bytes repeated. A uniformly random
/// key is any of these with probability below 10⁻³⁵ (the period-16 case, 256⁻¹⁶, dominates),
/// so nothing real is refused; a typed-in placeholder ("00…", "abab…", "0123…0123…") is.
pub fn key_weakness(key: &[u8; 32]) -> Option<String> {
    if key.iter().all(|&b| b == 0) {
        return Some("all zeros".into());
    }
    let mut seen = [false; 256];
    key.iter().for_each(|&b| seen[b as usize] = true);
    let distinct = seen.iter().filter(|&&s| s).count();
    if distinct < 8 {
        return Some(format!("only {distinct} distinct byte value(s) in 32 bytes"));
    }
    (1..=16).find(|&p| (p..32).all(|i| key[i] == key[i - p])).map(|p| format!("a {p}-byte block repeated"))
}

/// The control loop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Setpoints per second.
    #[serde(default = "default_control_rate")]
    pub rate_hz: f64,
    /// Vehicle mass, kg: the setpoint is F/m.
    pub mass_kg: f64,
    /// Where the pattern's origin sits in the swarm frame (north, east), m.
    #[serde(default)]
    pub centre: [f64; 2],
    /// `start` first flies each drone to its slot; within this distance (m) the formation
    /// force takes over.
    #[serde(default = "default_forming_tolerance")]
    pub forming_tolerance_m: f64,
    /// What flies the slot in formation: the non-affine force (the product) or, as the baseline
    /// of docs/results.md, the autopilot's own position hold at the slot.
    #[serde(default)]
    pub law: ControlLaw,
    /// Non-affine velocity damping c, s⁻¹ (per unit mass), for Model A and Model B: the force
    /// −c ∇χ(v) of the same stencil applied to the members' velocities (docs/physics.md, "The
    /// daemon"). Not in the paper (0, the default, is its literal force); a real airframe's lag
    /// needs it for any useful stiffness.
    #[serde(default)]
    pub damping: Damping,
    /// A member not flying the formation (silent, or on the ground) for this long is gone:
    /// the survivors re-slot into the pattern of N − k bots (`formation::reslot`); 0 never
    /// re-slots (the reduced Ω only), s.
    #[serde(default = "default_reslot_after")]
    pub reslot_after_s: f64,
    /// Model A's weak hold on the ring's affine mode (`formation::affine`): stiffness k, s⁻²,
    /// and damping c of the affine velocity field, s⁻¹ (per unit mass). Keeps a floppy ring's
    /// size and orientation on autopilots that track commanded velocity (docs/physics.md).
    #[serde(default)]
    pub affine_hold: AffineHold,
    /// A member farther than this from where the affine map of the other members puts it is
    /// left out of the force as if missing (`formation::outliers`: one neighbour's bounded say),
    /// m. Absent: off. Half the smallest distance between two pattern points is the natural
    /// radius (`formation::outliers::default_radius`); see docs/security.md for when it helps.
    #[serde(default)]
    pub outlier_residual_m: Option<f64>,
}

/// `control.affine_hold`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AffineHold {
    #[serde(default = "default_affine_k")]
    pub stiffness: f64,
    #[serde(default = "default_affine_c")]
    pub damping: f64,
}

impl Default for AffineHold {
    fn default() -> Self {
        Self { stiffness: default_affine_k(), damping: default_affine_c() }
    }
}

fn default_affine_k() -> f64 {
    0.01
}

fn default_affine_c() -> f64 {
    0.3
}

fn default_reslot_after() -> f64 {
    5.0
}

/// `control.damping`, s⁻¹.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Damping {
    #[serde(default)]
    pub floppy: f64,
    #[serde(default)]
    pub rigid: f64,
}

/// The control law in formation flight.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlLaw {
    /// Acceleration setpoints F_i/m from the non-affine force of the current model.
    #[default]
    Stencil,
    /// Position setpoints at the slot's fixed place in the swarm frame (per-drone absolute
    /// position hold through the autopilot; no mesh information used).
    PositionHold,
}

fn default_forming_tolerance() -> f64 {
    0.5
}

fn default_control_rate() -> f64 {
    50.0
}

impl ControlConfig {
    /// A control loop for a vehicle of `mass_kg`, every other field at its default.
    pub fn new(mass_kg: f64) -> Self {
        Self {
            rate_hz: default_control_rate(),
            mass_kg,
            centre: [0.0; 2],
            forming_tolerance_m: default_forming_tolerance(),
            law: ControlLaw::default(),
            damping: Damping::default(),
            reslot_after_s: default_reslot_after(),
            affine_hold: AffineHold::default(),
            outlier_residual_m: None,
        }
    }

    pub fn validate(&self) -> Result<(), FieldError> {
        rate("control.rate_hz", self.rate_hz, 1.0, 500.0)?;
        rate("control.mass_kg", self.mass_kg, 1e-3, 1e3)?;
        rate("control.forming_tolerance_m", self.forming_tolerance_m, 0.01, 100.0)?;
        rate("control.damping.floppy", self.damping.floppy, 0.0, 100.0)?;
        rate("control.damping.rigid", self.damping.rigid, 0.0, 100.0)?;
        rate("control.affine_hold.stiffness", self.affine_hold.stiffness, 0.0, 10.0)?;
        rate("control.affine_hold.damping", self.affine_hold.damping, 0.0, 10.0)?;
        if let Some(r) = self.outlier_residual_m {
            if r.is_nan() || r <= 0.0 {
                return Err(FieldError::new(
                    "control.outlier_residual_m",
                    format!("must be > 0 m (inf: off), got {r}"),
                ));
            }
        }
        if !(self.reslot_after_s == 0.0 || (0.5..=3600.0).contains(&self.reslot_after_s)) {
            return Err(FieldError::new(
                "control.reslot_after_s",
                format!("must be 0 (never) or 0.5 … 3600 s, got {}", self.reslot_after_s),
            ));
        }
        if !self.centre.iter().all(|c| c.is_finite() && c.abs() <= 100_000.0) {
            return Err(FieldError::new(
                "control.centre",
                format!("must be finite and within 100 km of the origin, got {:?}", self.centre),
            ));
        }
        Ok(())
    }
}

/// The link to the flight controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FcuConfig {
    /// `udpin:0.0.0.0:14540` (SITL), `serial:/dev/ttyAMA0:921600` (hardware).
    pub link: String,
    /// The autopilot's MAVLink component id (its system id is the roster's): frames from any
    /// other (system, component) on the link are ignored and counted.
    #[serde(default = "default_fcu_component")]
    pub component: u8,
    /// No autopilot HEARTBEAT for this long means the link is lost, s.
    #[serde(default = "default_fcu_timeout")]
    pub heartbeat_timeout_s: f64,
    /// The swarm frame's origin. With it, each vehicle's local frame is placed in the swarm
    /// frame from its HOME_POSITION (local tangent plane); without it, every vehicle's local
    /// frame is taken to be the swarm frame (a common EKF origin, docs/deploy.md).
    #[serde(default)]
    pub swarm_origin: Option<GeoPoint>,
    /// Autopilot streams the daemon does not use, turned off on its link at start-up
    /// (MAV_CMD_SET_MESSAGE_INTERVAL −1) to save wake-ups. Message names of the ardupilotmega
    /// dialect; empty keeps the autopilot's defaults (e.g. when other software shares the link).
    #[serde(default = "default_unused_streams")]
    pub unused_streams: Vec<String>,
    /// Rate asked for the readiness streams the daemon reads (SYS_STATUS, GPS_RAW_INT,
    /// EKF_STATUS_REPORT), Hz; 0 leaves the autopilot's rates alone.
    #[serde(default = "default_readiness_rate")]
    pub readiness_rate_hz: f64,
    /// Take the swarm's commands (COMMAND_LONG MAV_CMD_USER_1/2 for component 191) from a
    /// ground station that reaches the daemon through the autopilot (a GCS on the telemetry
    /// radio, routed by ArduPilot or forwarded by PX4): they are trusted as the autopilot link
    /// is, executed, relayed to the (signed) mesh and acknowledged back over the link.
    /// docs/security.md.
    #[serde(default = "default_accept_gcs_commands")]
    pub accept_gcs_commands: bool,
    /// What a PX4 vehicle's formation setpoints carry (ArduPilot: always acceleration).
    #[serde(default)]
    pub px4_setpoint: Px4Setpoint,
    /// Drag rate γ of the model whose velocity `px4_setpoint = "velocity"` sends, s⁻¹ (the
    /// vehicle's linear drag per unit mass; PX4 SIH's `SIH_KDV` / mass = 1 s⁻¹).
    #[serde(default = "default_reference_drag")]
    pub reference_drag_per_s: f64,
    /// Whose time the daemon runs on: the host's (default) or the autopilot's own
    /// (`time_boot_ms`), for lock-stepped simulators that run slower or faster than the wall
    /// clock (docs/deploy.md, "The daemon on the autopilot's clock").
    #[serde(default)]
    pub clock: FcuClock,
}

/// Where the daemon's time (pacing, ages, timers, report times) comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FcuClock {
    /// The host's monotonic clock.
    #[default]
    Host,
    /// The autopilot's boot clock, read from the `time_boot_ms` of its LOCAL_POSITION_NED and
    /// SYSTEM_TIME: a paused autopilot stops the daemon, a faster one speeds it up.
    Autopilot,
}

/// What a PX4 vehicle's SET_POSITION_TARGET_LOCAL_NED carries in formation (docs/deploy.md,
/// "Real PX4").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Px4Setpoint {
    /// Acceleration only (type mask 0x0C3F): PX4 flies it open loop.
    #[default]
    Acceleration,
    /// The horizontal acceleration as feed-forward plus the velocity it implies
    /// ([`crate::fcu::reference`]), which PX4's velocity loop closes; vertical acceleration as
    /// before.
    Velocity,
}

fn default_reference_drag() -> f64 {
    1.0
}

fn default_accept_gcs_commands() -> bool {
    true
}

fn default_unused_streams() -> Vec<String> {
    ["ATTITUDE", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT", "ALTITUDE", "VFR_HUD", "EXTENDED_SYS_STATE"]
        .map(String::from)
        .to_vec()
}

fn default_readiness_rate() -> f64 {
    2.0
}

/// Message ids of `names` (ardupilotmega dialect); the first unknown name is the error.
pub fn message_ids(names: &[String]) -> Result<Vec<u32>, UnknownMessage> {
    use mavlink::Message;
    names
        .iter()
        .map(|n| {
            mavlink::dialects::ardupilotmega::MavMessage::message_id_from_name(n)
                .ok_or_else(|| UnknownMessage(n.clone()))
        })
        .collect()
}

/// A name that is no message of the ardupilotmega dialect.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
#[error("{0:?} is not a MAVLink message name")]
pub struct UnknownMessage(pub String);

/// A geodetic point: degrees, degrees, metres above mean sea level.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeoPoint {
    pub lat: f64,
    pub lon: f64,
    pub alt: f64,
}

fn default_fcu_component() -> u8 {
    1
}

fn default_fcu_timeout() -> f64 {
    3.0
}

impl FcuConfig {
    /// An autopilot on `link`, every other field at its default.
    pub fn new(link: impl Into<String>) -> Self {
        Self {
            link: link.into(),
            component: default_fcu_component(),
            heartbeat_timeout_s: default_fcu_timeout(),
            swarm_origin: None,
            unused_streams: default_unused_streams(),
            readiness_rate_hz: default_readiness_rate(),
            accept_gcs_commands: default_accept_gcs_commands(),
            px4_setpoint: Px4Setpoint::default(),
            reference_drag_per_s: default_reference_drag(),
            clock: FcuClock::default(),
        }
    }

    pub fn validate(&self) -> Result<(), FieldError> {
        rate("fcu.heartbeat_timeout_s", self.heartbeat_timeout_s, 0.1, 60.0)?;
        rate("fcu.reference_drag_per_s", self.reference_drag_per_s, 0.01, 10.0)?;
        crate::fcu::endpoint::Endpoint::parse(&self.link).map_err(|e| FieldError::new("fcu.link", e.to_string()))?;
        if !(self.readiness_rate_hz == 0.0 || (0.2..=50.0).contains(&self.readiness_rate_hz)) {
            return Err(FieldError::new(
                "fcu.readiness_rate_hz",
                format!("must be 0 or 0.2 … 50, got {}", self.readiness_rate_hz),
            ));
        }
        let ids =
            message_ids(&self.unused_streams).map_err(|e| FieldError::new("fcu.unused_streams", e.to_string()))?;
        // The daemon's own inputs cannot be turned off.
        const NEEDED: [(u32, &str); 6] = [
            (0, "HEARTBEAT"),
            (1, "SYS_STATUS"),
            (24, "GPS_RAW_INT"),
            (32, "LOCAL_POSITION_NED"),
            (193, "EKF_STATUS_REPORT"),
            (242, "HOME_POSITION"),
        ];
        if let Some((_, n)) = NEEDED.iter().find(|(id, _)| ids.contains(id)) {
            return Err(FieldError::new(
                "fcu.unused_streams",
                format!("{n} is what the daemon flies by; it cannot be turned off"),
            ));
        }
        if let Some(o) = &self.swarm_origin {
            let ok = (-90.0..=90.0).contains(&o.lat) && (-180.0..=180.0).contains(&o.lon) && o.alt.is_finite();
            if !ok {
                return Err(FieldError::new("fcu.swarm_origin", format!("{o:?} is not a latitude/longitude/altitude")));
            }
        }
        Ok(())
    }
}

fn rate(field: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), FieldError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(FieldError::new(field, format!("must be between {lo} and {hi}, got {v}")))
    }
}
