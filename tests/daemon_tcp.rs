//! End to end, real processes: one `stencil daemon` flying a `stencil-sim run` ArduPilot vehicle
//! over TCP (`tcpout:`), as a companion connects to ArduPilot SITL's SERIAL0 on 5760 + 10·i:
//! arm, take off, form up, land to landed and disarmed. Loopback only, ephemeral ports, bounded
//! waits.

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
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

#[test]
fn a_daemon_flies_the_emulated_ardupilot_over_tcp() {
    let stencil = PathBuf::from(env!("CARGO_BIN_EXE_stencil"));
    let sim_bin = stencil.with_file_name("stencil-sim");
    assert!(sim_bin.exists(), "{} is missing: `cargo test --workspace --release` builds it", sim_bin.display());
    let dir = std::env::temp_dir().join(format!("stencil-e2e-tcp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("sim.toml"),
        "vehicles = 1\nspacing = 0.0\n[autopilot]\nflavour = \"ardupilot\"\nreadiness_delay = 1.0\n\
         [endpoints]\nonboard_transport = \"tcp\"\nonboard_bind = \"127.0.0.1\"\nonboard_port = 0\n\
         onboard_remote_port = 0\ngcs = false\n",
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
        .args(["run", "--duration", "100", "--config"])
        .arg(dir.join("sim.toml"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(s.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let eps: serde_json::Value = serde_json::from_str(&line).unwrap();
    let port: u16 = eps["endpoints"][0]["onboard"].as_str().unwrap().rsplit(':').next().unwrap().parse().unwrap();
    let stats_path = dir.join("stats.json");
    let d = Command::new(&stencil)
        .args(["daemon", "--duration", "90", "--fcu-link", &format!("tcpout:127.0.0.1:{port}")])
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
            let o = Command::new(&stencil)
                .args(["swarm", c, "--no-wait", "--timeout", "2", "--config"])
                .arg(&swarm)
                .output()
                .unwrap();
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
    let t0 = Instant::now();
    cmd("land", Duration::from_secs(10));
    wait("idle", Duration::from_secs(40));
    let s = stats();
    assert_eq!(s["fcu_link_losses"], 0, "{s}");
    let log = std::fs::read_to_string(dir.join("daemon.log")).unwrap_or_default();
    assert!(!log.contains("giving up"), "the landing was followed to the end");
    eprintln!("over TCP: landed and disarmed {:.1} s after `land`", t0.elapsed().as_secs_f64());
}
