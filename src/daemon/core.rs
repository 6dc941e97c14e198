//! One daemon's logic, without sockets or clocks: messages from the autopilot and the mesh come
//! in with the time they arrived, ticks come with `now`, and what to send goes out as values.
//! The shell ([`super::run`]) owns the sockets and the timers.

use std::net::SocketAddr;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::dialects::common as cm;
use mavlink::MavHeader;

use super::flight::{Action, FcuView, Flight, Phase, Request};
use super::frame::FrameOffset;
use super::status::{self, Beat, Stats};
use crate::config::daemon::ControlLaw;
use crate::config::{AnySwarm, GeoPoint, SwarmFile};
use crate::fcu::flavour::{self, Flavour, FlightMode};
use crate::formation::{Ghosts, Model, Point, ReducedCache, Swarm};
use crate::mesh::mode::{ModeAgreement, Outcome};
use crate::mesh::peers::{Peers, Report};
use crate::mesh::wire;
use crate::setpoint::{decide, Limits, OwnState, Setpoint};

/// COMMAND_LONG command of the flight sequence over the mesh: param1 = 1 arm, 2 take off,
/// 3 start (external control, formation), 4 land; param2 = an identifier of this command.
pub const CMD_FLIGHT: cm::MavCmd = cm::MavCmd::MAV_CMD_USER_2;

/// Type masks of SET_POSITION_TARGET_LOCAL_NED (bits: 0–2 position, 3–5 velocity, 6–8
/// acceleration ignored, 10 yaw, 11 yaw rate ignored).
pub const MASK_ACCEL: u16 = 0b111 | 0b111 << 3 | 1024 | 2048;
pub const MASK_POSITION: u16 = 0b111 << 3 | 0b111 << 6 | 1024 | 2048;

/// What the daemon's configuration says, for one slot.
#[derive(Clone, Debug)]
pub struct Settings {
    pub slot: usize,
    pub sysid: u8,
    pub roster: Vec<u8>,
    pub limits: Limits,
    pub mass: f64,
    pub control_rate: f64,
    pub stale_after: f64,
    pub fcu_timeout: f64,
    pub swarm_origin: Option<GeoPoint>,
    pub centre: [f64; 2],
    pub forming_tolerance: f64,
    pub ground_ids: Vec<u8>,
    pub law: ControlLaw,
    pub damping: crate::config::daemon::Damping,
    /// Autopilot streams to turn off (message ids).
    pub unused_streams: Vec<u32>,
    /// Rate of SYS_STATUS, GPS_RAW_INT, EKF_STATUS_REPORT, Hz (0: not asked).
    pub readiness_rate: f64,
    /// UNIX time at the shell's `now` = 0 (for the stats file only).
    pub unix_at_zero: f64,
}

impl Settings {
    /// Everything the daemon needs from the swarm file; names the missing section.
    pub fn from_file(f: &SwarmFile, bots: usize, slot: usize) -> Result<Self, String> {
        let roster = f.roster(bots).system_ids;
        let sysid = *roster.get(slot).ok_or_else(|| format!("--slot {slot}: the swarm has {bots} slots"))?;
        let limits = f.limits.clone().ok_or("the daemon needs a [limits] section")?;
        let control = f.control.clone().ok_or("the daemon needs a [control] section")?;
        let mesh = f.mesh.clone().ok_or("the daemon needs a [mesh] section")?;
        let fcu = f.fcu.clone().ok_or("the daemon needs an [fcu] section")?;
        Ok(Self {
            slot,
            sysid,
            roster,
            limits,
            mass: control.mass_kg,
            control_rate: control.rate_hz,
            stale_after: mesh.stale_after_s,
            fcu_timeout: fcu.heartbeat_timeout_s,
            swarm_origin: fcu.swarm_origin,
            centre: control.centre,
            forming_tolerance: control.forming_tolerance_m,
            ground_ids: mesh.ground_ids,
            law: control.law,
            damping: control.damping,
            unused_streams: crate::config::daemon::message_ids(&fcu.unused_streams)?,
            readiness_rate: fcu.readiness_rate_hz,
            unix_at_zero: 0.0,
        })
    }
}

