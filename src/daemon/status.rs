//! What a daemon tells the mesh and ground stations about itself: its HEARTBEAT (custom_mode
//! packs the model, the model command's sequence number and the flight phase) and a DEBUG_VECT
//! "stencil" with |F|, χ_i and X. Pure encoding; `stencil status` decodes the same.

use mavlink::dialects::common::{
    MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, DEBUG_VECT_DATA, HEARTBEAT_DATA,
};
use serde::Serialize;

use super::flight::Phase;
use crate::formation::Model;

/// The status a daemon's HEARTBEAT carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Beat {
    pub model: Model,
    pub seq: u16,
    pub phase: Phase,
    /// Holding position because the force cannot be computed.
    pub holding: bool,
    /// The autopilot link is up.
    pub fcu_link: bool,
}

const HOLDING: u32 = 1 << 8;
const LINK: u32 = 1 << 9;

impl Beat {
    pub fn custom_mode(&self) -> u32 {
        let model = matches!(self.model, Model::Rigid) as u32;
        let flags = if self.holding { HOLDING } else { 0 } | if self.fcu_link { LINK } else { 0 };
        model | (self.phase as u32) << 4 | flags | (self.seq as u32) << 16
    }

    pub fn heartbeat(&self) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: self.custom_mode(),
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    /// A daemon's status from its HEARTBEAT (None: not a daemon's heartbeat).
    pub fn decode(hb: &HEARTBEAT_DATA) -> Option<Self> {
        if hb.mavtype != MavType::MAV_TYPE_ONBOARD_CONTROLLER {
            return None;
        }
        let c = hb.custom_mode;
        Some(Self {
            model: if c & 1 == 1 { Model::Rigid } else { Model::Floppy },
            seq: (c >> 16) as u16,
            phase: Phase::from_u8(((c >> 4) & 0xF) as u8)?,
            holding: c & HOLDING != 0,
            fcu_link: c & LINK != 0,
        })
    }
}

/// |F| (m s⁻² per unit mass... the setpoint before clamping), χ_i and X as a DEBUG_VECT.
pub fn forces(time_usec: u64, force: f64, chi: f64, x: f64) -> MavMessage {
    MavMessage::DEBUG_VECT(DEBUG_VECT_DATA {
        time_usec,
        x: force as f32,
        y: chi as f32,
        z: x as f32,
        name: "stencil".into(),
    })
}

/// Counters a daemon keeps and writes to its `--stats` file (JSON).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Stats {
    pub slot: usize,
    pub sysid: u8,
    pub model: String,
    pub model_seq: u16,
    pub phase: String,
    /// Wall-clock (UNIX, s) times at which this daemon adopted a new model.
    pub model_switches_unix: Vec<(String, f64)>,
    pub setpoints_sent: u64,
    pub setpoints_clamped: u64,
    pub setpoints_fenced: u64,
    /// Ticks on which the force could not be computed and the drone held position.
    pub hold_ticks: u64,
    /// A neighbour's report went stale (fresh → stale transitions).
    pub stale_neighbour_events: u64,
    /// Ticks computed with a reduced Ω (some member missing).
    pub reduced_ticks: u64,
    pub mesh_in: u64,
    pub mesh_unknown_system: u64,
    pub mesh_malformed: u64,
    pub mesh_rejected_reports: u64,
    pub relayed: u64,
    pub fcu_link_losses: u64,
    pub fcu_reconnects: u64,
    pub fcu_flavour: Option<String>,
    /// Messages from the own autopilot, and whether it accepted the stream requests (the
    /// control-rate LOCAL_POSITION_NED and the unused streams turned off).
    pub fcu_in: u64,
    pub fcu_streams_set: bool,
    pub last_force: f64,
    pub last_chi: Option<f64>,
    pub last_x: Option<f64>,
    /// Control-tick compute time (µs): mean and max since start.
    pub tick_us_mean: f64,
    pub tick_us_max: f64,
    /// Sense-to-setpoint latency of the live loop (LOCAL_POSITION_NED read → setpoint written).
    pub sense_to_setpoint: super::latency::LatencySummary,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heartbeat_status_round_trips() {
        let b = Beat { model: Model::Rigid, seq: 4321, phase: Phase::Formation, holding: true, fcu_link: true };
        let MavMessage::HEARTBEAT(hb) = b.heartbeat() else { unreachable!() };
        assert_eq!(Beat::decode(&hb), Some(b));
        let gcs = HEARTBEAT_DATA { mavtype: MavType::MAV_TYPE_GCS, ..hb };
        assert_eq!(Beat::decode(&gcs), None);
    }
}
