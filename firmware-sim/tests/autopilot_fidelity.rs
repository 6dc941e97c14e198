//! What real ArduCopter SITL (ArduPilot master, 2025-07) and PX4 answer that the emulation used
//! to hide (issue 12): denied streams, STATUSTEXT on refusals, LAND's two-stage descent,
//! DISARM_DELAY, MAV_SYSID, MIS_TAKEOFF_ALT, MAVLink FTP. On the pure core's virtual clock: no
//! sockets, no wall time.

use mavlink::dialects::ardupilotmega::*;
use mavlink::MavHeader;
use stencil_sim::autopilot::{Flavour, Outbox};
use stencil_sim::sim::config::SimConfig;
use stencil_sim::sim::world::World;

const H: MavHeader = MavHeader { system_id: 255, component_id: 190, sequence: 0 };

fn cmd(command: MavCmd, p: [f32; 7]) -> MavMessage {
    stencil::fcu::command::long(1, 1, command, p)
}

fn world(flavour: Flavour, params: &[(&str, f64)]) -> World {
    let mut cfg = SimConfig { vehicles: 1, ..Default::default() };
    cfg.autopilot.flavour = flavour;
    cfg.autopilot.readiness_delay = 0.5;
    cfg.estimate.sigma_pos = 0.0;
    cfg.estimate.sigma_vel = 0.0;
    for (k, v) in params {
        cfg.autopilot.params.insert(k.to_string(), *v);
    }
    cfg.validate().unwrap();
    World::new(&cfg, 1).unwrap()
}

/// Sends `msg`, returns its COMMAND_ACK result and the STATUSTEXTs sent with it.
fn send(w: &mut World, msg: &MavMessage) -> (Option<MavResult>, Vec<String>) {
    let mut out = Outbox::default();
    w.handle(0, 0, &H, msg, &mut out);
    let ack = out.msgs.iter().find_map(|(_, m)| match m {
        MavMessage::COMMAND_ACK(a) => Some(a.result),
        _ => None,
    });
    (ack, texts(&mut out))
}

/// The STATUSTEXTs in `out`, chunks (same nonzero id) joined.
fn texts(out: &mut Outbox) -> Vec<String> {
    let mut v: Vec<(u16, String)> = Vec::new();
    for (_, m) in out.msgs.drain(..) {
        let MavMessage::STATUSTEXT(t) = m else { continue };
        let part = t.text.to_str().unwrap_or("").to_string();
        match v.last_mut() {
            Some((id, s)) if t.id != 0 && *id == t.id && t.chunk_seq > 0 => s.push_str(&part),
            _ => v.push((t.id, part)),
        }
    }
    v.into_iter().map(|(_, s)| s).collect()
}

/// Runs `seconds`; the STATUSTEXTs streamed meanwhile.
fn run(w: &mut World, seconds: f64) -> Vec<String> {
    let mut out = Outbox::default();
    let mut v = Vec::new();
    for _ in 0..(seconds / w.dt()).round() as usize {
        w.step();
        w.emit(0, &mut out);
        v.extend(texts(&mut out));
    }
    v
}

/// Runs until `done` or `limit` s; the time it took, and the STATUSTEXTs meanwhile.
fn run_until_texts(w: &mut World, limit: f64, mut done: impl FnMut(&World) -> bool) -> (Option<f64>, Vec<String>) {
    let t0 = w.time();
    let mut out = Outbox::default();
    let mut v = Vec::new();
    while w.time() - t0 < limit {
        w.step();
        w.emit(0, &mut out);
        v.extend(texts(&mut out));
        if done(w) {
            // The texts of this tick go out with the next streams.
            w.emit(0, &mut out);
            v.extend(texts(&mut out));
            return (Some(w.time() - t0), v);
        }
    }
    (None, v)
}

fn run_until(w: &mut World, limit: f64, done: impl FnMut(&World) -> bool) -> Option<f64> {
    run_until_texts(w, limit, done).0
}

const ARM: [f32; 7] = [1.0, 0., 0., 0., 0., 0., 0.];
const GUIDED: [f32; 7] = [1.0, 4.0, 0., 0., 0., 0., 0.];

