//! The router's behaviour against the command-path attacks of issue 10, on an in-memory swarm:
//! every daemon a real `Daemon`, frames passed as messages between them.

mod clock;
mod gcs;
mod rates;

use std::net::SocketAddr;

use mavlink::dialects::common as cm;
use mavlink::MavHeader;

use crate::daemon::harness::{self, flying, Flying};
#[allow(unused_imports)]
use crate::daemon::{
    autopilot::{Autopilot, Own, Source},
    control::{FormationControl, Members, Target},
    flight::{Flight, Phase},
    router::*,
    settings::Settings,
    stats::Stats,
};
use crate::formation::Pattern;
#[allow(unused_imports)]
use crate::formation::{Model, Point};
use crate::mesh::mode::GOSSIP_STEP;
#[allow(unused_imports)]
use crate::mesh::protocol::{self, Beat, Command, Inbound, Order, COMPONENT};
use crate::mesh::protocol::{CommandKey, Request, GROUND_SYSID, SEQ_NEXT};
use crate::mesh::subscribers::MAX_CREDIT;
#[allow(unused_imports)]
use mavlink::dialects::ardupilotmega as apm;

const N: usize = 8;

/// N daemons in formation flight and the frames in flight between them.
struct Net {
    d: Vec<Flying>,
    /// Frames relayed or sent on the mesh so far.
    mesh_frames: usize,
}

impl Net {
    fn new(model: &str) -> Self {
        Self { d: (0..N).map(|s| flying(model, N, s)).collect(), mesh_frames: 0 }
    }

    /// Delivers `out` of daemon `from` and everything it causes, breadth first, for at most
    /// `rounds` rounds; the number of rounds until the mesh went quiet (None: still busy).
    fn deliver(&mut self, from: usize, out: Vec<Out>, rounds: usize) -> Option<usize> {
        let mut wave: Vec<(usize, cm::MavMessage)> = mesh_of(from, out);
        for r in 0..rounds {
            if wave.is_empty() {
                return Some(r);
            }
            let mut next = Vec::new();
            for (src, m) in wave {
                self.mesh_frames += N - 1;
                let h = harness::daemon_header(src as u8 + 1);
                let addr = SocketAddr::from(([127, 0, 0, 1], 15_000 + src as u16));
                for j in (0..N).filter(|&j| j != src) {
                    let t = self.d[j].t;
                    let o = self.d[j].daemon.on_mesh(t, addr, 60, &h, &m);
                    next.extend(mesh_of(j, o));
                }
            }
            wave = next;
        }
        wave.is_empty().then_some(rounds)
    }

    fn ground(&mut self, to: usize, m: &cm::MavMessage, sequence: u8) -> Vec<Out> {
        let t = self.d[to].t;
        self.d[to].daemon.on_mesh(t, SocketAddr::from(harness::GROUND_ADDR), 60, &harness::ground_header(sequence), m)
    }

    /// A HEARTBEAT claiming to be slot 0's daemon (system id 1), heard by everyone else.
    fn spoof_peer_1(&mut self, beat: &Beat) {
        for f in &mut self.d[1..] {
            let t = f.t;
            f.daemon.on_mesh(
                t,
                SocketAddr::from(([127, 0, 0, 1], 1)),
                21,
                &harness::daemon_header(1),
                &beat.heartbeat(),
            );
        }
    }

    fn models(&self) -> Vec<Model> {
        self.d.iter().map(|f| f.daemon.model()).collect()
    }
}

fn mesh_of(from: usize, out: Vec<Out>) -> Vec<(usize, cm::MavMessage)> {
    out.into_iter().filter_map(|o| if let Out::Mesh(m) = o { Some((from, m)) } else { None }).collect()
}

fn model_cmd(id: u16, seq: u16, model: Model) -> cm::MavMessage {
    Command::model(CommandKey { origin: GROUND_SYSID, id }, seq, model).encode()
}

