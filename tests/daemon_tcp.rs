//! End to end, real processes: one `stencil daemon` flying a `stencil-sim run` ArduPilot vehicle
//! over TCP (`tcpout:`), as a companion connects to ArduPilot SITL's SERIAL0 on 5760 + 10·i:
//! arm, take off, form up, land to landed and disarmed. Loopback only, ephemeral ports, bounded
//! waits.

mod rig;

use std::time::{Duration, Instant};

use rig::solo::Solo;

#[test]
fn a_daemon_flies_the_emulated_ardupilot_over_tcp() {
    let sim_toml = |_: &std::path::Path| {
        "vehicles = 1\nspacing = 0.0\n[autopilot]\nflavour = \"ardupilot\"\nreadiness_delay = 1.0\n\
         [endpoints]\nonboard_transport = \"tcp\"\nonboard_bind = \"127.0.0.1\"\nonboard_port = 0\n\
         onboard_remote_port = 0\ngcs = false\n"
            .to_string()
    };
    let solo = Solo::start("tcp", sim_toml, (100, 90), |_, port| format!("tcpout:127.0.0.1:{port}"));
    solo.form_up();
    let t0 = Instant::now();
    solo.cmd("land", Duration::from_secs(10));
    solo.wait("idle", Duration::from_secs(40));
    let s = solo.stats();
    assert_eq!(s["fcu_link_losses"], 0, "{s}");
    let log = std::fs::read_to_string(solo.dir.join("daemon.log")).unwrap_or_default();
    assert!(!log.contains("giving up"), "the landing was followed to the end");
    eprintln!("over TCP: landed and disarmed {:.1} s after `land`", t0.elapsed().as_secs_f64());
}
