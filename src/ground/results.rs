//! What the ground tools find: a daemon's row as heard, and the results of `stencil mode` and
//! `stencil swarm` (printed, or JSON with `--json`). Plain data, shared by the pure
//! [`super::station`] and its socket shell.

use serde::Serialize;

use crate::mesh::protocol::{Phase, Request};

/// One daemon as the ground sees it.
#[derive(Clone, Debug, Default, Serialize, serde::Deserialize)]
pub struct Row {
    pub sysid: u8,
    pub model: Option<String>,
    pub model_seq: Option<u16>,
    pub phase: Option<String>,
    pub holding: bool,
    pub fcu_link: bool,
    pub position: Option<[f32; 3]>,
    /// The reported velocity NED, m s⁻¹ (LOCAL_POSITION_NED vx, vy, vz).
    #[serde(default)]
    pub velocity: Option<[f32; 3]>,
    /// When the position was heard, s on the station's clock.
    #[serde(skip)]
    pub position_at: Option<f64>,
    pub position_age_s: Option<f64>,
    pub force: Option<f32>,
    pub chi: Option<f32>,
    pub x: Option<f32>,
    /// Height above the swarm origin, m (−position down).
    #[serde(default)]
    pub altitude_m: Option<f32>,
    /// The autopilot's firmware (`px4`, `ardupilot`) and its mode by the firmware's own name
    /// (`OFFBOARD`, `AUTO.LOITER`, `GUIDED`, `LAND`).
    #[serde(default)]
    pub autopilot: Option<String>,
    #[serde(default)]
    pub autopilot_mode: Option<String>,
    /// The autopilot's battery: pack voltage (V), current (A), remaining capacity (%).
    #[serde(default)]
    pub battery_v: Option<f32>,
    #[serde(default)]
    pub battery_a: Option<f32>,
    #[serde(default)]
    pub battery_pct: Option<u8>,
    /// The autopilot's last arm refusal, in its own words (e.g. `PreArm: …`).
    #[serde(default)]
    pub refusal: Option<String>,
    #[serde(skip)]
    pub refusal_id: Option<u16>,
    /// When a new refusal was heard, s on the station's clock.
    #[serde(skip)]
    pub refusal_at: Option<f64>,
}

/// What `stencil mode` found.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ModeResult {
    pub model: String,
    pub id: u16,
    /// UNIX time of the first send.
    pub sent_unix: f64,
    /// Seconds until the last daemon confirmed (or the timeout).
    pub seconds: f64,
    /// System ids whose HEARTBEAT shows the new model.
    pub switched: Vec<u8>,
    /// Roster members that did not confirm.
    pub missing: Vec<u8>,
}

/// One drone's outcome of a waited `stencil swarm` command.
#[derive(Clone, Debug, Serialize)]
pub struct DroneOutcome {
    pub sysid: u8,
    pub accepted: bool,
    /// The flight phase its last heartbeat showed (None: never heard).
    pub phase: Option<String>,
    /// It reached the command's goal phase.
    pub reached: bool,
    /// Its autopilot's refusal heard while this command was asked (arm: e.g. ArduPilot's
    /// `PreArm: Need Position Estimate`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refusal: Option<String>,
}

/// What a waited `stencil swarm` command found: every drone's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct WaitResult {
    pub command: String,
    /// The phase every drone had to reach.
    pub goal: String,
    pub seconds: f64,
    pub drones: Vec<DroneOutcome>,
    /// Roster members that never answered.
    pub silent: Vec<u8>,
}

impl WaitResult {
    pub fn all_reached(&self) -> bool {
        self.drones.iter().all(|d| d.reached)
    }
}

/// The phase a flight command brings a drone to: armed; at altitude (hovering); in formation;
/// landed and disarmed (idle).
pub fn goal_of(req: Request) -> Phase {
    match req {
        Request::Arm => Phase::Armed,
        Request::Takeoff => Phase::Hovering,
        Request::Start => Phase::Formation,
        Request::Land => Phase::Idle,
    }
}

/// What `stencil swarm` found.
#[derive(Clone, Debug, Serialize)]
pub struct FlightResult {
    pub command: String,
    pub accepted: Vec<u8>,
    pub refused: Vec<u8>,
    /// Roster members that did not answer at all.
    pub silent: Vec<u8>,
}