#[test]
fn two_flight_commands_in_a_row_are_relayed_at_most_once_each() {
    let mut net = Net::new("floppy");
    // `stencil swarm takeoff` then `stencil swarm land`: two ids, one after the other, each
    // repeated by the ground tool; the old relay (last id only) circulated them forever.
    let mut quiet = Vec::new();
    for (id, req) in [(100, Request::Takeoff), (101, Request::Land), (100, Request::Takeoff), (101, Request::Land)] {
        let out = net.ground(0, &harness::flight_command(id, req), 0);
        quiet.push(net.deliver(0, out, 50));
    }
    assert!(quiet.iter().all(|q| q.is_some_and(|r| r <= 3)), "the mesh went quiet: {quiet:?}");
    // Each command crosses each link at most twice: N daemons relay it once to N − 1 peers.
    assert!(net.mesh_frames <= 2 * N * (N - 1), "{} frames for two commands", net.mesh_frames);
    for f in &mut net.d {
        let st = f.daemon.stats();
        assert_eq!(st.commands_taken, 2 + 3, "two flight commands (+ the harness's 3), each taken once");
        assert_eq!(st.relayed, 2 + 3);
    }
}

#[test]
fn a_flood_of_distinct_commands_is_not_multiplied_by_the_swarm() {
    let mut net = Net::new("floppy");
    let mut relayed = 0;
    for id in 0..1000u16 {
        let out = net.ground(0, &harness::flight_command(1000 + id, Request::Start), 0);
        relayed += out.iter().filter(|o| matches!(o, Out::Mesh(_))).count();
    }
    assert!(relayed <= crate::mesh::commands::RELAY_BURST as usize, "{relayed} relays in one instant");
    assert!(net.d[0].daemon.stats().relay_budget_spent >= 1000 - relayed as u64);
}

#[test]
fn sequence_65535_or_a_spoofed_heartbeat_cannot_lock_the_model() {
    let mut net = Net::new("floppy");
    // The attack: a command with seq 65535 (behind 0 in serial order: refused) and one as far
    // ahead as serial order allows (32767: taken), to everyone, then a "peer" heartbeat with 65535.
    for j in 0..N {
        net.ground(j, &model_cmd(7, 65_535, Model::Rigid), 0);
        assert_eq!(net.d[j].daemon.model(), Model::Floppy);
        net.ground(j, &model_cmd(6, 32_767, Model::Rigid), 0);
    }
    let spoof = Beat { model: Model::Rigid, seq: 65_535, phase: Phase::Formation, holding: false, fcu_link: true };
    net.spoof_peer_1(&spoof);
    assert!(net.models().iter().all(|m| *m == Model::Rigid));
    // The operator: `stencil mode floppy` (the stateless "next" form) to one daemon.
    let out = net.ground(0, &model_cmd(8, SEQ_NEXT, Model::Floppy), 1);
    assert!(out.iter().any(
        |o| matches!(o, Out::Reply(_, cm::MavMessage::COMMAND_ACK(a)) if a.result == cm::MavResult::MAV_RESULT_ACCEPTED)
    ));
    net.deliver(0, out, 10).expect("quiet");
    assert_eq!(net.models(), vec![Model::Floppy; N], "everyone took the operator's command");
    // A spoofed heartbeat far ahead cannot drag anyone back.
    let far = Beat { seq: net.d[1].daemon.stats().model_seq.wrapping_add(GOSSIP_STEP + 5), ..spoof };
    net.spoof_peer_1(&far);
    assert_eq!(net.models(), vec![Model::Floppy; N]);
}

#[test]
fn commands_must_come_from_a_ground_id() {
    let mut f = flying("floppy", N, 0);
    // A roster member (or anyone claiming to be one) issuing a command as its own origin.
    let cmd = Command::model(CommandKey { origin: 5, id: 1 }, SEQ_NEXT, Model::Rigid).encode();
    let t = f.t;
    f.daemon.on_mesh(t, SocketAddr::from(([127, 0, 0, 1], 1)), 60, &harness::daemon_header(5), &cmd);
    assert_eq!(f.daemon.model(), Model::Floppy);
    assert_eq!(f.daemon.stats().commands_malformed, 1);
    // An unknown system id is counted and ignored.
    let h = MavHeader { system_id: 77, component_id: 191, sequence: 0 };
    f.daemon.on_mesh(t, SocketAddr::from(([127, 0, 0, 1], 1)), 60, &h, &model_cmd(2, 9, Model::Rigid));
    assert_eq!((f.daemon.model(), f.daemon.stats().mesh_unknown_system), (Model::Floppy, 1));
}

