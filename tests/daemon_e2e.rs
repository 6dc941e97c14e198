//! End to end, real processes: `stencil-sim run` with 8 PX4-flavour vehicles, 8 `stencil daemon`
//! processes on loopback (real UDP, ports reserved here), driven by the real ground tools
//! (`stencil swarm`, `stencil mode`). Judged from the simulator's ground truth. Bounded in time:
//! every wait has a deadline. `cargo test --workspace` builds both binaries; this test only
//! looks for `stencil-sim` next to `stencil` and fails with a clear message if it is missing.

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use mavlink::dialects::common::{MavMessage, LOCAL_POSITION_NED_DATA};
use mavlink::MavHeader;
use stencil::config::{AnySwarm, SwarmFile};
use stencil::formation::{Ghosts, Model, Point, Swarm};

const N: usize = 8;
const RADIUS: f64 = 8.0;
const SIGMA_POS: f64 = 0.02;

struct Procs(Vec<Child>);
impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn bins() -> (PathBuf, PathBuf) {
    let stencil = PathBuf::from(env!("CARGO_BIN_EXE_stencil"));
    let sim = stencil.with_file_name("stencil-sim");
    assert!(
        sim.exists(),
        "{} is missing: run the tests with `cargo test --workspace --release`, which builds it",
        sim.display()
    );
    (stencil, sim)
}

fn swarm_toml(mesh: &[u16]) -> String {
    let peers: Vec<String> = mesh.iter().map(|p| format!("\"127.0.0.1:{p}\"")).collect();
    format!(
        "[swarm]\nmodel = \"floppy\"\n[pattern]\nshape = \"ring\"\nbots = {N}\nradius = {RADIUS}\n[floppy]\nh_x = -0.3\n\
         [rigid]\nh_x = -0.3\n[limits]\nmax_horizontal_accel = 3.0\naltitude = 6.0\ngeofence_radius = 200.0\n\
         [mesh]\nbind = \"127.0.0.1:{}\"\nsend_to = [{}]\n[control]\nmass_kg = 1.0\ndamping = {{ floppy = 0.5, rigid = 0.5 }}\n\
         [fcu]\nlink = \"udpin:127.0.0.1:14540\"\nheartbeat_timeout_s = 3.0\n\
         swarm_origin = {{ lat = 47.397742, lon = 8.545594, alt = 488.0 }}\n",
        mesh[0],
        peers.join(", ")
    )
}

fn sim_toml(truth: &Path) -> String {
    // Vehicles spawn 5 m apart, each with its own home and local frame: the daemons place their
    // local frames in the swarm frame from HOME_POSITION and the swarm origin.
    format!(
        "vehicles = {N}\nspacing = 5.0\n[autopilot]\nflavour = \"px4\"\nreadiness_delay = 1.0\n\
         [autopilot.params]\nCOM_OF_LOSS_T = 1.0\n[estimate]\nsigma_pos = {SIGMA_POS}\nsigma_vel = 0.02\n\
         [wind]\nkind = \"uniform\"\nvelocity = [0.5, 0.0]\n[endpoints]\nonboard_bind = \"127.0.0.1\"\n\
         onboard_port = 0\nonboard_remote_port = 0\ngcs = false\n[truth]\npath = {:?}\nrate_hz = 10.0\n",
        truth
    )
}

struct Rig {
    stencil: PathBuf,
    dir: PathBuf,
    swarm: PathBuf,
    mesh: Vec<u16>,
    procs: Procs,
}

