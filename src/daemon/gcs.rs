//! Ground stations behind the autopilot. A GCS on the telemetry radio (QGroundControl, MAVProxy,
//! Mission Planner) talks to the autopilot, which passes a message for component 191 on to the
//! companion link: ArduPilot routes by the (system, component) it has seen on each link, PX4
//! forwards between MAVLink instances that have `MAV_x_FORWARD` set. This part decides what such
//! a frame is — a swarm command for this daemon, a command it must refuse with a reason, or
//! nothing of its — and encodes the COMMAND_ACK that goes back the same way. Pure.

use mavlink::dialects::ardupilotmega as apm;
use mavlink::dialects::common as cm;
use mavlink::MavHeader;

use crate::mesh::protocol::{Command, COMPONENT};

/// What a COMMAND_LONG heard on the autopilot link means to the daemon.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// Not addressed to this daemon (another component or system): left to the autopilot session.
    NotOurs,
    /// One of the swarm's commands, well formed.
    Command(Command),
    /// Addressed to this daemon but refused: the ack's result and why (logged).
    Refused { result: apm::MavResult, why: String },
}

/// A COMMAND_LONG from `h` (not the autopilot itself) on the autopilot link of the daemon
/// with system id `me`. It is this daemon's when it names component 191 and system `me` or 0
/// (broadcast) — component 0 ("every component") is left alone: the autopilot answers that
/// one itself. `accept` is `fcu.accept_gcs_commands`; `ground_ids` the ids that may command
/// the swarm (the mesh would refuse the relay of any other).
pub fn judge(h: &MavHeader, c: &apm::COMMAND_LONG_DATA, me: u8, accept: bool, ground_ids: &[u8]) -> Verdict {
    if c.target_component != COMPONENT || !(c.target_system == 0 || c.target_system == me) {
        return Verdict::NotOurs;
    }
    let refused = |result, why: String| Verdict::Refused { result, why };
    if !accept {
        return refused(
            apm::MavResult::MAV_RESULT_DENIED,
            "fcu.accept_gcs_commands is off: commands over the autopilot link are refused".into(),
        );
    }
    let command = match c.command {
        apm::MavCmd::MAV_CMD_USER_1 => cm::MavCmd::MAV_CMD_USER_1,
        apm::MavCmd::MAV_CMD_USER_2 => cm::MavCmd::MAV_CMD_USER_2,
        other => {
            return refused(
                apm::MavResult::MAV_RESULT_UNSUPPORTED,
                format!("{other:?} is not a swarm command (MAV_CMD_USER_1 model, MAV_CMD_USER_2 flight)"),
            )
        }
    };
    let common = cm::COMMAND_LONG_DATA {
        param1: c.param1,
        param2: c.param2,
        param3: c.param3,
        param4: c.param4,
        param5: c.param5,
        param6: c.param6,
        param7: c.param7,
        command,
        target_system: c.target_system,
        target_component: c.target_component,
        confirmation: c.confirmation,
    };
    let cmd = match Command::decode(h, &common) {
        Some(Ok(cmd)) => cmd,
        Some(Err(e)) => return refused(apm::MavResult::MAV_RESULT_DENIED, e.to_string()),
        None => return refused(apm::MavResult::MAV_RESULT_UNSUPPORTED, "not a swarm command".into()),
    };
    if !ground_ids.contains(&cmd.key.origin) {
        return refused(
            apm::MavResult::MAV_RESULT_DENIED,
            format!("origin system id {} is not in mesh.ground_ids {ground_ids:?}", cmd.key.origin),
        );
    }
    Verdict::Command(cmd)
}

/// The COMMAND_ACK for `command`, addressed to the ground station `to` (the autopilot routes it
/// back by these target fields).
pub fn ack(to: &MavHeader, command: apm::MavCmd, result: apm::MavResult) -> apm::MavMessage {
    apm::MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
        command,
        result,
        target_system: to.system_id as u8,
        target_component: to.component_id,
        ..Default::default()
    })
}