/// Where a message goes.
#[derive(Clone, Debug, PartialEq)]
pub enum Out {
    Fcu(apm::MavMessage),
    /// To every mesh peer.
    Mesh(cm::MavMessage),
    /// To one address (a command's sender).
    Reply(SocketAddr, cm::MavMessage),
    /// To the ground stations subscribed to status.
    Subscribers(cm::MavMessage),
}

/// The own vehicle's state in the swarm frame.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Own {
    pos: [f64; 3],
    vel: [f64; 3],
}

#[derive(Clone, Debug, Default)]
struct FcuState {
    flavour: Option<Flavour>,
    up: bool,
    ever_up: bool,
    last_heartbeat: f64,
    armed: bool,
    mode: Option<FlightMode>,
    px4_ready: bool,
    ekf: Option<apm::EKF_STATUS_REPORT_DATA>,
    gps_fix: Option<apm::GpsFixType>,
    /// LOCAL_POSITION_NED (local frame) and when it arrived.
    local: Option<([f64; 3], [f64; 3], f64)>,
    offset: Option<FrameOffset>,
    home_alt_m: Option<f64>,
    streams_set: bool,
    /// SET_MESSAGE_INTERVAL commands in the last batch, and how many were accepted since.
    stream_batch: usize,
    streams_accepted: usize,
    last_request: f64,
}

/// One daemon.
pub struct Daemon {
    s: Settings,
    swarm: Swarm<2>,
    caches: [ReducedCache<2>; 2],
    peers: Peers<2>,
    agreement: ModeAgreement,
    flight: Flight,
    /// The last flight command's identifier and whether it was accepted (repeats get the same answer).
    last_flight_cmd: Option<(u16, bool)>,
    fcu: FcuState,
    hold_at: Option<[f64; 3]>,
    fresh: Vec<bool>,
    /// Each peer's flight phase from its last HEARTBEAT: only peers flying the formation count
    /// as members of Ω (one still forming up is treated as missing).
    peer_phase: Vec<Option<Phase>>,
    subscribers: Vec<(SocketAddr, f64)>,
    last_force: f64,
    pub stats: Stats,
}

impl Daemon {
    pub fn new(s: Settings, swarm: AnySwarm) -> Result<Self, String> {
        let AnySwarm::D2(swarm) = swarm else {
            return Err("the daemon flies 2-D patterns (a formation at one altitude)".into());
        };
        let model = swarm.model();
        let n = s.roster.len();
        let stats = Stats {
            slot: s.slot,
            sysid: s.sysid,
            model: model.to_string(),
            phase: Phase::Idle.name().into(),
            ..Default::default()
        };
        Ok(Self {
            peers: Peers::new(&s.roster, s.stale_after),
            agreement: ModeAgreement::new(model),
            flight: Flight::new(s.limits.altitude),
            caches: [ReducedCache::new(), ReducedCache::new()],
            fresh: vec![false; n],
            peer_phase: vec![None; n],
            swarm,
            last_flight_cmd: None,
            fcu: FcuState { last_request: f64::NEG_INFINITY, ..Default::default() },
            hold_at: None,
            subscribers: Vec::new(),
            last_force: 0.0,
            stats,
            s,
        })
    }

    pub fn model(&self) -> Model {
        self.agreement.model
    }

    pub fn phase(&self) -> Phase {
        self.flight.phase()
    }

    pub fn sysid(&self) -> u8 {
        self.s.sysid
    }

    fn own(&self, now: f64) -> Option<Own> {
        let (p, v, at) = self.fcu.local?;
        let offset = self.fcu.offset?;
        let age = now - at;
        if !(self.fcu.up && age <= self.s.stale_after) {
            return None;
        }
        let local = [0, 1, 2].map(|i| p[i] + v[i] * age);
        Some(Own { pos: offset.to_swarm(local), vel: v })
    }

    fn view(&self, now: f64) -> Option<FcuView> {
        let flavour = self.fcu.flavour.filter(|_| self.fcu.up)?;
        let ready = match flavour {
            Flavour::Px4 => self.fcu.px4_ready,
            Flavour::ArduPilot => match (&self.fcu.ekf, self.fcu.gps_fix) {
                (Some(e), Some(fix)) => flavour::ardupilot_ready(e, fix),
                _ => false,
            },
        } && self.fcu.offset.is_some();
        Some(FcuView {
            flavour,
            ready,
            armed: self.fcu.armed,
            mode: self.fcu.mode.unwrap_or(FlightMode::Other(u32::MAX)),
            height: self.own(now).map(|o| -o.pos[2]),
        })
    }