#[test]
fn ardupilot_denies_an_altitude_stream_with_the_sitl_text() {
    let mut w = world(Flavour::Ardupilot, &[]);
    let (ack, t) = send(&mut w, &cmd(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [141.0, 100_000.0, 0., 0., 0., 0., 0.]));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_DENIED));
    assert_eq!(t, vec!["No ap_message for mavlink id (141)".to_string()]);
    let (ack, t) = send(&mut w, &cmd(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [245.0, 100_000.0, 0., 0., 0., 0., 0.]));
    assert_eq!((ack, t.len()), (Some(MavResult::MAV_RESULT_ACCEPTED), 0), "EXTENDED_SYS_STATE exists");
    // PX4 streams ALTITUDE.
    let mut p = world(Flavour::Px4, &[]);
    let (ack, _) = send(&mut p, &cmd(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [141.0, 100_000.0, 0., 0., 0., 0., 0.]));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_ACCEPTED));
}

#[test]
fn ardupilot_refusals_come_with_statustext() {
    let mut w = world(Flavour::Ardupilot, &[]);
    // Not ready: GUIDED needs a position; STABILIZE arming needs one too here.
    let (ack, t) = send(&mut w, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, GUIDED));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(t, vec!["Mode change to GUIDED failed: requires position".to_string()]);
    let (ack, t) = send(&mut w, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(t, vec!["PreArm: Need Position Estimate".to_string()]);
    let (ack, t) = send(&mut w, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 99.0, 0., 0., 0., 0., 0.]));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(t, vec!["No such mode 99".to_string()]);
    run(&mut w, 1.0);
    // LAND is not an arming mode.
    let (ack, _) = send(&mut w, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 9.0, 0., 0., 0., 0., 0.]));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_ACCEPTED));
    let (ack, t) = send(&mut w, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(t, vec!["Arm: LAND mode not armable".to_string()]);
    send(&mut w, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, GUIDED));
    let (ack, t) = send(&mut w, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM));
    assert_eq!((ack, t), (Some(MavResult::MAV_RESULT_ACCEPTED), vec!["Arming motors".to_string()]));
}

#[test]
fn ardupilot_disarms_disarm_delay_after_arming_without_takeoff() {
    for (delay, expect) in [(10.0, Some(10.0)), (4.0, Some(4.0)), (0.0, None)] {
        let mut w = world(Flavour::Ardupilot, &[("DISARM_DELAY", delay)]);
        run(&mut w, 1.0);
        send(&mut w, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, GUIDED));
        assert_eq!(
            send(&mut w, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM)).0,
            Some(MavResult::MAV_RESULT_ACCEPTED)
        );
        let (t, texts) = run_until_texts(&mut w, 15.0, |w| !w.autopilot(0).is_armed());
        match expect {
            Some(d) => {
                let t = t.expect("auto-disarmed");
                assert!((t - d).abs() < 0.1, "DISARM_DELAY {delay}: disarmed after {t:.2} s");
                assert!(texts.contains(&"Disarming motors".to_string()), "{texts:?}");
            }
            None => assert_eq!(t, None, "DISARM_DELAY 0 never disarms"),
        }
    }
}

/// Takes off to `alt` m in GUIDED, hovers, LANDs; the seconds from LAND to disarmed.
fn land_from(alt: f32) -> f64 {
    let mut w = world(Flavour::Ardupilot, &[]);
    run(&mut w, 1.0);
    send(&mut w, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, GUIDED));
    send(&mut w, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM));
    let (ack, _) = send(&mut w, &cmd(MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., alt]));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_ACCEPTED));
    let up = run_until(&mut w, 30.0, |w| w.plant(0).state.pos.z < -(alt as f64) + 0.1);
    assert!(up.is_some(), "reached {alt} m");
    run(&mut w, 3.0);
    send(&mut w, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 9.0, 0., 0., 0., 0., 0.]));
    let t = run_until(&mut w, 60.0, |w| !w.autopilot(0).is_armed()).expect("landed and disarmed");
    assert_eq!(w.autopilot(0).mode_name(), "LAND");
    assert!(w.plant(0).state.pos.z.abs() < 0.05, "on the ground");
    t
}

