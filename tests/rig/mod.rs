//! The end-to-end rig shared by the daemon tests: `stencil-sim run` with N PX4-flavour
//! vehicles and N `stencil daemon` processes on loopback (real UDP, ports reserved here),
//! driven by the real ground tools, judged from the simulator's ground truth. Bounded in time:
//! every wait has a deadline.
#![allow(dead_code)]

pub mod demo;
pub mod pymavlink;
pub mod solo;
pub mod wait;

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use stencil::formation::{Ghosts, Model, Point, Swarm};

pub const N: usize = 8;
pub const RADIUS: f64 = 8.0;
pub const SIGMA_POS: f64 = 0.02;

/// One flight at a time within a test file: each is N daemons and a simulator, and two cores
/// running three at once starve their links (the rig's waits are bounded, not endless).
pub fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static ONE: std::sync::Mutex<()> = std::sync::Mutex::new(());
    ONE.lock().unwrap_or_else(|e| e.into_inner())
}

pub struct Procs(pub Vec<Child>);
impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

pub fn bins() -> (PathBuf, PathBuf) {
    let stencil = PathBuf::from(env!("CARGO_BIN_EXE_stencil"));
    let sim = stencil.with_file_name("stencil-sim");
    assert!(
        sim.exists(),
        "{} is missing: run the tests with `cargo test --workspace --release`, which builds it",
        sim.display()
    );
    (stencil, sim)
}

pub fn swarm_toml(mesh: &[u16], signing: &str) -> String {
    let peers: Vec<String> = mesh.iter().map(|p| format!("\"127.0.0.1:{p}\"")).collect();
    let mesh = format!("bind = \"127.0.0.1:{}\"\nsend_to = [{}]\n{signing}", mesh[0], peers.join(", "));
    swarm_file(N, -0.3, &mesh, "")
}

/// The swarm file of a rig: a ring of `bots` on [`RADIUS`], Model A's gain `floppy_h_x`, the
/// `[mesh]` section's body `mesh`, and `control` added to the `[control]` section.
pub fn swarm_file(bots: usize, floppy_h_x: f64, mesh: &str, control: &str) -> String {
    format!(
        "[swarm]\nmodel = \"floppy\"\n[pattern]\nshape = \"ring\"\nbots = {bots}\nradius = {RADIUS}\n[floppy]\nh_x = {floppy_h_x}\n\
         [rigid]\nh_x = -0.3\n[limits]\nmax_horizontal_accel = 3.0\naltitude = 6.0\ngeofence_radius = 200.0\n\
         [mesh]\n{mesh}[control]\nmass_kg = 1.0\ndamping = {{ floppy = 0.5, rigid = 0.5 }}\n{control}\
         [fcu]\nlink = \"udpin:127.0.0.1:14540\"\nheartbeat_timeout_s = 3.0\n\
         swarm_origin = {{ lat = 47.397742, lon = 8.545594, alt = 488.0 }}\n"
    )
}

/// The simulator's `[autopilot]` section of the PX4 rig.
pub const PX4_AUTOPILOT: &str =
    "[autopilot]\nflavour = \"px4\"\nreadiness_delay = 1.0\n[autopilot.params]\nCOM_OF_LOSS_T = 1.0\nCOM_OBL_RC_ACT = 5\n";

pub fn sim_toml(truth: &Path) -> String {
    sim_toml_with(truth, PX4_AUTOPILOT, false)
}

/// The simulator's autopilot flavour in a rig.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flavour {
    Px4,
    Ardupilot,
}

impl Flavour {
    /// The simulator's `[autopilot]` section of this flavour's rig.
    pub fn section(self) -> &'static str {
        match self {
            Flavour::Px4 => PX4_AUTOPILOT,
            Flavour::Ardupilot => {
                "[autopilot]\nflavour = \"ardupilot\"\nreadiness_delay = 1.0\n[autopilot.params]\nGUID_TIMEOUT = 1.0\n"
            }
        }
    }
}

/// The simulator's config with `autopilot` as its `[autopilot]` section (and subsections) and,
/// with `gcs`, each vehicle's GCS link on an ephemeral loopback port that answers whoever spoke
/// last (no fixed remote).
pub fn sim_toml_with(truth: &Path, autopilot: &str, gcs: bool) -> String {
    let gcs =
        if gcs { "gcs = true\ngcs_bind = \"127.0.0.1\"\ngcs_port = 0\ngcs_remote_port = 0\n" } else { "gcs = false\n" };
    sim_file(N, truth, autopilot, "127.0.0.1", gcs)
}

