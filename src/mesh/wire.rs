//! The mesh on the wire: MAVLink 2 frames (the `mavlink` crate's framing, CRC and SHA-256
//! signature), one per UDP datagram, signed with the swarm's key when one is configured; the
//! replay policy is [`super::signing`]'s. Pure: bytes and the wall time in, messages out.

use mavlink::dialects::common::MavMessage;
use mavlink::{MAVLinkMessageRaw, MAVLinkV2MessageRaw, MavHeader, MavlinkReader, MavlinkVersion, Message};
use thiserror::Error;

use super::signing::{timestamp, GuardState, Refusal, Reorder, ReplayGuard, Stamper};

pub use super::protocol::COMPONENT;

const IFLAG_SIGNED: u8 = 0x01;

#[derive(Debug, Error, PartialEq)]
pub enum WireError {
    #[error("malformed frame: {0}")]
    Malformed(String),
    #[error("unsigned frame on a signed mesh")]
    Unsigned,
    #[error("bad signature (wrong key or altered frame)")]
    BadSignature,
    #[error("signed frame refused: {0}")]
    Refused(Refusal),
}

struct Signing {
    key: [u8; 32],
    link_id: u8,
    stamper: Stamper,
    guard: ReplayGuard,
}

/// Frames to and from one mesh endpoint (a daemon or a ground tool).
pub struct Codec {
    sysid: u8,
    component: u8,
    seq: u8,
    signing: Option<Signing>,
}

impl Codec {
    /// `key`: the swarm's 32-byte signing key; with it, unsigned frames are refused.
    pub fn new(sysid: u8, component: u8, key: Option<[u8; 32]>) -> Self {
        let signing = key.map(|key| Signing {
            key,
            link_id: 0,
            stamper: Stamper::new(),
            guard: ReplayGuard::new(super::signing::DEFAULT_WINDOW_S),
        });
        Self { sysid, component, seq: 0, signing }
    }

    /// The signing link id (ground tools pick a random one per run so that two at once are
    /// two streams), the new-stream window and the persisted guard.
    pub fn with_signing_state(mut self, link_id: u8, window_s: f64, state: &GuardState) -> Self {
        if let Some(s) = &mut self.signing {
            s.link_id = link_id;
            s.guard = ReplayGuard::from_state(window_s, state);
        }
        self
    }

    /// Every stream's reorder window (`mesh.reorder_frames`, `mesh.reorder_window_s`).
    pub fn with_reorder(mut self, reorder: Reorder) -> Self {
        if let Some(s) = &mut self.signing {
            s.guard = s.guard.clone().with_reorder(reorder);
        }
        self
    }

    pub fn sysid(&self) -> u8 {
        self.sysid
    }

    pub fn signed(&self) -> bool {
        self.signing.is_some()
    }

    /// The guard's state if it changed since the last call (to persist).
    pub fn guard_changed(&mut self) -> Option<GuardState> {
        let s = self.signing.as_mut()?;
        s.guard.take_changed().then(|| s.guard.state())
    }

    pub fn guard_state(&self) -> Option<GuardState> {
        self.signing.as_ref().map(|s| s.guard.state())
    }

    /// One MAVLink 2 frame from this endpoint, signed at `unix_now` if the mesh is.
    pub fn encode(&mut self, unix_now: f64, msg: &MavMessage) -> Vec<u8> {
        let mut frame = Vec::new();
        self.encode_into(unix_now, msg, &mut frame);
        frame
    }

    /// [`Self::encode`] into `frame` (cleared first), which a sender reuses.
    pub fn encode_into(&mut self, unix_now: f64, msg: &MavMessage, frame: &mut Vec<u8>) {
        let header = MavHeader { system_id: self.sysid as u32, component_id: self.component, sequence: self.seq };
        self.seq = self.seq.wrapping_add(1);
        let mut raw = MAVLinkV2MessageRaw::new();
        frame.clear();
        let Some(s) = &mut self.signing else {
            raw.serialize_message(header, msg);
            frame.extend_from_slice(raw.raw_bytes());
            return;
        };
        raw.serialize_message_for_signing(header, msg);
        let ts = s.stamper.next(timestamp(unix_now));
        raw.signature_timestamp_bytes_mut().copy_from_slice(&ts.to_le_bytes()[..6]);
        *raw.signature_link_id_mut() = s.link_id;
        let mut sig = [0u8; 6];
        raw.calculate_signature(&s.key, &mut sig);
        raw.signature_value_mut().copy_from_slice(&sig);
        frame.extend_from_slice(raw.raw_bytes());
    }

