//! ArduPilot SITL's JSON external-physics protocol (`libraries/SITL/SIM_JSON.cpp`), pure: the
//! servo packet SITL sends (little-endian `u16 magic, u16 frame_rate, u32 frame_count,
//! u16 pwm[16 | 32]`, magic 18458 for 16 channels, 29569 for 32) and the one line of JSON the
//! physics answers with (`"\n{...}\n"`: timestamp s; imu.gyro rad/s and imu.accel_body m/s² in
//! body FRD; position and velocity NED; attitude as a quaternion [w, x, y, z] and Euler angles).

use serde::{Deserialize, Serialize};

/// Magic of the 16-channel servo packet.
pub const MAGIC_16: u16 = 18458;
/// Magic of the 32-channel servo packet (SERVO_32_ENABLE = 1).
pub const MAGIC_32: u16 = 29569;
/// Bytes of the 16- and 32-channel packets.
pub const LEN_16: usize = 8 + 2 * 16;
pub const LEN_32: usize = 8 + 2 * 32;

/// One servo-output frame from SITL.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ServoPacket {
    /// The physics step SITL asks for, Hz (SIM_RATE_HZ).
    pub frame_rate: u16,
    /// Increments once per frame; goes backwards when SITL restarts; repeats when SITL resends.
    pub frame_count: u32,
    /// PWM per output, µs (16 or 32 of them).
    pub pwm: Vec<u16>,
}

/// Why a datagram is not a servo packet.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DecodeError {
    #[error("servo packet of {len} bytes (expected {LEN_16} or {LEN_32})")]
    Length { len: usize },
    #[error("servo packet magic {magic} does not match its length {len} (18458 ↔ 40 bytes, 29569 ↔ 72)")]
    Magic { magic: u16, len: usize },
}

fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}

impl ServoPacket {
    /// Decodes one datagram.
    pub fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        let len = bytes.len();
        if len != LEN_16 && len != LEN_32 {
            return Err(DecodeError::Length { len });
        }
        let magic = u16_at(bytes, 0);
        let channels = match (magic, len) {
            (MAGIC_16, LEN_16) => 16,
            (MAGIC_32, LEN_32) => 32,
            _ => return Err(DecodeError::Magic { magic, len }),
        };
        Ok(Self {
            frame_rate: u16_at(bytes, 2),
            frame_count: u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]),
            pwm: (0..channels).map(|k| u16_at(bytes, 8 + 2 * k)).collect(),
        })
    }

    /// Encodes the packet as SITL sends it (16 channels unless it has more; missing ones are 0).
    pub fn encode(&self) -> Vec<u8> {
        let (magic, channels) = if self.pwm.len() > 16 { (MAGIC_32, 32) } else { (MAGIC_16, 16) };
        let mut out = Vec::with_capacity(8 + 2 * channels);
        out.extend_from_slice(&magic.to_le_bytes());
        out.extend_from_slice(&self.frame_rate.to_le_bytes());
        out.extend_from_slice(&self.frame_count.to_le_bytes());
        for k in 0..channels {
            out.extend_from_slice(&self.pwm.get(k).copied().unwrap_or(0).to_le_bytes());
        }
        out
    }
}

/// The IMU part of a reply.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuFields {
    /// Body rates (roll, pitch, yaw), rad/s.
    pub gyro: [f64; 3],
    /// Specific force in body FRD, m/s² (−g on z when level and still).
    pub accel_body: [f64; 3],
}

/// The physics' answer to one servo packet.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Physics time, s (absolute, not the step).
    pub timestamp: f64,
    pub imu: ImuFields,
    /// NED from the SITL home, m.
    pub position: [f64; 3],
    /// NED, m/s.
    pub velocity: [f64; 3],
    /// Attitude body → NED as [w, x, y, z] (SITL prefers it over `attitude`).
    pub quaternion: [f64; 4],
    /// Roll, pitch, yaw, rad (for people reading the traffic).
    pub attitude: [f64; 3],
}

/// Why a state cannot be sent.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("physics state has a non-finite value (SITL's parser would stop on it)")]
pub struct NonFinite;

