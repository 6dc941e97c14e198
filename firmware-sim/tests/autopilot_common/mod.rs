//! Shared helpers of the autopilot integration tests: a simulator on loopback with ephemeral
//! ports, and a minimal MAVLink client on a std UDP socket using the mavlink crate's framing.
#![allow(dead_code)]

use mavlink::dialects::ardupilotmega::*;
use mavlink::{MavHeader, MavlinkReader};
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use stencil_sim::autopilot::Flavour;
use stencil_sim::sim::config::SimConfig;
use stencil_sim::sim::runner::{self, RunOptions};

/// A config for tests: loopback, ephemeral ports, no GCS link, no estimate noise.
pub fn test_config(flavour: Flavour, vehicles: usize, truth: Option<PathBuf>) -> SimConfig {
    let mut c = SimConfig { vehicles, ..Default::default() };
    c.autopilot.flavour = flavour;
    c.autopilot.readiness_delay = 3.0;
    c.endpoints.onboard_bind = "127.0.0.1".into();
    c.endpoints.onboard_port = 0;
    c.endpoints.onboard_remote_port = 0;
    c.endpoints.gcs = false;
    c.estimate.sigma_pos = 0.0;
    c.estimate.sigma_vel = 0.0;
    c.truth.path = truth;
    c.validate().unwrap();
    c
}

/// Starts the simulator on a background thread; returns the onboard endpoints.
pub fn start(cfg: SimConfig, duration: f64) -> Vec<SocketAddr> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
        let opts = RunOptions { duration: Some(duration), speed: 1.0, wind_file: None, pause: None };
        rt.block_on(runner::run(cfg, opts, |eps| {
            tx.send(eps.iter().map(|e| e.onboard).collect::<Vec<_>>()).unwrap();
        }))
        .unwrap();
    });
    rx.recv_timeout(Duration::from_secs(10)).expect("simulator bound its sockets")
}

pub fn temp_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("stencil-sim-{}-{}-{name}", std::process::id(), rand_suffix()))
}

fn rand_suffix() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64
}

/// A GCS-like client (system 255, component 190).
pub struct Client {
    pub sock: UdpSocket,
    pub to: SocketAddr,
    seq: u8,
    pub use_v1: bool,
}

impl Client {
    pub fn new(to: SocketAddr) -> Self {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
        Self { sock, to, seq: 0, use_v1: false }
    }

    /// Sends a message of either dialect (their frames are alike).
    pub fn send(&mut self, msg: &impl mavlink::Message) {
        let h = MavHeader { system_id: 255, component_id: 190, sequence: self.seq };
        self.seq = self.seq.wrapping_add(1);
        let mut buf = Vec::new();
        if self.use_v1 {
            mavlink::write_v1_msg(&mut buf, h, msg).unwrap();
        } else {
            mavlink::write_v2_msg(&mut buf, h, msg).unwrap();
        }
        self.sock.send_to(&buf, self.to).unwrap();
    }

    /// All frames received within `d`.
    pub fn recv_for(&self, d: Duration) -> Vec<(MavHeader, MavMessage)> {
        let end = Instant::now() + d;
        let mut v = Vec::new();
        let mut buf = [0u8; 4096];
        while Instant::now() < end {
            if let Ok((n, _)) = self.sock.recv_from(&mut buf) {
                let mut r = MavlinkReader::new(&buf[..n]);
                while let Ok(f) = r.read_any_message::<MavMessage>() {
                    v.push(f);
                }
            }
        }
        v
    }

    /// The first frame matching `pred` within `d`.
    pub fn wait<T>(&self, d: Duration, mut pred: impl FnMut(&MavHeader, &MavMessage) -> Option<T>) -> Option<T> {
        let end = Instant::now() + d;
        let mut buf = [0u8; 4096];
        while Instant::now() < end {
            if let Ok((n, _)) = self.sock.recv_from(&mut buf) {
                let mut r = MavlinkReader::new(&buf[..n]);
                while let Ok((h, m)) = r.read_any_message::<MavMessage>() {
                    if let Some(t) = pred(&h, &m) {
                        return Some(t);
                    }
                }
            }
        }
        None
    }

    pub fn command(&mut self, target: u8, cmd: MavCmd, p: [f32; 7]) -> MavResult {
        self.send(&stencil::fcu::command::long(target, 1, cmd, p));
        self.wait(Duration::from_secs(3), |_, m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == cmd => Some(a.result),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no COMMAND_ACK for {cmd:?}"))
    }

    pub fn heartbeat_from(&self, sysid: u32) -> HEARTBEAT_DATA {
        self.wait(Duration::from_secs(3), |h, m| match m {
            MavMessage::HEARTBEAT(hb) if h.system_id == sysid => Some(hb.clone()),
            _ => None,
        })
        .expect("heartbeat")
    }

    /// The HEARTBEAT `stencil` ground tools send.
    pub fn gcs_heartbeat(&mut self) {
        self.send(&stencil::mesh::protocol::ground_heartbeat());
    }

    /// Waits until SYS_STATUS reports the GPS healthy (the readiness delay is over).
    pub fn wait_ready(&self) {
        self.wait(Duration::from_secs(10), |_, m| match m {
            MavMessage::SYS_STATUS(s) if s.onboard_control_sensors_health.bits() & 0x20 != 0 => Some(()),
            _ => None,
        })
        .expect("ready");
    }

    pub fn local_position(&self) -> LOCAL_POSITION_NED_DATA {
        self.wait(Duration::from_secs(3), |_, m| match m {
            MavMessage::LOCAL_POSITION_NED(p) => Some(p.clone()),
            _ => None,
        })
        .expect("LOCAL_POSITION_NED")
    }
}

pub fn setpoint(target: u8, mask: u16, pos: [f32; 3], acc: [f32; 3]) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        x: pos[0],
        y: pos[1],
        z: pos[2],
        afx: acc[0],
        afy: acc[1],
        afz: acc[2],
        type_mask: PositionTargetTypemask::from_bits_truncate(mask),
        target_system: target,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

/// Ground-truth lines as JSON values.
pub fn truth_lines(path: &std::path::Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path).unwrap().lines().filter_map(|l| serde_json::from_str(l).ok()).collect()
}
