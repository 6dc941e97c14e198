//! End to end, real processes: one `stencil daemon` flying a `stencil-sim run` PX4 vehicle
//! through a UDP relay that this test can cut. A lost autopilot link must leave the vehicle to
//! the autopilot's own failsafe (offboard loss → Hold, in the ground truth); the daemon must
//! reconnect by itself and, the drone still airborne and holding, rejoin the formation without
//! a new `start` (issue 11, item 3). Loopback only, ephemeral ports, bounded waits.

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

struct Procs(Vec<Child>);
impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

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
    let stencil = PathBuf::from(env!("CARGO_BIN_EXE_stencil"));
    let sim_bin = stencil.with_file_name("stencil-sim");
    assert!(sim_bin.exists(), "{} is missing: `cargo test --workspace --release` builds it", sim_bin.display());
    let dir = std::env::temp_dir().join(format!("stencil-e2e-link-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let truth = dir.join("truth.jsonl");
    std::fs::write(
        dir.join("sim.toml"),
        format!(
            "vehicles = 1\nspacing = 0.0\n[autopilot]\nflavour = \"px4\"\nreadiness_delay = 1.0\n\
             [autopilot.params]\nCOM_OF_LOSS_T = 1.0\n[endpoints]\nonboard_bind = \"127.0.0.1\"\nonboard_port = 0\n\
             onboard_remote_port = 0\ngcs = false\n[truth]\npath = {truth:?}\nrate_hz = 10.0\n"
        ),
    )
    .unwrap();
    let mesh = UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let swarm = dir.join("swarm.toml");
    std::fs::write(
        &swarm,
        format!(
            "[swarm]\nmodel = \"floppy\"\n[pattern]\nshape = \"ring\"\nbots = 8\nradius = 6.0\n[floppy]\nh_x = -0.3\n\
             [rigid]\nh_x = -0.1\n[limits]\nmax_horizontal_accel = 3.0\naltitude = 4.0\ngeofence_radius = 100.0\n\
             [mesh]\nbind = \"127.0.0.1:{mesh}\"\nsend_to = [\"127.0.0.1:{mesh}\"]\n[control]\nmass_kg = 1.0\n\
             [fcu]\nlink = \"udpin:127.0.0.1:14540\"\nheartbeat_timeout_s = 2.0\n"
        ),
    )
    .unwrap();
    let mut s = Command::new(&sim_bin)
        .args(["run", "--duration", "110", "--config"])
        .arg(dir.join("sim.toml"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(s.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let eps: serde_json::Value = serde_json::from_str(&line).unwrap();
    let port: u16 = eps["endpoints"][0]["onboard"].as_str().unwrap().rsplit(':').next().unwrap().parse().unwrap();
    let up = Arc::new(AtomicBool::new(true));
    let relay_port = relay(format!("127.0.0.1:{port}").parse().unwrap(), up.clone());
    let stats_path = dir.join("stats.json");
    let d = Command::new(&stencil)
        .args(["daemon", "--duration", "100", "--fcu-link", &format!("udpout:127.0.0.1:{relay_port}")])
        .arg("--stats")
        .arg(&stats_path)
        .arg("--config")
        .arg(&swarm)
        .env("RUST_LOG", "info")
        .stderr(std::fs::File::create(dir.join("daemon.log")).unwrap())
        .spawn()
        .unwrap();
    let _procs = Procs(vec![s, d]);
    let stats = || -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(&stats_path).unwrap_or_default()).unwrap_or_default()
    };
    let cmd = |c: &str, deadline: Duration| {
        let t0 = Instant::now();
        loop {
            let o =
                Command::new(&stencil).args(["swarm", c, "--timeout", "2", "--config"]).arg(&swarm).output().unwrap();
            // One daemon of the ring's 8 slots flies here: one acceptance is everyone.
            if String::from_utf8_lossy(&o.stdout).contains("\"accepted\":1,") {
                return;
            }
            assert!(t0.elapsed() < deadline, "`stencil swarm {c}` not accepted");
        }
    };
    let wait = |phase: &str, deadline: Duration| {
        let t0 = Instant::now();
        while stats()["phase"] != phase {
            assert!(t0.elapsed() < deadline, "not {phase} within {deadline:?}: {}", stats());
            std::thread::sleep(Duration::from_millis(200));
        }
    };
    cmd("arm", Duration::from_secs(15));
    cmd("takeoff", Duration::from_secs(10));
    wait("hovering", Duration::from_secs(30));
    cmd("start", Duration::from_secs(10));
    wait("formation", Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(1));
    assert_eq!(stats()["fcu_link_losses"], 0);

    // Cut the link for 4 s.
    up.store(false, Ordering::SeqCst);
    std::thread::sleep(Duration::from_secs(4));
    let s = stats();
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
    while stats()["fcu_reconnects"] != 1 {
        assert!(t0.elapsed() < Duration::from_secs(10), "no reconnect: {}", stats());
        std::thread::sleep(Duration::from_millis(200));
    }
    wait("formation", Duration::from_secs(20));
    eprintln!("link restored → formation again in {:.1} s, without `start`", t0.elapsed().as_secs_f64());
    cmd("land", Duration::from_secs(10));
    wait("idle", Duration::from_secs(40));
}
