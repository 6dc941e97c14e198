//! End to end, real processes: one `stencil daemon` flying a `stencil-sim run` PX4 vehicle
//! through a UDP relay that this test can cut. A lost autopilot link must leave the vehicle to
//! the autopilot's own failsafe (offboard loss → Hold, in the ground truth); the daemon must
//! reconnect by itself and, the drone still airborne and holding, rejoin the formation without
//! a new `start` (issue 11, item 3). Loopback only, ephemeral ports, bounded waits.

mod rig;

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use rig::solo::Solo;
use rig::wait::{until, POLL};

/// Relays datagrams between the daemon and the simulator while `up` is set; drops them otherwise.
fn relay(sim: SocketAddr, up: Arc<AtomicBool>) -> u16 {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
    let port = sock.local_addr().unwrap().port();
    std::thread::spawn(move || {
        let mut daemon: Option<SocketAddr> = None;
        let mut buf = [0u8; 4096];
        let deadline = Instant::now() + Duration::from_secs(120);
        while Instant::now() < deadline {
            let Ok((n, from)) = sock.recv_from(&mut buf) else { continue };
            if !up.load(Ordering::SeqCst) {
                continue;
            }
            if from == sim {
                if let Some(d) = daemon {
                    let _ = sock.send_to(&buf[..n], d);
                }
            } else {
                daemon = Some(from);
                let _ = sock.send_to(&buf[..n], sim);
            }
        }
    });
    port
}

#[test]
fn a_lost_autopilot_link_leaves_the_failsafe_to_the_autopilot_and_the_drone_rejoins_when_it_is_back() {
    let sim_toml = |dir: &std::path::Path| {
        format!(
            "vehicles = 1\nspacing = 0.0\n[autopilot]\nflavour = \"px4\"\nreadiness_delay = 1.0\n\
             [autopilot.params]\nCOM_OF_LOSS_T = 1.0\nCOM_OBL_RC_ACT = 5\n[endpoints]\nonboard_bind = \"127.0.0.1\"\nonboard_port = 0\n\
             onboard_remote_port = 0\ngcs = false\n[truth]\npath = {:?}\nrate_hz = 10.0\n",
            dir.join("truth.jsonl")
        )
    };
    let up = Arc::new(AtomicBool::new(true));
    let relay_to = |_: &std::path::Path, port: u16| {
        let relay_port = relay(format!("127.0.0.1:{port}").parse().unwrap(), up.clone());
        format!("udpout:127.0.0.1:{relay_port}")
    };
    let solo = Solo::start("link", sim_toml, (110, 100), relay_to);
    let truth = solo.dir.join("truth.jsonl");
    let stats = || solo.stats();
    solo.form_up();
    // "No loss while the link is up" is a claim about a span of time: the window is the check.
    std::thread::sleep(Duration::from_secs(1));
    assert_eq!(stats()["fcu_link_losses"], 0);

    // Cut the link until the daemon has noticed and the autopilot's failsafe acted (bounded).
    up.store(false, Ordering::SeqCst);
    let failsafe =
        || std::fs::read_to_string(&truth).unwrap_or_default().lines().any(|l| l.contains("\"offboard_loss\""));
    let s = until(Duration::from_secs(15), POLL, stats, |s| {
        s["fcu_link_losses"] == 1 && s["phase"] == "hovering" && failsafe()
    });
    assert_eq!(s["fcu_link_losses"], 1, "the daemon did not notice the lost link: {s}");
    assert_eq!(s["phase"], "hovering", "without its autopilot the daemon stops streaming: {s}");
    let text = std::fs::read_to_string(&truth).unwrap();
    assert!(
        text.lines().any(|l| l.contains("\"offboard_loss\"")),
        "the autopilot's own failsafe (offboard loss → Hold) did not act"
    );

    // Restore it: the daemon reconnects and rejoins the formation by itself (no `start`).
    up.store(true, Ordering::SeqCst);
    let t0 = Instant::now();
    let s = until(Duration::from_secs(10), POLL, stats, |s| s["fcu_reconnects"] == 1);
    assert_eq!(s["fcu_reconnects"], 1, "no reconnect: {s}");
    solo.wait("formation", Duration::from_secs(20));
    eprintln!("link restored → formation again in {:.1} s, without `start`", t0.elapsed().as_secs_f64());
    solo.cmd("land", Duration::from_secs(10));
    solo.wait("idle", Duration::from_secs(40));
}
