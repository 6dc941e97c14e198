//! The router's ground-station path over the autopilot link (issue 12, item 4), on an in-memory
//! swarm of real `Daemon`s: a GCS's COMMAND_LONG reaches one daemon through its autopilot,
//! switches everyone through the mesh, executes once however often it is heard, and is
//! acknowledged back over the autopilot link.

use std::net::SocketAddr;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::dialects::common as cm;
use mavlink::MavHeader;

use super::*;
use crate::daemon::harness::{self, flying, Flying};
use crate::mesh::protocol::{GROUND_COMPONENT, GROUND_SYSID};

const N: usize = 6;

fn swarm(model: &str) -> Vec<Flying> {
    (0..N).map(|s| flying(model, N, s)).collect()
}

fn fcu_addr() -> Source {
    Some(SocketAddr::from(harness::FCU_ADDR))
}

fn gcs(sequence: u8) -> MavHeader {
    MavHeader { system_id: GROUND_SYSID as u32, component_id: GROUND_COMPONENT, sequence }
}

/// What QGroundControl's "Rigid" action sends (configs/qgc/MavlinkActions.json): a bare
/// MAV_CMD_USER_1 to component 191 of `target`.
fn long(command: apm::MavCmd, target: u8, param1: f32) -> apm::MavMessage {
    apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        command,
        target_system: target,
        target_component: COMPONENT,
        param1,
        ..Default::default()
    })
}

/// Delivers the mesh frames in `out` of daemon `from` and everything they cause.
fn deliver(d: &mut [Flying], from: usize, out: &[Out]) {
    let mut wave: Vec<(usize, cm::MavMessage)> =
        out.iter().filter_map(|o| if let Out::Mesh(m) = o { Some((from, m.clone())) } else { None }).collect();
    for _ in 0..20 {
        let mut next = Vec::new();
        for (src, m) in wave {
            let h = harness::daemon_header(src as u8 + 1);
            let addr = SocketAddr::from(([127, 0, 0, 1], 15_000 + src as u16));
            for (j, f) in d.iter_mut().enumerate().filter(|(j, _)| *j != src) {
                let t = f.t;
                for o in f.daemon.on_mesh(t, addr, 60, &h, &m) {
                    if let Out::Mesh(m) = o {
                        next.push((j, m));
                    }
                }
            }
        }
        if next.is_empty() {
            return;
        }
        wave = next;
    }
    panic!("the mesh did not go quiet");
}

fn acks(out: &[Out]) -> Vec<apm::COMMAND_ACK_DATA> {
    out.iter()
        .filter_map(|o| if let Out::Fcu(apm::MavMessage::COMMAND_ACK(a)) = o { Some(a.clone()) } else { None })
        .collect()
}

#[test]
fn a_gcs_command_over_the_autopilot_link_switches_the_swarm_once_and_is_acked_to_the_gcs() {
    let mut d = swarm("floppy");
    let t = d[0].t;
    let (out, _) = d[0].daemon.on_fcu(t, fcu_addr(), &gcs(41), &long(apm::MavCmd::MAV_CMD_USER_1, 1, 1.0));
    let a = acks(&out);
    assert_eq!(a.len(), 1, "{out:?}");
    assert_eq!(
        (a[0].command, a[0].result, a[0].target_system, a[0].target_component),
        (apm::MavCmd::MAV_CMD_USER_1, apm::MavResult::MAV_RESULT_ACCEPTED, GROUND_SYSID, GROUND_COMPONENT)
    );
    assert_eq!(out.iter().filter(|o| matches!(o, Out::Mesh(_))).count(), 1, "relayed to the mesh once");
    assert!(!out.iter().any(|o| matches!(o, Out::Reply(..))), "nothing goes to a mesh address");
    deliver(&mut d, 0, &out);
    let seqs: Vec<u16> = d.iter_mut().map(|f| f.daemon.stats().model_seq).collect();
    for f in &mut d {
        assert_eq!(f.daemon.model(), Model::Rigid, "slot {} switched", f.daemon.sysid());
        assert_eq!(f.daemon.stats().commands_taken, 3 + 1, "executed once (after the harness's 3)");
    }
    // The same frame reaches slot 3 through its own autopilot too (a broadcast on a shared
    // radio): answered from memory, neither executed nor relayed again.
    let t = d[3].t;
    let duplicates = d[3].daemon.stats().commands_duplicate;
    let (again, _) = d[3].daemon.on_fcu(t, fcu_addr(), &gcs(41), &long(apm::MavCmd::MAV_CMD_USER_1, 0, 1.0));
    assert_eq!(acks(&again)[0].result, apm::MavResult::MAV_RESULT_ACCEPTED);
    assert!(!again.iter().any(|o| matches!(o, Out::Mesh(_))), "{again:?}");
    let st = d[3].daemon.stats();
    assert_eq!(
        (st.model_seq, st.commands_taken, st.commands_duplicate, st.gcs_commands),
        (seqs[3], 3 + 1, duplicates + 1, 1)
    );
    // Floppy again, from another frame: everyone follows.
    let (out, _) = d[0].daemon.on_fcu(t, fcu_addr(), &gcs(42), &long(apm::MavCmd::MAV_CMD_USER_1, 1, 0.0));
    deliver(&mut d, 0, &out);
    assert!(d.iter().all(|f| f.daemon.model() == Model::Floppy));
}

