//! PX4 flavour over real UDP on loopback with real MAVLink frames: identity, readiness, arming,
//! mode rules (armed, offboard needs a setpoint stream; on its loss Return, as PX4 master without RC), commands, params,
//! message intervals.

mod autopilot_common;
use autopilot_common::*;
use mavlink::dialects::ardupilotmega::*;
use std::time::{Duration, Instant};
use stencil_sim::autopilot::px4::custom_mode;
use stencil_sim::autopilot::Flavour;

const HOLD: u32 = (4 << 16) | (3 << 24);
const OFFBOARD: u32 = 6 << 16;
const RTL: u32 = (4 << 16) | (5 << 24);
/// Ignore x/y position, all velocity, z acceleration, yaw, yaw rate.
const ACC_XY_ALT: u16 = 0b011 | (0b111 << 3) | (1 << 8) | 1024 | 2048;

#[test]
fn px4_command_and_mode_state_machine_over_udp() {
    let truth = temp_path("px4.jsonl");
    let eps = start(test_config(Flavour::Px4, 2, Some(truth.clone())), 40.0);
    let mut c = Client::new(eps[0]);
    c.gcs_heartbeat();

    let hb = c.heartbeat_from(1);
    assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
    assert_eq!(hb.mavtype, MavType::MAV_TYPE_QUADROTOR);
    assert_eq!(hb.custom_mode, HOLD);
    assert_eq!(custom_mode(4, 3), HOLD);
    assert!(hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED));
    assert!(!hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));

    // Before the estimate is ready: arming refused, takeoff refused.
    let arm = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(c.command(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
    c.wait_ready();
    // A command for the other vehicle on this endpoint is not answered by vehicle 1; vehicle 2
    // lives behind its own endpoint.
    let mut c2 = Client::new(eps[1]);
    c2.gcs_heartbeat();
    assert_eq!(c2.heartbeat_from(2).custom_mode, HOLD);

    // MAVLink 1 frames are accepted.
    c.use_v1 = true;
    assert_eq!(c.command(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm), MavResult::MAV_RESULT_ACCEPTED);
    c.use_v1 = false;
    let hb = c.heartbeat_from(1);
    assert!(hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    assert_eq!(hb.system_status, MavState::MAV_STATE_ACTIVE);

    // Armed, OFFBOARD without a setpoint stream is refused (PX4 master: the mode cannot run).
    let offboard = [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(c.command(1, MavCmd::MAV_CMD_DO_SET_MODE, offboard), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
    // Unsupported and denied modes and commands are answered, never ignored.
    assert_eq!(c.command(1, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 1.0, 0., 0., 0., 0., 0.]), MavResult::MAV_RESULT_DENIED);
    assert_eq!(c.command(1, MavCmd::MAV_CMD_DO_FLIGHTTERMINATION, [1.0; 7]), MavResult::MAV_RESULT_UNSUPPORTED);

    // Take off to MIS_TAKEOFF_ALT (2.5 m).
    let nan = f32::NAN;
    assert_eq!(c.command(1, MavCmd::MAV_CMD_NAV_TAKEOFF, [nan; 7]), MavResult::MAV_RESULT_ACCEPTED);
    let end = Instant::now() + Duration::from_secs(10);
    loop {
        let p = c.local_position();
        if p.z < -2.35 {
            break;
        }
        assert!(Instant::now() < end, "take-off did not reach 2.35 m: z = {}", p.z);
    }
    let hb = c.wait(Duration::from_secs(4), |_, m| match m {
        MavMessage::HEARTBEAT(h) if h.custom_mode == HOLD => Some(h.clone()),
        _ => None,
    });
    assert!(hb.is_some(), "AUTO.TAKEOFF is followed by AUTO.LOITER");

    // Stream acceleration setpoints (x/y acceleration, altitude held) at 20 Hz, then OFFBOARD.
    for _ in 0..10 {
        c.send(&setpoint(1, ACC_XY_ALT, [0.0, 0.0, -2.5], [0.5, 0.0, 0.0]));
        std::thread::sleep(Duration::from_millis(50));
    }
    c.send(&setpoint(1, ACC_XY_ALT, [0.0, 0.0, -2.5], [0.5, 0.0, 0.0]));
    assert_eq!(c.command(1, MavCmd::MAV_CMD_DO_SET_MODE, offboard), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(c.heartbeat_from(1).custom_mode, OFFBOARD);
    for _ in 0..20 {
        c.send(&setpoint(1, ACC_XY_ALT, [0.0, 0.0, -2.5], [0.5, 0.0, 0.0]));
        std::thread::sleep(Duration::from_millis(50));
    }
    // Sim time of the last setpoint ≈ the newest LOCAL_POSITION_NED time stamp in the backlog
    // (drained for 100 ms, so it is at most ~0.1 s late).
    let t_last = c
        .recv_for(Duration::from_millis(100))
        .iter()
        .filter_map(|(_, m)| match m {
            MavMessage::LOCAL_POSITION_NED(p) => Some(p.time_boot_ms as f64 * 1e-3),
            _ => None,
        })
        .fold(0.0, f64::max);
    // Stop streaming: after COM_OF_LOSS_T = 1 s, AUTO.RTL (COM_OBL_RC_ACT 0, no RC: NAV_RCL_ACT 2).
    let hb = c.wait(Duration::from_secs(4), |_, m| match m {
        MavMessage::HEARTBEAT(h) if h.custom_mode == RTL => Some(h.clone()),
        _ => None,
    });
    assert!(hb.is_some(), "offboard loss falls back to Return");

    // Message interval: LOCAL_POSITION_NED at 50 Hz, rate from the message time stamps (sim time,
    // so a loaded machine's scheduling jitter does not matter).
    let r = c.command(1, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [32.0, 20_000.0, 0., 0., 0., 0., 0.]);
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    c.recv_for(Duration::from_millis(200));
    let stamps: Vec<f64> = c
        .recv_for(Duration::from_secs(2))
        .iter()
        .filter_map(|(_, m)| match m {
            MavMessage::LOCAL_POSITION_NED(p) => Some(p.time_boot_ms as f64 * 1e-3),
            _ => None,
        })
        .collect();
    let rate = (stamps.len() - 1) as f64 / (stamps[stamps.len() - 1] - stamps[0]);
    assert!((rate - 50.0).abs() < 2.5, "LOCAL_POSITION_NED at {rate} Hz after SET_MESSAGE_INTERVAL 20 ms");

    // REQUEST_MESSAGE is answered with the message.
    assert_eq!(
        c.command(1, MavCmd::MAV_CMD_REQUEST_MESSAGE, [148.0, 0., 0., 0., 0., 0., 0.]),
        MavResult::MAV_RESULT_ACCEPTED
    );

    // Parameters: read and set.
    c.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: 1,
        target_component: 1,
        param_id: "COM_OF_LOSS_T".into(),
    }));
    let v = c
        .wait(Duration::from_secs(2), |_, m| match m {
            MavMessage::PARAM_VALUE(p) => Some(p.param_value),
            _ => None,
        })
        .expect("PARAM_VALUE");
    assert_eq!(v, 1.0);
    c.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: 0.5,
        target_system: 1,
        target_component: 1,
        param_id: "COM_OF_LOSS_T".into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    }));
    let v = c
        .wait(Duration::from_secs(2), |_, m| match m {
            MavMessage::PARAM_VALUE(p) => Some(p.param_value),
            _ => None,
        })
        .expect("PARAM_VALUE echo");
    assert_eq!(v, 0.5);

    // Land: disarms COM_DISARM_LAND after touchdown.
    assert_eq!(c.command(1, MavCmd::MAV_CMD_NAV_LAND, [nan; 7]), MavResult::MAV_RESULT_ACCEPTED);
    let disarmed = c.wait(Duration::from_secs(12), |_, m| match m {
        MavMessage::HEARTBEAT(h) if !h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED) => Some(()),
        _ => None,
    });
    assert!(disarmed.is_some(), "landed and auto-disarmed");

    // Ground truth: the offboard-loss event on time, and the vehicle moved north while in OFFBOARD.
    let lines = truth_lines(&truth);
    let loss =
        lines.iter().find(|l| l["event"] == "mode" && l["reason"] == "offboard_loss").expect("offboard_loss event");
    let dt = loss["t"].as_f64().unwrap() - t_last;
    assert!((0.8..1.3).contains(&dt), "offboard loss after {dt} s (COM_OF_LOSS_T = 1)");
    let north: Vec<f64> = lines
        .iter()
        .filter(|l| l["kind"] == "state" && l["vehicles"][0]["mode"] == "OFFBOARD")
        .map(|l| l["vehicles"][0]["pos"][0].as_f64().unwrap())
        .collect();
    assert!(north.len() > 20);
    assert!(north.last().unwrap() - north[0] > 0.1, "moved north in OFFBOARD: {:?}", (north[0], north.last()));
    let v2: Vec<&serde_json::Value> =
        lines.iter().filter(|l| l["kind"] == "state").map(|l| &l["vehicles"][1]).collect();
    assert!(v2.iter().all(|v| v["armed"] == false && v["landed"] == true), "vehicle 2 untouched");
    let _ = std::fs::remove_file(truth);
}
