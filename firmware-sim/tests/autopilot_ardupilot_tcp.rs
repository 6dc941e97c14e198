//! The onboard link over TCP, as ArduPilot SITL serves SERIAL0 on 5760 + 10·i: frames split
//! across reads are reassembled, garbage between frames is skipped, a second client replaces the
//! first. Loopback, ephemeral ports (base 0), bounded waits.

mod autopilot_common;
use autopilot_common::*;
use mavlink::dialects::ardupilotmega::*;
use mavlink::{MavHeader, MavlinkReader};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};
use stencil_sim::autopilot::Flavour;
use stencil_sim::sim::config::Transport;

fn frame(msg: &MavMessage, seq: u8) -> Vec<u8> {
    let mut b = Vec::new();
    mavlink::write_v2_msg(&mut b, MavHeader { system_id: 255, component_id: 190, sequence: seq }, msg).unwrap();
    b
}

/// Reads frames from `s` for up to `d` until `pred` matches.
fn wait<T>(s: &mut TcpStream, d: Duration, mut pred: impl FnMut(&MavHeader, &MavMessage) -> Option<T>) -> Option<T> {
    s.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
    let end = Instant::now() + d;
    let mut acc = Vec::new();
    let mut buf = [0u8; 4096];
    while Instant::now() < end {
        if let Ok(n) = s.read(&mut buf) {
            acc.extend_from_slice(&buf[..n]);
            let mut r = MavlinkReader::new(&acc[..]);
            while let Ok((h, m)) = r.read_any_message::<MavMessage>() {
                if let Some(t) = pred(&h, &m) {
                    return Some(t);
                }
            }
        }
    }
    None
}

#[test]
fn ardupilot_serves_its_link_over_tcp() {
    let mut cfg = test_config(Flavour::Ardupilot, 2, None);
    cfg.endpoints.onboard_transport = Transport::Tcp;
    let eps = start(cfg, 20.0);
    assert_ne!(eps[0].port(), eps[1].port());
    let mut c = TcpStream::connect(eps[1]).unwrap();
    let hb = wait(&mut c, Duration::from_secs(3), |h, m| match m {
        MavMessage::HEARTBEAT(hb) => Some((h.system_id, hb.autopilot)),
        _ => None,
    });
    assert_eq!(hb, Some((2, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA)), "vehicle 2 on its own port");
    // A command split in two writes with garbage before it.
    let cmd = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        param1: 141.0,
        param2: 100_000.0,
        target_system: 2,
        target_component: 1,
        ..Default::default()
    });
    let f = frame(&cmd, 0);
    c.write_all(b"\x00\x13garbage").unwrap();
    c.write_all(&f[..7]).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    c.write_all(&f[7..]).unwrap();
    let ack = wait(&mut c, Duration::from_secs(3), |_, m| match m {
        MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => Some(a.result),
        _ => None,
    });
    assert_eq!(ack, Some(MavResult::MAV_RESULT_DENIED), "ALTITUDE denied, over TCP");
    // A new client takes the link over.
    let mut c2 = TcpStream::connect(eps[1]).unwrap();
    c2.write_all(&frame(&cmd, 1)).unwrap();
    let ack = wait(&mut c2, Duration::from_secs(3), |_, m| matches!(m, MavMessage::COMMAND_ACK(_)).then_some(()));
    assert!(ack.is_some(), "the second client is answered");
}
