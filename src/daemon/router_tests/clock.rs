//! The router's side of `fcu.clock = "autopilot"`: whose frames set the daemon's time, and an
//! autopilot restart (its time gone back) that resets the session.

use super::*;
use crate::daemon::clock::Source as TimeSource;
use crate::daemon::harness::{fcu_heartbeat, local_position, FCU_ADDR, PX4_HOLD};

fn own_header(f: &Flying) -> MavHeader {
    MavHeader { system_id: f.daemon.sysid() as u32, component_id: 1, sequence: 0 }
}

#[test]
fn only_the_locked_autopilots_positions_and_system_time_carry_its_time() {
    let f = flying("floppy", N, 0);
    let fcu = Some(SocketAddr::from(FCU_ADDR));
    let h = own_header(&f);
    let lpn = local_position(2_020, 0.0, 0.0, -10.0);
    assert_eq!(f.daemon.autopilot_time(fcu, &h, &lpn), Some((2_020, TimeSource::Position)));
    let st = apm::MavMessage::SYSTEM_TIME(apm::SYSTEM_TIME_DATA { time_boot_ms: 2_500, time_unix_usec: 0 });
    assert_eq!(f.daemon.autopilot_time(fcu, &h, &st), Some((2_500, TimeSource::SystemTime)));
    let elsewhere = Some(SocketAddr::from(([127, 0, 0, 1], 14_999)));
    assert_eq!(f.daemon.autopilot_time(elsewhere, &h, &lpn), None, "another address: not the locked autopilot");
    let other = MavHeader { system_id: 99, ..h };
    assert_eq!(f.daemon.autopilot_time(fcu, &other, &lpn), None, "another system");
    assert_eq!(f.daemon.autopilot_time(fcu, &h, &fcu_heartbeat(true, PX4_HOLD)), None, "no time in a HEARTBEAT");
}

#[test]
fn a_restarted_autopilot_resets_the_session_and_its_new_positions_are_taken() {
    let mut f = flying("floppy", N, 0);
    let me = Pattern::ring(N, harness::RADIUS).unwrap().points()[0];
    f.t = 2.02;
    f.fcu(&local_position(2_020, me.x as f32, me.y as f32, -10.0));
    assert!(!f.daemon.control(f.t).is_empty(), "streaming before the restart");
    // Without the restart, the rebooted autopilot's positions look like time going backwards.
    f.daemon.autopilot_restarted(f.t);
    assert_eq!(f.daemon.phase(), Phase::Hovering, "the formation flight waits to rejoin");
    assert!(f.daemon.control(f.t).is_empty(), "no setpoints from a session that restarted");
    f.t = 2.5;
    f.fcu(&fcu_heartbeat(true, PX4_HOLD));
    let (_, taken) = f.daemon.on_fcu(
        f.t,
        Some(SocketAddr::from(FCU_ADDR)),
        &own_header(&f),
        &local_position(300, me.x as f32, me.y as f32, -10.0),
    );
    assert!(taken, "the new boot's position is taken");
    let st = f.daemon.stats();
    assert_eq!((st.fcu_rejected_positions, st.fcu_reconnects, st.fcu_link_losses), (0, 1, 1));
}
