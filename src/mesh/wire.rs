//! The mesh on the wire: MAVLink 2 frames (the `mavlink` crate), one per UDP datagram, signed
//! with the swarm's key when one is configured. Pure: bytes in, messages out. docs/protocol.md
//! lists every message and why.

use mavlink::dialects::common::{MavCmd, MavMessage, COMMAND_LONG_DATA, LOCAL_POSITION_NED_DATA};
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion, SigningConfig, SigningData};
use thiserror::Error;

use crate::formation::{Model, Point};

/// MAV_COMP_ID_ONBOARD_COMPUTER: the daemon is this component of its vehicle's system id.
pub const COMPONENT: u8 = 191;
/// COMMAND_LONG command that switches the swarm's model: param1 = 0 floppy / 1 rigid,
/// param2 = sequence number (MAV_CMD_USER_1, which no autopilot interprets).
pub const CMD_SET_MODEL: MavCmd = MavCmd::MAV_CMD_USER_1;

#[derive(Debug, Error)]
pub enum WireError {
    #[error("malformed frame: {0}")]
    Malformed(String),
    #[error("frame rejected by signing (unsigned, bad signature or replayed)")]
    Signature,
}

/// Frames to and from one daemon's mesh link.
pub struct Codec {
    sysid: u8,
    seq: u8,
    signing: Option<SigningData>,
}

impl Codec {
    /// `key`: the swarm's 32-byte signing key; with it, unsigned frames are refused.
    pub fn new(sysid: u8, key: Option<[u8; 32]>) -> Self {
        let signing = key.map(|k| SigningData::from_config(SigningConfig::new(k, sysid, true, false)));
        Self { sysid, seq: 0, signing }
    }

    pub fn sysid(&self) -> u8 {
        self.sysid
    }

    /// One MAVLink 2 frame from this daemon.
    pub fn encode(&mut self, msg: &MavMessage) -> Vec<u8> {
        let header = MavHeader { system_id: self.sysid as u32, component_id: COMPONENT, sequence: self.seq };
        self.seq = self.seq.wrapping_add(1);
        let mut out = Vec::with_capacity(64);
        mavlink::write_v2_msg_signed(&mut out, header, msg, self.signing.as_ref())
            .expect("writing to a Vec cannot fail");
        out
    }

    /// The frame in one datagram. Trailing bytes after a valid frame are ignored.
    pub fn decode(&self, datagram: &[u8]) -> Result<(MavHeader, MavMessage), WireError> {
        let mut reader = MavlinkReader::new(datagram);
        let r = reader.read_message_signed::<MavMessage>(MavlinkVersion::V2, self.signing.as_ref());
        r.map_err(|e| match e {
            mavlink::error::MessageReadError::Io(_) if self.signing.is_some() && looks_like_frame(datagram) => {
                WireError::Signature
            }
            other => WireError::Malformed(other.to_string()),
        })
    }
}

/// A whole v2 frame is present (so failing to read it means signing refused it).
fn looks_like_frame(d: &[u8]) -> bool {
    d.len() >= 12 && d[0] == 0xFD && d.len() >= 12 + d[1] as usize
}

/// A position report in the swarm's local NED frame, extrapolated by the sender to the send time.
pub fn state(time_boot_ms: u32, position_ned: [f64; 3], velocity_ned: [f64; 3]) -> MavMessage {
    let [x, y, z] = position_ned.map(|c| c as f32);
    let [vx, vy, vz] = velocity_ned.map(|c| c as f32);
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA { time_boot_ms, x, y, z, vx, vy, vz })
}

/// Horizontal position and velocity (north, east) of a state report.
pub fn horizontal_state(msg: &MavMessage) -> Option<(Point<2>, Point<2>)> {
    match msg {
        MavMessage::LOCAL_POSITION_NED(d) => {
            Some((Point::<2>::new(d.x as f64, d.y as f64), Point::<2>::new(d.vx as f64, d.vy as f64)))
        }
        _ => None,
    }
}

