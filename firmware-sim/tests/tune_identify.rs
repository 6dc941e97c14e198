//! `stencil tune`'s identification (`stencil::tune::identify`) against the emulated autopilots
//! with known lag and noise: a vehicle flies the identification maneuver in PX4 OFFBOARD or
//! ArduPilot GUIDED (acceleration setpoints at 50 Hz, as the daemon sends them), the log is
//! what the daemon would see (LOCAL_POSITION_NED as streamed), and the fit must recover the
//! lag the daemon sees (the plant's τ plus the estimate's latency) and σ, τ_σ within 20 %.

use mavlink::dialects::ardupilotmega::*;
use mavlink::MavHeader;
use stencil::tune::identify::{self, Maneuver, Sample};
use stencil_sim::autopilot::{Flavour, Outbox};
use stencil_sim::sim::config::{SimConfig, WindConfig};
use stencil_sim::sim::world::World;

const H: MavHeader = MavHeader { system_id: 255, component_id: 190, sequence: 0 };

fn cmd(command: MavCmd, p: [f32; 7]) -> MavMessage {
    stencil::fcu::command::long(1, 1, command, p)
}

fn accel(flavour: Flavour, a: [f64; 2]) -> MavMessage {
    // PX4: horizontal acceleration with an altitude target; ArduPilot: acceleration on all axes.
    let (z_pos, mask) = match flavour {
        Flavour::Px4 => (true, 0b011 | (0b111 << 3) | (1 << 8) | 1024 | 2048),
        _ => (false, 0b111 | (0b111 << 3) | 1024 | 2048),
    };
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        z: if z_pos { -5.0 } else { 0.0 },
        afx: a[0] as f32,
        afy: a[1] as f32,
        type_mask: PositionTargetTypemask::from_bits_truncate(mask),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

struct Case {
    flavour: Flavour,
    tau: f64,
    sigma: f64,
    tau_sigma: f64,
    guid_options: f64,
}

/// Take off, hold, then the maneuver and `hover` s of zero setpoint in the acceleration mode.
fn fly(c: &Case, hover: f64) -> (Vec<Sample>, f64) {
    let mut cfg = SimConfig { vehicles: 1, seed: 7, ..Default::default() };
    cfg.autopilot.flavour = c.flavour;
    cfg.autopilot.readiness_delay = 0.5;
    cfg.autopilot.rates.insert("LOCAL_POSITION_NED".into(), 50.0);
    if c.flavour == Flavour::Ardupilot {
        cfg.autopilot.params.insert("GUID_OPTIONS".into(), c.guid_options);
    }
    cfg.plant.tau = c.tau;
    cfg.estimate.sigma_pos = c.sigma;
    cfg.estimate.pos_noise_tau = c.tau_sigma;
    cfg.wind = WindConfig::Uniform { velocity: [0.4, -0.3] };
    cfg.validate().unwrap();
    let latency = cfg.estimate.latency;
    let mut w = World::new(&cfg, 1).unwrap();
    let mut out = Outbox::default();
    let ticks = |s: f64, w: &World| (s / w.dt()).round() as usize;
    for _ in 0..ticks(1.0, &w) {
        w.step();
    }
    let arm = cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0., 0., 0., 0., 0., 0.]);
    match c.flavour {
        Flavour::Px4 => {
            w.handle(0, 0, &H, &arm, &mut out);
            w.handle(0, 0, &H, &cmd(MavCmd::MAV_CMD_NAV_TAKEOFF, [f32::NAN; 7]), &mut out);
        }
        _ => {
            w.handle(0, 0, &H, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0., 0., 0., 0., 0.]), &mut out);
            w.handle(0, 0, &H, &arm, &mut out);
            w.handle(0, 0, &H, &cmd(MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., 5.0]), &mut out);
        }
    }
    for _ in 0..ticks(20.0, &w) {
        w.step();
    }
    let m = Maneuver::default();
    let start = w.time();
    let every = ticks(0.02, &w);
    let mut log = Vec::new();
    let mut sent = [0.0; 2];
    for k in 0..ticks(m.duration() + hover, &w) {
        if k % every == 0 {
            sent = m.setpoint(w.time() - start - 1.0);
            w.handle(0, 0, &H, &accel(c.flavour, sent), &mut out);
        }
        if k == every * 5 && c.flavour == Flavour::Px4 {
            w.handle(0, 0, &H, &cmd(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 6.0, 0., 0., 0., 0., 0.]), &mut out);
        }
        w.step();
        out.msgs.clear();
        w.emit(0, &mut out);
        for (_, msg) in out.msgs.drain(..) {
            if let MavMessage::LOCAL_POSITION_NED(p) = msg {
                let s = Sample {
                    t: w.time() - start,
                    a_cmd: sent,
                    pos: [p.x as f64, p.y as f64],
                    vel: [p.vx as f64, p.vy as f64],
                };
                if log.last().is_none_or(|l: &Sample| s.t > l.t) && s.t > 1.0 {
                    log.push(s);
                }
            }
        }
    }
    let mode = w.autopilot(0).mode_name();
    assert!(mode == "OFFBOARD" || mode == "GUIDED", "flew the maneuver in {mode}");
    (log, latency)
}

fn within(got: f64, want: f64, rel: f64) -> bool {
    (got / want - 1.0).abs() <= rel
}

#[test]
fn px4_and_ardupilot_lag_and_noise_are_recovered_within_20_percent() {
    let cases = [
        Case { flavour: Flavour::Px4, tau: 0.15, sigma: 0.02, tau_sigma: 0.0, guid_options: 0.0 },
        Case { flavour: Flavour::Px4, tau: 0.5, sigma: 0.3, tau_sigma: 2.0, guid_options: 0.0 },
        Case { flavour: Flavour::Ardupilot, tau: 0.25, sigma: 0.1, tau_sigma: 1.0, guid_options: 32.0 },
    ];
    for c in &cases {
        let (log, latency) = fly(c, 120.0);
        let r = identify::response(&log).unwrap();
        let n = identify::noise(&log).unwrap();
        let lag = c.tau + latency;
        println!(
            "{:?} τ {} σ {} τ_σ {}: {r:?} lag {:.3} (want {lag:.3}); {n:?}",
            c.flavour,
            c.tau,
            c.sigma,
            c.tau_sigma,
            r.lag()
        );
        assert!(within(r.lag(), lag, 0.2), "lag {} vs {lag}", r.lag());
        assert!(within(r.gamma, 0.5, 0.2), "drag {}", r.gamma);
        assert!(within(n.sigma, c.sigma, 0.2), "σ {} vs {}", n.sigma, c.sigma);
        if c.tau_sigma > 0.0 {
            assert!(within(n.tau_sigma, c.tau_sigma, 0.2), "τ_σ {} vs {}", n.tau_sigma, c.tau_sigma);
        } else {
            assert!(n.tau_sigma < 0.05, "white noise: τ_σ {}", n.tau_sigma);
        }
    }
}

#[test]
fn ardupilot_without_guid_options_bit_5_tracks_a_path_and_looks_drag_free() {
    // ArduCopter integrates acceleration targets into a kinematic path and its own position
    // loop holds it against drag and wind: to the daemon the vehicle has (nearly) no drag.
    let c = Case { flavour: Flavour::Ardupilot, tau: 0.15, sigma: 0.02, tau_sigma: 0.0, guid_options: 0.0 };
    let (log, _) = fly(&c, 20.0);
    let r = identify::response(&log).unwrap();
    println!("ArduPilot, GUID_OPTIONS 0: {r:?} lag {:.3}", r.lag());
    assert!(r.gamma < 0.2, "{r:?}");
}