/// The simulator's config of a rig: `vehicles` in uniform wind, `autopilot` as the
/// `[autopilot]` section, the onboard links on ephemeral ports of `bind`, `gcs` the GCS lines.
pub fn sim_file(vehicles: usize, truth: &Path, autopilot: &str, bind: &str, gcs: &str) -> String {
    // Vehicles spawn 5 m apart, each with its own home and local frame: the daemons place their
    // local frames in the swarm frame from HOME_POSITION and the swarm origin.
    format!(
        "vehicles = {vehicles}\nspacing = 5.0\n{autopilot}[estimate]\nsigma_pos = {SIGMA_POS}\nsigma_vel = 0.02\n\
         [wind]\nkind = \"uniform\"\nvelocity = [0.5, 0.0]\n[endpoints]\nonboard_bind = \"{bind}\"\n\
         onboard_port = 0\nonboard_remote_port = 0\n{gcs}[truth]\npath = {truth:?}\nrate_hz = 10.0\n"
    )
}

/// What a flight writes into its folder `dir`: each daemon's stats file, the simulator's
/// ground truth of `n` vehicles.
pub fn stats_in(dir: &Path, i: usize) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(format!("stats-{i}.json"))).unwrap_or_default())
        .unwrap_or_default()
}

/// The ground truth's samples of all `n` vehicles in `dir`: (t, horizontal positions in slot order).
pub fn truth_in(dir: &Path, n: usize) -> Vec<(f64, Vec<Point<2>>)> {
    std::fs::read_to_string(dir.join("truth.jsonl"))
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v["kind"] == "state" && v["vehicles"].as_array().is_some_and(|a| a.len() == n))
        .map(|v| {
            let mut pos = vec![Point::<2>::zeros(); n];
            for veh in v["vehicles"].as_array().unwrap() {
                let id = veh["id"].as_u64().unwrap() as usize;
                pos[id - 1] = Point::<2>::new(veh["pos"][0].as_f64().unwrap(), veh["pos"][1].as_f64().unwrap());
            }
            (v["t"].as_f64().unwrap(), pos)
        })
        .collect()
}

/// Whether every one of `slots` in `dir` reports `phase` within `deadline` (looked at every 200 ms).
pub fn phase_reached(dir: &Path, slots: &[usize], phase: &str, deadline: Duration) -> bool {
    let all_there = |s: &Vec<serde_json::Value>| s.iter().all(|v| v["phase"] == phase);
    all_there(&wait::until(deadline, wait::POLL, || slots.iter().map(|&i| stats_in(dir, i)).collect(), all_there))
}

/// `cmd` (the simulator, or a command that runs it) with `run --duration SECS` on `dir`/sim.toml,
/// its log in `dir`/sim.log; returns it and the endpoints line it prints once bound.
pub fn run_sim(cmd: Command, dir: &Path, secs: u32) -> (Child, serde_json::Value) {
    run_sim_with(cmd, dir, secs, &[])
}

/// As [`run_sim`], with `args` added to `run`'s.
pub fn run_sim_with(mut cmd: Command, dir: &Path, secs: u32, args: &[&str]) -> (Child, serde_json::Value) {
    let mut s = cmd
        .args(["run", "--duration", &secs.to_string()])
        .args(args)
        .arg("--config")
        .arg(dir.join("sim.toml"))
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(dir.join("sim.log")).unwrap())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(s.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let eps = serde_json::from_str(&line).unwrap_or_else(|e| panic!("the simulator's endpoints line {line:?}: {e}"));
    (s, eps)
}

/// What a rig flies beyond the defaults ([`Rig::start_extra`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct Extra<'a> {
    /// Lines added to the swarm file's `[fcu]` section.
    pub fcu: &'a str,
    /// Options added to `stencil-sim run`'s.
    pub sim_args: &'a [&'a str],
    /// The simulator's `--duration`, simulated s (default 170: the daemons stop after 160 wall s).
    pub sim_s: Option<u32>,
}

pub struct Rig {
    pub stencil: PathBuf,
    pub dir: PathBuf,
    pub swarm: PathBuf,
    pub mesh: Vec<u16>,
    pub procs: Procs,
    /// Each daemon's command line (to restart one).
    pub daemon_args: Vec<Vec<String>>,
    /// Each vehicle's GCS link (the autopilot's second MAVLink link), when the rig has them.
    pub gcs: Vec<SocketAddr>,
}

impl Rig {
    /// Starts the simulator and N daemons; `signed`: make a key with `stencil keygen` and fly
    /// a signed mesh (state in the rig's folder).
    pub fn start(name: &str, signed: bool) -> Self {
        Self::start_with(name, signed, PX4_AUTOPILOT, false)
    }

