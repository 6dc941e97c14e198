//! The fuzz entry points: `fuzz/fuzz_targets/{mesh,fcu,config}.rs` call them with libFuzzer's
//! inputs, and `tests/fuzz_corpus.rs` replays the committed corpus through them under an
//! ordinary `cargo test` (docs/security.md, "Fuzzing"). Each is pure and deterministic — the
//! bytes decide everything, times included — and panics (assert!) when the invariant breaks:
//! nothing panics, and no setpoint to the autopilot is non-finite or beyond the limits.
//!
//! The bytes are read with [`arbitrary::Unstructured`] as a script of operations: raw
//! datagrams or link bytes, well-formed frames with fuzzer-chosen fields (to get past the
//! framing, CRC and signature into the handlers), replays, bit flips, and the daemon's ticks
//! at advancing times.

use std::net::SocketAddr;
use std::path::{Component, Path, PathBuf};
use std::sync::OnceLock;

use arbitrary::{Result, Unstructured};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::dialects::common as cm;
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion, Message};

use crate::config::{GeoPoint, PatternSpec, SwarmFile};
use crate::daemon::harness::{self, Flying, FCU_ADDR, GROUND_ADDR, PX4_HOLD, PX4_OFFBOARD, RADIUS};
use crate::daemon::{Daemon, Out, Settings};
use crate::formation::{Model, Pattern, Point};
use crate::mesh::protocol::{
    self, Beat, Command, CommandKey, Phase, Request, CMD_FLIGHT, CMD_SET_MODEL, COMPONENT, GROUND_COMPONENT,
    GROUND_SYSID,
};
use crate::mesh::wire::Codec;
use crate::setpoint::Limits;

/// The wall clock at the daemon's `now` = 0 (signing timestamps are taken from it).
const UNIX_AT_ZERO: f64 = 1_765_000_000.0;
/// The signed mesh's key, and one that is not it.
const KEY: [u8; 32] = [0x5a; 32];
const WRONG_KEY: [u8; 32] = [0xa5; 32];
/// The config target skips patterns of more bots than this (an absurd `bots` is refused by
/// nothing yet and only costs memory and time: tracked separately, docs/security.md).
pub const MAX_CONFIG_BOTS: usize = 4096;
/// Datagrams and link chunks longer than a MAVLink 2 frame (280 bytes) add nothing.
const MAX_CHUNK: usize = 300;

/// Panics unless every setpoint in `out` is within `limits`, and serialises every message as
/// the shell would (the encoders must not panic on what the daemon produces either).
fn check(out: &[Out], limits: &Limits, tx: &mut Codec, unix: f64, what: &str) {
    if let Some(sp) = harness::setpoint_violation(out, limits) {
        panic!("setpoint beyond the limits after {what}: {sp}");
    }
    for o in out {
        match o {
            Out::Fcu(m) => {
                let h = MavHeader { system_id: tx.sysid() as u32, component_id: COMPONENT, sequence: 0 };
                let mut frame = Vec::new();
                assert!(mavlink::write_v2_msg(&mut frame, h, m).is_ok(), "an autopilot frame encodes");
            }
            Out::Mesh(m) | Out::Peers(_, m) | Out::Reply(_, m) | Out::Subscribers(m) => {
                assert!(!tx.encode(unix, m).is_empty(), "a mesh frame encodes");
            }
        }
    }
}

/// A float the handlers care about: small integers (ids, parameters), specials, fine
/// fractions, or any bit pattern.
fn number(u: &mut Unstructured) -> Result<f32> {
    Ok(match u.choose_index(4)? {
        0 => u.int_in_range(0u16..=300)? as f32,
        1 => f32::from_bits(u.arbitrary()?),
        2 => *u.choose(&[
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -0.0,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
            0.5,
            -1.0,
            255.0,
            256.0,
            65_535.0,
            65_536.0,
            1e30,
        ])?,
        _ => u.arbitrary::<i16>()? as f32 / 64.0,
    })
}

