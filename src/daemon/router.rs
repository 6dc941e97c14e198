//! One daemon, without sockets or clocks: a router over the parts it owns. Frames from the
//! autopilot go to the [`Autopilot`] session, frames from the mesh are classified by
//! [`protocol`] and go to the peer table, the model agreement, the at-most-once command set or
//! the subscribers; ticks come with `now` and ask [`FormationControl`] for the setpoint and
//! [`Flight`] for the next step of the sequence. What to send goes out as [`Out`] values; the
//! shell ([`super::run`]) moves them.

use std::net::SocketAddr;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::dialects::common as cm;
use mavlink::MavHeader;

use super::autopilot::{Autopilot, Own, Source};
use super::clock::Source as TimeSource;
use super::control::{FormationControl, Members, Target};
use super::flight::{Flight, Phase};
use super::gcs;
use super::settings::Settings;
use super::stats::Stats;
use crate::config::{AnySwarm, ConfigError};
use crate::fcu::flavour::Flavour;
use crate::fcu::reference::VelocityReference;
use crate::formation::{Model, Point};
use crate::mesh::commands::{Budget, Recent};
use crate::mesh::mode::{ModeAgreement, Outcome};
use crate::mesh::peers::{Peers, Report};
use crate::mesh::protocol::{self, Beat, Command, Inbound, Order, COMPONENT};
use crate::mesh::rates::{self, Needs, Schedule};
use crate::mesh::subscribers::{Subscribed, Subscribers};
use crate::mesh::wire::{Codec, WireError};
use crate::separation::Other;

/// Seconds an autopilot's arm refusal is repeated to the subscribers (once a second).
const REFUSAL_REPORT_S: f64 = 10.0;

/// Where a message goes.
#[derive(Clone, Debug, PartialEq)]
pub enum Out {
    Fcu(apm::MavMessage),
    /// To every mesh peer.
    Mesh(cm::MavMessage),
    /// To the mesh addresses of these slots (`mesh.far`: `mesh.send_to[slot]`).
    Peers(Vec<usize>, cm::MavMessage),
    /// To one address (a command's sender).
    Reply(SocketAddr, cm::MavMessage),
    /// To the ground stations subscribed to status, as far as their credit goes.
    Subscribers(cm::MavMessage),
}

/// One daemon.
pub struct Daemon {
    /// (The daemon's unit tests, `daemon::router_tests`, read the settings and the peers.)
    pub(super) s: Settings,
    autopilot: Autopilot,
    control: FormationControl,
    flight: Flight,
    pub(super) peers: Peers<2>,
    /// Each peer's flight phase from its last HEARTBEAT: only peers flying the formation count
    /// as members of Ω (one still forming up is treated as missing).
    peer_phase: Vec<Option<Phase>>,
    fresh: Vec<bool>,
    /// When each peer was last seen with the swarm (fresh and in a streaming phase), for
    /// re-slotting; reset when this daemon starts streaming.
    with_swarm_at: Vec<f64>,
    was_streaming: bool,
    agreement: ModeAgreement,
    recent: Recent,
    relays: Budget,
    subscribers: Subscribers,
    /// When the autopilot's mode and battery last went to the subscribers.
    last_autopilot_report: f64,
    /// The autopilot's last arm refusal: when, its number (the ground tells repeats apart by
    /// it) and its text; repeated to subscribers for [`REFUSAL_REPORT_S`].
    refusal: Option<(f64, u16, String)>,
    /// Who gets every report (`mesh.far`; None: every peer).
    rates: Option<Rates>,
    /// PX4 with `fcu.px4_setpoint = "velocity"`: the velocity the formation's acceleration implies.
    reference: Option<VelocityReference>,
    stats: Stats,
}

/// `mesh.far`'s two sides ([`crate::mesh::rates`]) and what they need from the settings.
struct Rates {
    schedule: Schedule,
    needs: Needs,
    far: crate::config::FarRate,
    /// The full rate's report interval, µs (the request's param2).
    interval_us: f32,
    horizon: f64,
}

/// A peer stays near until it is this much farther than `mesh.far.near_m` (no flapping at the
/// edge).
const NEAR_HYSTERESIS: f64 = 1.2;

