//! A daemon driven through its real message handlers into formation flight, for the unit
//! tests, the benchmarks and the fuzz targets (one setup, so they test the same thing). Also
//! the invariant they all check: no setpoint beyond the configured limits.

use std::net::SocketAddr;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::dialects::common as cm;
use mavlink::MavHeader;

use super::router::{Daemon, Out};
use super::settings::Settings;
use crate::config::SwarmFile;
use crate::formation::Pattern;
use crate::mesh::protocol::{
    self, Beat, Command, CommandKey, Phase, Request, COMPONENT, GROUND_COMPONENT, GROUND_SYSID,
};
use crate::setpoint::Limits;

/// Ring radius of the harness swarm, m.
pub const RADIUS: f64 = 8.0;
/// The ground station's address in the harness.
pub const GROUND_ADDR: ([u8; 4], u16) = ([127, 0, 0, 1], 9);
/// The autopilot's address in the harness.
pub const FCU_ADDR: ([u8; 4], u16) = ([127, 0, 0, 1], 14_580);

/// A swarm file: an `n`-drone ring starting in `model` (the demo's gains, with damping).
pub fn swarm_file(model: &str, n: usize) -> SwarmFile {
    let text = format!(
        "[swarm]\nmodel = \"{model}\"\n[pattern]\nshape = \"ring\"\nbots = {n}\nradius = {RADIUS}\n[floppy]\nh_x = -0.5\n\
         [rigid]\nh_x = -0.3\n[limits]\nmax_horizontal_accel = 3.0\naltitude = 10.0\ngeofence_radius = 200.0\n\
         [mesh]\nbind = \"127.0.0.1:15000\"\nsend_to = [\"127.0.0.1:15001\"]\n[control]\nmass_kg = 1.0\n\
         damping = {{ floppy = 0.5, rigid = 0.5 }}\n\
         [fcu]\nlink = \"udpin:127.0.0.1:14540\"\n"
    );
    SwarmFile::parse(&text, std::path::Path::new("harness.toml")).expect("the harness file parses")
}

pub fn daemon(file: &SwarmFile, slot: usize) -> Daemon {
    let swarm = file.build().expect("the harness swarm builds");
    let n = swarm.len();
    Daemon::new(Settings::from_file(file, n, slot).expect("settings"), swarm).expect("a 2-D swarm")
}

pub fn fcu_heartbeat(armed: bool, custom_mode: u32) -> apm::MavMessage {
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

pub fn local_position(ms: u32, x: f32, y: f32, z: f32) -> apm::MavMessage {
    apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
        time_boot_ms: ms,
        x,
        y,
        z,
        ..Default::default()
    })
}

pub fn ground_header(sequence: u8) -> MavHeader {
    MavHeader { system_id: GROUND_SYSID as u32, component_id: GROUND_COMPONENT, sequence }
}

pub fn daemon_header(sysid: u8) -> MavHeader {
    MavHeader { system_id: sysid as u32, component_id: COMPONENT, sequence: 0 }
}

pub fn flight_command(id: u16, req: Request) -> cm::MavMessage {
    Command::flight(CommandKey { origin: GROUND_SYSID, id }, req).encode()
}

/// PX4 main/sub modes the harness flies through.
pub const PX4_HOLD: u32 = (4 << 16) | (3 << 24);
pub const PX4_OFFBOARD: u32 = 6 << 16;

/// A daemon driven into formation flight on its slot; every peer reported at the returned time
/// and the own autopilot's clock at 2 s (2000 ms).
pub struct Flying {
    pub daemon: Daemon,
    pub t: f64,
    pub fcu_ms: u32,
}

impl Flying {
    pub fn fcu(&mut self, msg: &apm::MavMessage) -> Vec<Out> {
        let h = MavHeader { system_id: self.daemon.sysid() as u32, component_id: 1, sequence: 0 };
        self.daemon.on_fcu(self.t, Some(SocketAddr::from(FCU_ADDR)), &h, msg).0
    }

    pub fn ground(&mut self, msg: &cm::MavMessage) -> Vec<Out> {
        self.daemon.on_mesh(self.t, SocketAddr::from(GROUND_ADDR), 60, &ground_header(0), msg)
    }

    /// Every other slot reports its reference place, flying the formation.
    pub fn peers_at_slots(&mut self, n: usize) {
        self.peers_at_slots_except(n, &[]);
    }