/// Near a reference place (a small offset) or anywhere (any float).
fn near(u: &mut Unstructured, c: f64) -> Result<f32> {
    Ok(if u.arbitrary()? { (c + u.arbitrary::<i8>()? as f64 / 16.0) as f32 } else { number(u)? })
}

/// A position near a slot, 10 m up, and a velocity near rest (LOCAL_POSITION_NED's x…vz): both
/// dialects' messages carry the same six numbers.
fn near_slot(u: &mut Unstructured, p: Point<2>) -> Result<[f32; 6]> {
    Ok([near(u, p.x)?, near(u, p.y)?, near(u, -10.0)?, near(u, 0.0)?, near(u, 0.0)?, near(u, 0.0)?])
}

/// The next wall time: `now`, or skewed by up to ±2 min (the signing window and the replay
/// guard look at it).
fn skewed(u: &mut Unstructured, unix: f64) -> Result<f64> {
    Ok(if u.ratio(3, 4)? { unix } else { unix + u.arbitrary::<i8>()? as f64 })
}

/// Raw bytes, as many as the script says.
fn chunk<'a>(u: &mut Unstructured<'a>) -> Result<&'a [u8]> {
    let len = u.int_in_range(0..=MAX_CHUNK)?;
    let len = len.min(u.len());
    u.bytes(len)
}

/// Any message of one of the dialect's ids, fields straight from the bytes (`None`: the
/// payload is not a valid one, e.g. an enum value out of range).
fn parsed<M: Message>(u: &mut Unstructured, ids: &[u32]) -> Result<Option<M>> {
    let id = if u.ratio(7, 8)? { *u.choose(ids)? } else { u.arbitrary()? };
    let len = u.int_in_range(0..=255usize)?.min(u.len());
    Ok(M::parse(MavlinkVersion::V2, id, u.bytes(len)?).ok())
}

// ---------------------------------------------------------------------------- mesh

/// The daemon's mesh side: `data` is a script of datagrams (raw, or well-formed frames from the
/// ground station, the roster's daemons or strangers, signed with the swarm's key, another key
/// or not at all, bit-flipped or replayed) decoded by the daemon's codec and handed to
/// `Daemon::on_mesh`, interleaved with the control, status and publish ticks at advancing times.
/// Two daemons hear the same datagrams: one on an unsigned mesh, one on a signed one.
pub fn mesh(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let model = if u.arbitrary().unwrap_or(false) { "rigid" } else { "floppy" };
    let n = if u.ratio(1, 4).unwrap_or(false) { 16 } else { 8 };
    let slot = u.choose_index(n).unwrap_or(0);
    let mut m = Mesh::new(model, n, slot);
    // The script ends where the bytes do (or where they do not fit the next operation).
    let _ = m.run(&mut u);
    m.tick_all("the last control tick");
}

struct Receiver {
    f: Flying,
    codec: Codec,
    /// Encodes what this daemon sends (the check), as the shell's codec does.
    tx: Codec,
}

struct Mesh {
    rx: [Receiver; 2],
    limits: Limits,
    n: usize,
    ring: Pattern<2>,
    /// Senders by (system, component, key: 0 none, 1 the swarm's, 2 another).
    senders: Vec<((u8, u8, u8), Codec)>,
    last: Vec<u8>,
    last_from: SocketAddr,
}

impl Mesh {
    fn new(model: &str, n: usize, slot: usize) -> Self {
        let limits = harness::swarm_file(model, n).limits.expect("the harness file has limits");
        let receiver = |key: Option<[u8; 32]>| {
            let f = harness::flying(model, n, slot);
            let sysid = f.daemon.sysid();
            Receiver { f, codec: Codec::new(sysid, COMPONENT, key), tx: Codec::new(sysid, COMPONENT, key) }
        };
        Self {
            rx: [receiver(None), receiver(Some(KEY))],
            limits,
            n,
            ring: Pattern::ring(n, RADIUS).expect("ring"),
            senders: Vec::new(),
            last: Vec::new(),
            last_from: SocketAddr::from(GROUND_ADDR),
        }
    }