#[test]
fn a_flight_command_over_the_link_is_taken_and_relayed() {
    let mut d = swarm("floppy");
    let t = d[2].t;
    let (out, _) = d[2].daemon.on_fcu(t, fcu_addr(), &gcs(7), &long(apm::MavCmd::MAV_CMD_USER_2, 3, 4.0));
    assert_eq!(acks(&out)[0].result, apm::MavResult::MAV_RESULT_ACCEPTED, "{out:?}");
    deliver(&mut d, 2, &out);
    for f in &mut d {
        assert_eq!(f.daemon.phase(), Phase::Landing, "slot {} lands", f.daemon.sysid());
    }
}

#[test]
fn commands_not_for_191_or_not_from_the_autopilots_address_are_ignored() {
    let mut f = flying("floppy", N, 0);
    let t = f.t;
    let rigid = long(apm::MavCmd::MAV_CMD_USER_1, 1, 1.0);
    let elsewhere = Some(SocketAddr::from(([127, 0, 0, 1], 40_000)));
    let (out, _) = f.daemon.on_fcu(t, elsewhere, &gcs(1), &rigid);
    assert!(out.is_empty(), "{out:?}");
    let apm::MavMessage::COMMAND_LONG(mut c) = rigid.clone() else { unreachable!() };
    for (sys, comp) in [(1, 1), (1, 0), (2, COMPONENT)] {
        c.target_system = sys;
        c.target_component = comp;
        let (out, _) = f.daemon.on_fcu(t, fcu_addr(), &gcs(2), &apm::MavMessage::COMMAND_LONG(c.clone()));
        assert!(acks(&out).is_empty(), "({sys}, {comp}): {out:?}");
    }
    assert_eq!(f.daemon.model(), Model::Floppy);
    let st = f.daemon.stats();
    assert_eq!((st.gcs_commands, st.gcs_commands_refused), (0, 0));
}

#[test]
fn bad_unknown_or_switched_off_commands_are_acked_with_a_reason_and_change_nothing() {
    let mut f = flying("floppy", N, 0);
    let t = f.t;
    let cases = [
        (long(apm::MavCmd::MAV_CMD_USER_1, 1, 0.5), apm::MavResult::MAV_RESULT_DENIED),
        (long(apm::MavCmd::MAV_CMD_USER_2, 1, 9.0), apm::MavResult::MAV_RESULT_DENIED),
        (long(apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1, 1.0), apm::MavResult::MAV_RESULT_UNSUPPORTED),
    ];
    for (m, want) in &cases {
        let (out, _) = f.daemon.on_fcu(t, fcu_addr(), &gcs(3), m);
        assert_eq!(acks(&out).iter().map(|a| a.result).collect::<Vec<_>>(), vec![*want], "{m:?}");
        assert!(!out.iter().any(|o| matches!(o, Out::Mesh(_))));
    }
    // A GCS whose id is not a ground id: the mesh would refuse the relay, so the daemon does.
    let stranger = MavHeader { system_id: 77, ..gcs(4) };
    let (out, _) = f.daemon.on_fcu(t, fcu_addr(), &stranger, &long(apm::MavCmd::MAV_CMD_USER_1, 1, 1.0));
    assert_eq!(acks(&out)[0].result, apm::MavResult::MAV_RESULT_DENIED);
    assert_eq!(acks(&out)[0].target_system, 77);
    assert_eq!(f.daemon.model(), Model::Floppy);
    assert_eq!(f.daemon.stats().gcs_commands_refused, 4);

    let mut file = harness::swarm_file("floppy", N);
    file.fcu.as_mut().unwrap().accept_gcs_commands = false;
    let mut off = harness::daemon(&file, 0);
    // The session must be locked onto the autopilot first.
    let h = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
    off.on_fcu(0.0, fcu_addr(), &h, &harness::fcu_heartbeat(false, harness::PX4_HOLD));
    let (out, _) = off.on_fcu(0.1, fcu_addr(), &gcs(5), &long(apm::MavCmd::MAV_CMD_USER_1, 1, 1.0));
    assert_eq!(acks(&out)[0].result, apm::MavResult::MAV_RESULT_DENIED);
    assert_eq!(off.model(), Model::Floppy);
}