    /// As [`Self::peers_at_slots`], but the slots in `silent` say nothing.
    pub fn peers_at_slots_except(&mut self, n: usize, silent: &[usize]) {
        let ring = Pattern::ring(n, RADIUS).expect("ring");
        let me = self.daemon.sysid();
        let model = self.daemon.model();
        for s in 0..n {
            let sysid = s as u8 + 1;
            if sysid == me || silent.contains(&s) {
                continue;
            }
            let p = ring.points()[s];
            let beat = Beat { model, seq: 0, phase: Phase::Formation, holding: false, fcu_link: true };
            let ms = (self.t * 1e3) as u32;
            for m in [protocol::state(ms, [p.x, p.y, -10.0], [0.0; 3]), beat.heartbeat()] {
                self.daemon.on_mesh(
                    self.t,
                    SocketAddr::from(([127, 0, 0, 1], 15_000 + s as u16)),
                    60,
                    &daemon_header(sysid),
                    &m,
                );
            }
        }
    }
}

/// Slot `slot` of an `n`-ring in `model`, armed, airborne, in OFFBOARD and formation flight.
pub fn flying(model: &str, n: usize, slot: usize) -> Flying {
    flying_with(&swarm_file(model, n), n, slot)
}

/// `file` on a fan-out mesh (slot s at 127.0.0.1:15000 + s) with `mesh.far` at its defaults.
pub fn with_far_rate(mut file: SwarmFile, n: usize) -> SwarmFile {
    let mesh = file.mesh.as_mut().expect("the harness file has a mesh");
    mesh.send_to = (0..n).map(|s| SocketAddr::from(([127, 0, 0, 1], 15_000 + s as u16))).collect();
    mesh.far = Some(crate::config::FarRate::default());
    file
}

/// As [`flying`], from `file` (an `n`-ring).
pub fn flying_with(file: &SwarmFile, n: usize, slot: usize) -> Flying {
    let mut f = Flying { daemon: daemon(file, slot), t: 0.0, fcu_ms: 0 };
    let me = Pattern::ring(n, RADIUS).expect("ring").points()[slot];
    let ok = apm::MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS
        | apm::MavSysStatusSensor::MAV_SYS_STATUS_AHRS
        | apm::MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
    f.fcu(&fcu_heartbeat(false, PX4_HOLD));
    f.fcu(&apm::MavMessage::SYS_STATUS(apm::SYS_STATUS_DATA {
        onboard_control_sensors_present: ok,
        onboard_control_sensors_enabled: ok,
        onboard_control_sensors_health: ok,
        ..Default::default()
    }));
    f.fcu(&apm::MavMessage::HOME_POSITION(apm::HOME_POSITION_DATA::default()));
    f.fcu(&local_position(0, me.x as f32, me.y as f32, 0.0));
    f.ground(&flight_command(1, Request::Arm));
    f.fcu(&fcu_heartbeat(true, PX4_HOLD));
    f.ground(&flight_command(2, Request::Takeoff));
    f.t = 1.0;
    f.fcu(&local_position(1000, me.x as f32, me.y as f32, -10.0));
    f.ground(&flight_command(3, Request::Start));
    f.t = 2.0;
    f.fcu_ms = 2000;
    f.fcu(&fcu_heartbeat(true, PX4_OFFBOARD));
    f.fcu(&local_position(2000, me.x as f32, me.y as f32, -10.0));
    f.daemon.control(f.t);
    assert_eq!(f.daemon.phase(), Phase::Formation, "the harness reached formation flight");
    f.peers_at_slots(n);
    f
}

/// Every setpoint in `out` is finite and within `limits` (acceleration), or a position
/// setpoint with finite coordinates; a description of the first that is not.
pub fn setpoint_violation(out: &[Out], limits: &Limits) -> Option<String> {
    for o in out {
        let Out::Fcu(apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp)) = o else { continue };
        let pos = [sp.x, sp.y, sp.z];
        let acc = [sp.afx, sp.afy, sp.afz].map(f64::from);
        let ok = pos.iter().all(|c| c.is_finite())
            && acc.iter().all(|c| c.is_finite())
            && acc[0].hypot(acc[1]) <= limits.max_horizontal_accel * (1.0 + 1e-6)
            && acc[2].abs() <= limits.max_vertical_accel * (1.0 + 1e-6)
            && (pos[0] as f64).hypot(pos[1] as f64) <= limits.geofence_radius + 1e3;
        if !ok {
            return Some(format!("{sp:?}"));
        }
    }
    None
}