    fn t(&self) -> f64 {
        self.rx[0].f.t
    }

    fn me(&self) -> u8 {
        self.rx[0].f.daemon.sysid()
    }

    fn run(&mut self, u: &mut Unstructured) -> Result<()> {
        while !u.is_empty() {
            match u.choose_index(10)? {
                0 => {
                    let bytes = chunk(u)?;
                    let from = self.address(u, None)?;
                    self.deliver(bytes, from);
                }
                1..=3 => self.frame(u)?,
                4 => {
                    let (bytes, from) = (std::mem::take(&mut self.last), self.last_from);
                    self.deliver(&bytes, from);
                    self.last = bytes;
                }
                5 => {
                    let dt = u.int_in_range(0..=3000u32)? as f64 * 1e-3;
                    for r in &mut self.rx {
                        r.f.t += dt;
                    }
                }
                6 => self.tick_all("a control tick"),
                7 => {
                    let t = self.t();
                    for r in &mut self.rx {
                        let out = r.f.daemon.status(t);
                        check(&out, &self.limits, &mut r.tx, UNIX_AT_ZERO + t, "a status tick");
                        let out = r.f.daemon.publish(t);
                        check(&out, &self.limits, &mut r.tx, UNIX_AT_ZERO + t, "a publish tick");
                    }
                }
                8 => {
                    // The own autopilot keeps talking (link up, position fresh) at the ring slot.
                    let t = self.t();
                    let me = self.ring.points()[self.me() as usize - 1];
                    let hb = harness::fcu_heartbeat(true, PX4_OFFBOARD);
                    let ms = (t * 1e3) as u32;
                    let pos = harness::local_position(ms, me.x as f32, me.y as f32, -10.0);
                    for r in &mut self.rx {
                        r.f.fcu_ms = ms;
                        for msg in [&hb, &pos] {
                            let out = r.f.fcu(msg);
                            check(&out, &self.limits, &mut r.tx, UNIX_AT_ZERO + t, "an autopilot frame");
                        }
                    }
                }
                _ => {
                    for r in &mut self.rx {
                        r.f.peers_at_slots(self.n);
                    }
                }
            }
        }
        Ok(())
    }

    fn tick_all(&mut self, what: &str) {
        let t = self.t();
        for r in &mut self.rx {
            let out = r.f.daemon.control(t);
            check(&out, &self.limits, &mut r.tx, UNIX_AT_ZERO + t, what);
        }
    }

    /// Where a datagram comes from: the sender's usual address or anywhere.
    fn address(&self, u: &mut Unstructured, sysid: Option<u8>) -> Result<SocketAddr> {
        Ok(match (u.ratio(7, 8)?, sysid) {
            (true, Some(GROUND_SYSID)) | (true, None) => SocketAddr::from(GROUND_ADDR),
            (true, Some(s)) => SocketAddr::from(([127, 0, 0, 1], 15_000 + s.saturating_sub(1) as u16)),
            (false, _) => SocketAddr::from((u.arbitrary::<[u8; 4]>()?, u.arbitrary::<u16>()?)),
        })
    }

    /// A well-formed frame with fuzzer-chosen fields, from a chosen sender, signed or not.
    fn frame(&mut self, u: &mut Unstructured) -> Result<()> {
        let (sysid, component) = match u.choose_index(4)? {
            0 | 1 => (GROUND_SYSID, GROUND_COMPONENT),
            2 => (u.int_in_range(1..=self.n as u8)?, COMPONENT),
            _ => (u.arbitrary()?, u.arbitrary()?),
        };
        let Some(msg) = self.message(u, sysid)? else { return Ok(()) };
        let key = match u.choose_index(8)? {
            0 => 0u8,
            1 => 2,
            _ => 1,
        };
        let unix = skewed(u, UNIX_AT_ZERO + self.t())?;
        let i = match self.senders.iter().position(|(k, _)| *k == (sysid, component, key)) {
            Some(i) => i,
            None => {
                let k = [None, Some(KEY), Some(WRONG_KEY)][key as usize];
                self.senders.push(((sysid, component, key), Codec::new(sysid, component, k)));
                self.senders.len() - 1
            }
        };
        let mut bytes = self.senders[i].1.encode(unix, &msg);
        if u.ratio(1, 16)? {
            let at = u.choose_index(bytes.len())?;
            bytes[at] ^= u.int_in_range(1..=255u8)?;
        }
        if u.ratio(1, 16)? {
            bytes.extend_from_slice(chunk(u)?);
        }
        let from = self.address(u, Some(sysid))?;
        self.deliver(&bytes, from);
        self.last = bytes;
        self.last_from = from;
        Ok(())
    }