#[test]
fn ardupilot_lands_fast_to_land_alt_low_then_at_land_speed() {
    // From 10 m (= LAND_ALT_LOW) all at LAND_SPEED 0.5 m/s: 20 s + touchdown + 1 s land detector;
    // the real SITL took ≈ 23 s.
    let t10 = land_from(10.0);
    assert!((20.0..24.0).contains(&t10), "from 10 m: {t10:.1} s");
    // From 20 m: WPNAV_SPEED_DN 1.5 m/s down to ~10 m first (≈ 7 s + slowing), not 40 s at 0.5.
    let t20 = land_from(20.0);
    assert!((26.0..31.0).contains(&t20), "from 20 m: {t20:.1} s");
    eprintln!("LAND to disarmed: from 10 m {t10:.1} s, from 20 m {t20:.1} s");
}

#[test]
fn ardupilot_system_id_parameter_is_mav_sysid_and_the_old_name_is_ignored() {
    let mut w = world(Flavour::Ardupilot, &[("SYSID_THISMAV", 7.0)]);
    let read = |w: &mut World, name: &str| {
        let mut out = Outbox::default();
        let msg = MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
        });
        w.handle(0, 0, &H, &msg, &mut out);
        out.msgs.into_iter().find_map(|(_, m)| match m {
            MavMessage::PARAM_VALUE(p) => Some(p.param_value),
            _ => None,
        })
    };
    assert_eq!(read(&mut w, "MAV_SYSID"), Some(1.0));
    assert_eq!(read(&mut w, "SYSID_THISMAV"), None, "4.7+ has no such parameter");
    // Other unknown names still fail the config.
    let mut cfg = SimConfig::default();
    cfg.autopilot.flavour = Flavour::Ardupilot;
    cfg.autopilot.params.insert("NO_SUCH_PARAM".into(), 1.0);
    assert!(World::new(&cfg, 1).is_err());
}

#[test]
fn px4_refusals_come_with_statustext_and_takeoff_uses_mis_takeoff_alt() {
    let mut w = world(Flavour::Px4, &[("MIS_TAKEOFF_ALT", 4.0)]);
    let (ack, t) = send(&mut w, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_TEMPORARILY_REJECTED));
    assert_eq!(t, vec!["Arming denied: Resolve system health failures first".to_string()]);
    // Disarmed, PX4 master takes OFFBOARD with no setpoint stream; arming is refused in it.
    let offboard = [1.0, 6.0, 0., 0., 0., 0., 0.];
    let (ack, t) = send(&mut w, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, offboard));
    assert_eq!((ack, t), (Some(MavResult::MAV_RESULT_ACCEPTED), vec![]));
    assert_eq!(w.autopilot(0).mode_name(), "OFFBOARD");
    run(&mut w, 1.0);
    let (ack, _) = send(&mut w, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_TEMPORARILY_REJECTED), "no offboard signal");
    let (ack, _) = send(&mut w, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 3.0, 0., 0., 0., 0.]));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_ACCEPTED));
    let (ack, t) = send(&mut w, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM));
    assert_eq!((ack, t), (Some(MavResult::MAV_RESULT_ACCEPTED), vec!["Armed by external command".to_string()]));
    let (ack, _) = send(&mut w, &cmd(MavCmd::MAV_CMD_NAV_TAKEOFF, [f32::NAN; 7]));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_ACCEPTED));
    run(&mut w, 8.0);
    let z = w.plant(0).state.pos.z;
    assert!((z + 4.0).abs() < 0.1, "took off to MIS_TAKEOFF_ALT = 4 m: z {z:.2}");
    assert_eq!(w.autopilot(0).mode_name(), "AUTO.LOITER");
    let (ack, t) = send(&mut w, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_TEMPORARILY_REJECTED));
    assert_eq!(t, vec!["Disarming denied: not landed".to_string()]);
}

