//! One `stencil daemon` flying one `stencil-sim run` vehicle (the autopilot-link tests): slot 0
//! of a ring of 8 whose other slots never fly, so one acceptance is everyone's. Loopback only,
//! ephemeral ports, every wait bounded.

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::{bins, wait, Procs};

pub struct Solo {
    pub stencil: PathBuf,
    pub dir: PathBuf,
    pub swarm: PathBuf,
    pub stats_path: PathBuf,
    pub procs: Procs,
    /// The vehicle's GCS link (its second MAVLink link), when the simulator's config has one.
    pub gcs: Option<SocketAddr>,
}

/// The swarm file of the solo rig: a ring of 8 meshing with itself on `mesh`.
fn swarm_toml(mesh: u16) -> String {
    format!(
        "[swarm]\nmodel = \"floppy\"\n[pattern]\nshape = \"ring\"\nbots = 8\nradius = 6.0\n[floppy]\nh_x = -0.3\n\
         [rigid]\nh_x = -0.1\n[limits]\nmax_horizontal_accel = 3.0\naltitude = 4.0\ngeofence_radius = 100.0\n\
         [mesh]\nbind = \"127.0.0.1:{mesh}\"\nsend_to = [\"127.0.0.1:{mesh}\"]\n[control]\nmass_kg = 1.0\n\
         [fcu]\nlink = \"udpin:127.0.0.1:14540\"\nheartbeat_timeout_s = 2.0\n"
    )
}

impl Solo {
    /// Starts the simulator with the config `sim_toml(dir)` for `sim_s` seconds, then the daemon
    /// for `daemon_s` on the link `link(dir, port)` names for the vehicle's onboard `port`.
    pub fn start(
        name: &str,
        sim_toml: impl FnOnce(&Path) -> String,
        (sim_s, daemon_s): (u32, u32),
        link: impl FnOnce(&Path, u16) -> String,
    ) -> Self {
        let (stencil, sim_bin) = bins();
        let dir = std::env::temp_dir().join(format!("stencil-e2e-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("sim.toml"), sim_toml(&dir)).unwrap();
        let mesh = UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let swarm = dir.join("swarm.toml");
        std::fs::write(&swarm, swarm_toml(mesh)).unwrap();
        let mut s = Command::new(&sim_bin)
            .args(["run", "--duration", &sim_s.to_string(), "--config"])
            .arg(dir.join("sim.toml"))
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(s.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let eps: serde_json::Value = serde_json::from_str(&line).unwrap();
        let port: u16 = eps["endpoints"][0]["onboard"].as_str().unwrap().rsplit(':').next().unwrap().parse().unwrap();
        let gcs = eps["endpoints"][0]["gcs"].as_str().map(|a| a.parse().unwrap());
        let mut procs = Procs(vec![s]);
        let stats_path = dir.join("stats.json");
        let d = Command::new(&stencil)
            .args(["daemon", "--duration", &daemon_s.to_string(), "--fcu-link", &link(&dir, port)])
            .arg("--stats")
            .arg(&stats_path)
            .arg("--config")
            .arg(&swarm)
            .env("RUST_LOG", "info")
            .stderr(std::fs::File::create(dir.join("daemon.log")).unwrap())
            .spawn()
            .unwrap();
        procs.0.push(d);
        Solo { stencil, dir, swarm, stats_path, procs, gcs }
    }

    pub fn stats(&self) -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(&self.stats_path).unwrap_or_default()).unwrap_or_default()
    }

    /// `stencil swarm CMD --no-wait` until the daemon accepts it (bounded).
    pub fn cmd(&self, c: &str, deadline: Duration) {
        let t0 = Instant::now();
        loop {
            let o = Command::new(&self.stencil)
                .args(["swarm", c, "--no-wait", "--timeout", "2", "--config"])
                .arg(&self.swarm)
                .output()
                .unwrap();
            // One daemon of the ring's 8 slots flies here: one acceptance is everyone.
            if String::from_utf8_lossy(&o.stdout).contains("\"accepted\":1,") {
                return;
            }
            assert!(t0.elapsed() < deadline, "`stencil swarm {c}` not accepted");
        }
    }

    /// Waits for the daemon's phase to be `phase` (bounded).
    pub fn wait(&self, phase: &str, deadline: Duration) {
        let s = wait::until(deadline, wait::POLL, || self.stats(), |s| s["phase"] == phase);
        assert_eq!(s["phase"], phase, "not {phase} within {deadline:?}: {s}");
    }

    /// Arm, take off, hover, start: in formation.
    pub fn form_up(&self) {
        self.cmd("arm", Duration::from_secs(15));
        self.cmd("takeoff", Duration::from_secs(10));
        self.wait("hovering", Duration::from_secs(30));
        self.cmd("start", Duration::from_secs(10));
        self.wait("formation", Duration::from_secs(30));
    }
}