    fn message(&self, u: &mut Unstructured, sysid: u8) -> Result<Option<cm::MavMessage>> {
        let me = self.me();
        let t = self.t();
        let ms = |u: &mut Unstructured| -> Result<u32> {
            Ok(if u.ratio(3, 4)? {
                ((t * 1e3) as i64 + u.arbitrary::<i16>()? as i64).clamp(0, u32::MAX as i64) as u32
            } else {
                u.arbitrary()?
            })
        };
        Ok(Some(match u.choose_index(6)? {
            0 => {
                let key = CommandKey {
                    origin: if u.ratio(3, 4)? { GROUND_SYSID } else { u.arbitrary()? },
                    id: u.arbitrary()?,
                };
                let mut c = if u.arbitrary()? {
                    let req = *u.choose(&[Request::Arm, Request::Takeoff, Request::Start, Request::Land])?;
                    Command::flight(key, req)
                } else {
                    let model = if u.arbitrary()? { Model::Rigid } else { Model::Floppy };
                    Command::model(key, u.arbitrary()?, model)
                };
                c.target = *u.choose(&[0, me, me.wrapping_add(1)])?;
                c.encode()
            }
            1 => cm::MavMessage::COMMAND_LONG(cm::COMMAND_LONG_DATA {
                param1: number(u)?,
                param2: number(u)?,
                param3: number(u)?,
                param4: number(u)?,
                param5: number(u)?,
                param6: number(u)?,
                param7: number(u)?,
                command: *u.choose(&[CMD_SET_MODEL, CMD_FLIGHT, cm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM])?,
                target_system: {
                    let any = u.arbitrary()?;
                    *u.choose(&[0, me, me.wrapping_add(1), any])?
                },
                target_component: {
                    let any = u.arbitrary()?;
                    *u.choose(&[0, COMPONENT, any])?
                },
                confirmation: u.arbitrary()?,
            }),
            2 => {
                let slot = (sysid as usize).saturating_sub(1).min(self.n - 1);
                let p = self.ring.points()[slot];
                let time_boot_ms = ms(u)?;
                let [x, y, z, vx, vy, vz] = near_slot(u, p)?;
                cm::MavMessage::LOCAL_POSITION_NED(cm::LOCAL_POSITION_NED_DATA { time_boot_ms, x, y, z, vx, vy, vz })
            }
            3 => {
                let beat = Beat {
                    model: if u.arbitrary()? { Model::Rigid } else { Model::Floppy },
                    seq: u.arbitrary()?,
                    phase: Phase::from_u8(u.int_in_range(0..=8)?).unwrap_or(Phase::Formation),
                    holding: u.arbitrary()?,
                    fcu_link: u.arbitrary()?,
                };
                match u.choose_index(3)? {
                    0 => beat.heartbeat(),
                    1 => protocol::ground_heartbeat(),
                    _ => {
                        let cm::MavMessage::HEARTBEAT(mut hb) = beat.heartbeat() else { unreachable!() };
                        hb.custom_mode = u.arbitrary()?;
                        cm::MavMessage::HEARTBEAT(hb)
                    }
                }
            }
            _ => return parsed(u, &[0, 32, 76, 77, 250]),
        }))
    }