impl State {
    fn values(&self) -> impl Iterator<Item = f64> + '_ {
        std::iter::once(self.timestamp)
            .chain(self.imu.gyro)
            .chain(self.imu.accel_body)
            .chain(self.position)
            .chain(self.velocity)
            .chain(self.quaternion)
            .chain(self.attitude)
    }

    /// The reply datagram: compact JSON (SITL's parser expects `"key":` with no space) between
    /// two newlines, as `SIM_JSON.cpp` frames a message.
    pub fn encode(&self) -> Result<String, NonFinite> {
        if !self.values().all(f64::is_finite) {
            return Err(NonFinite);
        }
        let json = serde_json::to_string(self).expect("a struct of finite floats serialises");
        Ok(format!("\n{json}\n"))
    }

    /// Parses a reply (the SITL side, for tests and tools).
    pub fn decode(text: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str(text.trim())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The packet SITL sends for frame 7 at 1200 Hz with outputs 1..4 at 1100, 1200, 1300, 1400.
    const FRAME_16: [u8; 40] = [
        0x1a, 0x48, // 18458
        0xb0, 0x04, // 1200
        0x07, 0x00, 0x00, 0x00, // 7
        0x4c, 0x04, 0xb0, 0x04, 0x14, 0x05, 0x78, 0x05, // 1100 1200 1300 1400
        0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    ];

    #[test]
    fn a_16_channel_packet_decodes_byte_exactly() {
        let p = ServoPacket::decode(&FRAME_16).unwrap();
        assert_eq!(p.frame_rate, 1200);
        assert_eq!(p.frame_count, 7);
        assert_eq!(&p.pwm[..5], &[1100, 1200, 1300, 1400, 0]);
        assert_eq!(p.pwm.len(), 16);
        assert_eq!(p.encode(), FRAME_16.to_vec());
    }

    #[test]
    fn a_32_channel_packet_decodes_byte_exactly() {
        let mut b = vec![0x81, 0x73, 0x90, 0x01, 0xff, 0xff, 0xff, 0xff];
        for k in 0..32u16 {
            b.extend_from_slice(&(1000 + k).to_le_bytes());
        }
        let p = ServoPacket::decode(&b).unwrap();
        assert_eq!((p.frame_rate, p.frame_count), (400, u32::MAX));
        assert_eq!(p.pwm[31], 1031);
        assert_eq!(p.encode(), b);
    }

    #[test]
    fn bad_datagrams_are_errors_not_panics() {
        assert_eq!(ServoPacket::decode(&[]), Err(DecodeError::Length { len: 0 }));
        assert_eq!(ServoPacket::decode(&FRAME_16[..39]), Err(DecodeError::Length { len: 39 }));
        let mut b = FRAME_16;
        b[0] = 0x81;
        b[1] = 0x73;
        assert_eq!(ServoPacket::decode(&b), Err(DecodeError::Magic { magic: MAGIC_32, len: 40 }));
        b[1] = 0;
        assert!(ServoPacket::decode(&b).unwrap_err().to_string().contains("magic"));
    }

    fn resting() -> State {
        State {
            timestamp: 2.5,
            imu: ImuFields { gyro: [0.0, 0.0, 0.0], accel_body: [0.0, 0.0, -9.80665] },
            position: [1.0, -2.0, 0.0],
            velocity: [0.0, 0.0, 0.0],
            quaternion: [1.0, 0.0, 0.0, 0.0],
            attitude: [0.0, 0.0, 0.0],
        }
    }

    #[test]
    fn the_reply_is_one_compact_json_line_between_newlines_byte_exactly() {
        let s = resting().encode().unwrap();
        assert_eq!(
            s,
            "\n{\"timestamp\":2.5,\"imu\":{\"gyro\":[0.0,0.0,0.0],\"accel_body\":[0.0,0.0,-9.80665]},\
             \"position\":[1.0,-2.0,0.0],\"velocity\":[0.0,0.0,0.0],\"quaternion\":[1.0,0.0,0.0,0.0],\
             \"attitude\":[0.0,0.0,0.0]}\n"
        );
        assert_eq!(State::decode(&s).unwrap(), resting());
    }

    #[test]
    fn a_non_finite_state_is_refused() {
        let mut s = resting();
        s.velocity[1] = f64::NAN;
        assert_eq!(s.encode(), Err(NonFinite));
    }

    proptest! {
        #[test]
        fn packets_round_trip(rate in any::<u16>(), count in any::<u32>(), pwm in proptest::collection::vec(any::<u16>(), 16)) {
            let p = ServoPacket { frame_rate: rate, frame_count: count, pwm };
            prop_assert_eq!(ServoPacket::decode(&p.encode()).unwrap(), p);
        }

        #[test]
        fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..100)) {
            let _ = ServoPacket::decode(&bytes);
        }

        #[test]
        fn states_round_trip(x in -1e6f64..1e6, v in -100.0f64..100.0, t in 0.0f64..1e5) {
            // (serde_json's default parser may be one ulp off ryu's shortest output; SITL reads f32.)
            let mut s = resting();
            s.position = [x, -x, x / 3.0];
            s.velocity = [v, v * 1e-9, -v];
            s.timestamp = t;
            let back = State::decode(&s.encode().unwrap()).unwrap();
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(1.0);
            prop_assert!(close(back.timestamp, s.timestamp));
            for k in 0..3 {
                prop_assert!(close(back.position[k], s.position[k]) && close(back.velocity[k], s.velocity[k]));
            }
        }
    }
}
