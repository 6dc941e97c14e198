//! MAVLink routing between an autopilot's links, as the real firmware does it: every frame
//! heard teaches the link it came on its source (system, component); a frame addressed to
//! someone else goes to the other links that have seen that someone, a broadcast (no target,
//! or target system 0) to every other link that has seen anyone. This is how a ground station
//! on the telemetry radio reaches the companion computer (component 191) and hears its
//! HEARTBEAT and COMMAND_ACKs.
//!
//! - **ArduPilot** (`GCS_MAVLink/MAVLink_routing.cpp`): always on, on every link.
//! - **PX4** (`Mavlink::forward_message`): only between instances that both have forwarding
//!   on (`MAV_x_FORWARD`, or `-f` on `mavlink start`: PX4 SITL starts both its GCS and its
//!   onboard instance with `-f`), heartbeats only with `MAV_HB_FORW_EN` (default 1).
//!
//! Pure: frames in, the links to copy them to out; the runner copies the frame with its
//! original header.

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, Message};

/// Learned sources per link, at most this many (PX4 keeps 16, ArduPilot 20 routes).
const MAX_SEEN: usize = 16;

/// The routing state of one autopilot.
#[derive(Clone, Debug)]
pub struct Routes {
    own: (u8, u8),
    /// Per link: whether it forwards (PX4's forwarding flag; ArduPilot: always).
    forwarding: Vec<bool>,
    heartbeats: bool,
    /// Per link: the (system, component) pairs heard on it.
    seen: Vec<Vec<(u8, u8)>>,
}

impl Routes {
    /// ArduPilot's routing over `links` links of the autopilot (`sysid`, `compid`).
    pub fn ardupilot(sysid: u8, compid: u8, links: usize) -> Self {
        Self { own: (sysid, compid), forwarding: vec![true; links], heartbeats: true, seen: vec![Vec::new(); links] }
    }

    /// PX4's forwarding: `forwarding[l]` for each link, heartbeats when `heartbeats`.
    pub fn px4(sysid: u8, compid: u8, forwarding: Vec<bool>, heartbeats: bool) -> Self {
        let links = forwarding.len();
        Self { own: (sysid, compid), forwarding, heartbeats, seen: vec![Vec::new(); links] }
    }

    /// Whether link `l` has seen (`system`, `component`) — component 0: any of that system;
    /// system 0: anyone at all.
    fn has_seen(&self, l: usize, system: u8, component: u8) -> bool {
        let seen = &self.seen[l];
        if system == 0 {
            return !seen.is_empty();
        }
        seen.iter().any(|&(s, c)| s == system && (component == 0 || c == component))
    }

    /// A frame heard on `link`: learns its source and returns the other links to copy it to.
    pub fn forward(&mut self, link: usize, h: &MavHeader, msg: &MavMessage) -> Vec<usize> {
        if link >= self.seen.len() || h.system_id > 255 {
            return Vec::new();
        }
        let source = (h.system_id as u8, h.component_id);
        if source == self.own {
            // Our own identity coming back: a loop, learned nowhere, forwarded nowhere.
            return Vec::new();
        }
        let seen = &mut self.seen[link];
        if !seen.contains(&source) && seen.len() < MAX_SEEN {
            seen.push(source);
        }
        if !self.forwarding[link] {
            return Vec::new();
        }
        let system = msg.target_system_id().unwrap_or(0);
        let component = msg.target_component_id().unwrap_or(0);
        if (system, component) == self.own {
            return Vec::new();
        }
        if matches!(msg, MavMessage::HEARTBEAT(_)) && !self.heartbeats {
            return Vec::new();
        }
        (0..self.seen.len())
            .filter(|&l| l != link && self.forwarding[l] && self.has_seen(l, system, component))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::*;

    const ONBOARD: usize = 0;
    const GCS: usize = 1;

    fn hdr(system: u8, component: u8) -> MavHeader {
        MavHeader { system_id: system as u32, component_id: component, sequence: 0 }
    }

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())
    }

    fn long(system: u8, component: u8) -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_USER_1,
            target_system: system,
            target_component: component,
            ..Default::default()
        })
    }

    fn ack(system: u8, component: u8) -> MavMessage {
        MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_USER_1,
            target_system: system,
            target_component: component,
            ..Default::default()
        })
    }

    /// The exchange of the issue: the companion (1, 191) and a GCS (255, 190) each say who they
    /// are; the GCS's command for 191 goes to the onboard link, the ack and the companion's
    /// heartbeat to the GCS link.
    fn exchange(r: &mut Routes) -> [Vec<usize>; 4] {
        let hb_companion = r.forward(ONBOARD, &hdr(1, 191), &heartbeat());
        r.forward(GCS, &hdr(255, 190), &heartbeat());
        let cmd = r.forward(GCS, &hdr(255, 190), &long(1, 191));
        let back = r.forward(ONBOARD, &hdr(1, 191), &ack(255, 190));
        let hb_again = r.forward(ONBOARD, &hdr(1, 191), &heartbeat());
        [hb_companion, cmd, back, hb_again]
    }

    #[test]
    fn ardupilot_routes_a_gcs_command_to_the_companion_and_its_answers_back() {
        let mut r = Routes::ardupilot(1, 1, 2);
        let [first_hb, cmd, back, hb] = exchange(&mut r);
        assert!(first_hb.is_empty(), "before the GCS spoke, no link had seen anyone");
        assert_eq!((cmd, back, hb), (vec![ONBOARD], vec![GCS], vec![GCS]));
    }

    #[test]
    fn a_target_not_seen_or_the_autopilot_itself_is_not_forwarded() {
        let mut r = Routes::ardupilot(1, 1, 2);
        r.forward(GCS, &hdr(255, 190), &heartbeat());
        assert!(r.forward(GCS, &hdr(255, 190), &long(1, 191)).is_empty(), "191 never spoke");
        r.forward(ONBOARD, &hdr(1, 191), &heartbeat());
        assert!(r.forward(GCS, &hdr(255, 190), &long(1, 1)).is_empty(), "for the autopilot: kept");
        assert!(r.forward(GCS, &hdr(255, 190), &long(2, 191)).is_empty(), "another vehicle's companion");
        assert_eq!(r.forward(GCS, &hdr(255, 190), &long(1, 0)), vec![ONBOARD], "any component of system 1");
        assert_eq!(r.forward(GCS, &hdr(255, 190), &long(0, 0)), vec![ONBOARD], "broadcast");
        assert!(r.forward(ONBOARD, &hdr(1, 1), &heartbeat()).is_empty(), "own identity: a loop");
    }

    #[test]
    fn px4_forwards_only_between_links_that_both_have_forwarding_on() {
        // SITL: both instances started with -f.
        let mut sitl = Routes::px4(1, 1, vec![true, true], true);
        let [_, cmd, back, hb] = exchange(&mut sitl);
        assert_eq!((cmd, back, hb), (vec![ONBOARD], vec![GCS], vec![GCS]));
        for forwarding in [vec![false, true], vec![true, false]] {
            let mut r = Routes::px4(1, 1, forwarding.clone(), true);
            let [_, cmd, back, hb] = exchange(&mut r);
            assert!(cmd.is_empty() && back.is_empty() && hb.is_empty(), "{forwarding:?}");
        }
        let mut no_hb = Routes::px4(1, 1, vec![true, true], false);
        let [_, cmd, back, hb] = exchange(&mut no_hb);
        assert_eq!((cmd, back), (vec![ONBOARD], vec![GCS]));
        assert!(hb.is_empty(), "MAV_HB_FORW_EN = 0: heartbeats stay");
    }
}
