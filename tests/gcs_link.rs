//! A ground station on the autopilots' links (issue 12, item 4): a real UDP socket speaking real
//! MAVLink 2 (the `mavlink` crate) as system 255, component 190 — QGroundControl's and
//! MAVProxy's identity — that talks **only** to the vehicles' GCS ports of `stencil-sim run`,
//! never to the mesh. It sees every daemon's HEARTBEAT routed by the autopilots, sends "rigid"
//! (a bare MAV_CMD_USER_1, as configs/qgc/MavlinkActions.json does) to vehicle 1's companion,
//! gets the COMMAND_ACK back through the autopilot, and the whole swarm switches: every daemon's
//! heartbeat, as the GCS sees it, reports rigid, and each daemon executed it once. Both
//! autopilot flavours (ArduPilot routes by learned routes, PX4 SITL forwards with `-f`). Loopback,
//! signed mesh, bounded in time.

mod rig;

use std::collections::BTreeMap;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use rig::wait::until;
use rig::{Flavour, Rig, N};

/// The daemon's MAVLink component (MAV_COMP_ID_ONBOARD_COMPUTER).
const COMPANION: u8 = 191;

struct Gcs {
    sock: UdpSocket,
    seq: u8,
}

impl Gcs {
    fn new() -> Self {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
        Self { sock, seq: 0 }
    }

    fn send(&mut self, to: SocketAddr, msg: &apm::MavMessage) {
        let h = MavHeader { system_id: 255, component_id: 190, sequence: self.seq };
        self.seq = self.seq.wrapping_add(1);
        let mut frame = Vec::new();
        mavlink::write_v2_msg(&mut frame, h, msg).unwrap();
        self.sock.send_to(&frame, to).unwrap();
    }

    /// A GCS heartbeat to every vehicle (the autopilots learn where the GCS is).
    fn beat(&mut self, to: &[SocketAddr]) {
        let hb = rig::gcs_heartbeat();
        for &a in to {
            self.send(a, &hb);
        }
    }

    /// Every frame that arrives within `for_` (datagram source, header, message).
    fn hear(&self, for_: Duration) -> Vec<(SocketAddr, MavHeader, apm::MavMessage)> {
        let end = Instant::now() + for_;
        let mut buf = [0u8; 2048];
        let mut got = Vec::new();
        while Instant::now() < end {
            let Ok((n, from)) = self.sock.recv_from(&mut buf) else { continue };
            let mut r = mavlink::MavlinkReader::new(&buf[..n]);
            while let Ok((h, m)) = r.read_any_message::<apm::MavMessage>() {
                got.push((from, h, m));
            }
        }
        got
    }
}

/// The companion heartbeats the GCS sees: system id → custom_mode (the daemon's status word,
/// bit 0 = rigid), and from which GCS port it arrived.
fn companion_beats(frames: &[(SocketAddr, MavHeader, apm::MavMessage)]) -> BTreeMap<u32, (u32, SocketAddr)> {
    frames
        .iter()
        .filter_map(|(from, h, m)| match m {
            apm::MavMessage::HEARTBEAT(hb)
                if h.component_id == COMPANION && hb.mavtype == apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER =>
            {
                Some((h.system_id, (hb.custom_mode, *from)))
            }
            _ => None,
        })
        .collect()
}

/// Every daemon's stats once all run rigid and executed the command (bounded), then again
/// after `quiet`: "executed once" is a claim about what does not come later, which only a
/// window after the state can check.
fn stats_once_rigid(rig: &Rig, quiet: Duration) -> Vec<serde_json::Value> {
    rig.stats_when(Duration::from_secs(15), |_, s| s["model"] == "rigid" && s["commands_taken"].as_u64() >= Some(1));
    std::thread::sleep(quiet);
    (0..N).map(|i| rig.stats(i)).collect()
}

