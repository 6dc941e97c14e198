//! Issue 28, item 2, end to end: a real daemon on a signed mesh hears a neighbour's signed
//! reports (real MAVLink 2 frames over loopback UDP, 20 Hz for 10 s) each delayed by a seeded
//! U[0, 200 ms] — the reordering a radio or a router does. Its replay guard must take them all
//! but at most 1 % (the strict "newer than the last" rule refused ~40 %); then a captured frame
//! replayed inside the reorder window and one replayed from below it are both refused.
//! Judged from the daemon's own counters (its stats file).

use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use stencil::config::SwarmFile;
use stencil::mesh::protocol;
use stencil::mesh::wire::{Codec, COMPONENT};

fn unix() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64()
}

fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// xorshift64: the delays are seeded and the same every run.
fn delays(n: usize, mut x: u64) -> Vec<f64> {
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            0.2 * (x % 1_000_001) as f64 / 1e6
        })
        .collect()
}

#[test]
fn a_signed_daemon_takes_reordered_reports_and_refuses_replays_inside_and_below_the_window() {
    let dir = tempfile::tempdir().unwrap();
    let stencil = env!("CARGO_BIN_EXE_stencil");
    assert!(Command::new(stencil)
        .arg("keygen")
        .arg("--out")
        .arg(dir.path().join("swarm.key"))
        .output()
        .unwrap()
        .status
        .success());
    let base = std::fs::read_to_string(repo("configs/demo-ring16.toml")).unwrap();
    let swarm = dir.path().join("swarm.toml");
    std::fs::write(&swarm, base.replacen("[mesh]\n", "[mesh]\nkey_file = \"swarm.key\"\n", 1)).unwrap();
    let (file, _) = SwarmFile::open(&swarm).unwrap();
    let key = file.mesh_key().unwrap().expect("signed");

    let port = free_udp_port();
    let stats = dir.path().join("stats.json");
    let mut daemon = Command::new(stencil)
        .env("RUST_LOG", "warn")
        .args(["daemon", "--slot", "0", "--duration", "14"])
        .args(["--fcu-link", &format!("udpin:127.0.0.1:{}", free_udp_port())])
        .args(["--mesh-bind", &format!("127.0.0.1:{port}")])
        .arg("--state-dir")
        .arg(dir.path())
        .arg("--stats")
        .arg(&stats)
        .arg("--config")
        .arg(&swarm)
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(800));

    // Slot 1's reports (system id 2), stamped when "sent" and delivered after their delay.
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let to = ("127.0.0.1", port);
    let mut neighbour = Codec::new(2, COMPONENT, Some(key));
    let n = 200;
    let delay = delays(n, 0x9e37_79b9_7f4a_7c15);
    let t0 = unix() + 0.1;
    let mut frames: Vec<(f64, Vec<u8>)> = (0..n)
        .map(|i| {
            let sent = t0 + 0.05 * i as f64;
            let msg = protocol::state(1000 + 50 * i as u32, [0.0, 1.0, -10.0], [0.0; 3]);
            (sent + delay[i], neighbour.encode(sent, &msg))
        })
        .collect();
    let reordered = frames.windows(2).filter(|w| w[1].0 < w[0].0).count();
    frames.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (at, f) in &frames {
        let wait = at - unix();
        if wait > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(wait));
        }
        sock.send_to(f, to).unwrap();
    }
    // Replays: the last-delivered frame again (inside the window), and one sent 2 s before the
    // newest (below it; its signature and timestamp are still genuine).
    std::thread::sleep(Duration::from_millis(300));
    sock.send_to(&frames[n - 1].1, to).unwrap();
    sock.send_to(&frames[n - 41].1, to).unwrap();

    let deadline = Instant::now() + Duration::from_secs(20);
    let status = loop {
        if let Some(s) = daemon.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "the daemon did not end after its --duration");
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(status.success(), "daemon: {status}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let refused = s["mesh_signature_refused"].as_u64().unwrap();
    let heard = s["mesh_in"].as_u64().unwrap();
    eprintln!("{n} signed reports, {reordered} overtaken by the next; the daemon heard {heard}, refused {refused} (2 replays)");
    assert!(reordered > n / 10, "the delays reorder: {reordered}");
    // The two replays are refused; of the reordered reports at most 1 % is.
    assert!(refused >= 2, "a replay was taken: refused {refused}");
    let lost = refused - 2;
    assert!((lost as f64) <= 0.01 * n as f64, "the guard refused {lost} of {n} reordered reports");
    assert_eq!(heard, n as u64 - lost, "every report not refused was taken, none twice");
}