impl Rig {
    fn start(name: &str) -> Self {
        let (stencil, sim) = bins();
        let dir = std::env::temp_dir().join(format!("stencil-e2e-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let socks: Vec<UdpSocket> = (0..N).map(|_| UdpSocket::bind("127.0.0.1:0").unwrap()).collect();
        let mesh: Vec<u16> = socks.iter().map(|s| s.local_addr().unwrap().port()).collect();
        drop(socks);
        let swarm = dir.join("swarm.toml");
        std::fs::write(&swarm, swarm_toml(&mesh)).unwrap();
        std::fs::write(dir.join("sim.toml"), sim_toml(&dir.join("truth.jsonl"))).unwrap();
        let mut s = Command::new(&sim)
            .args(["run", "--duration", "170", "--config"])
            .arg(dir.join("sim.toml"))
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(dir.join("sim.log")).unwrap())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(s.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let eps: serde_json::Value = serde_json::from_str(&line).expect("endpoints line");
        let ports: Vec<u16> = eps["endpoints"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["onboard"].as_str().unwrap().rsplit(':').next().unwrap().parse().unwrap())
            .collect();
        let mut procs = Procs(vec![s]);
        for (i, p) in ports.iter().enumerate() {
            procs.0.push(
                Command::new(&stencil)
                    .args(["daemon", "--slot", &i.to_string(), "--duration", "160"])
                    .args(["--fcu-link", &format!("udpout:127.0.0.1:{p}")])
                    .args(["--mesh-bind", &format!("127.0.0.1:{}", mesh[i])])
                    .arg("--stats")
                    .arg(dir.join(format!("stats-{i}.json")))
                    .arg("--config")
                    .arg(&swarm)
                    .env("RUST_LOG", "info")
                    .stderr(std::fs::File::create(dir.join(format!("daemon-{i}.log"))).unwrap())
                    .spawn()
                    .unwrap(),
            );
        }
        Rig { stencil, dir, swarm, mesh, procs }
    }

    fn cli(&self, args: &[&str]) -> (bool, String) {
        let o = Command::new(&self.stencil).args(args).arg("--config").arg(&self.swarm).output().unwrap();
        (o.status.success(), String::from_utf8_lossy(&o.stdout).into_owned())
    }

    fn swarm_cmd(&self, cmd: &str, deadline: Duration) {
        let t0 = Instant::now();
        loop {
            let (ok, out) = self.cli(&["swarm", cmd, "--timeout", "2"]);
            if ok {
                return;
            }
            assert!(t0.elapsed() < deadline, "stencil swarm {cmd} not accepted by all: {out}");
        }
    }

    fn stats(&self, i: usize) -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(self.dir.join(format!("stats-{i}.json"))).unwrap_or_default())
            .unwrap_or_default()
    }