/// The ack's result for a command the swarm took or refused.
pub fn result(accepted: bool) -> apm::MavResult {
    if accepted {
        apm::MavResult::MAV_RESULT_ACCEPTED
    } else {
        apm::MavResult::MAV_RESULT_DENIED
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::Model;
    use crate::mesh::protocol::{CommandKey, Order, Request, FRAME_IDS, GROUND_COMPONENT, GROUND_SYSID};

    const ME: u8 = 3;

    fn gcs(sequence: u8) -> MavHeader {
        MavHeader { system_id: GROUND_SYSID as u32, component_id: GROUND_COMPONENT, sequence }
    }

    fn long(command: apm::MavCmd, target_system: u8, target_component: u8, p: [f32; 4]) -> apm::COMMAND_LONG_DATA {
        apm::COMMAND_LONG_DATA {
            command,
            target_system,
            target_component,
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            ..Default::default()
        }
    }

    fn judge_default(h: &MavHeader, c: &apm::COMMAND_LONG_DATA) -> Verdict {
        judge(h, c, ME, true, &[GROUND_SYSID])
    }

    #[test]
    fn a_bare_rigid_for_this_system_or_broadcast_is_a_command_keyed_by_the_frame() {
        for target in [ME, 0] {
            let v =
                judge_default(&gcs(41), &long(apm::MavCmd::MAV_CMD_USER_1, target, COMPONENT, [1.0, 0.0, 0.0, 0.0]));
            let Verdict::Command(c) = v else { panic!("{v:?}") };
            assert_eq!(c.key, CommandKey { origin: GROUND_SYSID, id: FRAME_IDS | 41 });
            assert_eq!(c.order, Order::Model { seq: 0, model: Model::Rigid });
        }
        let v = judge_default(&gcs(0), &long(apm::MavCmd::MAV_CMD_USER_2, ME, COMPONENT, [4.0, 9.0, 0.0, 0.0]));
        assert!(matches!(v, Verdict::Command(c) if c.order == Order::Flight(Request::Land) && c.key.id == 9), "{v:?}");
    }

    #[test]
    fn commands_for_other_components_or_systems_are_not_ours() {
        for (sys, comp) in [(ME, 1), (ME, 0), (ME + 1, COMPONENT), (ME, 190)] {
            let c = long(apm::MavCmd::MAV_CMD_USER_1, sys, comp, [1.0, 0.0, 0.0, 0.0]);
            assert_eq!(judge_default(&gcs(0), &c), Verdict::NotOurs, "target ({sys}, {comp})");
        }
    }

    #[test]
    fn unknown_malformed_foreign_or_switched_off_commands_are_refused_with_a_result() {
        let unknown = long(apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ME, COMPONENT, [1.0, 0.0, 0.0, 0.0]);
        assert!(matches!(
            judge_default(&gcs(0), &unknown),
            Verdict::Refused { result: apm::MavResult::MAV_RESULT_UNSUPPORTED, .. }
        ));
        let bad_model = long(apm::MavCmd::MAV_CMD_USER_1, ME, COMPONENT, [0.5, 0.0, 0.0, 0.0]);
        let bad_flight = long(apm::MavCmd::MAV_CMD_USER_2, ME, COMPONENT, [7.0, 0.0, 0.0, 0.0]);
        let nan_id = long(apm::MavCmd::MAV_CMD_USER_2, ME, COMPONENT, [1.0, f32::NAN, 0.0, 0.0]);
        for c in [bad_model, bad_flight, nan_id] {
            let v = judge_default(&gcs(0), &c);
            assert!(
                matches!(&v, Verdict::Refused { result: apm::MavResult::MAV_RESULT_DENIED, why } if !why.is_empty()),
                "{v:?}"
            );
        }
        let rigid = long(apm::MavCmd::MAV_CMD_USER_1, ME, COMPONENT, [1.0, 0.0, 0.0, 0.0]);
        let other_gcs = MavHeader { system_id: 200, ..gcs(0) };
        let v = judge_default(&other_gcs, &rigid);
        assert!(matches!(&v, Verdict::Refused { why, .. } if why.contains("200")), "{v:?}");
        let v = judge(&gcs(0), &rigid, ME, false, &[GROUND_SYSID]);
        assert!(matches!(&v, Verdict::Refused { why, .. } if why.contains("accept_gcs_commands")), "{v:?}");
    }

    #[test]
    fn the_ack_is_addressed_to_the_sender() {
        let apm::MavMessage::COMMAND_ACK(a) =
            ack(&gcs(0), apm::MavCmd::MAV_CMD_USER_1, apm::MavResult::MAV_RESULT_ACCEPTED)
        else {
            unreachable!()
        };
        assert_eq!((a.target_system, a.target_component), (GROUND_SYSID, GROUND_COMPONENT));
        assert_eq!(a.result, apm::MavResult::MAV_RESULT_ACCEPTED);
    }
}