#[test]
fn subscriptions_from_many_sources_get_no_more_than_they_sent() {
    let mut f = flying("floppy", N, 0);
    let hb = crate::mesh::protocol::ground_heartbeat();
    let mut asked = 0usize;
    for k in 0..15_000u32 {
        let addr = SocketAddr::from(([10, 0, (k / 250) as u8, (k % 250) as u8], 14_550));
        let t = f.t;
        f.daemon.on_mesh(t, addr, 21, &harness::ground_header(0), &hb);
        asked += 21;
    }
    let mut sent = 0usize;
    for k in 0..20 {
        f.t = 2.0 + k as f64 * 0.5;
        for o in f.daemon.status(f.t) {
            if let Out::Subscribers(_) = o {
                sent += 60 * f.daemon.charge_subscribers(60).len();
            }
        }
    }
    assert!(sent <= 8 * MAX_CREDIT.min(21 * 15_000), "{sent} bytes out");
    assert!(sent <= asked, "{sent} bytes out for {asked} in");
    assert!(f.daemon.stats().subscribers_refused >= 15_000 - 8);
}

#[test]
fn spoofed_autopilot_frames_move_nothing() {
    let mut f = flying("floppy", N, 0);
    f.daemon.control(f.t);
    let before = f.daemon.control(f.t + 0.001);
    let h = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
    let attacker = Some(SocketAddr::from(([127, 0, 0, 1], 4444)));
    let t = f.t + 0.002;
    let spoofs =
        [harness::fcu_heartbeat(false, 0), cm_home(11.4), harness::local_position(f.fcu_ms + 10, 1e30, 0.0, -10.0)];
    for m in &spoofs {
        let (out, position) = f.daemon.on_fcu(t, attacker, &h, m);
        assert!(out.is_empty() && !position);
    }
    assert_eq!(f.daemon.stats().fcu_foreign_frames, 3);
    assert_eq!(f.daemon.phase(), Phase::Formation);
    assert_eq!(f.daemon.control(t), before, "the same setpoint as before the spoofs");
    // From the autopilot's own address: a 1e30 own position is refused and the drone holds.
    f.fcu_ms += 20;
    let out = f.fcu(&harness::local_position(f.fcu_ms, 1e30, 0.0, -10.0));
    assert!(out.is_empty());
    let hold = f.daemon.control(t);
    let Some(Out::Fcu(apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp))) = hold.first() else { panic!("{hold:?}") };
    let me = crate::formation::Pattern::ring(N, harness::RADIUS).unwrap().points()[0];
    assert!(((sp.x as f64 - me.x).hypot(sp.y as f64 - me.y)) < 1e-3, "holds where it was: {sp:?}");
    assert_eq!(f.daemon.stats().fcu_rejected_positions, 1);
}

fn cm_home(x: f32) -> apm::MavMessage {
    apm::MavMessage::HOME_POSITION(apm::HOME_POSITION_DATA { x, ..Default::default() })
}

#[test]
fn no_setpoint_leaves_the_limits_whatever_the_neighbours_report() {
    let mut f = flying("rigid", N, 0);
    let limits = crate::daemon::harness::swarm_file("rigid", N).limits.unwrap();
    for (k, x) in [3.4e38f64, -1e30, 150.0, 1e-30, 7.0].into_iter().enumerate() {
        f.t += 0.02;
        let m = crate::mesh::protocol::state((f.t * 1e3) as u32 + k as u32, [x, x, -10.0], [x, 0.0, 0.0]);
        let t = f.t;
        f.daemon.on_mesh(t, SocketAddr::from(([127, 0, 0, 1], 15_001)), 60, &harness::daemon_header(2), &m);
        let out = f.daemon.control(t);
        assert_eq!(harness::setpoint_violation(&out, &limits), None);
    }
}

/// Flies `secs` of 20 Hz ticks with the slots in `silent` saying nothing.
fn fly_with_silent(f: &mut harness::Flying, n: usize, silent: &[usize], secs: f64) -> Vec<Out> {
    let me = Pattern::ring(n, harness::RADIUS).unwrap().points()[f.daemon.sysid() as usize - 1];
    let mut last = Vec::new();
    for _ in 0..(secs * 20.0) as usize {
        f.t += 0.05;
        f.fcu_ms += 50;
        let (t, ms) = (f.t, f.fcu_ms);
        f.fcu(&harness::local_position(ms, me.x as f32, me.y as f32, -10.0));
        f.peers_at_slots_except(n, silent);
        last = f.daemon.control(t);
    }
    last
}