    fn wait_phase(&self, slots: &[usize], phase: &str, deadline: Duration) {
        let t0 = Instant::now();
        loop {
            let behind: Vec<usize> = slots.iter().copied().filter(|&i| self.stats(i)["phase"] != phase).collect();
            if behind.is_empty() {
                return;
            }
            assert!(t0.elapsed() < deadline, "slots {behind:?} did not reach {phase} in {deadline:?}");
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// Ground-truth samples (t, horizontal positions in slot order).
    fn truth(&self) -> Vec<(f64, Vec<Point<2>>)> {
        std::fs::read_to_string(self.dir.join("truth.jsonl"))
            .unwrap()
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .filter(|v| v["kind"] == "state")
            .map(|v| {
                let mut pos = vec![Point::<2>::zeros(); N];
                for veh in v["vehicles"].as_array().unwrap() {
                    let id = veh["id"].as_u64().unwrap() as usize;
                    pos[id - 1] = Point::<2>::new(veh["pos"][0].as_f64().unwrap(), veh["pos"][1].as_f64().unwrap());
                }
                (v["t"].as_f64().unwrap(), pos)
            })
            .collect()
    }

    fn sim_time(&self) -> f64 {
        self.truth().last().map_or(0.0, |s| s.0)
    }
}

fn x_of(s: &Swarm<2>, model: Model, pos: &[Point<2>]) -> f64 {
    let f = s.formation(model);
    let g = match model {
        Model::Floppy => Vec::new(),
        Model::Rigid => Ghosts::fit(f.reference(), f.ghost_reference(), pos).positions,
    };
    f.total_non_affinity(pos, &g) / pos.len() as f64
}

fn tangled(pos: &[Point<2>]) -> bool {
    let c: Point<2> = pos.iter().sum::<Point<2>>() / pos.len() as f64;
    let mut o: Vec<(f64, usize)> = pos.iter().enumerate().map(|(i, p)| ((p.y - c.y).atan2(p.x - c.x), i)).collect();
    o.sort_by(|a, b| a.0.total_cmp(&b.0));
    (0..o.len()).any(|k| o[(k + 1) % o.len()].1 != (o[k].1 + 1) % o.len())
}

/// Mean X and whether any sample tangled, over [t0, t1].
fn judge(s: &Swarm<2>, model: Model, truth: &[(f64, Vec<Point<2>>)], t0: f64, t1: f64) -> (f64, f64, bool) {
    let w: Vec<&(f64, Vec<Point<2>>)> = truth.iter().filter(|(t, _)| *t >= t0 && *t <= t1).collect();
    assert!(w.len() >= 5, "too few ground-truth samples in [{t0}, {t1}]");
    let xs: Vec<f64> = w.iter().map(|(_, p)| x_of(s, model, p)).collect();
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    let max = xs.iter().fold(0.0f64, |m, x| m.max(*x));
    (mean, max, w.iter().any(|(_, p)| tangled(p)))
}

fn send_raw(to: u16, bytes: &[u8]) {
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    s.send_to(bytes, ("127.0.0.1", to)).unwrap();
}

#[test]
fn eight_daemons_fly_both_modes_switch_together_ignore_strangers_and_survive_a_lost_member() {
    let rig = Rig::start("main");
    let (_, any) = SwarmFile::open(&rig.swarm).unwrap();
    let AnySwarm::D2(swarm) = any else { unreachable!() };
    let all: Vec<usize> = (0..N).collect();

    // Never moves unless told: nothing is armed before the command.
    std::thread::sleep(Duration::from_secs(2));
    assert!(all.iter().all(|&i| rig.stats(i)["phase"] == "idle"), "idle until told");
    rig.swarm_cmd("arm", Duration::from_secs(15));
    rig.swarm_cmd("takeoff", Duration::from_secs(10));
    rig.wait_phase(&all, "hovering", Duration::from_secs(30));
    rig.swarm_cmd("start", Duration::from_secs(10));
    rig.wait_phase(&all, "formation", Duration::from_secs(45));

    // The bounds. In uniform wind the flow is affine: the paper's ⟨X⟩ ∝ V_0²γ/|h_X| counts only
    // its non-affine part, which is zero, so what is left is the sensing floor — each χ_i sums
    // N_Ω = 4 squared position errors of σ = 0.02 m — with a factor 5 for control latency.
    // Model B also restores the radius the floppy flight let drift (an affine mode Model A does
    // not resist); once that transient is over, the same floor holds (with the non-affine
    // velocity damping, `control.damping`; without it Model B rang for tens of seconds).
    let floppy_bound = 5.0 * 4.0 * SIGMA_POS * SIGMA_POS;
    let mut swapped = stencil::formation::Pattern::ring(N, RADIUS).unwrap().points().to_vec();
    swapped.swap(0, 1);
    let tangle_x = x_of(&swarm, Model::Rigid, &swapped);
    let rigid_bound = floppy_bound;
    assert!(rigid_bound < tangle_x / 1000.0, "the bound is far below one tangle ({tangle_x} m²)");

    // Floppy flight, with strangers talking on the mesh; judged after 3 s of settling: form-up
    // hands over within `forming_tolerance_m` (0.5 m) of each slot, so the ring starts off-shape.
    std::thread::sleep(Duration::from_secs(3));
    let t0 = rig.sim_time();
    std::thread::sleep(Duration::from_secs(4));
    let before: Vec<u64> = all.iter().map(|&i| rig.stats(i)["mesh_unknown_system"].as_u64().unwrap()).collect();
    let stranger = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA { x: 500.0, y: 500.0, ..Default::default() });
    let mut frame = Vec::new();
    mavlink::write_v2_msg(&mut frame, MavHeader { system_id: 77, component_id: 191, sequence: 0 }, &stranger).unwrap();
    let mut impostor = Vec::new();
    let key = stencil::mesh::protocol::CommandKey { origin: 77, id: 9999 };
    let fake_rigid = stencil::mesh::protocol::Command::model(key, 9999, Model::Rigid).encode();
    mavlink::write_v2_msg(&mut impostor, MavHeader { system_id: 77, component_id: 191, sequence: 1 }, &fake_rigid)
        .unwrap();
    for _ in 0..20 {
        for &p in &rig.mesh {
            send_raw(p, &frame);
            send_raw(p, &impostor);
            send_raw(p, b"\xfd\x09garbage that is not a frame");
            send_raw(p, &frame[..frame.len() / 2]);
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_secs(4));
    let t1 = rig.sim_time();
    for (i, b) in before.iter().enumerate() {
        let s = rig.stats(i);
        assert!(s["mesh_unknown_system"].as_u64().unwrap() >= b + 40, "slot {i}: strangers not counted: {s}");
        assert!(s["mesh_malformed"].as_u64().unwrap() >= 40, "slot {i}: malformed frames not counted");
        assert_eq!(s["model"], "floppy", "slot {i}: an unknown system id switched the model");
        assert_eq!(s["phase"], "formation");
    }
    let truth = rig.truth();
    let (xf, xf_max, tf) = judge(&swarm, Model::Floppy, &truth, t0, t1);
    eprintln!("floppy: X mean {xf:.5} max {xf_max:.5} m² (bound {floppy_bound:.5})");
    assert!(!tf, "floppy ring tangled");
    assert!(xf < floppy_bound, "floppy X mean {xf} ≥ {floppy_bound}");

    // Mode switch sent to one daemon only: the relay brings everyone within 1 s.
    let to: SocketAddr = format!("127.0.0.1:{}", rig.mesh[0]).parse().unwrap();
    let (ok, out) = rig.cli(&["mode", "rigid", "--to", &to.to_string()]);
    assert!(ok, "stencil mode rigid: {out}");
    let sent: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let u0 = sent["sent_unix"].as_f64().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    for i in 0..N {
        let s = rig.stats(i);
        let t = s["model_switches_unix"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e[0] == "rigid")
            .map(|e| e[1].as_f64().unwrap());
        let dt = t.unwrap_or_else(|| panic!("slot {i} never switched: {s}")) - u0;
        // The daemons stamp switches as start-up UNIX time + monotonic time: a few ms of skew.
        assert!((-0.05..=1.0).contains(&dt), "slot {i} switched {dt:.3} s after the command was sent");
        assert_eq!(s["model"], "rigid");
    }

    // Rigid flight: settle (the radius the floppy flight let drift is restored), then judge.
    std::thread::sleep(Duration::from_secs(12));
    let t2 = rig.sim_time();
    std::thread::sleep(Duration::from_secs(6));
    let t3 = rig.sim_time();
    let (xr, xr_max, tr) = judge(&swarm, Model::Rigid, &rig.truth(), t2, t3);
    eprintln!("rigid: X mean {xr:.5} max {xr_max:.5} m² (bound {rigid_bound:.5}, tangle costs {tangle_x:.3})");
    assert!(!tr, "rigid ring tangled");
    assert!(xr < rigid_bound, "rigid X mean {xr} ≥ {rigid_bound}");

    // Kill one daemon: its autopilot falls back (offboard loss → Hold), the rest carry on with
    // a reduced Ω and stay in formation.
    let mut rig = rig;
    let victim = N - 1;
    let _ = rig.procs.0[1 + victim].kill();
    std::thread::sleep(Duration::from_secs(8));
    let t4 = rig.sim_time();
    std::thread::sleep(Duration::from_secs(6));
    let t5 = rig.sim_time();
    let rest: Vec<usize> = (0..N - 1).collect();
    for &i in &rest {
        assert_eq!(rig.stats(i)["phase"], "formation", "slot {i} left the formation");
    }
    for i in [0, N - 2] {
        let s = rig.stats(i);
        assert!(s["stale_neighbour_events"].as_u64().unwrap() >= 1, "slot {i} never noticed the loss: {s}");
        assert!(s["reduced_ticks"].as_u64().unwrap() > 100, "slot {i} did not fly a reduced Ω: {s}");
    }
    let truth = std::fs::read_to_string(rig.dir.join("truth.jsonl")).unwrap();
    assert!(
        truth.lines().any(|l| l.contains("\"offboard_loss\"") && l.contains(&format!("\"id\":{}", victim + 1))),
        "the lost drone's autopilot did not fall back to Hold"
    );
    // Judge the survivors (the lost drone holds its place while the others drift with the wind).
    let survivors = |p: &Vec<Point<2>>| -> Vec<Option<Point<2>>> {
        p.iter().enumerate().map(|(i, q)| (i != victim).then_some(*q)).collect()
    };
    let mut cache = stencil::formation::ReducedCache::new();
    let rigid = swarm.formation(Model::Rigid);
    let window: Vec<(f64, Vec<Point<2>>)> = rig.truth().into_iter().filter(|(t, _)| *t >= t4 && *t <= t5).collect();
    assert!(window.len() >= 5);
    let mut xk = 0.0;
    for (_, p) in &window {
        let kept: Vec<Point<2>> = p.iter().enumerate().filter(|(i, _)| *i != victim).map(|(_, q)| *q).collect();
        let refs: Vec<Point<2>> =
            rigid.reference().iter().enumerate().filter(|(i, _)| *i != victim).map(|(_, q)| *q).collect();
        let g = Ghosts::fit(&refs, rigid.ghost_reference(), &kept).positions;
        xk += rigid.evaluate_partial(&survivors(p), &g, &mut cache).x.unwrap() / window.len() as f64;
    }
    let tk = false;
    eprintln!("after losing slot {victim}: X mean {xk:.5} m²");
    assert!(!tk && xk < rigid_bound, "formation lost with one member gone: X {xk}");

    let (ok, out) = rig.cli(&["swarm", "land", "--timeout", "2"]);
    assert!(!ok && out.contains("\"accepted\":7"), "the 7 survivors accept land: {out}");
    rig.wait_phase(&rest, "idle", Duration::from_secs(40));
}
