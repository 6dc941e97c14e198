//! The pure core on a virtual clock (no sockets, no wall time): several vehicles in one uniform
//! wind, driven through the autopilot state machines with real MAVLink message values.

use mavlink::dialects::ardupilotmega::*;
use mavlink::MavHeader;
use stencil_sim::autopilot::{Flavour, Outbox};
use stencil_sim::sim::config::{SimConfig, WindConfig};
use stencil_sim::sim::world::World;

const H: MavHeader = MavHeader { system_id: 255, component_id: 190, sequence: 0 };

fn cmd(target: u8, command: MavCmd, p: [f32; 7]) -> MavMessage {
    stencil::fcu::command::long(target, 1, command, p)
}

fn acks(out: &mut Outbox) -> Vec<MavResult> {
    out.msgs
        .drain(..)
        .filter_map(|(_, m)| match m {
            MavMessage::COMMAND_ACK(a) => Some(a.result),
            _ => None,
        })
        .collect()
}

fn accel_xy_alt(target: u8, ax: f32, ay: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        z: -2.5,
        afx: ax,
        afy: ay,
        type_mask: PositionTargetTypemask::from_bits_truncate(0b011 | (0b111 << 3) | (1 << 8) | 1024 | 2048),
        target_system: target,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

fn run(w: &mut World, seconds: f64, mut each_tick: impl FnMut(&mut World, usize)) {
    let n = (seconds / w.dt()).round() as usize;
    for k in 0..n {
        each_tick(w, k);
        w.step();
    }
}

#[test]
fn px4_hold_in_wind_and_offboard_terminal_velocity_is_wind_plus_a_over_gamma() {
    let wind = [0.0, 2.0];
    let mut cfg = SimConfig { vehicles: 3, ..Default::default() };
    cfg.autopilot.flavour = Flavour::Px4;
    cfg.autopilot.readiness_delay = 0.5;
    cfg.wind = WindConfig::Uniform { velocity: wind };
    cfg.estimate.sigma_pos = 0.0;
    cfg.estimate.sigma_vel = 0.0;
    cfg.validate().unwrap();
    let gamma = cfg.plant.gamma;
    let mut w = World::new(&cfg, 1).unwrap();
    let mut out = Outbox::default();
    let arm = [1.0, 0., 0., 0., 0., 0., 0.];
    w.handle(0, 0, &H, &cmd(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm), &mut out);
    assert_eq!(acks(&mut out), vec![MavResult::MAV_RESULT_TEMPORARILY_REJECTED]);
    run(&mut w, 1.0, |_, _| {});
    for i in 0..3 {
        let id = (i + 1) as u8;
        w.handle(i, 0, &H, &cmd(id, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm), &mut out);
        w.handle(i, 0, &H, &cmd(id, MavCmd::MAV_CMD_NAV_TAKEOFF, [f32::NAN; 7]), &mut out);
    }
    assert_eq!(acks(&mut out), vec![MavResult::MAV_RESULT_ACCEPTED; 6]);
    // Take off and hold 30 s in a 2 m/s crosswind: the integrator holds position.
    run(&mut w, 30.0, |_, _| {});
    for i in 0..3 {
        let s = w.plant(i).state;
        assert_eq!(w.autopilot(i).mode_name(), "AUTO.LOITER");
        assert!((s.pos.z + 2.5).abs() < 0.05, "altitude {}", s.pos.z);
        assert!(s.vel.norm() < 0.05, "holding: {:?}", s.vel);
        // Thrust against the wind: a = γ(v − U) = −γU.
        assert!((s.acc.y + gamma * wind[1]).abs() < 0.05, "{:?}", s.acc);
    }
    // Vehicle 1: offboard acceleration 1 m/s² north at 50 Hz for 30 s; vehicle 2 stays in Hold.
    let start = w.plant(0).state.pos;
    run(&mut w, 30.0, |w, k| {
        if k % 5 == 0 {
            w.handle(0, 0, &H, &accel_xy_alt(1, 1.0, 0.0), &mut out);
        }
        if k == 50 {
            w.handle(0, 0, &H, &cmd(1, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 6.0, 0., 0., 0., 0., 0.]), &mut out);
        }
    });
    assert_eq!(w.autopilot(0).mode_name(), "OFFBOARD");
    let s = w.plant(0).state;
    // Terminal ground velocity U + a/γ: 2 m/s north, drifting east with the wind at 2 m/s.
    assert!((s.vel.x - 1.0 / gamma).abs() < 0.01, "{:?}", s.vel);
    assert!((s.vel.y - wind[1]).abs() < 0.01, "{:?}", s.vel);
    assert!(s.pos.x - start.x > 40.0 && s.pos.y - start.y > 40.0);
    assert!((s.pos.z + 2.5).abs() < 0.05);
    assert!(w.plant(1).state.vel.norm() < 0.05, "vehicle 2 unaffected");
    // Stop the stream: after COM_OF_LOSS_T, Return (COM_OBL_RC_ACT 0 without RC → NAV_RCL_ACT 2).
    run(&mut w, 1.2, |_, _| {});
    assert_eq!(w.autopilot(0).mode_name(), "AUTO.RTL");
    let events = w.drain_events();
    let loss = events
        .iter()
        .find(|(id, e)| *id == 1 && format!("{:?}", e.kind).contains("offboard_loss"))
        .expect("offboard_loss event");
    assert!((loss.1.t - (w.time() - 1.2) - 1.0).abs() < 0.1, "loss at {}", loss.1.t);
}