    /// One datagram to both daemons, through their codecs (as the shell does).
    fn deliver(&mut self, bytes: &[u8], from: SocketAddr) {
        let t = self.t();
        let unix = UNIX_AT_ZERO + t;
        for r in &mut self.rx {
            if let Ok((h, msg)) = r.codec.decode(unix, bytes) {
                let out = r.f.daemon.on_mesh(t, from, bytes.len(), &h, &msg);
                check(&out, &self.limits, &mut r.tx, unix, "a mesh frame");
            }
        }
    }
}

// ---------------------------------------------------------------------------- fcu

/// The daemon's autopilot side: `data` is a script of link bytes (parsed as the link does,
/// MAVLink 1 and 2, several frames per chunk) and well-formed frames — LOCAL_POSITION_NED with
/// any floats and clocks, HOME_POSITION, HEARTBEAT with any mode and arming, COMMAND_ACK,
/// SYS_STATUS, anything else the dialect parses — with the autopilot's header or another, from
/// the locked address, another or a serial port, into `Daemon::on_fcu`, interleaved with the
/// ticks and the ground's flight commands. The daemon starts in formation flight, or idle with
/// a geodetic swarm origin (so that HOME_POSITION places the frame).
pub fn fcu(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let model = if u.arbitrary().unwrap_or(false) { "rigid" } else { "floppy" };
    let n = if u.ratio(1, 4).unwrap_or(false) { 16 } else { 8 };
    let slot = u.choose_index(n).unwrap_or(0);
    let file = harness::swarm_file(model, n);
    let limits = file.limits.clone().expect("the harness file has limits");
    let f = if u.ratio(1, 4).unwrap_or(false) {
        let mut file = file;
        if let Some(fcu) = &mut file.fcu {
            fcu.swarm_origin = Some(ORIGIN);
        }
        Flying { daemon: harness::daemon(&file, slot), t: 0.0, fcu_ms: 0 }
    } else {
        harness::flying(model, n, slot)
    };
    let sysid = f.daemon.sysid();
    let mut s = Fcu { f, limits, n, tx: Codec::new(sysid, COMPONENT, None), cmd: 100 };
    let _ = s.run(&mut u);
    s.control("the last control tick");
}

const ORIGIN: GeoPoint = GeoPoint { lat: 47.397742, lon: 8.545594, alt: 488.0 };

struct Fcu {
    f: Flying,
    limits: Limits,
    n: usize,
    tx: Codec,
    cmd: u16,
}

impl Fcu {
    fn run(&mut self, u: &mut Unstructured) -> Result<()> {
        while !u.is_empty() {
            match u.choose_index(9)? {
                0 => {
                    let bytes = chunk(u)?;
                    let (from, _) = self.source(u)?;
                    let mut r = MavlinkReader::new(bytes);
                    while let Ok((h, msg)) = r.read_any_message::<apm::MavMessage>() {
                        self.on_fcu(from, &h, &msg);
                    }
                }
                1..=3 => {
                    let Some(msg) = self.message(u)? else { continue };
                    let (from, h) = self.source(u)?;
                    self.on_fcu(from, &h, &msg);
                }
                4 => {
                    let dt = u.int_in_range(0..=3000u32)?;
                    self.f.t += dt as f64 * 1e-3;
                    if u.arbitrary()? {
                        self.f.fcu_ms = self.f.fcu_ms.wrapping_add(dt);
                    }
                }
                5 => self.control("a control tick"),
                6 => {
                    let t = self.f.t;
                    let out = self.f.daemon.status(t);
                    check(&out, &self.limits, &mut self.tx, UNIX_AT_ZERO + t, "a status tick");
                    let out = self.f.daemon.publish(t);
                    check(&out, &self.limits, &mut self.tx, UNIX_AT_ZERO + t, "a publish tick");
                }
                7 => {
                    self.cmd = self.cmd.wrapping_add(1);
                    let req = *u.choose(&[Request::Arm, Request::Takeoff, Request::Start, Request::Land])?;
                    let out = self.f.ground(&harness::flight_command(self.cmd, req));
                    check(&out, &self.limits, &mut self.tx, UNIX_AT_ZERO + self.f.t, "a ground command");
                }
                _ => self.f.peers_at_slots(self.n),
            }
        }
        Ok(())
    }