    /// The frame in one datagram, checked against the key and the replay guard at `unix_now`.
    /// Trailing bytes after a valid frame are ignored.
    pub fn decode(&mut self, unix_now: f64, datagram: &[u8]) -> Result<(MavHeader, MavMessage), WireError> {
        // The smallest read-ahead (one frame's 280 bytes): `MavlinkReader::new` allocated and
        // zeroed 16 KiB for every datagram.
        let mut reader = MavlinkReader::with_capacity(1, datagram);
        let raw = match reader.read_raw_message::<MavMessage>(MavlinkVersion::V2) {
            Ok(MAVLinkMessageRaw::V2(raw)) => raw,
            Ok(MAVLinkMessageRaw::V1(_)) => return Err(WireError::Malformed("MAVLink 1 frame".into())),
            Err(e) => return Err(WireError::Malformed(e.to_string())),
        };
        let sysid = u8::try_from(raw.system_id()).map_err(|_| WireError::Malformed("32-bit system id".into()))?;
        if let Some(s) = &mut self.signing {
            if raw.incompatibility_flags() & IFLAG_SIGNED == 0 {
                return Err(WireError::Unsigned);
            }
            let mut sig = [0u8; 6];
            raw.calculate_signature(&s.key, &mut sig);
            if sig != raw.signature_value() {
                return Err(WireError::BadSignature);
            }
            let stream = (raw.signature_link_id(), sysid, raw.component_id());
            let ts = raw.signature_timestamp();
            s.guard.check(stream, ts, timestamp(unix_now)).map_err(WireError::Refused)?;
            s.guard.accept(stream, ts);
        }
        let msg = MavMessage::parse(MavlinkVersion::V2, raw.message_id(), raw.payload())
            .map_err(|e| WireError::Malformed(e.to_string()))?;
        let header = MavHeader { system_id: sysid as u32, component_id: raw.component_id(), sequence: raw.sequence() };
        Ok((header, msg))
    }
}

#[cfg(test)]
mod tests {
    use super::super::protocol::{self, StateReport};
    use super::*;
    use crate::formation::Point;

    const NOW: f64 = 1_765_000_000.0;

    fn report(m: &MavMessage) -> StateReport {
        let MavMessage::LOCAL_POSITION_NED(p) = m else { panic!("not a state report") };
        protocol::state_report(p)
    }

    #[test]
    fn a_state_report_round_trips_through_a_real_frame() {
        let mut a = Codec::new(3, COMPONENT, None);
        let bytes = a.encode(NOW, &protocol::state(1234, [1.5, -2.0, -10.0], [0.25, 0.0, 0.0]));
        let (h, m) = Codec::new(9, COMPONENT, None).decode(NOW, &bytes).unwrap();
        assert_eq!((h.system_id, h.component_id), (3u32, COMPONENT));
        assert_eq!(report(&m).position, Point::<2>::new(1.5, -2.0));
    }

    #[test]
    fn signed_mesh_refuses_unsigned_forged_replayed_and_malformed_frames() {
        let key = [7u8; 32];
        let mut good = Codec::new(2, COMPONENT, Some(key));
        let mut rx = Codec::new(1, COMPONENT, Some(key));
        let s = |t| protocol::state(t, [0.0; 3], [0.0; 3]);
        let frame = good.encode(NOW, &s(1));
        assert!(rx.decode(NOW, &frame).is_ok());
        assert_eq!(rx.decode(NOW, &frame).unwrap_err(), WireError::Refused(Refusal::Replay));
        let unsigned = Codec::new(2, COMPONENT, None).encode(NOW, &s(2));
        assert_eq!(rx.decode(NOW, &unsigned).unwrap_err(), WireError::Unsigned);
        let forged = Codec::new(2, COMPONENT, Some([8u8; 32])).encode(NOW, &s(3));
        assert_eq!(rx.decode(NOW, &forged).unwrap_err(), WireError::BadSignature);
        let mut corrupt = good.encode(NOW, &s(4));
        corrupt[14] ^= 0xFF;
        assert!(rx.decode(NOW, &corrupt).is_err(), "bad checksum");
        for cut in [0, 1, 5, frame.len() - 1] {
            assert!(rx.decode(NOW, &frame[..cut]).is_err(), "truncated at {cut}");
        }
        assert!(rx.decode(NOW, b"not mavlink at all").is_err());
        let late = Codec::new(5, COMPONENT, Some(key)).encode(NOW - 30.0, &s(5));
        assert_eq!(rx.decode(NOW, &late).unwrap_err(), WireError::Refused(Refusal::OutsideWindow));
    }

    #[test]
    fn a_captured_frame_is_refused_by_a_restarted_receiver() {
        let key = [1u8; 32];
        let mut ground = Codec::new(255, 190, Some(key));
        let mut daemon = Codec::new(1, COMPONENT, Some(key));
        let land = ground.encode(NOW, &protocol::ground_heartbeat());
        daemon.decode(NOW, &land).unwrap();
        let saved = daemon.guard_changed().expect("accepted something");
        let mut restarted = Codec::new(1, COMPONENT, Some(key)).with_signing_state(0, 5.0, &saved);
        assert_eq!(restarted.decode(NOW + 2.0, &land).unwrap_err(), WireError::Refused(Refusal::BelowWindow));
    }

    #[test]
    fn unsigned_meshes_take_signed_frames_too() {
        let signed = Codec::new(2, COMPONENT, Some([3u8; 32])).encode(NOW, &protocol::ground_heartbeat());
        assert!(Codec::new(1, COMPONENT, None).decode(NOW, &signed).is_ok());
    }
}
