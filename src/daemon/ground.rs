//! The ground side of the mesh (`stencil mode`, `stencil status`, `stencil swarm`): a MAVLink
//! ground station (system id 255, component 190) on an ephemeral UDP port that sends to the
//! daemons' mesh addresses and hears their status. Blocking std sockets: these are one-shot
//! command-line tools.

use std::collections::BTreeMap;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use mavlink::dialects::common::{self as cm, MavMessage};
use mavlink::MavHeader;
use serde::Serialize;

use super::core::CMD_FLIGHT;
use super::flight::Request;
use super::status::Beat;
use crate::formation::Model;
use crate::mesh::wire::{self, CMD_SET_MODEL};

pub const GROUND_SYSID: u8 = 255;
const GROUND_COMPONENT: u8 = 190;

/// One daemon as the ground sees it.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Row {
    pub sysid: u8,
    pub model: Option<String>,
    pub model_seq: Option<u16>,
    pub phase: Option<String>,
    pub holding: bool,
    pub fcu_link: bool,
    pub position: Option<[f32; 3]>,
    #[serde(skip)]
    pub position_at: Option<Instant>,
    pub position_age_s: Option<f64>,
    pub force: Option<f32>,
    pub chi: Option<f32>,
    pub x: Option<f32>,
}

pub struct Ground {
    sock: UdpSocket,
    daemons: Vec<SocketAddr>,
    seq: u8,
    pub rows: BTreeMap<u8, Row>,
    pub acks: BTreeMap<u8, cm::MavResult>,
}

impl Ground {
    pub fn new(daemons: Vec<SocketAddr>) -> std::io::Result<Self> {
        let local = if daemons.iter().all(|a| a.ip().is_loopback()) { "127.0.0.1:0" } else { "0.0.0.0:0" };
        let sock = UdpSocket::bind(local)?;
        sock.set_broadcast(true)?;
        sock.set_read_timeout(Some(Duration::from_millis(20)))?;
        Ok(Self { sock, daemons, seq: 0, rows: BTreeMap::new(), acks: BTreeMap::new() })
    }

    fn send(&mut self, m: &MavMessage, to: Option<SocketAddr>) {
        let h = MavHeader { system_id: GROUND_SYSID as u32, component_id: GROUND_COMPONENT, sequence: self.seq };
        self.seq = self.seq.wrapping_add(1);
        let mut buf = Vec::new();
        if mavlink::write_v2_msg(&mut buf, h, m).is_err() {
            return;
        }
        let targets = to.map(|t| vec![t]).unwrap_or_else(|| self.daemons.clone());
        for t in targets {
            let _ = self.sock.send_to(&buf, t);
        }
    }

    /// A GCS HEARTBEAT: daemons send their status here for the next 5 s.
    pub fn subscribe(&mut self) {
        self.send(
            &MavMessage::HEARTBEAT(cm::HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: cm::MavType::MAV_TYPE_GCS,
                autopilot: cm::MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: cm::MavModeFlag::empty(),
                system_status: cm::MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            }),
            None,
        );
    }

    /// Hears for `d`, updating rows and acks.
    pub fn listen(&mut self, d: Duration) {
        let end = Instant::now() + d;
        let mut buf = [0u8; 2048];
        while Instant::now() < end {
            let Ok((n, _)) = self.sock.recv_from(&mut buf) else { continue };
            let mut r = mavlink::MavlinkReader::new(&buf[..n]);
            while let Ok((h, m)) = r.read_any_message::<MavMessage>() {
                self.hear(&h, &m);
            }
        }
    }

    fn hear(&mut self, h: &MavHeader, m: &MavMessage) {
        let sysid = h.system_id as u8;
        if h.component_id != wire::COMPONENT {
            return;
        }
        let row = self.rows.entry(sysid).or_insert_with(|| Row { sysid, ..Default::default() });
        match m {
            MavMessage::HEARTBEAT(hb) => {
                if let Some(b) = Beat::decode(hb) {
                    row.model = Some(b.model.to_string());
                    row.model_seq = Some(b.seq);
                    row.phase = Some(b.phase.name().into());
                    row.holding = b.holding;
                    row.fcu_link = b.fcu_link;
                }
            }
            MavMessage::LOCAL_POSITION_NED(p) => {
                row.position = Some([p.x, p.y, p.z]);
                row.position_at = Some(Instant::now());
            }
            MavMessage::DEBUG_VECT(d) => {
                row.force = Some(d.x);
                row.chi = Some(d.y);
                row.x = Some(d.z);
            }
            MavMessage::COMMAND_ACK(a) if a.command == CMD_SET_MODEL || a.command == CMD_FLIGHT => {
                self.acks.insert(sysid, a.result);
            }
            _ => {}
        }
    }

    /// The status rows with ages filled in.
    pub fn table(&mut self) -> Vec<Row> {
        let now = Instant::now();
        self.rows
            .values_mut()
            .map(|r| {
                r.position_age_s = r.position_at.map(|t| (now - t).as_secs_f64());
                r.clone()
            })
            .collect()
    }

    /// Switches the swarm's model. Learns the current sequence number from status first, sends
    /// a newer one (to `to`, or every daemon), and waits until `expect` daemons report the new
    /// model (by ack or by status). Returns (seq, UNIX time of the first send, seconds until all,
    /// daemons that switched).
    pub fn mode(
        &mut self,
        model: Model,
        to: Option<SocketAddr>,
        expect: usize,
        timeout: Duration,
    ) -> (u16, f64, f64, usize) {
        self.subscribe();
        self.listen(Duration::from_millis(700));
        let seq = self.rows.values().filter_map(|r| r.model_seq).max().unwrap_or(0).wrapping_add(1).max(1);
        self.acks.clear();
        let t0 = Instant::now();
        let sent_unix =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
        let mut last_send = t0 - Duration::from_secs(1);
        loop {
            if last_send.elapsed() >= Duration::from_millis(300) {
                self.send(&wire::set_model(seq, model, 0), to);
                self.subscribe();
                last_send = Instant::now();
            }
            self.listen(Duration::from_millis(20));
            let switched = self
                .rows
                .iter()
                .filter(|(id, r)| {
                    self.acks.get(id) == Some(&cm::MavResult::MAV_RESULT_ACCEPTED)
                        || r.model_seq.is_some_and(|s| s >= seq)
                })
                .count();
            if switched >= expect || t0.elapsed() > timeout {
                return (seq, sent_unix, t0.elapsed().as_secs_f64(), switched);
            }
        }
    }

    /// Sends a flight command to every daemon; returns the acks heard within `timeout`.
    pub fn flight(&mut self, req: Request, expect: usize, timeout: Duration) -> BTreeMap<u8, cm::MavResult> {
        let id = (std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis())
            % 65_521) as u16;
        let cmd = MavMessage::COMMAND_LONG(cm::COMMAND_LONG_DATA {
            param1: req as u8 as f32,
            param2: id as f32,
            command: CMD_FLIGHT,
            target_system: 0,
            target_component: 0,
            ..Default::default()
        });
        self.acks.clear();
        let t0 = Instant::now();
        while t0.elapsed() < timeout && self.acks.len() < expect {
            self.send(&cmd, None);
            self.listen(Duration::from_millis(300));
        }
        self.acks.clone()
    }
}