    fn control(&mut self, what: &str) {
        let t = self.f.t;
        let out = self.f.daemon.control(t);
        check(&out, &self.limits, &mut self.tx, UNIX_AT_ZERO + t, what);
    }

    fn on_fcu(&mut self, from: Option<SocketAddr>, h: &MavHeader, msg: &apm::MavMessage) {
        let t = self.f.t;
        let (out, position) = self.f.daemon.on_fcu(t, from, h, msg);
        check(&out, &self.limits, &mut self.tx, UNIX_AT_ZERO + t, "an autopilot frame");
        if position {
            // The shell runs the control tick on every trusted own position.
            self.control("a control tick on a position");
        }
    }

    /// The locked address, another, or a serial port; the autopilot's header or another.
    fn source(&self, u: &mut Unstructured) -> Result<(Option<SocketAddr>, MavHeader)> {
        let from = match u.choose_index(8)? {
            0 => None,
            1 => Some(SocketAddr::from((u.arbitrary::<[u8; 4]>()?, u.arbitrary::<u16>()?))),
            _ => Some(SocketAddr::from(FCU_ADDR)),
        };
        let sysid = self.f.daemon.sysid();
        let (system_id, component_id) = match u.choose_index(8)? {
            0 => (u.arbitrary::<u8>()? as u32, u.arbitrary()?),
            1 => (sysid as u32, u.arbitrary()?),
            _ => (sysid as u32, 1),
        };
        Ok((from, MavHeader { system_id, component_id, sequence: u.arbitrary()? }))
    }

    fn message(&mut self, u: &mut Unstructured) -> Result<Option<apm::MavMessage>> {
        let base = self.f.fcu_ms;
        Ok(Some(match u.choose_index(7)? {
            0 | 1 => {
                let time_boot_ms = match u.choose_index(4)? {
                    0 => u.arbitrary()?,
                    1 => base,
                    _ => base.wrapping_add(u.int_in_range(1..=2000)?),
                };
                if u.ratio(3, 4)? {
                    self.f.fcu_ms = self.f.fcu_ms.max(time_boot_ms);
                }
                let slot = self.f.daemon.sysid() as usize - 1;
                let p = Pattern::ring(self.n, RADIUS).expect("ring").points()[slot];
                let [x, y, z, vx, vy, vz] = near_slot(u, p)?;
                apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA { time_boot_ms, x, y, z, vx, vy, vz })
            }
            2 => {
                let deg = |u: &mut Unstructured, c: f64| -> Result<i32> {
                    Ok(if u.ratio(3, 4)? { (c * 1e7) as i32 + u.arbitrary::<i16>()? as i32 } else { u.arbitrary()? })
                };
                apm::MavMessage::HOME_POSITION(apm::HOME_POSITION_DATA {
                    latitude: deg(u, ORIGIN.lat)?,
                    longitude: deg(u, ORIGIN.lon)?,
                    altitude: deg(u, ORIGIN.alt * 1e-4)?,
                    x: near(u, 0.0)?,
                    y: near(u, 0.0)?,
                    z: near(u, 0.0)?,
                    approach_x: number(u)?,
                    ..Default::default()
                })
            }
            3 => {
                let any = u.arbitrary()?;
                let custom_mode = *u.choose(&[PX4_OFFBOARD, PX4_HOLD, 4, 5, 9, any])?;
                let apm::MavMessage::HEARTBEAT(mut hb) = harness::fcu_heartbeat(u.arbitrary()?, custom_mode) else {
                    unreachable!()
                };
                hb.autopilot = *u.choose(&[
                    apm::MavAutopilot::MAV_AUTOPILOT_PX4,
                    apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                    apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
                ])?;
                if u.ratio(1, 4)? {
                    hb.base_mode = apm::MavModeFlag::from_bits_truncate(u.arbitrary()?);
                }
                apm::MavMessage::HEARTBEAT(hb)
            }
            4 => apm::MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
                command: *u.choose(&[
                    apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                    apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                    apm::MavCmd::MAV_CMD_NAV_TAKEOFF,
                    apm::MavCmd::MAV_CMD_DO_SET_MODE,
                ])?,
                result: *u.choose(&[
                    apm::MavResult::MAV_RESULT_ACCEPTED,
                    apm::MavResult::MAV_RESULT_DENIED,
                    apm::MavResult::MAV_RESULT_FAILED,
                ])?,
                ..Default::default()
            }),
            5 => {
                let bits = apm::MavSysStatusSensor::from_bits_truncate;
                apm::MavMessage::SYS_STATUS(apm::SYS_STATUS_DATA {
                    onboard_control_sensors_present: bits(u.arbitrary()?),
                    onboard_control_sensors_enabled: bits(u.arbitrary()?),
                    onboard_control_sensors_health: bits(u.arbitrary()?),
                    ..Default::default()
                })
            }
            _ => return parsed(u, &[0, 1, 24, 32, 77, 193, 242]),
        }))
    }
}