impl Daemon {
    pub fn new(s: Settings, swarm: AnySwarm) -> Result<Self, ConfigError> {
        let swarm = match swarm {
            AnySwarm::D2(swarm) => swarm,
            other => return Err(ConfigError::NotPlanar { dimension: other.dimension() }),
        };
        let model = swarm.model();
        let n = s.roster.len();
        let stats = Stats {
            slot: s.slot,
            sysid: s.sysid,
            model: model.to_string(),
            phase: Phase::Idle.name().into(),
            flying_slots: n,
            ..Default::default()
        };
        Ok(Self {
            autopilot: Autopilot::new(&s),
            control: FormationControl::new(&s, swarm),
            flight: Flight::new(s.limits.altitude),
            peers: Peers::new(&s.roster, s.stale_after, s.plausibility()),
            peer_phase: vec![None; n],
            fresh: vec![false; n],
            with_swarm_at: vec![0.0; n],
            was_streaming: false,
            agreement: ModeAgreement::new(model),
            recent: Recent::default(),
            relays: Budget::relays(),
            subscribers: Subscribers::default(),
            last_autopilot_report: f64::NEG_INFINITY,
            refusal: None,
            rates: s.far.map(|far| Rates {
                schedule: Schedule::new(n, s.slot, far.every(s.mesh_rate), far.beat_every(), far.lease_s),
                needs: Needs::new(n, s.slot, s.stale_after, far.stale_after_s, far.lease_s),
                far,
                interval_us: (1e6 / s.mesh_rate) as f32,
                horizon: far.horizon(s.stale_after),
            }),
            reference: s.px4_velocity_drag.map(VelocityReference::new),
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

    /// The address the autopilot session is locked onto (replies go only there).
    pub fn fcu_source(&self) -> Option<Source> {
        self.autopilot.source()
    }

    /// The shell's own counters (tick time, latency, deferred reads), without the sync of
    /// [`Self::stats`]: cheap enough for every tick.
    pub fn counters_mut(&mut self) -> &mut Stats {
        &mut self.stats
    }

    /// The counters, brought up to date (for the stats file and tests).
    pub fn stats(&mut self) -> &mut Stats {
        let c = self.autopilot.counters;
        let st = &mut self.stats;
        st.fcu_in = c.frames_in;
        st.fcu_foreign_frames = c.foreign_frames;
        st.fcu_rejected_positions = c.rejected_positions;
        st.fcu_home_changes_ignored = c.home_changes_ignored;
        st.fcu_home_refused = c.home_refused;
        st.fcu_link_losses = c.link_losses;
        st.fcu_reconnects = c.reconnects;
        st.fcu_streams_set = self.autopilot.streams_set();
        st.fcu_flavour = self.autopilot.flavour().map(|f| format!("{f:?}"));
        let r = self.peers.rejects();
        st.mesh_rejected_reports =
            r.non_finite + r.out_of_order + r.outside_fence + r.jumps + r.too_fast + r.quarantined + r.wrong_source;
        st.mesh_quarantines = r.quarantines;
        st.mesh_wrong_source = r.wrong_source;
        st.phase = self.flight.phase().name().into();
        &mut self.stats
    }

    // ---------------------------------------------------------------- autopilot side

    /// A frame from the autopilot link; the bool says a trusted own position arrived.
    pub fn on_fcu(&mut self, now: f64, from: Source, h: &MavHeader, msg: &apm::MavMessage) -> (Vec<Out>, bool) {
        if let apm::MavMessage::COMMAND_LONG(c) = msg {
            if let Some(out) = self.gcs_command(now, from, h, c) {
                return (out, false);
            }
        }
        let heard = self.autopilot.on_frame(now, from, h, msg);
        if let Some(text) = heard.arm_refusal {
            let n = self.refusal.as_ref().map_or(1, |(_, n, _)| n.wrapping_add(1).max(1));
            self.refusal = Some((now, n, text));
        }
        let mut out: Vec<Out> = heard.out.into_iter().map(Out::Fcu).collect();
        if heard.trusted {
            self.advance_flight(now, &mut out);
        }
        (out, heard.position)
    }

    /// The autopilot's own time on a frame from the link (`time_boot_ms`, ms, and which
    /// message carried it), if the frame is the autopilot's: the roster's (system, component),
    /// from the address the session is locked onto (any, before the first lock). Only
    /// LOCAL_POSITION_NED and SYSTEM_TIME count: both PX4 and ArduPilot send them on their
    /// boot clock, which in lock-step is the simulator's (`fcu.clock = "autopilot"`,
    /// [`super::clock`]).
    pub fn autopilot_time(&self, from: Source, h: &MavHeader, msg: &apm::MavMessage) -> Option<(u32, TimeSource)> {
        let ours = h.system_id == self.s.sysid as u32 && h.component_id == self.s.fcu_component;
        if !ours || self.autopilot.source().is_some_and(|s| s != from) {
            return None;
        }
        match msg {
            apm::MavMessage::LOCAL_POSITION_NED(p) => Some((p.time_boot_ms, TimeSource::Position)),
            apm::MavMessage::SYSTEM_TIME(t) => Some((t.time_boot_ms, TimeSource::SystemTime)),
            _ => None,
        }
    }

    /// The autopilot restarted (its time went back by more than [`super::clock::RESTART_MS`]):
    /// the session starts afresh as after a lost link, and a formation flight waits in hover
    /// to rejoin when the autopilot is back and airborne.
    pub fn autopilot_restarted(&mut self, now: f64) {
        if self.autopilot.restarted() {
            self.flight.link_lost(now);
        }
    }

    /// A ground station's command that the autopilot passed on (`None`: not one for this
    /// daemon, or not from where the autopilot speaks). It is taken as a command from the mesh
    /// is — at most once by (origin, id), relayed to the mesh once — and acknowledged to its
    /// sender over the autopilot link.
    fn gcs_command(&mut self, now: f64, from: Source, h: &MavHeader, c: &apm::COMMAND_LONG_DATA) -> Option<Vec<Out>> {
        let the_autopilot = h.system_id == self.s.sysid as u32 && h.component_id == self.s.fcu_component;
        if the_autopilot || self.autopilot.source() != Some(from) {
            return None;
        }
        let verdict = gcs::judge(h, c, self.s.sysid, self.s.accept_gcs_commands, &self.s.ground_ids);
        let mut out = Vec::new();
        let result = match verdict {
            gcs::Verdict::NotOurs => return None,
            gcs::Verdict::Refused { result, why } => {
                self.stats.gcs_commands_refused += 1;
                tracing::warn!(gcs_sysid = h.system_id, gcs_component = h.component_id, command = ?c.command, %why, "ground station command over the autopilot link refused");
                result
            }
            gcs::Verdict::Command(cmd) => {
                self.stats.gcs_commands += 1;
                tracing::info!(
                    gcs_sysid = h.system_id,
                    origin = cmd.key.origin,
                    id = cmd.key.id,
                    "ground station command over the autopilot link"
                );
                gcs::result(self.take(now, cmd, &mut out))
            }
        };
        out.push(Out::Fcu(gcs::ack(h, c.command, result)));
        Some(out)
    }

    fn advance_flight(&mut self, now: f64, out: &mut Vec<Out>) {
        let Some(view) = self.autopilot.view(now) else { return };
        let Some(action) = self.flight.update(now, &view) else { return };
        if let Some(m) = self.autopilot.action(action) {
            tracing::info!(?action, phase = self.flight.phase().name(), "asking the autopilot");
            out.push(Out::Fcu(m));
        }
    }

    // ---------------------------------------------------------------- mesh side

    /// A frame of `bytes` heard on the mesh, from `from`.
    pub fn on_mesh(
        &mut self,
        now: f64,
        from: SocketAddr,
        bytes: usize,
        h: &MavHeader,
        msg: &cm::MavMessage,
    ) -> Vec<Out> {
        let mut out = Vec::new();
        let sysid = h.system_id as u8;
        if h.system_id > 255 || sysid == self.s.sysid {
            return out;
        }
        self.stats.mesh_in += 1;
        let member = self.peers.slot_of(sysid).is_some() && h.component_id == COMPONENT;
        let ground = self.s.ground_ids.contains(&sysid);
        if !member && !ground {
            self.stats.mesh_unknown_system += 1;
            return out;
        }
        match protocol::classify(h, msg, self.s.sysid) {
            Inbound::State(r) if member => {
                let report =
                    Report { position: r.position, velocity: r.velocity, measured_at: now, sent_ms: r.time_boot_ms };
                if let Err(why) = self.peers.update_from(sysid, report, Some(from)) {
                    tracing::debug!(%why, "neighbour report refused");
                }
            }
            Inbound::Beat(b) if member => {
                if let Some(slot) = self.peers.slot_of(sysid) {
                    self.peer_phase[slot] = Some(b.phase);
                }
                let o = self.agreement.gossip(b.seq, b.model);
                self.adopted(now, o);
            }
            Inbound::RateRequest if member => {
                if let (Some(r), Some(slot)) = (&mut self.rates, self.peers.slot_of(sysid)) {
                    r.schedule.grant(slot, now);
                    self.stats.mesh_rate_requests_in += 1;
                }
            }
            Inbound::Subscribe if ground => match self.subscribers.hear(now, from, bytes) {
                Subscribed::Full => self.stats.subscribers_refused += 1,
                Subscribed::New | Subscribed::Renewed => {}
            },
            Inbound::Command(c) => self.command(now, from, ground, c, &mut out),
            Inbound::BadCommand(why) => {
                self.stats.commands_malformed += 1;
                tracing::debug!(%why, sysid, "malformed command");
            }
            _ => {}
        }
        out
    }

    /// A datagram heard on the mesh from `from`, dated `now`: decoded and checked by `codec`
    /// (signature and replay guard at the wall time `unix`), then [`Self::on_mesh`]; a frame
    /// the codec refuses is counted and dropped.
    pub fn on_datagram(&mut self, now: f64, unix: f64, codec: &mut Codec, from: SocketAddr, bytes: &[u8]) -> Vec<Out> {
        match codec.decode(unix, bytes) {
            Ok((h, m)) => self.on_mesh(now, from, bytes.len(), &h, &m),
            Err(e) => {
                match e {
                    WireError::Malformed(_) => self.stats.mesh_malformed += 1,
                    _ => self.stats.mesh_signature_refused += 1,
                }
                tracing::debug!(%from, error = %e, "mesh frame dropped");
                Vec::new()
            }
        }
    }

    /// A command from the mesh, first copy or not. Only ground ids issue commands; members
    /// relay them.
    fn command(&mut self, now: f64, from: SocketAddr, direct: bool, c: Command, out: &mut Vec<Out>) {
        if !self.s.ground_ids.contains(&c.key.origin) {
            self.stats.commands_malformed += 1;
            return;
        }
        let name = match c.order {
            Order::Model { .. } => protocol::CMD_SET_MODEL,
            Order::Flight(_) => protocol::CMD_FLIGHT,
        };
        let accepted = self.take(now, c, out);
        if direct {
            out.push(Out::Reply(from, protocol::ack(name, accepted)));
        }
    }

    /// A command from a ground id, however it came: the answer given to its key before, or
    /// executed (and relayed to the mesh once, as far as the relay budget goes) now.
    fn take(&mut self, now: f64, c: Command, out: &mut Vec<Out>) -> bool {
        match self.recent.answer(&c.key, now) {
            Some(answer) => {
                self.stats.commands_duplicate += 1;
                answer
            }
            None => {
                self.stats.commands_taken += 1;
                if self.relays.take(now) {
                    out.push(Out::Mesh(c.relayed().encode()));
                    self.stats.relayed += 1;
                } else {
                    self.stats.relay_budget_spent += 1;
                }
                let accepted = self.execute(now, &c, out);
                self.recent.remember(c.key, accepted, now);
                accepted
            }
        }
    }

    fn execute(&mut self, now: f64, c: &Command, out: &mut Vec<Out>) -> bool {
        match c.order {
            Order::Model { seq, model } => {
                let o = self.agreement.command(seq, model);
                tracing::info!(origin = c.key.origin, id = c.key.id, seq, %model, outcome = ?o, "model command");
                self.adopted(now, o);
                matches!(o, Outcome::Adopted { .. } | Outcome::Duplicate)
            }
            Order::Flight(req) => {
                let view = self.autopilot.view(now);
                match self.flight.request(req, now, view.as_ref()) {
                    Ok(()) => {
                        tracing::info!(?req, origin = c.key.origin, id = c.key.id, "flight command");
                        self.advance_flight(now, out);
                        true
                    }
                    Err(why) => {
                        tracing::warn!(?req, why, "flight command refused");
                        false
                    }
                }
            }
        }
    }

    fn adopted(&mut self, now: f64, o: Outcome) {
        let Outcome::Adopted { changed } = o else { return };
        self.stats.model_seq = self.agreement.seq;
        if changed {
            let model = self.agreement.model;
            let positions = self.positions(now);
            self.control.switch(model, &positions);
            self.stats.model = model.to_string();
            self.stats.model_switches_unix.push((model.to_string(), self.s.unix_at_zero + now));
            tracing::info!(%model, seq = self.agreement.seq, "model switched");
        }
    }

    // ---------------------------------------------------------------- ticks

    /// Positions (swarm frame, horizontal) of every slot: peers extrapolated, self from the FCU.
    fn positions(&self, now: f64) -> Vec<Option<Point<2>>> {
        self.positions_with(now, self.autopilot.own(now).ok())
    }

    fn positions_with(&self, now: f64, own: Option<Own>) -> Vec<Option<Point<2>>> {
        let mut p = self.peers.positions_at(now);
        p[self.s.slot] = own.map(|o| Point::<2>::new(o.pos[0], o.pos[1]));
        p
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
        let own = self.autopilot.own(now);
        let mut positions = self.positions_with(now, own.ok());
        for (s, b) in positions.iter_mut().enumerate() {
            if s != self.s.slot && self.peer_phase[s] != Some(Phase::Formation) {
                *b = None;
            }
        }
        let mut velocities = self.peers.velocities_at(now);
        velocities[self.s.slot] = own.ok().map(|o| Point::<2>::new(o.vel[0], o.vel[1]));
        let phase = self.flight.phase();
        self.track_membership(now, phase, &positions);
        let others = self.others(now);
        let members = Members { positions: &positions, velocities: &velocities, others: &others };
        let d = self.control.tick(phase, own, self.autopilot.last_trusted(), &members);
        if d.formed {
            self.flight.formed(now);
        }
        let st = &mut self.stats;
        st.setpoints_clamped += d.clamped as u64;
        st.setpoints_fenced += d.fenced as u64;
        st.hold_ticks += (d.held && phase == Phase::Formation) as u64;
        st.reduced_ticks += d.reduced as u64;
        st.outliers_left_out += d.outliers as u64;
        let Some(target) = d.target else {
            self.reset_reference();
            return Vec::new();
        };
        st.setpoints_sent += 1;
        let px4 = self.autopilot.flavour() == Some(Flavour::Px4);
        let reference = match (target, own, self.reference.as_mut()) {
            (Target::Accel(a), Ok(o), Some(r)) if px4 => Some(r.step(now, [a[0], a[1]], [o.vel[0], o.vel[1]])),
            _ => None,
        };
        if reference.is_none() {
            self.reset_reference();
        }
        vec![Out::Fcu(match (target, reference) {
            (Target::Accel(a), Some(v)) => self.autopilot.velocity_accel_setpoint(v, a),
            (Target::Accel(a), None) => self.autopilot.accel_setpoint(a),
            (Target::Position(p), _) => self.autopilot.position_setpoint(p),
        })]
    }

    fn reset_reference(&mut self) {
        if let Some(r) = self.reference.as_mut() {
            r.reset();
        }
    }

    /// Who is still with the swarm, and the re-slot when that changes: a peer is with it
    /// while its reports are fresh and its heartbeat says it streams (starting, forming or in
    /// formation); away longer than `control.reslot_after_s`, it is gone.
    fn track_membership(&mut self, now: f64, phase: Phase, positions: &[Option<Point<2>>]) {
        let streaming = phase.streams();
        if streaming && !self.was_streaming {
            self.with_swarm_at.fill(now);
        }
        self.was_streaming = streaming;
        for s in 0..self.with_swarm_at.len() {
            let streams = self.peer_phase[s].is_some_and(|p| p.streams());
            if s == self.s.slot || (self.fresh[s] && streams) {
                self.with_swarm_at[s] = now;
            }
        }
        if !streaming || self.s.reslot_after <= 0.0 {
            return;
        }
        let present: Vec<usize> =
            (0..self.with_swarm_at.len()).filter(|&s| now - self.with_swarm_at[s] <= self.s.reslot_after).collect();
        if self.control.reslot(&present, positions) {
            self.stats.reslots += 1;
            self.stats.flying_slots = self.control.flying().len();
            self.stats.reslots_unix.push(self.s.unix_at_zero + now);
        }
    }

    /// Every other vehicle in the air, to keep clear of: fresh peers where they are now, stale
    /// ones (a dead drone hovers where it was) at their last report; peers whose heartbeat
    /// says they are on the ground (idle) are left out.
    fn others(&self, now: f64) -> Vec<Other> {
        (0..self.fresh.len())
            .filter(|&s| s != self.s.slot && self.peer_phase[s].is_some_and(|p| p != Phase::Idle))
            .filter_map(|s| match self.peers.fresh(s, now) {
                Some(r) => Some(Other { pos: r.position + r.velocity * (now - r.measured_at), vel: r.velocity }),
                None => self.peers.last(s).map(|r| Other { pos: r.position, vel: Point::<2>::zeros() }),
            })
            .collect()
    }

    /// The mesh tick: our position and velocity in the swarm frame, to every peer (ground
    /// stations get it with the status, at 2 Hz).
    /// With `mesh.far` it goes to the peers holding a lease and the far peers whose turn it is,
    /// after this daemon's own requests for the full rate.
    pub fn publish(&mut self, now: f64) -> Vec<Out> {
        let mut out = self.ask_for_reports(now);
        let Ok(o) = self.autopilot.own(now) else { return out };
        let report = protocol::state((now * 1e3) as u32, o.pos, o.vel);
        out.push(match &mut self.rates {
            Some(r) => {
                self.stats.mesh_full_rate_peers = r.schedule.leases(now);
                Out::Peers(r.schedule.recipients(now), report)
            }
            None => Out::Mesh(report),
        });
        out
    }

    /// `mesh.far`: the requests for the full rate this daemon owes (new needs, renewals), and
    /// every peer's staleness threshold for the rate it is sent at.
    fn ask_for_reports(&mut self, now: f64) -> Vec<Out> {
        let Some(needed) = self.needed(now) else { return Vec::new() };
        let Some(r) = &mut self.rates else { return Vec::new() };
        let ask = r.needs.update(now, &needed);
        for s in 0..needed.len() {
            self.peers.set_stale_after(s, r.needs.stale_after(s, now));
        }
        self.stats.mesh_needed_peers = needed.iter().filter(|&&b| b).count();
        self.stats.mesh_rate_requests_out += ask.len() as u64;
        ask.into_iter().map(|s| Out::Peers(vec![s], protocol::rate_request(self.s.roster[s], r.interval_us))).collect()
    }

    /// Which peers this daemon needs at the full rate (`mesh.far`): its force's stencil support,
    /// and in formation flight (where the separation filter acts) every airborne peer near
    /// enough or closing fast enough ([`rates::near`]).
    fn needed(&self, now: f64) -> Option<Vec<bool>> {
        let r = self.rates.as_ref()?;
        let mut needed = vec![false; self.s.roster.len()];
        for &s in self.control.support() {
            needed[s] = true;
        }
        let own = self.autopilot.own(now).ok().filter(|_| self.flight.phase() == Phase::Formation);
        if let Some(o) = own {
            let (pos, vel) = (Point::<2>::new(o.pos[0], o.pos[1]), Point::<2>::new(o.vel[0], o.vel[1]));
            for (s, need) in needed.iter_mut().enumerate() {
                let airborne = self.peer_phase[s].is_some_and(|p| p != Phase::Idle);
                let Some(p) = self.peers.fresh(s, now).filter(|_| airborne && s != self.s.slot) else { continue };
                let at = p.position + p.velocity * (now - p.measured_at);
                let range = r.far.near_m * if r.needs.needed(s) { NEAR_HYSTERESIS } else { 1.0 };
                *need |= rates::near(at - pos, p.velocity - vel, range, r.horizon);
            }
        }
        Some(needed)
    }

    /// The status tick (2 Hz): heartbeats to the autopilot and the mesh, link supervision,
    /// stream requests, status to subscribed ground stations.
    pub fn status(&mut self, now: f64) -> Vec<Out> {
        let beat = self.beat(now);
        // The status word goes to the autopilot too: a ground station behind it (routed or
        // forwarded) sees the daemon's model and phase.
        let mut fcu = vec![Autopilot::companion_heartbeat(beat.custom_mode())];
        if self.autopilot.tick(now, &mut fcu) {
            self.flight.link_lost(now);
        }
        let mut out: Vec<Out> = fcu.into_iter().map(Out::Fcu).collect();
        if self.autopilot.up() {
            self.advance_flight(now, &mut out);
        }
        let beat = self.beat(now);
        out.push(match &mut self.rates {
            Some(r) => Out::Peers(r.schedule.beat_recipients(now), beat.heartbeat()),
            None => Out::Mesh(beat.heartbeat()),
        });
        self.subscribers.expire(now);
        let positions = self.positions(now);
        let (chi, x) = self.control.evaluate(&positions);
        let st = &mut self.stats;
        st.last_force = self.control.last_force();
        st.last_chi = chi;
        st.last_x = x;
        if !self.subscribers.is_empty() {
            // Status first: a subscriber short of credit gets the most useful frame.
            out.push(Out::Subscribers(beat.heartbeat()));
            if let Ok(o) = self.autopilot.own(now) {
                out.push(Out::Subscribers(protocol::state((now * 1e3) as u32, o.pos, o.vel)));
            }
            let f = protocol::forces(
                (now * 1e6) as u64,
                self.control.last_force(),
                chi.unwrap_or(f64::NAN),
                x.unwrap_or(f64::NAN),
            );
            out.push(Out::Subscribers(f));
            // The autopilot's mode and battery, once a second, last: a subscriber short of
            // credit still gets the status above (docs/protocol.md).
            if now - self.last_autopilot_report >= protocol::AUTOPILOT_REPORT_EVERY_S {
                // Mode, then a recent refusal, then the battery: what a ground tool waiting on
                // an arm needs comes first while the credit lasts.
                let report = self.autopilot.report();
                if let Some((flavour, custom_mode, _)) = report {
                    self.last_autopilot_report = now;
                    out.push(Out::Subscribers(protocol::autopilot_mode((now * 1e3) as u32, flavour, custom_mode)));
                }
                if let Some((_, n, text)) = self.refusal.as_ref().filter(|(at, _, _)| now - at <= REFUSAL_REPORT_S) {
                    for m in protocol::refusal((now * 1e3) as u32, *n, text) {
                        out.push(Out::Subscribers(m));
                    }
                }
                if let Some((_, _, Some(b))) = report {
                    out.push(Out::Subscribers(protocol::battery(&b)));
                }
            }
        }
        out
    }

    /// The daemon's status, as its HEARTBEAT carries it.
    fn beat(&self, now: f64) -> Beat {
        let holding =
            self.flight.phase() == Phase::Formation && (self.control.holding() || self.autopilot.own(now).is_err());
        Beat {
            model: self.agreement.model,
            seq: self.agreement.seq,
            phase: self.flight.phase(),
            holding,
            fcu_link: self.autopilot.up(),
        }
    }

    /// The subscribers that can afford a frame of `bytes`, charged for it.
    pub fn charge_subscribers(&mut self, bytes: usize) -> Vec<SocketAddr> {
        self.subscribers.charge(bytes)
    }
}