/// A PX4 flown `north` m away in OFFBOARD (position setpoints at 20 Hz) at 5 m, then left
/// without a stream: the mode it ends in, and where it is 60 s later.
fn px4_offboard_loss(params: &[(&str, f64)], north: f32) -> (Vec<String>, &'static str, nalgebra::Vector3<f64>, bool) {
    let mut w = world(Flavour::Px4, params);
    run(&mut w, 1.0);
    assert_eq!(send(&mut w, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM)).0, Some(MavResult::MAV_RESULT_ACCEPTED));
    let takeoff = [0., 0., 0., 0., 0., 0., 5.0 + w.autopilot(0).core().home.alt as f32];
    assert_eq!(send(&mut w, &cmd(MavCmd::MAV_CMD_NAV_TAKEOFF, takeoff)).0, Some(MavResult::MAV_RESULT_ACCEPTED));
    run(&mut w, 8.0);
    let sp = MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        x: north,
        z: -5.0,
        type_mask: PositionTargetTypemask::from_bits_truncate(0b111 << 3 | 0b111 << 6 | 1024 | 2048),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    });
    for k in 0..400 {
        send(&mut w, &sp);
        if k == 10 {
            let r = send(&mut w, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 6.0, 0., 0., 0., 0., 0.])).0;
            assert_eq!(r, Some(MavResult::MAV_RESULT_ACCEPTED));
        }
        run(&mut w, 0.05);
    }
    assert!((w.plant(0).state.pos.x - north as f64).abs() < 0.3, "flew to the setpoint");
    let texts = run(&mut w, 1.5);
    let mode = w.autopilot(0).mode_name();
    run(&mut w, 60.0);
    (texts, mode, w.plant(0).state.pos, w.autopilot(0).core().armed)
}

#[test]
fn px4_offboard_loss_without_rc_returns_home_and_lands() {
    let (texts, mode, pos, armed) = px4_offboard_loss(&[], 40.0);
    assert_eq!(mode, "AUTO.RTL", "COM_OBL_RC_ACT 0 without RC: NAV_RCL_ACT 2 (Return)");
    assert!(texts.iter().any(|t| t.contains("Failsafe")), "{texts:?}");
    assert!(pos.xy().norm() < 0.5 && pos.z > -0.1 && !armed, "landed at home and disarmed: {pos:?} armed {armed}");
}

#[test]
fn px4_offboard_loss_holds_with_com_obl_rc_act_5() {
    let (_, mode, pos, armed) = px4_offboard_loss(&[("COM_OBL_RC_ACT", 5.0)], 40.0);
    assert_eq!(mode, "AUTO.LOITER");
    assert!((pos.x - 40.0).abs() < 0.5 && (pos.z + 5.0).abs() < 0.3 && armed, "holding where it was: {pos:?}");
}

#[test]
fn px4_answers_mavlink_ftp_at_once_as_without_an_sd_card() {
    let mut w = world(Flavour::Px4, &[]);
    let ftp = |seq: u16, opcode: u8| {
        let mut payload = [0u8; 251];
        payload[..2].copy_from_slice(&seq.to_le_bytes());
        payload[3] = opcode;
        let path = b"@PARAM/param.pck";
        payload[4] = path.len() as u8;
        payload[12..12 + path.len()].copy_from_slice(path);
        MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: 1,
            target_component: 1,
            payload,
        })
    };
    let reply = |w: &mut World, msg: &MavMessage| {
        let mut out = Outbox::default();
        w.handle(0, 0, &H, msg, &mut out);
        out.msgs
            .into_iter()
            .find_map(|(_, m)| match m {
                MavMessage::FILE_TRANSFER_PROTOCOL(f) => Some(f),
                _ => None,
            })
            .expect("an FTP answer in the same tick")
    };
    // OpenFileRO → NAK FailErrno ENOENT; seq + 1; req_opcode echoed; addressed to the sender.
    let r = reply(&mut w, &ftp(41, 4));
    assert_eq!((r.target_system, r.target_component), (255, 190));
    assert_eq!(u16::from_le_bytes([r.payload[0], r.payload[1]]), 42);
    assert_eq!((r.payload[3], r.payload[5]), (129, 4));
    assert_eq!((r.payload[4], r.payload[12], r.payload[13]), (2, 2, 2));
    // ListDirectory likewise; ReadFile has no session; ResetSessions is acknowledged.
    assert_eq!(reply(&mut w, &ftp(1, 3)).payload[12], 2);
    let r = reply(&mut w, &ftp(2, 5));
    assert_eq!((r.payload[3], r.payload[12]), (129, 4));
    assert_eq!(reply(&mut w, &ftp(3, 2)).payload[3], 128);
}

