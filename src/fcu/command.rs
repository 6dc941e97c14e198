//! COMMAND_LONG as a companion computer sends it to its autopilot (ardupilotmega dialect, which
//! both PX4 and ArduPilot parse): the seven parameters in order, no confirmation count. Pure.

use mavlink::dialects::ardupilotmega as apm;

/// `command` with parameters `p` (param1…param7) for `target_system`/`target_component`.
pub fn long(target_system: u8, target_component: u8, command: apm::MavCmd, p: [f32; 7]) -> apm::MavMessage {
    let [param1, param2, param3, param4, param5, param6, param7] = p;
    apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        param1,
        param2,
        param3,
        param4,
        param5,
        param6,
        param7,
        command,
        target_system,
        target_component,
        confirmation: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parameters_go_in_order_to_the_addressed_component() {
        let m = long(3, 1, apm::MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
        let apm::MavMessage::COMMAND_LONG(c) = m else { panic!("not a COMMAND_LONG") };
        assert_eq!(
            [c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7],
            [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
        );
        assert_eq!((c.target_system, c.target_component, c.confirmation), (3, 1, 0));
        assert_eq!(c.command, apm::MavCmd::MAV_CMD_DO_SET_MODE);
    }
}