#[test]
fn the_heartbeat_to_the_autopilot_carries_the_daemons_status() {
    let mut f = flying("rigid", N, 0);
    let t = f.t + 0.5;
    let out = f.daemon.status(t);
    let hb = out
        .iter()
        .find_map(|o| if let Out::Fcu(apm::MavMessage::HEARTBEAT(hb)) = o { Some(hb.clone()) } else { None })
        .expect("a heartbeat to the autopilot");
    assert_eq!(hb.mavtype, apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER);
    let as_mesh = cm::HEARTBEAT_DATA {
        custom_mode: hb.custom_mode,
        mavtype: cm::MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        ..Default::default()
    };
    let beat = Beat::decode(&as_mesh).expect("a daemon's status word");
    assert_eq!((beat.model, beat.phase, beat.fcu_link), (Model::Rigid, Phase::Formation, true));
}

/// One action of QGroundControl's Custom MAVLink Actions file (docs.qgroundcontrol.com,
/// "Custom Mavlink Action": label, description, mavCmd required; compId defaults to the
/// autopilot, params to 0).
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct QgcAction {
    label: String,
    description: String,
    mav_cmd: u32,
    comp_id: Option<u8>,
    #[serde(default)]
    param1: f32,
    #[serde(default)]
    param2: f32,
    #[serde(default)]
    param3: f32,
    #[serde(default)]
    param4: f32,
    #[serde(default)]
    param5: f32,
    #[serde(default)]
    param6: f32,
    #[serde(default)]
    param7: f32,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct QgcActions {
    version: u32,
    file_type: String,
    actions: Vec<QgcAction>,
}

#[test]
fn every_action_of_the_shipped_qgc_file_is_a_command_the_daemon_takes() {
    let text = include_str!("../../../configs/qgc/MavlinkActions.json");
    let file: QgcActions = serde_json::from_str(text).expect("configs/qgc/MavlinkActions.json parses");
    assert_eq!((file.version, file.file_type.as_str()), (1, "MavlinkActions"));
    let labels: Vec<&str> = file.actions.iter().map(|a| a.label.as_str()).collect();
    assert_eq!(labels, ["Floppy", "Rigid", "Land swarm"]);
    for (k, a) in file.actions.iter().enumerate() {
        assert!(!a.description.is_empty());
        // Rigid is tried on a floppy swarm, the others on a rigid one: each must change it.
        let mut f = flying(if a.label == "Rigid" { "floppy" } else { "rigid" }, N, 2);
        let command = match a.mav_cmd {
            31010 => apm::MavCmd::MAV_CMD_USER_1,
            31011 => apm::MavCmd::MAV_CMD_USER_2,
            other => panic!("{}: mavCmd {other} is not a swarm command", a.label),
        };
        // QGC sends COMMAND_LONG to the active vehicle's system id and compId (else 1).
        let m = apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            command,
            target_system: f.daemon.sysid(),
            target_component: a.comp_id.unwrap_or(1),
            param1: a.param1,
            param2: a.param2,
            param3: a.param3,
            param4: a.param4,
            param5: a.param5,
            param6: a.param6,
            param7: a.param7,
            confirmation: 0,
        });
        let t = f.t;
        // Frame sequence 100 + k: ids 1–3 (sequence 0–2) are the harness's own commands.
        let (out, _) = f.daemon.on_fcu(t, fcu_addr(), &gcs(100 + k as u8), &m);
        assert_eq!(
            acks(&out).iter().map(|a| a.result).collect::<Vec<_>>(),
            [apm::MavResult::MAV_RESULT_ACCEPTED],
            "{}",
            a.label
        );
        assert!(out.iter().any(|o| matches!(o, Out::Mesh(_))), "{}: relayed to the swarm", a.label);
        match a.label.as_str() {
            "Floppy" => assert_eq!(f.daemon.model(), Model::Floppy),
            "Rigid" => assert_eq!(f.daemon.model(), Model::Rigid),
            _ => assert_eq!(f.daemon.phase(), Phase::Landing),
        }
    }
}
