//! Per-tick compute of one daemon flying its slot of a 16-drone ring (Model A and Model B):
//! `Daemon::control` with a full peer table (extrapolation, Model B ghost fit, force, clamp,
//! setpoint message), and the sense-to-setpoint path (a LOCAL_POSITION_NED in, then the tick).
//! The daemon is driven into formation flight through its real message handlers; the demo's
//! gains and non-affine velocity damping (so each tick evaluates the stencil twice).

use std::net::SocketAddr;

use criterion::{criterion_group, criterion_main, Criterion};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::dialects::common as cm;
use mavlink::MavHeader;
use stencil::config::SwarmFile;
use stencil::daemon::core::{Daemon, Settings, CMD_FLIGHT};
use stencil::daemon::flight::Phase;
use stencil::daemon::status::Beat;
use stencil::formation::{Model, Pattern};

const N: usize = 16;

fn file(model: &str) -> SwarmFile {
    let text = format!(
        "[swarm]\nmodel = \"{model}\"\n[pattern]\nshape = \"ring\"\nbots = {N}\nradius = 8.0\n[floppy]\nh_x = -0.5\n\
         [rigid]\nh_x = -0.3\n[limits]\nmax_horizontal_accel = 3.0\naltitude = 10.0\ngeofence_radius = 200.0\n\
         [mesh]\nbind = \"127.0.0.1:15000\"\nsend_to = [\"127.0.0.1:15001\"]\n[control]\nmass_kg = 1.0\n\
         damping = {{ floppy = 0.5, rigid = 0.5 }}\n\
         [fcu]\nlink = \"udpin:127.0.0.1:14540\"\n"
    );
    SwarmFile::parse(&text, std::path::Path::new("bench.toml")).unwrap()
}

fn fcu_hb(armed: bool, custom_mode: u32) -> apm::MavMessage {
    let mut base = apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        base |= apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode,
        mavtype: apm::MavType::MAV_TYPE_QUADROTOR,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: base,
        system_status: apm::MavState::MAV_STATE_STANDBY,
        mavlink_version: 3,
    })
}

fn lpn(x: f32, y: f32, z: f32) -> apm::MavMessage {
    apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA { x, y, z, ..Default::default() })
}

/// A daemon for slot 0 flying the formation, with every peer reported at `t`.
fn flying(model: &str) -> (Daemon, Vec<(MavHeader, cm::MavMessage)>) {
    let f = file(model);
    let swarm = f.build().unwrap();
    let mut d = Daemon::new(Settings::from_file(&f, N, 0).unwrap(), swarm).unwrap();
    let h = |sysid: u32| MavHeader { system_id: sysid, component_id: 1, sequence: 0 };
    let ground = MavHeader { system_id: 255, component_id: 190, sequence: 0 };
    let gaddr: SocketAddr = "127.0.0.1:9".parse().unwrap();
    let ring = Pattern::ring(N, 8.0).unwrap();
    let me = ring.points()[0];
    let ok = apm::MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS
        | apm::MavSysStatusSensor::MAV_SYS_STATUS_AHRS
        | apm::MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
    let hold = (4 << 16) | (3 << 24);
    let mut t = 0.0;
    d.on_fcu(t, &h(1), &fcu_hb(false, hold));
    d.on_fcu(
        t,
        &h(1),
        &apm::MavMessage::SYS_STATUS(apm::SYS_STATUS_DATA {
            onboard_control_sensors_present: ok,
            onboard_control_sensors_enabled: ok,
            onboard_control_sensors_health: ok,
            ..Default::default()
        }),
    );
    d.on_fcu(t, &h(1), &apm::MavMessage::HOME_POSITION(apm::HOME_POSITION_DATA::default()));
    let flight = |id: f32, what: f32| {
        cm::MavMessage::COMMAND_LONG(cm::COMMAND_LONG_DATA {
            param1: what,
            param2: id,
            command: CMD_FLIGHT,
            ..Default::default()
        })
    };
    d.on_fcu(t, &h(1), &lpn(me.x as f32, me.y as f32, 0.0));
    d.on_mesh(t, gaddr, &ground, &flight(1.0, 1.0));
    d.on_fcu(t, &h(1), &fcu_hb(true, hold));
    d.on_mesh(t, gaddr, &ground, &flight(2.0, 2.0));
    t = 1.0;
    d.on_fcu(t, &h(1), &lpn(me.x as f32, me.y as f32, -10.0));
    d.on_mesh(t, gaddr, &ground, &flight(3.0, 3.0));
    t = 2.0;
    d.on_fcu(t, &h(1), &fcu_hb(true, 6 << 16));
    d.on_fcu(t, &h(1), &lpn(me.x as f32, me.y as f32, -10.0));
    d.control(t);
    assert_eq!(d.phase(), Phase::Formation);
    let peers: Vec<(MavHeader, cm::MavMessage)> = (1..N)
        .flat_map(|s| {
            let p = ring.points()[s];
            let hd = MavHeader { system_id: s as u32 + 1, component_id: 191, sequence: 0 };
            let beat = Beat { model: d.model(), seq: 0, phase: Phase::Formation, holding: false, fcu_link: true };
            [(hd, stencil::mesh::wire::state(0, [p.x, p.y, -10.0], [0.0; 3])), (hd, beat.heartbeat())]
        })
        .collect();
    for (hd, m) in &peers {
        d.on_mesh(t, gaddr, hd, m);
    }
    (d, peers)
}

fn bench(c: &mut Criterion) {
    for model in ["floppy", "rigid"] {
        let (mut d, _) = flying(model);
        assert_eq!(d.model(), if model == "rigid" { Model::Rigid } else { Model::Floppy });
        let out = d.control(2.01);
        assert_eq!(out.len(), 1, "one setpoint per tick");
        c.bench_function(&format!("daemon_tick_{model}_n16"), |b| b.iter(|| d.control(std::hint::black_box(2.01))));
        let h = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
        let m = lpn(8.0, 0.0, -10.0);
        c.bench_function(&format!("daemon_sense_to_setpoint_{model}_n16"), |b| {
            b.iter(|| {
                d.on_fcu(2.01, &h, &m);
                d.control(2.01)
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