#[test]
fn survivors_reslot_after_the_timeout_and_a_returning_drone_gets_its_slot_back() {
    let n = 8;
    let mut f = flying("floppy", n, 0);
    fly_with_silent(&mut f, n, &[3, 4], 4.0);
    assert_eq!(f.daemon.stats().reslots, 0, "within control.reslot_after_s (5 s) the reduced Ω flies");
    fly_with_silent(&mut f, n, &[3, 4], 2.0);
    let st = f.daemon.stats();
    assert_eq!((st.reslots, st.flying_slots), (1, 6), "the six survivors fly the ring of six");
    fly_with_silent(&mut f, n, &[], 1.0);
    let st = f.daemon.stats();
    assert_eq!((st.reslots, st.flying_slots), (2, 8), "both back: the ring of eight again");
}

#[test]
fn a_dead_drones_last_position_pushes_a_neighbour_away() {
    let n = 8;
    let mut f = flying("floppy", n, 0);
    // Slot 1 goes stale, reports once from 1 m beside slot 0 (a fresh start, so no jump), then
    // dies there.
    fly_with_silent(&mut f, n, &[1], 1.0);
    let me = Pattern::ring(n, harness::RADIUS).unwrap().points()[0];
    let t = f.t + 0.05;
    let m = crate::mesh::protocol::state((t * 1e3) as u32 + 7, [me.x, me.y + 1.0, -10.0], [0.0; 3]);
    f.daemon.on_mesh(t, SocketAddr::from(([127, 0, 0, 1], 15_001)), 60, &harness::daemon_header(2), &m);
    let out = fly_with_silent(&mut f, n, &[1], 1.0);
    let Some(Out::Fcu(apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp))) = out.first() else { panic!("{out:?}") };
    assert!(sp.afy < -1.0, "pushed away from the dead drone (east of it): {sp:?}");
}

#[test]
fn px4_velocity_setpoints_carry_the_acceleration_and_the_velocity_it_implies() {
    use crate::config::daemon::Px4Setpoint;
    use crate::daemon::autopilot::{MASK_ACCEL, MASK_VELOCITY_ACCEL};
    let n = 8;
    let first = |out: &[Out]| match out.first() {
        Some(Out::Fcu(apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp))) => sp.clone(),
        other => panic!("{other:?}"),
    };
    let mut plain = flying("floppy", n, 0);
    let sp = first(&plain.daemon.control(plain.t));
    assert_eq!(sp.type_mask.bits(), MASK_ACCEL, "acceleration only by default");
    let mut file = harness::swarm_file("floppy", n);
    file.fcu.as_mut().unwrap().px4_setpoint = Px4Setpoint::Velocity;
    let mut f = harness::flying_with(&file, n, 0);
    // Displaced 1 m outward from its slot at rest: the ring pulls it back.
    let me = Pattern::ring(n, harness::RADIUS).unwrap().points()[0];
    let mut v_prev: Option<[f64; 2]> = None;
    for k in 0..10 {
        f.t += 0.02;
        f.fcu_ms += 20;
        f.fcu(&harness::local_position(f.fcu_ms, me.x as f32 * 1.125, me.y as f32 * 1.125, -10.0));
        let sp = first(&f.daemon.control(f.t));
        assert_eq!(sp.type_mask.bits(), MASK_VELOCITY_ACCEL);
        let (v, a) = ([sp.vx as f64, sp.vy as f64], [sp.afx as f64, sp.afy as f64]);
        match v_prev {
            None => assert_eq!(v, [0.0, 0.0], "starts at the measured velocity"),
            // The model's velocity grows along a; the low-passed lead over the measured
            // velocity (0 here) is what PX4 is shown.
            Some(p) => {
                let grows = (v[0] - p[0]) * a[0] + (v[1] - p[1]) * a[1];
                assert!(grows > 0.0, "k {k}: v {v:?} after {p:?} under {a:?}");
            }
        }
        v_prev = Some(v);
    }
    let v = v_prev.unwrap();
    assert!(v[0] * me.x + v[1] * me.y < 0.0, "inward, towards the slot: {v:?}");
}