#[test]
fn ardupilot_arming_needs_an_arming_mode_and_position() {
    let mut cfg = SimConfig { vehicles: 1, ..Default::default() };
    cfg.autopilot.flavour = Flavour::Ardupilot;
    cfg.autopilot.readiness_delay = 0.5;
    let mut w = World::new(&cfg, 1).unwrap();
    let mut out = Outbox::default();
    let arm = [1.0, 0., 0., 0., 0., 0., 0.];
    w.handle(0, 0, &H, &cmd(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm), &mut out);
    run(&mut w, 1.0, |_, _| {});
    w.handle(0, 0, &H, &cmd(1, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 9.0, 0., 0., 0., 0., 0.]), &mut out);
    w.handle(0, 0, &H, &cmd(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm), &mut out);
    w.handle(0, 0, &H, &cmd(1, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0., 0., 0., 0., 0.]), &mut out);
    w.handle(0, 0, &H, &cmd(1, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 6.0, 0., 0., 0., 0., 0.]), &mut out);
    w.handle(0, 0, &H, &cmd(1, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 200.0, 0., 0., 0., 0., 0.]), &mut out);
    w.handle(0, 0, &H, &cmd(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm), &mut out);
    use MavResult::*;
    assert_eq!(
        acks(&mut out),
        vec![
            MAV_RESULT_FAILED,      // not ready
            MAV_RESULT_ACCEPTED,    // LAND
            MAV_RESULT_FAILED,      // LAND does not allow arming
            MAV_RESULT_ACCEPTED,    // GUIDED
            MAV_RESULT_UNSUPPORTED, // RTL: not emulated
            MAV_RESULT_FAILED,      // no such mode
            MAV_RESULT_ACCEPTED,    // arm in GUIDED
        ]
    );
    // Armed on the ground without take-off: disarmed after DISARM_DELAY (10 s).
    run(&mut w, 10.5, |_, _| {});
    assert!(!w.autopilot(0).is_armed());
}

#[test]
fn vehicles_can_fly_in_the_synthetic_turbulent_field_and_truth_reports_it() {
    use stencil_sim::wind::{Synthetic, SyntheticParams};
    let params = SyntheticParams { v0: 1.0, c: 0.5, n_modes: 64, zeta: 100.0, seed: 4, ..Default::default() };
    let mut cfg = SimConfig { vehicles: 4, spacing: 7.0, ..Default::default() };
    cfg.wind = WindConfig::Synthetic { params: params.clone(), realisation: 2 };
    cfg.validate().unwrap();
    let mut w = World::new(&cfg, 1).unwrap();
    let mut truth = Vec::new();
    w.truth(&mut truth);
    // The wind each vehicle feels is the field itself at its horizontal position.
    let reference = Synthetic::new(&params, 2).unwrap();
    let pts: Vec<_> = truth.iter().map(|t| stencil::formation::Point::<2>::new(t.pos[0], t.pos[1])).collect();
    let mut expect = vec![stencil::formation::Point::<2>::zeros(); pts.len()];
    stencil_sim::wind::WindField::velocity(&reference, &pts, &mut expect);
    for (t, e) in truth.iter().zip(&expect) {
        assert!((t.wind[0] - e[0]).abs() < 1e-12 && (t.wind[1] - e[1]).abs() < 1e-12, "{:?} vs {e:?}", t.wind);
    }
    assert!(truth.windows(2).any(|p| p[0].wind != p[1].wind), "not uniform");
    run(&mut w, 0.5, |_, _| {});
    w.truth(&mut truth);
    assert!(truth.iter().all(|t| t.wind.iter().all(|c| c.is_finite())));

    cfg.wind = WindConfig::Synthetic { params: SyntheticParams { n_modes: 0, ..params }, realisation: 0 };
    assert!(cfg.validate().unwrap_err().to_string().contains("wind.params"));
}

#[test]
fn vehicles_can_fly_in_a_saved_dns_flow() {
    use stencil_sim::wind::dns::{state_file, Dns, DnsParams};
    let mut dns = Dns::new(DnsParams::scaled(32)).unwrap();
    // Populate the forcing shell (k_inj = 8 at 32²): the seed's forcing divides by its energy.
    dns.set_random_spectrum(5, 1.0, 9.5, -5.0 / 3.0, 2e-3);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flow.state");
    state_file::save(&dns, &path).unwrap();
    let mut cfg = SimConfig { vehicles: 4, spacing: 7.0, ..Default::default() };
    cfg.wind = WindConfig::Dns { state: path, box_m: 200.0, u_rms_m_s: 1.5, frozen: false };
    cfg.validate().unwrap();
    let mut w = World::new(&cfg, 1).unwrap();
    let mut truth = Vec::new();
    w.truth(&mut truth);
    run(&mut w, 1.0, |_, _| {});
    w.truth(&mut truth);
    let speeds: Vec<f64> = truth.iter().map(|t| t.wind[0].hypot(t.wind[1])).collect();
    assert!(speeds.iter().all(|s| s.is_finite() && *s < 10.0), "{speeds:?}");
    assert!(truth.windows(2).any(|p| p[0].wind != p[1].wind), "the DNS wind varies in space");
    cfg.wind = WindConfig::Dns { state: dir.path().join("missing.state"), box_m: 200.0, u_rms_m_s: 1.5, frozen: true };
    assert!(World::new(&cfg, 1).err().unwrap().to_string().contains("missing.state"));
}