    /// As [`Self::start`], with `autopilot` as the simulator's `[autopilot]` section and, with
    /// `gcs`, GCS links on the vehicles.
    pub fn start_with(name: &str, signed: bool, autopilot: &str, gcs: bool) -> Self {
        Self::start_extra(name, signed, autopilot, gcs, Extra::default())
    }

    /// As [`Self::start_with`], with [`Extra`] lines and simulator options.
    pub fn start_extra(name: &str, signed: bool, autopilot: &str, gcs: bool, extra: Extra) -> Self {
        let (stencil, sim) = bins();
        let dir = std::env::temp_dir().join(format!("stencil-e2e-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let socks: Vec<UdpSocket> = (0..N).map(|_| UdpSocket::bind("127.0.0.1:0").unwrap()).collect();
        let mesh: Vec<u16> = socks.iter().map(|s| s.local_addr().unwrap().port()).collect();
        drop(socks);
        let swarm = dir.join("swarm.toml");
        let signing = if signed {
            let key = dir.join("swarm.key");
            let _ = std::fs::remove_file(&key);
            let ok = Command::new(&stencil).arg("keygen").arg("--out").arg(&key).status().unwrap().success();
            assert!(ok, "stencil keygen failed");
            format!("key_file = \"swarm.key\"\nstate_dir = {:?}\n", dir.join("state"))
        } else {
            String::new()
        };
        // `[fcu]` is the swarm file's last section: the extra lines go into it.
        std::fs::write(&swarm, swarm_toml(&mesh, &signing) + extra.fcu).unwrap();
        std::fs::write(dir.join("sim.toml"), sim_toml_with(&dir.join("truth.jsonl"), autopilot, gcs)).unwrap();
        let (s, eps) = run_sim_with(Command::new(&sim), &dir, extra.sim_s.unwrap_or(170), extra.sim_args);
        let ports: Vec<u16> = eps["endpoints"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["onboard"].as_str().unwrap().rsplit(':').next().unwrap().parse().unwrap())
            .collect();
        let gcs: Vec<SocketAddr> = eps["endpoints"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|e| e["gcs"].as_str().map(|a| a.parse().unwrap()))
            .collect();
        let mut rig = Rig { stencil, dir, swarm, mesh, procs: Procs(vec![s]), daemon_args: Vec::new(), gcs };
        for (i, p) in ports.iter().enumerate() {
            let args: Vec<String> = [
                "daemon",
                "--slot",
                &i.to_string(),
                "--duration",
                "160",
                "--fcu-link",
                &format!("udpout:127.0.0.1:{p}"),
                "--mesh-bind",
                &format!("127.0.0.1:{}", rig.mesh[i]),
            ]
            .iter()
            .map(|s| s.to_string())
            .collect();
            rig.daemon_args.push(args);
            let c = rig.spawn_daemon(i, 0);
            rig.procs.0.push(c);
        }
        rig
    }

    /// Starts daemon `i` (its `run`-th start: a fresh log file).
    pub fn spawn_daemon(&self, i: usize, run: usize) -> Child {
        let log = self.dir.join(if run == 0 { format!("daemon-{i}.log") } else { format!("daemon-{i}.{run}.log") });
        Command::new(&self.stencil)
            .args(&self.daemon_args[i])
            .arg("--stats")
            .arg(self.dir.join(format!("stats-{i}.json")))
            .arg("--config")
            .arg(&self.swarm)
            .env("RUST_LOG", "info")
            .stderr(std::fs::File::create(log).unwrap())
            .spawn()
            .unwrap()
    }

    /// Daemon `i`'s autopilot-link socket (from its start-up log line).
    pub fn fcu_local(&self, i: usize) -> SocketAddr {
        let t0 = Instant::now();
        loop {
            let log = std::fs::read_to_string(self.dir.join(format!("daemon-{i}.log"))).unwrap_or_default();
            if let Some(rest) = log.split("fcu_local=Some(").nth(1) {
                return rest.split(')').next().unwrap().parse().unwrap();
            }
            assert!(t0.elapsed() < Duration::from_secs(10), "daemon {i} never logged its link address");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    pub fn cli(&self, args: &[&str]) -> (bool, String) {
        let o = Command::new(&self.stencil).args(args).arg("--config").arg(&self.swarm).output().unwrap();
        (o.status.success(), String::from_utf8_lossy(&o.stdout).into_owned())
    }

    pub fn swarm_cmd(&self, cmd: &str, deadline: Duration) {
        let t0 = Instant::now();
        loop {
            let (ok, out) = self.cli(&["swarm", cmd, "--no-wait", "--timeout", "2"]);
            if ok {
                return;
            }
            assert!(t0.elapsed() < deadline, "stencil swarm {cmd} not accepted by all: {out}");
        }
    }

    pub fn stats(&self, i: usize) -> serde_json::Value {
        stats_in(&self.dir, i)
    }

    pub fn wait_phase(&self, slots: &[usize], phase: &str, deadline: Duration) {
        if !phase_reached(&self.dir, slots, phase, deadline) {
            let behind: Vec<usize> = slots.iter().copied().filter(|&i| self.stats(i)["phase"] != phase).collect();
            panic!("slots {behind:?} did not reach {phase} in {deadline:?}");
        }
    }

    /// The operator's sequence up to the formation: arm, take off, hover, start, formation.
    pub fn to_formation(&self) {
        let all: Vec<usize> = (0..N).collect();
        self.swarm_cmd("arm", Duration::from_secs(15));
        self.swarm_cmd("takeoff", Duration::from_secs(10));
        self.wait_phase(&all, "hovering", Duration::from_secs(30));
        self.swarm_cmd("start", Duration::from_secs(10));
        self.wait_phase(&all, "formation", Duration::from_secs(45));
    }

    /// Ground-truth samples (t, horizontal positions in slot order).
    pub fn truth(&self) -> Vec<(f64, Vec<Point<2>>)> {
        truth_in(&self.dir, N)
    }

    pub fn sim_time(&self) -> f64 {
        self.truth().last().map_or(0.0, |s| s.0)
    }

    /// Lets the swarm fly `secs` of the simulator's time (bounded: 4× that of wall time and
    /// 10 s more); returns the simulator time reached.
    pub fn fly_for(&self, secs: f64) -> f64 {
        let t = self.sim_time() + secs;
        wait::clock_reaches(t, Duration::from_secs_f64(4.0 * secs + 10.0), || self.sim_time())
    }

    /// Every daemon's stats once `done` holds for all of them, or after `deadline` (the last
    /// read: the caller's assertions say what was missing).
    pub fn stats_when(
        &self,
        deadline: Duration,
        done: impl Fn(usize, &serde_json::Value) -> bool,
    ) -> Vec<serde_json::Value> {
        wait::until(
            deadline,
            wait::POLL,
            || (0..N).map(|i| self.stats(i)).collect::<Vec<_>>(),
            |s| s.iter().enumerate().all(|(i, v)| done(i, v)),
        )
    }
}

pub fn x_of(s: &Swarm<2>, model: Model, pos: &[Point<2>]) -> f64 {
    let f = s.formation(model);
    let g = match model {
        Model::Floppy => Vec::new(),
        Model::Rigid => Ghosts::fit(f.reference(), f.ghost_reference(), pos).positions,
    };
    f.total_non_affinity(pos, &g) / pos.len() as f64
}

pub fn tangled(pos: &[Point<2>]) -> bool {
    let c: Point<2> = pos.iter().sum::<Point<2>>() / pos.len() as f64;
    let mut o: Vec<(f64, usize)> = pos.iter().enumerate().map(|(i, p)| ((p.y - c.y).atan2(p.x - c.x), i)).collect();
    o.sort_by(|a, b| a.0.total_cmp(&b.0));
    (0..o.len()).any(|k| o[(k + 1) % o.len()].1 != (o[k].1 + 1) % o.len())
}

/// Mean X and whether any sample tangled, over [t0, t1].
pub fn judge(s: &Swarm<2>, model: Model, truth: &[(f64, Vec<Point<2>>)], t0: f64, t1: f64) -> (f64, f64, bool) {
    let w: Vec<&(f64, Vec<Point<2>>)> = truth.iter().filter(|(t, _)| *t >= t0 && *t <= t1).collect();
    assert!(w.len() >= 5, "too few ground-truth samples in [{t0}, {t1}]");
    let xs: Vec<f64> = w.iter().map(|(_, p)| x_of(s, model, p)).collect();
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    let max = xs.iter().fold(0.0f64, |m, x| m.max(*x));
    (mean, max, w.iter().any(|(_, p)| tangled(p)))
}

pub fn send_raw(to: u16, bytes: &[u8]) {
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    s.send_to(bytes, ("127.0.0.1", to)).unwrap();
}

/// A ground station's HEARTBEAT (what QGroundControl sends: the autopilots learn its route).
pub fn gcs_heartbeat() -> mavlink::dialects::ardupilotmega::MavMessage {
    use mavlink::dialects::ardupilotmega as apm;
    apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: apm::MavType::MAV_TYPE_GCS,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: apm::MavModeFlag::empty(),
        system_status: apm::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}
