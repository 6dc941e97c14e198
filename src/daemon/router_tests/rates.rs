//! `mesh.far` in the router: who is asked for every report, who gets each report, and each
//! peer's staleness following the rate it is sent at.

use std::net::SocketAddr;

use super::*;
use crate::daemon::harness::{self, flying_with, with_far_rate, Flying};
use crate::formation::Pattern;

const N: usize = 16;

fn far_swarm(model: &str) -> Vec<Flying> {
    let file = with_far_rate(harness::swarm_file(model, N), N);
    (0..N).map(|s| flying_with(&file, N, s)).collect()
}

/// The (slots, message) of every `Out::Peers` in `out`.
fn to_peers(out: &[Out]) -> Vec<(Vec<usize>, cm::MavMessage)> {
    out.iter().filter_map(|o| if let Out::Peers(s, m) = o { Some((s.clone(), m.clone())) } else { None }).collect()
}

fn is_request(m: &cm::MavMessage) -> bool {
    matches!(m, cm::MavMessage::COMMAND_LONG(c) if c.command == cm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL)
}

/// Slot `from`'s output delivered to the slots it names (Out::Peers only).
fn deliver(d: &mut [Flying], from: usize, out: &[Out]) {
    let h = harness::daemon_header(from as u8 + 1);
    let addr = SocketAddr::from(([127, 0, 0, 1], 15_000 + from as u16));
    for (slots, m) in to_peers(out) {
        for s in slots {
            let t = d[s].t;
            d[s].daemon.on_mesh(t, addr, 60, &h, &m);
        }
    }
}

/// The own position at the slot, at `t`.
fn hover(f: &mut Flying, t: f64) {
    f.t = t;
    f.fcu_ms = (t * 1e3) as u32;
    let me = Pattern::ring(N, harness::RADIUS).unwrap().points()[f.daemon.s.slot];
    let ms = f.fcu_ms;
    f.fcu(&harness::local_position(ms, me.x as f32, me.y as f32, -10.0));
}

#[test]
fn each_daemon_asks_its_stencil_support_and_reports_every_time_only_to_who_asked() {
    let mut d = far_swarm("floppy");
    for s in 0..N {
        let t = d[s].t;
        let out = d[s].daemon.publish(t);
        let asked: Vec<usize> =
            to_peers(&out).into_iter().filter(|(_, m)| is_request(m)).flat_map(|(slots, _)| slots).collect();
        // Model A's support on a ring is i±1 … i±4 (Model B's, i±1, i±2, is inside it); the
        // rest of a radius-8 ring within 10 m is i±3, also inside.
        let mut want: Vec<usize> = [1, 2, 3, 4, N - 4, N - 3, N - 2, N - 1].iter().map(|o| (s + o) % N).collect();
        want.sort_unstable();
        assert_eq!(asked, want, "slot {s}");
        deliver(&mut d, s, &out);
    }
    // Ten reports of slot 0 (one far period): its support every time, the others once.
    let mut got = [0usize; N];
    for k in 0..10 {
        let t = 2.0 + 0.05 * (k + 1) as f64;
        hover(&mut d[0], t);
        for (slots, m) in to_peers(&d[0].daemon.publish(t)) {
            if matches!(m, cm::MavMessage::LOCAL_POSITION_NED(_)) {
                for s in slots {
                    got[s] += 1;
                }
            }
        }
    }
    assert_eq!(got, [0, 10, 10, 10, 10, 1, 1, 1, 1, 1, 1, 1, 10, 10, 10, 10]);
    assert_eq!(d[0].daemon.stats().mesh_full_rate_peers, 8);
    assert_eq!(d[0].daemon.stats().mesh_rate_requests_in, 8);
    // 8 + 7/10 reports instead of 15: the whole swarm's sends per report round.
    let sent: usize = got.iter().sum();
    assert_eq!(sent, 8 * 10 + 7);
}

#[test]
fn a_needed_peer_goes_stale_at_the_full_rates_threshold_and_a_far_one_at_the_far_one() {
    let mut d = far_swarm("rigid");
    let f = &mut d[0];
    f.daemon.publish(2.0);
    // Every peer reported at 2.0 (the harness). Nobody reports again.
    hover(f, 2.45);
    f.daemon.publish(2.45);
    f.daemon.control(2.45);
    assert_eq!(f.daemon.stats().stale_neighbour_events, 0);
    hover(f, 2.6);
    f.daemon.publish(2.6);
    f.daemon.control(2.6);
    assert_eq!(f.daemon.stats().stale_neighbour_events, 8, "the support: stale after 0.5 s once asked 0.5 s ago");
    let p = f.daemon.peers.positions_at(2.6);
    assert!(p[1].is_none() && p[4].is_none() && p[12].is_none());
    assert!(p[5..12].iter().all(Option::is_some), "far peers: fresh for 2 s");
    hover(f, 4.1);
    f.daemon.publish(4.1);
    f.daemon.control(4.1);
    assert_eq!(f.daemon.stats().stale_neighbour_events, 15);
}

#[test]
fn an_airborne_stranger_closing_in_is_asked_for_every_report() {
    let mut d = far_swarm("floppy");
    let f = &mut d[0];
    let me = Pattern::ring(N, harness::RADIUS).unwrap().points()[0];
    let t = f.t;
    let before = to_peers(&f.daemon.publish(t)).into_iter().filter(|(_, m)| is_request(m)).count();
    assert_eq!(before, 8);
    // Slot 8 (across the ring, 16 m away, a far peer) now 14 m away and closing at 5 m/s: inside
    // 10 m within the horizon (1.0 s).
    let h = harness::daemon_header(9);
    let addr = SocketAddr::from(([127, 0, 0, 1], 15_008));
    let at = [me.x - 14.0, me.y, -10.0];
    let t = t + 0.1;
    hover(f, t);
    f.daemon.on_mesh(t, addr, 60, &h, &protocol::state((t * 1e3) as u32, at, [5.0, 0.0, 0.0]));
    let asked: Vec<usize> =
        to_peers(&f.daemon.publish(t)).into_iter().filter(|(_, m)| is_request(m)).flat_map(|(s, _)| s).collect();
    assert_eq!(asked, vec![8]);
    assert_eq!(f.daemon.stats().mesh_needed_peers, 9);
}

#[test]
fn after_a_re_slot_the_new_support_is_asked() {
    let mut d = far_swarm("floppy");
    let f = &mut d[0];
    let (mut asked_5, mut asked_1) = (Vec::new(), Vec::new());
    for k in 0..140 {
        let t = 2.0 + 0.05 * k as f64;
        hover(f, t);
        // Slot 1's daemon is dead: it says nothing from the start.
        f.peers_at_slots_except(N, &[1]);
        f.daemon.control(t);
        let out = f.daemon.publish(t);
        for (slots, _) in to_peers(&out).into_iter().filter(|(_, m)| is_request(m)) {
            match slots[..] {
                [5] => asked_5.push(t),
                [1] => asked_1.push(t),
                _ => {}
            }
        }
    }
    let st = f.daemon.stats();
    assert_eq!(st.reslots, 1, "the survivors fly the ring of 15");
    // In the ring of 15 (slot 1 gone), slot 0's i±4 reaches slot 5; slot 1 is no longer asked.
    let first = asked_5.first().copied().expect("slot 5 asked after the re-slot");
    assert!(first > 2.0 + 5.0, "only after control.reslot_after_s: {first}");
    assert!(asked_1.iter().all(|&t| t < first), "the dead slot is asked no more: {asked_1:?}");
    assert_eq!(st.mesh_needed_peers, 8);
}