fn rigid_over_the_autopilot_link(name: &str, flavour: Flavour) {
    let _one = rig::one_at_a_time();
    let rig = Rig::start_with(name, true, flavour.section(), true);
    assert_eq!(rig.gcs.len(), N, "every vehicle has a GCS link");
    let mut gcs = Gcs::new();

    // 1. The daemons' heartbeats, routed by the autopilots to the GCS link (bounded: the
    //    daemons start, find their autopilots and beat at 1 Hz).
    let mut seen = BTreeMap::new();
    until(
        Duration::from_secs(60),
        Duration::ZERO,
        || {
            gcs.beat(&rig.gcs);
            seen.extend(companion_beats(&gcs.hear(Duration::from_millis(500))));
            seen.len()
        },
        |&n| n == N,
    );
    assert_eq!(seen.len(), N, "{flavour:?}: companions seen through the autopilots in 60 s: {seen:?}");
    for (sysid, (mode, from)) in &seen {
        assert_eq!(
            *from,
            rig.gcs[*sysid as usize - 1],
            "daemon {sysid}'s heartbeat came from its own vehicle's GCS port"
        );
        assert_eq!(mode & 1, 0, "daemon {sysid} starts floppy");
    }

    // 2. "Rigid" to vehicle 1's companion only, over its autopilot; the ack comes back that way.
    let rigid = apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        command: apm::MavCmd::MAV_CMD_USER_1,
        target_system: 1,
        target_component: COMPANION,
        param1: 1.0,
        ..Default::default()
    });
    gcs.beat(&rig.gcs);
    gcs.send(rig.gcs[0], &rigid);
    let sent = Instant::now();
    let mut ack = None;
    let mut rigid_at: BTreeMap<u32, f64> = BTreeMap::new();
    while rigid_at.len() < N {
        assert!(
            sent.elapsed() < Duration::from_secs(15),
            "{flavour:?}: after 15 s, ack {ack:?}, rigid heartbeats from {:?}",
            rigid_at.keys().collect::<Vec<_>>()
        );
        gcs.beat(&rig.gcs);
        let frames = gcs.hear(Duration::from_millis(200));
        for (from, h, m) in &frames {
            if let apm::MavMessage::COMMAND_ACK(a) = m {
                if h.component_id == COMPANION && a.command == apm::MavCmd::MAV_CMD_USER_1 {
                    ack = Some((*from, h.system_id, a.result, a.target_system, a.target_component));
                }
            }
        }
        for (sysid, (mode, _)) in companion_beats(&frames) {
            if mode & 1 == 1 {
                rigid_at.entry(sysid).or_insert(sent.elapsed().as_secs_f64());
            }
        }
    }
    let ack = ack.expect("a COMMAND_ACK from the companion");
    assert_eq!(
        ack,
        (rig.gcs[0], 1, apm::MavResult::MAV_RESULT_ACCEPTED, 255, 190),
        "{flavour:?}: the ack came from vehicle 1's GCS port, from its companion, to the GCS"
    );
    eprintln!(
        "{flavour:?}: every daemon's heartbeat reports rigid, last seen {:.2} s after the command",
        rigid_at.values().fold(0.0f64, |m, t| m.max(*t))
    );

    // 3. Executed once per daemon, whichever way each copy came; only daemon 1 heard the GCS.
    let stats = stats_once_rigid(&rig, Duration::from_millis(1500));
    for (i, st) in stats.iter().enumerate() {
        assert_eq!(st["model"], "rigid", "{flavour:?} daemon {i}: {st}");
        assert_eq!(st["commands_taken"], 1, "{flavour:?} daemon {i} executed it once: {st}");
        assert_eq!(st["gcs_commands"], if i == 0 { 1 } else { 0 }, "{flavour:?} daemon {i}: {st}");
    }
}

#[test]
fn a_gcs_on_the_px4_gcs_links_switches_the_swarm_to_rigid() {
    rigid_over_the_autopilot_link("gcs-px4", Flavour::Px4);
}

#[test]
fn a_gcs_on_the_ardupilot_gcs_links_switches_the_swarm_to_rigid() {
    rigid_over_the_autopilot_link("gcs-ardupilot", Flavour::Ardupilot);
}

#[test]
fn pymavlink_on_a_px4_gcs_link_switches_the_swarm_to_rigid() {
    let _one = rig::one_at_a_time();
    let rig = Rig::start_with("gcs-pymavlink", true, Flavour::Px4.section(), true);
    let (v, stderr) = rig::pymavlink::gcs(rig.gcs[0].port(), 1, 20.0);
    rig::pymavlink::assert_switched_rigid(&v, &stderr, 1);
    let stats = stats_once_rigid(&rig, Duration::from_millis(1500));
    for (i, st) in stats.iter().enumerate() {
        assert_eq!(st["model"], "rigid", "daemon {i} switched: {st}");
        assert_eq!(st["commands_taken"], 1, "daemon {i} executed it once: {st}");
    }
}
