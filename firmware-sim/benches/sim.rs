//! Cost of one physics tick of 128 airborne PX4 vehicles (plant + estimator + autopilot +
//! controller + telemetry streams with LOCAL_POSITION_NED at 50 Hz + MAVLink 2 encoding), and of
//! decoding and handling one SET_POSITION_TARGET_LOCAL_NED frame. The 250 Hz budget is 4 ms a tick.

use criterion::{criterion_group, criterion_main, Criterion};
use mavlink::dialects::ardupilotmega::*;
use mavlink::{MavHeader, MavlinkReader};
use std::hint::black_box;
use stencil_sim::autopilot::Outbox;
use stencil_sim::sim::config::SimConfig;
use stencil_sim::sim::world::World;

const N: usize = 128;

fn header() -> MavHeader {
    MavHeader { system_id: 255, component_id: 190, sequence: 0 }
}

fn cmd(target: u8, command: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param7: p[6],
        command,
        target_system: target,
        target_component: 1,
        ..Default::default()
    })
}

fn setpoint(target: u8) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        z: -2.5,
        afx: 0.3,
        type_mask: PositionTargetTypemask::from_bits_truncate(0b011 | (0b111 << 3) | (1 << 8) | 1024 | 2048),
        target_system: target,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

/// 128 PX4 vehicles armed, taken off, hovering in Hold.
fn airborne_world() -> World {
    let mut cfg = SimConfig { vehicles: N, ..Default::default() };
    cfg.autopilot.readiness_delay = 0.0;
    cfg.autopilot.rates.insert("LOCAL_POSITION_NED".into(), 50.0);
    cfg.endpoints.gcs = false;
    let mut w = World::new(&cfg, 1).unwrap();
    let mut out = Outbox::default();
    w.step();
    for i in 0..N {
        let id = (i + 1) as u8;
        w.handle(
            i,
            0,
            &header(),
            &cmd(id, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0., 0., 0., 0., 0., 0.]),
            &mut out,
        );
        w.handle(i, 0, &header(), &cmd(id, MavCmd::MAV_CMD_NAV_TAKEOFF, [f32::NAN; 7]), &mut out);
    }
    for _ in 0..(8 * 250) {
        w.step();
    }
    w
}

fn bench(c: &mut Criterion) {
    let mut w = airborne_world();
    assert!((0..N).all(|i| !w.plant(i).state.landed), "all airborne before measuring");
    let mut out = Outbox::default();
    let mut frame = Vec::with_capacity(300);
    c.bench_function("tick_128_vehicles_step_emit_encode", |b| {
        b.iter(|| {
            w.step();
            for i in 0..N {
                w.emit(i, &mut out);
                for (_, m) in out.msgs.drain(..) {
                    frame.clear();
                    mavlink::write_v2_msg(&mut frame, header(), &m).unwrap();
                    black_box(&frame);
                }
            }
        })
    });
    let mut bytes = Vec::new();
    mavlink::write_v2_msg(&mut bytes, header(), &setpoint(1)).unwrap();
    c.bench_function("decode_and_handle_setpoint", |b| {
        b.iter(|| {
            let mut r = MavlinkReader::new(&bytes[..]);
            let (h, m) = r.read_any_message::<MavMessage>().unwrap();
            w.handle(0, 0, &h, &m, &mut out);
            out.msgs.clear();
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