// ---------------------------------------------------------------------------- config

/// The swarm file: UTF-8 text → `SwarmFile::parse` → `build` → `Settings::from_file` →
/// `Daemon::new` (and its first ticks). Errors are fine; panics are not. Files the text names
/// (`pattern.file`, `mesh.key_file`) are read from a scratch directory holding a 2-D and a 3-D
/// points file and a key file; a name that leaves it (absolute, `..`) skips the input, and so
/// does a pattern of more than [`MAX_CONFIG_BOTS`] bots.
pub fn config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = scratch().join("swarm.toml");
    let Ok(file) = SwarmFile::parse(text, &path) else { return };
    if !within_bounds(&file) {
        return;
    }
    let Ok(swarm) = file.build() else { return };
    let n = swarm.len();
    let _ = Settings::from_file(&file, n, n);
    let Ok(s) = Settings::from_file(&file, n, n.saturating_sub(1)) else { return };
    let limits = s.limits.clone();
    let Ok(mut d) = Daemon::new(s, swarm) else { return };
    let mut tx = Codec::new(d.sysid(), COMPONENT, None);
    for t in [0.0, 0.5, 1.0] {
        let out = [d.status(t), d.control(t), d.publish(t)].concat();
        check(&out, &limits, &mut tx, UNIX_AT_ZERO + t, "a tick of a fresh daemon");
    }
}

/// The points files and the key the config inputs may name, made once per process.
fn scratch() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("stencil-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a scratch directory");
        let ring = Pattern::ring(6, 5.0).expect("ring");
        let points2: Vec<String> = ring.points().iter().map(|p| format!("[{}, {}]", p.x, p.y)).collect();
        let points3: Vec<String> = (0..8).map(|i| format!("[{}, {}, {}]", i & 1, (i >> 1) & 1, i >> 2)).collect();
        let files = [
            ("points.toml", format!("points = [{}]\n", points2.join(", "))),
            ("points3.toml", format!("points = [{}]\n", points3.join(", "))),
            ("key.hex", format!("{}\n", "5a".repeat(32))),
        ];
        for (name, text) in files {
            std::fs::write(dir.join(name), text).expect("a scratch file");
        }
        dir
    })
}

/// Within what the target feeds the daemon: no file outside the scratch directory, no absurd
/// swarm (see [`MAX_CONFIG_BOTS`]).
fn within_bounds(f: &SwarmFile) -> bool {
    let inside = |p: &Path| p.components().all(|c| matches!(c, Component::Normal(_)));
    let bots_ok = match &f.pattern {
        PatternSpec::Ring { bots, .. } => *bots <= MAX_CONFIG_BOTS,
        PatternSpec::Points { points, file, .. } => {
            points.as_ref().is_none_or(|p| p.len() <= MAX_CONFIG_BOTS) && file.as_deref().is_none_or(inside)
        }
    };
    let key_ok = f.mesh.as_ref().and_then(|m| m.key_file.as_deref()).is_none_or(inside);
    bots_ok && key_ok
}