    // ---------------------------------------------------------------- autopilot side

    /// A message from the autopilot.
    pub fn on_fcu(&mut self, now: f64, h: &MavHeader, msg: &apm::MavMessage) -> Vec<Out> {
        let mut out = Vec::new();
        if h.system_id != self.s.sysid as u32 {
            return out;
        }
        self.stats.fcu_in += 1;
        self.stats.fcu_streams_set = self.fcu.streams_set;
        match msg {
            apm::MavMessage::HEARTBEAT(hb) => {
                let Some(flavour) = flavour::Flavour::detect(hb) else { return out };
                if !self.fcu.up {
                    if self.fcu.ever_up {
                        self.stats.fcu_reconnects += 1;
                        tracing::info!(sysid = self.s.sysid, "autopilot link back");
                    } else {
                        tracing::info!(sysid = self.s.sysid, ?flavour, "autopilot found");
                    }
                    self.fcu.up = true;
                    self.fcu.ever_up = true;
                    self.fcu.streams_set = false;
                    self.fcu.last_request = f64::NEG_INFINITY;
                }
                self.fcu.flavour = Some(flavour);
                self.stats.fcu_flavour = Some(format!("{flavour:?}"));
                self.fcu.last_heartbeat = now;
                self.fcu.armed = flavour::armed(hb);
                self.fcu.mode = Some(flavour.mode(hb.custom_mode));
                self.request_streams(now, &mut out);
            }
            apm::MavMessage::LOCAL_POSITION_NED(p) => {
                let pos = [p.x, p.y, p.z].map(f64::from);
                let vel = [p.vx, p.vy, p.vz].map(f64::from);
                if pos.iter().chain(&vel).all(|c| c.is_finite()) {
                    self.fcu.local = Some((pos, vel, now));
                }
            }
            apm::MavMessage::HOME_POSITION(hp) => {
                self.fcu.home_alt_m = Some(hp.altitude as f64 * 1e-3);
                self.fcu.offset = Some(match &self.s.swarm_origin {
                    Some(o) => FrameOffset::from_home(o, hp.latitude, hp.longitude, hp.altitude, [hp.x, hp.y, hp.z]),
                    None => FrameOffset::IDENTITY,
                });
            }
            apm::MavMessage::SYS_STATUS(st) => self.fcu.px4_ready = flavour::px4_ready(st),
            apm::MavMessage::EKF_STATUS_REPORT(e) => self.fcu.ekf = Some(e.clone()),
            apm::MavMessage::GPS_RAW_INT(g) => self.fcu.gps_fix = Some(g.fix_type),
            apm::MavMessage::COMMAND_ACK(a) => {
                if a.command == apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
                    && a.result == apm::MavResult::MAV_RESULT_ACCEPTED
                {
                    // The ack does not say which message: the batch is done when all are in.
                    self.fcu.streams_accepted += 1;
                    self.fcu.streams_set |= self.fcu.streams_accepted >= self.fcu.stream_batch;
                }
                tracing::debug!(command = ?a.command, result = ?a.result, "autopilot ack");
            }
            _ => {}
        }
        self.advance_flight(now, &mut out);
        out
    }

