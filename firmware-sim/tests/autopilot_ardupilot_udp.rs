//! ArduPilot Copter flavour over real UDP on loopback: mode numbers, arming and take-off rules,
//! GUIDED acceleration targets tracked by the position controller unless GUID_OPTIONS says
//! otherwise, the guided timeout, partial masks and the FORCE bit stopping the vehicle, LAND.

mod autopilot_common;
#[path = "../../tests/rig/wait.rs"]
mod wait;
use autopilot_common::*;
use mavlink::dialects::ardupilotmega::*;
use std::time::Duration;
use stencil_sim::autopilot::Flavour;

/// Ignore position and velocity, yaw and yaw rate: acceleration on all three axes.
const ACC_ALL: u16 = 0b111 | (0b111 << 3) | 1024 | 2048;

/// Sim time now, from the newest LOCAL_POSITION_NED in the socket backlog.
fn sim_now(c: &Client) -> f64 {
    c.recv_for(Duration::from_millis(60))
        .iter()
        .filter_map(|(_, m)| match m {
            MavMessage::LOCAL_POSITION_NED(p) => Some(p.time_boot_ms as f64 * 1e-3),
            _ => None,
        })
        .fold(0.0, f64::max)
}

/// Flies on for `secs` of the simulator's time (bounded); returns the sim time reached.
fn hold(c: &Client, secs: f64) -> f64 {
    let t = sim_now(c) + secs;
    wait::clock_reaches(t, Duration::from_secs_f64(4.0 * secs + 10.0), || sim_now(c))
}