/// The model-switch command, to `target` (0 = every daemon).
pub fn set_model(seq: u16, model: Model, target: u8) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: match model {
            Model::Floppy => 0.0,
            Model::Rigid => 1.0,
        },
        param2: seq as f32,
        command: CMD_SET_MODEL,
        target_system: target,
        target_component: 0,
        ..COMMAND_LONG_DATA::default()
    })
}

/// (seq, model) of a model-switch command addressed to `sysid` (or to everyone).
pub fn model_command(msg: &MavMessage, sysid: u8) -> Option<(u16, Model)> {
    let MavMessage::COMMAND_LONG(c) = msg else { return None };
    let for_us = (c.target_system == 0 || c.target_system == sysid)
        && (c.target_component == 0 || c.target_component == COMPONENT);
    if c.command != CMD_SET_MODEL || !for_us {
        return None;
    }
    let model = if c.param1 == 0.0 {
        Model::Floppy
    } else if c.param1 == 1.0 {
        Model::Rigid
    } else {
        return None;
    };
    let seq = c.param2;
    (seq.fract() == 0.0 && (0.0..=u16::MAX as f32).contains(&seq)).then_some((seq as u16, model))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_state_report_round_trips_through_a_real_frame() {
        let mut a = Codec::new(3, None);
        let bytes = a.encode(&state(1234, [1.5, -2.0, -10.0], [0.25, 0.0, 0.0]));
        let (h, m) = Codec::new(9, None).decode(&bytes).unwrap();
        assert_eq!((h.system_id, h.component_id), (3u32, COMPONENT));
        assert_eq!(horizontal_state(&m), Some((Point::<2>::new(1.5, -2.0), Point::<2>::new(0.25, 0.0))));
    }

    #[test]
    fn model_commands_decode_only_when_addressed_and_well_formed() {
        assert_eq!(model_command(&set_model(7, Model::Rigid, 0), 4), Some((7, Model::Rigid)));
        assert_eq!(model_command(&set_model(7, Model::Floppy, 4), 4), Some((7, Model::Floppy)));
        assert_eq!(model_command(&set_model(7, Model::Rigid, 5), 4), None, "for another drone");
        let MavMessage::COMMAND_LONG(mut c) = set_model(1, Model::Rigid, 0) else { unreachable!() };
        c.param1 = 0.5;
        assert_eq!(model_command(&MavMessage::COMMAND_LONG(c.clone()), 4), None);
        c.param1 = 1.0;
        c.param2 = 2.5;
        assert_eq!(model_command(&MavMessage::COMMAND_LONG(c), 4), None);
    }

    #[test]
    fn signed_mesh_refuses_unsigned_forged_and_malformed_frames() {
        let key = [7u8; 32];
        let mut good = Codec::new(2, Some(key));
        let rx = Codec::new(1, Some(key));
        let frame = good.encode(&state(1, [0.0; 3], [0.0; 3]));
        assert!(rx.decode(&frame).is_ok());
        let unsigned = Codec::new(2, None).encode(&state(2, [0.0; 3], [0.0; 3]));
        assert!(matches!(rx.decode(&unsigned), Err(WireError::Signature)), "unsigned");
        let forged = Codec::new(2, Some([8u8; 32])).encode(&state(3, [0.0; 3], [0.0; 3]));
        assert!(matches!(rx.decode(&forged), Err(WireError::Signature)), "wrong key");
        let mut corrupt = good.encode(&state(4, [1.0; 3], [0.0; 3]));
        corrupt[14] ^= 0xFF;
        assert!(rx.decode(&corrupt).is_err(), "bad checksum");
        for cut in [0, 1, 5, frame.len() - 1] {
            assert!(rx.decode(&frame[..cut]).is_err(), "truncated at {cut}");
        }
        assert!(rx.decode(b"not mavlink at all").is_err());
    }
}