    /// Asks for LOCAL_POSITION_NED at the control rate, turns the unused streams off, and asks
    /// for HOME_POSITION, until answered.
    fn request_streams(&mut self, now: f64, out: &mut Vec<Out>) {
        if now - self.fcu.last_request < 2.0 || (self.fcu.streams_set && self.fcu.offset.is_some()) {
            return;
        }
        self.fcu.last_request = now;
        let interval_us = 1e6 / self.s.control_rate;
        if !self.fcu.streams_set {
            let set = |id: u32, us: f64| [id as f32, us as f32, 0.0, 0.0, 0.0, 0.0, 0.0];
            // SYS_STATUS (PX4 health), GPS_RAW_INT + EKF_STATUS_REPORT (ArduPilot readiness).
            let readiness: &[u32] = if self.s.readiness_rate > 0.0 { &[1, 24, 193] } else { &[] };
            let batch: Vec<[f32; 7]> = std::iter::once(set(32, interval_us))
                .chain(readiness.iter().map(|&id| set(id, 1e6 / self.s.readiness_rate)))
                .chain(self.s.unused_streams.iter().map(|&id| set(id, -1.0)))
                .collect();
            self.fcu.stream_batch = batch.len();
            self.fcu.streams_accepted = 0;
            for p in batch {
                out.push(self.command(apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, p));
            }
        }
        if self.fcu.offset.is_none() {
            out.push(self.command(apm::MavCmd::MAV_CMD_REQUEST_MESSAGE, [242.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        }
    }

    fn command(&self, command: apm::MavCmd, p: [f32; 7]) -> Out {
        Out::Fcu(apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command,
            target_system: self.s.sysid,
            target_component: 1,
            confirmation: 0,
        }))
    }

    fn advance_flight(&mut self, now: f64, out: &mut Vec<Out>) {
        let Some(view) = self.view(now) else { return };
        let Some(action) = self.flight.update(now, &view) else { return };
        let Some(flavour) = self.fcu.flavour else { return };
        let c = match action {
            Action::Arm => self.command(apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0., 0., 0., 0., 0., 0.]),
            Action::Takeoff => {
                let alt = self.s.limits.altitude;
                let offset_down = self.fcu.offset.map_or(0.0, |o| o.ned[2]);
                let p7 = match (flavour, &self.s.swarm_origin, self.fcu.home_alt_m) {
                    // PX4: AMSL altitude. ArduPilot: above home.
                    (Flavour::Px4, Some(o), _) => o.alt + alt,
                    (Flavour::Px4, None, Some(home)) => home + alt,
                    (Flavour::Px4, None, None) => f64::NAN,
                    (Flavour::ArduPilot, _, _) => alt + offset_down,
                };
                self.command(apm::MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., f32::NAN, f32::NAN, f32::NAN, p7 as f32])
            }
            Action::SetMode(m) => {
                let Some(p) = flavour.set_mode_params(m) else { return };
                self.command(apm::MavCmd::MAV_CMD_DO_SET_MODE, [p[0], p[1], p[2], 0., 0., 0., 0.])
            }
        };
        tracing::info!(?action, phase = self.flight.phase().name(), "asking the autopilot");
        out.push(c);
    }

    // ---------------------------------------------------------------- mesh side

    /// A frame heard on the mesh, from `from`.
    pub fn on_mesh(&mut self, now: f64, from: SocketAddr, h: &MavHeader, msg: &cm::MavMessage) -> Vec<Out> {
        let mut out = Vec::new();
        let sysid = h.system_id as u8;
        if h.system_id > 255 || sysid == self.s.sysid {
            return out;
        }
        self.stats.mesh_in += 1;
        let member = self.peers.slot_of(sysid).is_some();
        let ground = self.s.ground_ids.contains(&sysid);
        if !member && !ground {
            self.stats.mesh_unknown_system += 1;
            return out;
        }
        match msg {
            cm::MavMessage::LOCAL_POSITION_NED(_) if member => {
                if let Some((p, v)) = wire::horizontal_state(msg) {
                    if self.peers.update(sysid, Report { position: p, velocity: v, measured_at: now }).is_err() {
                        self.stats.mesh_rejected_reports += 1;
                    }
                }
            }
            cm::MavMessage::HEARTBEAT(hb) if member => {
                if let Some(b) = Beat::decode(hb) {
                    if let Some(slot) = self.peers.slot_of(sysid) {
                        self.peer_phase[slot] = Some(b.phase);
                    }
                    self.hear_model(now, b.seq, b.model, false, &mut out);
                }
            }
            cm::MavMessage::HEARTBEAT(hb) if hb.mavtype == cm::MavType::MAV_TYPE_GCS => {
                match self.subscribers.iter_mut().find(|(a, _)| *a == from) {
                    Some(s) => s.1 = now,
                    None => self.subscribers.push((from, now)),
                }
            }
            cm::MavMessage::COMMAND_LONG(c) => {
                if let Some((seq, model)) = wire::model_command(msg, self.s.sysid) {
                    let outcome = self.hear_model(now, seq, model, true, &mut out);
                    let ok = matches!(outcome, Outcome::Adopted { .. } | Outcome::Duplicate);
                    if ground {
                        out.push(Out::Reply(from, self.ack(c, h, ok)));
                    }
                } else if c.command == CMD_FLIGHT && (c.target_system == 0 || c.target_system == self.s.sysid) {
                    let ok = self.hear_flight(now, c, &mut out);
                    if ground {
                        out.push(Out::Reply(from, self.ack(c, h, ok)));
                    }
                }
            }
            _ => {}
        }
        out
    }

    fn ack(&self, c: &cm::COMMAND_LONG_DATA, _h: &MavHeader, ok: bool) -> cm::MavMessage {
        cm::MavMessage::COMMAND_ACK(cm::COMMAND_ACK_DATA {
            command: c.command,
            result: if ok { cm::MavResult::MAV_RESULT_ACCEPTED } else { cm::MavResult::MAV_RESULT_DENIED },
            ..Default::default()
        })
    }

    /// A model command or a peer's status. Adopted commands are relayed once.
    fn hear_model(&mut self, now: f64, seq: u16, model: Model, command: bool, out: &mut Vec<Out>) -> Outcome {
        let outcome = self.agreement.hear(seq, model);
        if let Outcome::Adopted { changed } = outcome {
            if command {
                out.push(Out::Mesh(wire::set_model(seq, model, 0)));
                self.stats.relayed += 1;
            }
            if changed {
                self.apply_model(now, model);
            }
            self.stats.model_seq = seq;
        }
        outcome
    }

    fn apply_model(&mut self, now: f64, model: Model) {
        let fill = self
            .positions(now)
            .iter()
            .enumerate()
            .map(|(s, p)| p.unwrap_or_else(|| self.slot_point(s)))
            .collect::<Vec<_>>();
        self.swarm.switch(model, &fill);
        self.stats.model = model.to_string();
        self.stats.model_switches_unix.push((model.to_string(), self.s.unix_at_zero + now));
        tracing::info!(%model, seq = self.agreement.seq, "model switched");
    }

    fn hear_flight(&mut self, now: f64, c: &cm::COMMAND_LONG_DATA, out: &mut Vec<Out>) -> bool {
        let Some(req) = Request::from_param(c.param1) else { return false };
        let id = c.param2 as u16;
        if let Some((last, ok)) = self.last_flight_cmd {
            if last == id {
                return ok;
            }
        }
        let mut relay = c.clone();
        relay.target_system = 0;
        out.push(Out::Mesh(cm::MavMessage::COMMAND_LONG(relay)));
        self.stats.relayed += 1;
        let view = self.view(now);
        let ok = match self.flight.request(req, now, view.as_ref()) {
            Ok(()) => {
                tracing::info!(?req, "flight command");
                self.advance_flight(now, out);
                true
            }
            Err(why) => {
                tracing::warn!(?req, why, "flight command refused");
                false
            }
        };
        self.last_flight_cmd = Some((id, ok));
        ok
    }

    // ---------------------------------------------------------------- ticks

    /// Positions (swarm frame, horizontal) of every slot: peers extrapolated, self from the FCU.
    fn positions(&self, now: f64) -> Vec<Option<Point<2>>> {
        let mut p = self.peers.positions_at(now);
        p[self.s.slot] = self.own(now).map(|o| Point::<2>::new(o.pos[0], o.pos[1]));
        p
    }

    /// The slot's place in the swarm frame (pattern point + centre).
    fn slot_point(&self, slot: usize) -> Point<2> {
        self.swarm.formation(Model::Floppy).reference()[slot] + Point::<2>::new(self.s.centre[0], self.s.centre[1])
    }

    /// The control tick: one setpoint to the autopilot while the daemon has external control.
    pub fn control(&mut self, now: f64) -> Vec<Out> {
        for s in 0..self.fresh.len() {
            let fresh = s != self.s.slot && self.peers.fresh(s, now).is_some();
            if self.fresh[s] && !fresh {
                self.stats.stale_neighbour_events += 1;
            }
            self.fresh[s] = fresh;
        }
        let phase = self.flight.phase();
        if !phase.streams() {
            self.hold_at = None;
            return Vec::new();
        }
        let Some(own) = self.own(now) else {
            // No usable own position: keep holding where we were, if we know where.
            return self.hold_at.map(|h| vec![self.position_setpoint(h)]).unwrap_or_default();
        };
        let alt = -self.s.limits.altitude;
        let sp = match phase {
            Phase::Starting => {
                let h = *self.hold_at.get_or_insert([own.pos[0], own.pos[1], alt]);
                self.position_setpoint(h)
            }
            Phase::Forming => {
                self.hold_at = None;
                let slot = self.slot_point(self.s.slot);
                let d = (slot - Point::<2>::new(own.pos[0], own.pos[1])).norm();
                let speed = own.vel[0].hypot(own.vel[1]);
                if d < self.s.forming_tolerance && speed < 0.5 && (own.pos[2] - alt).abs() < 0.5 {
                    self.flight.formed(now);
                }
                self.position_setpoint([slot.x, slot.y, alt])
            }
            _ if self.s.law == ControlLaw::PositionHold => {
                let slot = self.slot_point(self.s.slot);
                self.position_setpoint([slot.x, slot.y, alt])
            }
            _ => self.formation_setpoint(now, own),
        };
        self.stats.setpoints_sent += 1;
        vec![sp]
    }

    fn formation_setpoint(&mut self, now: f64, own: Own) -> Out {
        let mut bots = self.positions(now);
        for (s, b) in bots.iter_mut().enumerate() {
            if s != self.s.slot && self.peer_phase[s] != Some(Phase::Formation) {
                *b = None;
            }
        }
        let present = bots.iter().filter(|b| b.is_some()).count();
        if present < bots.len() {
            self.stats.reduced_ticks += 1;
        }
        let model = self.swarm.model();
        if model == Model::Rigid {
            // Ghosts by the best rigid fit of the reference to everyone known now: the same
            // on every daemon, no integrated drift (docs/physics.md).
            let rigid = self.swarm.formation(Model::Rigid);
            let (r, c): (Vec<Point<2>>, Vec<Point<2>>) =
                bots.iter().zip(rigid.reference()).filter_map(|(b, r)| b.map(|b| (*r, b))).unzip();
            if r.len() >= 3 {
                let g = Ghosts::fit(&r, rigid.ghost_reference(), &c);
                // Same length as the reference ghosts by construction.
                let _ = self.swarm.set_ghosts(g);
            }
        }
        let cache = &mut self.caches[model as usize];
        let f = self.swarm.formation(model).force_on_partial(self.s.slot, &bots, self.swarm.ghosts(), cache);
        let f = f.map(|f| f + self.damping_force(now, model, &bots, own.vel));
        let accel = match &f {
            Ok(f) => Some([f.x / self.s.mass, f.y / self.s.mass]),
            Err(why) => {
                if self.hold_at.is_none() {
                    tracing::warn!(%why, "cannot compute the formation force: holding position");
                }
                None
            }
        };
        self.last_force = accel.map_or(f64::NAN, |a| a[0].hypot(a[1]));
        let own_state = OwnState { position_ned: own.pos, velocity_ned: own.vel };
        let d = decide(accel, &own_state, &self.s.limits);
        self.stats.setpoints_clamped += d.clamped as u64;
        self.stats.setpoints_fenced += d.fenced as u64;
        match d.setpoint {
            Setpoint::Accel(a) => {
                self.hold_at = None;
                self.accel_setpoint(a)
            }
            Setpoint::Hold => {
                self.stats.hold_ticks += 1;
                let h = *self.hold_at.get_or_insert([own.pos[0], own.pos[1], -self.s.limits.altitude]);
                self.position_setpoint(h)
            }
        }
    }

    /// Non-affine velocity damping (`control.damping`, `formation::damping`) from the velocities
    /// of the members present in `bots`; zero when it cannot be computed.
    fn damping_force(&mut self, now: f64, model: Model, bots: &[Option<Point<2>>], own_vel: [f64; 3]) -> Point<2> {
        let c = match model {
            Model::Floppy => self.s.damping.floppy,
            Model::Rigid => self.s.damping.rigid,
        };
        if c == 0.0 {
            return Point::<2>::zeros();
        }
        let mut vel = self.peers.velocities_at(now);
        vel[self.s.slot] = Some(Point::<2>::new(own_vel[0], own_vel[1]));
        let vel: Vec<Option<Point<2>>> = bots.iter().zip(vel).map(|(b, v)| b.and(v)).collect();
        let cache = &mut self.caches[model as usize];
        self.swarm
            .formation(model)
            .damping_on_partial(self.s.slot, &vel, c, cache)
            .unwrap_or_else(|_| Point::<2>::zeros())
    }

    fn target(&self, mask: u16, pos: [f64; 3], acc: [f64; 3]) -> Out {
        Out::Fcu(apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
            x: pos[0] as f32,
            y: pos[1] as f32,
            z: pos[2] as f32,
            afx: acc[0] as f32,
            afy: acc[1] as f32,
            afz: acc[2] as f32,
            type_mask: apm::PositionTargetTypemask::from_bits_truncate(mask),
            target_system: self.s.sysid,
            target_component: 1,
            coordinate_frame: apm::MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        }))
    }

    /// A position setpoint; `swarm` in the swarm frame, sent in the vehicle's local frame.
    fn position_setpoint(&self, swarm: [f64; 3]) -> Out {
        let local = self.fcu.offset.unwrap_or(FrameOffset::IDENTITY).to_local(swarm);
        self.target(MASK_POSITION, local, [0.0; 3])
    }

    /// An acceleration setpoint (frame-independent: every local frame is NED-aligned).
    fn accel_setpoint(&self, a: [f64; 3]) -> Out {
        debug_assert!(a.iter().all(|c| c.is_finite()));
        self.target(MASK_ACCEL, [0.0; 3], a)
    }

    /// The mesh tick: our position and velocity in the swarm frame, to everyone.
    pub fn publish(&mut self, now: f64) -> Vec<Out> {
        let Some(o) = self.own(now) else { return Vec::new() };
        let ms = (now * 1e3) as u32;
        let m = wire::state(ms, o.pos, o.vel);
        vec![Out::Mesh(m.clone()), Out::Subscribers(m)]
    }

    /// The status tick (2 Hz): heartbeats to the autopilot and the mesh, link supervision,
    /// stream requests, status to subscribed ground stations.
    pub fn status(&mut self, now: f64) -> Vec<Out> {
        let mut out = vec![Out::Fcu(apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: apm::MavModeFlag::empty(),
            system_status: apm::MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }))];
        if self.fcu.up && now - self.fcu.last_heartbeat > self.s.fcu_timeout {
            self.fcu.up = false;
            self.fcu.local = None;
            self.stats.fcu_link_losses += 1;
            self.flight.link_lost(now);
            tracing::warn!(sysid = self.s.sysid, "autopilot link lost: its own failsafe acts; reconnecting");
        }
        if self.fcu.up {
            self.request_streams(now, &mut out);
            self.advance_flight(now, &mut out);
        }
        let beat = Beat {
            model: self.agreement.model,
            seq: self.agreement.seq,
            phase: self.flight.phase(),
            holding: self.hold_at.is_some() && self.flight.phase() == Phase::Formation,
            fcu_link: self.fcu.up,
        };
        out.push(Out::Mesh(beat.heartbeat()));
        self.subscribers.retain(|(_, t)| now - *t < 5.0);
        if !self.subscribers.is_empty() {
            out.push(Out::Subscribers(beat.heartbeat()));
        }
        let bots = self.positions(now);
        let model = self.swarm.model();
        let eval =
            self.swarm.formation(model).evaluate_partial(&bots, self.swarm.ghosts(), &mut self.caches[model as usize]);
        let chi = eval.chi[self.s.slot];
        self.stats.last_force = self.last_force;
        self.stats.last_chi = chi;
        self.stats.last_x = eval.x;
        self.stats.phase = self.flight.phase().name().into();
        if !self.subscribers.is_empty() {
            let f = status::forces(
                (now * 1e6) as u64,
                self.last_force,
                chi.unwrap_or(f64::NAN),
                eval.x.unwrap_or(f64::NAN),
            );
            out.push(Out::Subscribers(f));
        }
        out
    }

    pub fn subscribers(&self) -> impl Iterator<Item = SocketAddr> + '_ {
        self.subscribers.iter().map(|(a, _)| *a)
    }
}