/// Runs `seconds`; the last SYS_STATUS and BATTERY_STATUS streamed meanwhile.
fn battery_reports(w: &mut World, seconds: f64) -> (SYS_STATUS_DATA, BATTERY_STATUS_DATA) {
    let mut out = Outbox::default();
    let (mut sys, mut bat) = (None, None);
    for _ in 0..(seconds / w.dt()).round() as usize {
        w.step();
        w.emit(0, &mut out);
        for (_, m) in out.msgs.drain(..) {
            match m {
                MavMessage::SYS_STATUS(s) => sys = Some(s),
                MavMessage::BATTERY_STATUS(b) => bat = Some(b),
                _ => {}
            }
        }
    }
    (sys.expect("SYS_STATUS streamed"), bat.expect("BATTERY_STATUS streamed"))
}

#[test]
fn both_autopilots_report_a_battery_that_discharges_in_flight() {
    for (flavour, per_cell) in [(Flavour::Ardupilot, false), (Flavour::Px4, true)] {
        let mut w = world(flavour, &[]);
        let (sys, bat) = battery_reports(&mut w, 3.0);
        // A full 4S pack on the ground, disarmed: 16.8 V less the avionics' 0.4 A × 0.06 Ω.
        assert!((16_750..=16_800).contains(&sys.voltage_battery), "{flavour:?}: {} mV", sys.voltage_battery);
        assert_eq!((sys.current_battery, sys.battery_remaining), (40, 100), "{flavour:?}");
        let cells: Vec<u16> = bat.voltages.iter().copied().filter(|&v| v != u16::MAX).collect();
        assert_eq!(cells.len(), if per_cell { 4 } else { 1 }, "{flavour:?}: {:?}", bat.voltages);
        let total: u32 = cells.iter().map(|&c| c as u32).sum();
        assert!(total.abs_diff(sys.voltage_battery as u32) <= 2, "{flavour:?}: cells {total} mV");
        if flavour == Flavour::Ardupilot {
            send(&mut w, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, GUIDED));
        }
        send(&mut w, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM));
        // ArduPilot: param7 above home; PX4: AMSL (home at 488 m).
        let alt = if flavour == Flavour::Px4 { 493.0 } else { 5.0 };
        let (ack, _) = send(&mut w, &cmd(MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., alt]));
        assert_eq!(ack, Some(MavResult::MAV_RESULT_ACCEPTED), "{flavour:?}");
        // 60 s in the air at ≈ 14.4 A from 5 Ah: ≈ 5 % of the pack.
        let (sys, bat) = battery_reports(&mut w, 60.0);
        assert!(w.plant(0).state.pos.z < -4.0, "{flavour:?} is flying");
        assert!((1_200..1_700).contains(&sys.current_battery), "{flavour:?}: {} cA in hover", sys.current_battery);
        assert!((94..=96).contains(&sys.battery_remaining), "{flavour:?}: {} %", sys.battery_remaining);
        assert!(sys.voltage_battery < 16_000, "{flavour:?}: {} mV under load", sys.voltage_battery);
        assert!((50..=300).contains(&bat.current_consumed), "{flavour:?}: {} mAh", bat.current_consumed);
        eprintln!(
            "{flavour:?}: after 60 s of hover {} mV, {:.1} A, {} %, {} mAh",
            sys.voltage_battery,
            sys.current_battery as f64 / 100.0,
            sys.battery_remaining,
            bat.current_consumed
        );
    }
}

#[test]
fn ardupilot_refuses_to_arm_below_batt_arm_volt_with_its_text() {
    let mut w = world(Flavour::Ardupilot, &[("BATT_ARM_VOLT", 17.0)]);
    run(&mut w, 1.0);
    send(&mut w, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, GUIDED));
    let (ack, t) = send(&mut w, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(t, vec!["Arm: Battery 1 below minimum arming voltage".to_string()]);
    let mut ok = world(Flavour::Ardupilot, &[("BATT_ARM_VOLT", 16.5)]);
    run(&mut ok, 1.0);
    send(&mut ok, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, GUIDED));
    let (ack, _) = send(&mut ok, &cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM));
    assert_eq!(ack, Some(MavResult::MAV_RESULT_ACCEPTED), "a full pack is above 16.5 V");
}