fn stream(c: &mut Client, msg: &MavMessage, seconds: f64) {
    let n = (seconds / 0.1).round() as usize;
    for _ in 0..n {
        c.send(msg);
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Position and velocity (north) of vehicle 1 at the state line nearest to `t`.
fn at(lines: &[serde_json::Value], t: f64) -> (f64, f64) {
    let l = lines
        .iter()
        .filter(|l| l["kind"] == "state")
        .min_by(|a, b| {
            let da = (a["t"].as_f64().unwrap() - t).abs();
            let db = (b["t"].as_f64().unwrap() - t).abs();
            da.total_cmp(&db)
        })
        .unwrap();
    let v = &l["vehicles"][0];
    (v["pos"][0].as_f64().unwrap(), v["vel"][0].as_f64().unwrap())
}

#[test]
fn ardupilot_guided_rules_over_udp() {
    let truth = temp_path("apm.jsonl");
    let eps = start(test_config(Flavour::Ardupilot, 1, Some(truth.clone())), 90.0);
    let mut c = Client::new(eps[0]);
    c.gcs_heartbeat();
    let hb = c.heartbeat_from(1);
    assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
    assert_eq!(hb.mavtype, MavType::MAV_TYPE_QUADROTOR);
    assert_eq!(hb.custom_mode, 0, "starts in STABILIZE");
    for f in [
        MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED,
        MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
        MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    ] {
        assert!(hb.base_mode.contains(f));
    }
    let guided = [1.0, 4.0, 0., 0., 0., 0., 0.];
    assert_eq!(c.command(1, MavCmd::MAV_CMD_DO_SET_MODE, guided), MavResult::MAV_RESULT_FAILED, "no position yet");
    c.wait_ready();
    let r = c.command(1, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [32.0, 20_000.0, 0., 0., 0., 0., 0.]);
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);

    // SET_MODE (the message MAVProxy sends) to GUIDED, acked as DO_SET_MODE.
    #[allow(deprecated)]
    c.send(&MavMessage::SET_MODE(SET_MODE_DATA {
        custom_mode: 4,
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    }));
    let ack = c.wait(Duration::from_secs(2), |_, m| match m {
        MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_DO_SET_MODE => Some(a.result),
        _ => None,
    });
    assert_eq!(ack, Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(c.heartbeat_from(1).custom_mode, 4);

    let takeoff = [0., 0., 0., 0., 0., 0., 3.0];
    assert_eq!(c.command(1, MavCmd::MAV_CMD_NAV_TAKEOFF, takeoff), MavResult::MAV_RESULT_FAILED, "disarmed");
    let arm = [1.0, 0., 0., 0., 0., 0., 0.];
    assert_eq!(c.command(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(c.command(1, MavCmd::MAV_CMD_NAV_TAKEOFF, takeoff), MavResult::MAV_RESULT_ACCEPTED);
    let up = c.wait(Duration::from_secs(10), |_, m| match m {
        MavMessage::LOCAL_POSITION_NED(p) if p.z < -2.85 => Some(()),
        _ => None,
    });
    assert!(up.is_some(), "took off to 3 m");
    hold(&c, 1.5);

    // 1. Acceleration 1 m/s² north for 3 s, GUID_OPTIONS = 0: the position controller tracks the
    //    integrated path, so drag is compensated (≈ ½at² = 4.5 m, v ≈ 3 m/s).
    let acc = setpoint(1, ACC_ALL, [0.0; 3], [1.0, 0.0, 0.0]);
    let t0 = sim_now(&c);
    stream(&mut c, &acc, 3.0);
    let t1 = sim_now(&c);
    // 2. Stop streaming: GUID_TIMEOUT (3 s) later the vehicle stops.
    let t2 = hold(&c, 7.0);

    // 3. Position z with acceleration x/y is not an accepted combination: GUIDED re-initialises.
    let partial = setpoint(1, 0b011 | (0b111 << 3) | (1 << 8) | 1024 | 2048, [0.0, 0.0, -3.0], [1.0, 0.0, 0.0]);
    c.send(&partial);
    // 4. GUID_OPTIONS = 48 (bits 4 and 5): pure feed-forward, drag acts.
    c.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: 48.0,
        target_system: 1,
        target_component: 1,
        param_id: "GUID_OPTIONS".into(),
        param_type: MavParamType::MAV_PARAM_TYPE_INT32,
    }));
    let echo = c.wait(Duration::from_secs(2), |_, m| match m {
        MavMessage::PARAM_VALUE(p) if p.param_id.to_str() == Ok("GUID_OPTIONS") => Some(p.param_value),
        _ => None,
    });
    assert_eq!(echo, Some(48.0), "ArduPilot encodes integers C-cast");
    let t3 = hold(&c, 1.5);
    stream(&mut c, &acc, 3.0);
    let t4 = sim_now(&c);
    // 5. FORCE bit: stop.
    c.send(&setpoint(1, ACC_ALL | 512, [0.0; 3], [1.0, 0.0, 0.0]));
    let t5 = hold(&c, 3.0);

    // LAND → touchdown → disarm.
    assert_eq!(
        c.command(1, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 9.0, 0., 0., 0., 0., 0.]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let disarmed = c.wait(Duration::from_secs(15), |_, m| match m {
        MavMessage::HEARTBEAT(h) if !h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED) => {
            Some(h.custom_mode)
        }
        _ => None,
    });
    assert_eq!(disarmed, Some(9), "disarmed in LAND after touchdown");

    let lines = truth_lines(&truth);
    let (x0, v0) = at(&lines, t0);
    let (x1, v1) = at(&lines, t1);
    let (_, v2) = at(&lines, t2);
    let (x3, v3) = at(&lines, t3);
    let (x4, v4) = at(&lines, t4);
    let (_, v5) = at(&lines, t5);
    eprintln!("tracked: dx {:.2} v {:.2}; ff: dx {:.2} v {:.2}; stops v {v2:.2} {v5:.2}", x1 - x0, v1, x4 - x3, v4);
    let dur = t1 - t0;
    assert!(v0.abs() < 0.1 && v3.abs() < 0.15, "phases start from rest: {v0} {v3}");
    assert!((x1 - x0) > 0.8 * 0.5 * dur * dur, "tracked path compensates drag: {}", x1 - x0);
    assert!((v1 - dur).abs() < 0.2 * dur, "tracked velocity ≈ a t: {v1}");
    assert!(v2.abs() < 0.3, "stopped after the guided timeout: {v2}");
    // Pure feed-forward against drag γ = 0.5: terminal speed 2 m/s, v(3 s) ≈ 1.5 m/s.
    let dur = t4 - t3;
    let v_ff = (1.0 / 0.5) * (1.0 - (-0.5 * dur).exp());
    assert!((v4 - v_ff).abs() < 0.2 * v_ff, "feed-forward velocity {v4} vs {v_ff}");
    assert!((x4 - x3) < 0.8 * 0.5 * dur * dur, "feed-forward falls behind ½at²: {}", x4 - x3);
    assert!(v5.abs() < 0.3, "FORCE bit stopped the vehicle: {v5}");
    let stops = lines.iter().filter(|l| l["event"] == "setpoint_rejected").count();
    assert!(stops >= 2, "partial mask and FORCE bit both re-initialised GUIDED: {stops}");
    let _ = std::fs::remove_file(truth);
}
