//! A mesh across hosts, on one machine: every drone's daemon in a network namespace of its
//! own with one address, the namespaces joined by veth pairs to a bridge, the simulator and the
//! ground tools on the bridge. The daemons' mesh is a broadcast address or a multicast group,
//! as on a radio network; each reaches its autopilot over the bridge (UDP to the simulator).
//! Midway one drone's link is cut (`ip link set … down`) for 4 s and restored: that drone holds
//! (its autopilot's offboard-loss Hold), comes back into the formation, and the others keep the
//! ring throughout. Judged from the daemons' stats files and the simulator's ground truth.
//!
//! Everything runs inside one private user + network namespace (`unshare -rn`: no root needed,
//! no global names, no traffic leaves it); the drones' namespaces are made inside it and die
//! with it. The set-up is docs/deploy.md's ("A mesh across network namespaces").

mod rig;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::time::{Duration, Instant};

use stencil::formation::{Model, Pattern, Point, Swarm};

const N: usize = 6;
const CUT_SLOT: usize = 2;
const CUT_S: f64 = 4.0;
/// The bridge (simulator, ground tools) is .1, drone i is .(10 + i).
const NET: &str = "10.213.0";
const PORT: u16 = 15000;

/// Run by `sh` inside `unshare -rn`: the bridge in the private namespace, one namespace per
/// drone (held by a `sleep`) with a veth pair to the bridge. Prints each drone's holder pid,
/// then waits for its stdin to close (the test ended, however) and ends the holders.
const SETUP: &str = r#"
set -eu
n=$1; net=$2
ip link set lo up
ip link add br0 type bridge
ip link set br0 type bridge mcast_snooping 0
ip addr add "$net.1/24" dev br0
ip link set br0 up
ip route add 224.0.0.0/4 dev br0
me=$(readlink /proc/self/ns/net)
holders=""
trap 'kill $holders 2>/dev/null || true' EXIT
i=0
while [ "$i" -lt "$n" ]; do
  unshare -n sleep 900 &
  pid=$!
  holders="$holders $pid"
  k=0
  while [ "$(readlink /proc/$pid/ns/net)" = "$me" ]; do
    k=$((k + 1)); [ "$k" -lt 500 ] || { echo "namespace $i never appeared" >&2; exit 1; }
    sleep 0.01
  done
  ip link add "h$i" type veth peer name "d$i"
  ip link set "d$i" netns "$pid"
  ip link set "h$i" master br0 up
  nsenter -t "$pid" -n sh -c "set -e; ip link set lo up; ip addr add $net.$((10 + i))/24 dev d$i; \
    ip link set d$i up; ip route add 224.0.0.0/4 dev d$i"
  echo "drone $i $pid"
  i=$((i + 1))
done
echo ready
read _ || true
"#;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Mesh {
    Broadcast,
    Multicast,
}

/// The private network and everything started in it; all ended on drop.
struct Net {
    /// The `unshare -rn sh` process: its namespaces are the bridge's (and the ground's).
    hub: Child,
    hub_stdin: Option<ChildStdin>,
    /// The holder process of each drone's namespace.
    drones: Vec<u32>,
    procs: rig::Procs,
}

impl Net {
    fn start() -> Self {
        use std::os::unix::process::CommandExt;
        let mut hub = Command::new("unshare")
            .args(["-rn", "sh", "-c", SETUP, "sh", &N.to_string(), NET])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .process_group(0)
            .spawn()
            .expect("unshare (util-linux) makes the private network");
        let hub_stdin = hub.stdin.take();
        let mut lines = BufReader::new(hub.stdout.take().unwrap()).lines();
        let mut drones = Vec::new();
        for line in lines.by_ref() {
            let line = line.unwrap();
            if line == "ready" {
                break;
            }
            let pid = line.strip_prefix("drone ").and_then(|r| r.split(' ').nth(1)).and_then(|p| p.parse().ok());
            drones.push(pid.unwrap_or_else(|| panic!("set-up said {line:?}")));
        }
        assert_eq!(drones.len(), N, "the set-up script failed (see its stderr above)");
        Net { hub, hub_stdin, drones, procs: rig::Procs(Vec::new()) }
    }

    /// `prog` in the namespaces of process `pid` (user and network).
    fn cmd_in(pid: u32, prog: &Path) -> Command {
        let mut c = Command::new("nsenter");
        c.args(["-t", &pid.to_string(), "-U", "-n", "--preserve-credentials", "--"]).arg(prog);
        c
    }

    /// `prog` on the bridge (the simulator, the ground tools, `ip`).
    fn on_bridge(&self, prog: &Path) -> Command {
        Self::cmd_in(self.hub.id(), prog)
    }

    fn ip(&self, args: &[&str]) {
        let ok = self.on_bridge(Path::new("ip")).args(args).status().unwrap().success();
        assert!(ok, "ip {args:?}");
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        for c in &mut self.procs.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
        // The script ends its holders when its stdin closes; then the namespaces are gone.
        drop(self.hub_stdin.take());
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(5) {
            if self.hub.try_wait().ok().flatten().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = Command::new("kill").args(["-KILL", &format!("-{}", self.hub.id())]).status();
        let _ = self.hub.wait();
    }
}

struct Flight {
    net: Net,
    stencil: PathBuf,
    dir: PathBuf,
    swarm: PathBuf,
}

impl Flight {
    fn ground(&self, args: &[&str]) -> (bool, String) {
        let o = self.net.on_bridge(&self.stencil).args(args).arg("--config").arg(&self.swarm).output().unwrap();
        (o.status.success(), format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr)))
    }

    fn swarm_cmd(&self, cmd: &str, deadline: Duration) {
        let t0 = Instant::now();
        loop {
            let (ok, out) = self.ground(&["swarm", cmd, "--no-wait", "--timeout", "2"]);
            if ok {
                return;
            }
            assert!(t0.elapsed() < deadline, "stencil swarm {cmd} not accepted by all: {out}");
        }
    }

    fn stats(&self, i: usize) -> serde_json::Value {
        rig::stats_in(&self.dir, i)
    }

    fn phase(&self, i: usize) -> String {
        self.stats(i)["phase"].as_str().unwrap_or("?").to_string()
    }

    fn wait_phase(&self, slots: &[usize], phase: &str, deadline: Duration) -> bool {
        rig::phase_reached(&self.dir, slots, phase, deadline)
    }

    /// Flies for `secs` (wall), checking every 200 ms that `slots` stay in formation.
    fn fly(&self, secs: f64, slots: &[usize], what: &str) {
        let t0 = Instant::now();
        while t0.elapsed().as_secs_f64() < secs {
            for &i in slots {
                assert_eq!(self.phase(i), "formation", "slot {i} left the formation {what}");
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// Ground truth: (t, horizontal positions in slot order).
    fn truth(&self) -> Vec<(f64, Vec<Point<2>>)> {
        rig::truth_in(&self.dir, N)
    }

    fn sim_time(&self) -> f64 {
        self.truth().last().map_or(0.0, |s| s.0)
    }
}

/// How far `pos` is from an affine image of `reference` (the best A·r + b, least squares): the
/// mean squared residual, m². The shape the listed drones keep, whatever the others do.
fn non_affine(reference: &[Point<2>], pos: &[Point<2>]) -> f64 {
    let m = nalgebra::DMatrix::from_fn(reference.len(), 3, |i, j| if j < 2 { reference[i][j] } else { 1.0 });
    let r = nalgebra::DMatrix::from_fn(pos.len(), 2, |i, j| pos[i][j]);
    let fit = m.clone().svd(true, true).solve(&r, 1e-9).expect("least squares");
    (r - m * fit).norm_squared() / pos.len() as f64
}

fn swarm_toml(mesh: Mesh, state: &Path) -> String {
    let send_to = match mesh {
        Mesh::Broadcast => format!("{NET}.255:{PORT}"),
        Mesh::Multicast => format!("239.255.42.1:{PORT}"),
    };
    // One daemon per namespace: every drone binds the same port on its own address, as on
    // separate hosts. The survivors keep the reduced Ω through the cut (no re-slot within 30 s).
    let mesh = format!(
        "bind = \"0.0.0.0:{PORT}\"\nsend_to = [\"{send_to}\"]\nkey_file = \"swarm.key\"\nstate_dir = {state:?}\n"
    );
    rig::swarm_file(N, -0.5, &mesh, "reslot_after_s = 30.0\n")
}

fn sim_toml(truth: &Path) -> String {
    rig::sim_file(N, truth, rig::PX4_AUTOPILOT, &format!("{NET}.1"), "gcs = false\n")
}

fn start(mesh: Mesh) -> Flight {
    let (stencil, sim) = rig::bins();
    let dir = std::env::temp_dir().join(format!("stencil-netns-{mesh:?}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let swarm = dir.join("swarm.toml");
    std::fs::write(&swarm, swarm_toml(mesh, &dir.join("state"))).unwrap();
    let ok = Command::new(&stencil).arg("keygen").arg("--out").arg(dir.join("swarm.key")).status().unwrap().success();
    assert!(ok, "stencil keygen failed");
    std::fs::write(dir.join("sim.toml"), sim_toml(&dir.join("truth.jsonl"))).unwrap();

    let mut net = Net::start();
    let (s, eps) = rig::run_sim(net.on_bridge(&sim), &dir, 200);
    net.procs.0.push(s);
    let links: Vec<String> = eps["endpoints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["onboard"].as_str().unwrap().to_string())
        .inspect(|a| assert!(a.starts_with(&format!("{NET}.1:")), "the simulator on the bridge: {a}"))
        .collect();
    for (i, link) in links.iter().enumerate() {
        let c = Net::cmd_in(net.drones[i], &stencil)
            .args(["daemon", "--slot", &i.to_string(), "--duration", "190", "--fcu-link", &format!("udpout:{link}")])
            .arg("--stats")
            .arg(dir.join(format!("stats-{i}.json")))
            .arg("--config")
            .arg(&swarm)
            .env("RUST_LOG", "info")
            .stderr(std::fs::File::create(dir.join(format!("daemon-{i}.log"))).unwrap())
            .spawn()
            .unwrap();
        net.procs.0.push(c);
    }
    Flight { net, stencil, dir, swarm }
}

/// Forms the ring, cuts one drone's link for [`CUT_S`], restores it, and judges.
fn fly_with_a_cut(mesh: Mesh) {
    let _one = rig::one_at_a_time();
    let wall0 = Instant::now();
    let f = start(mesh);
    let all: Vec<usize> = (0..N).collect();
    let others: Vec<usize> = all.iter().copied().filter(|&i| i != CUT_SLOT).collect();
    f.swarm_cmd("arm", Duration::from_secs(30));
    f.swarm_cmd("takeoff", Duration::from_secs(10));
    assert!(f.wait_phase(&all, "hovering", Duration::from_secs(40)), "not all hovering");
    f.swarm_cmd("start", Duration::from_secs(10));
    assert!(f.wait_phase(&all, "formation", Duration::from_secs(60)), "not all in formation");
    let t_formed = f.sim_time();
    f.fly(8.0, &all, "before the cut");
    let t_cut = f.sim_time();
    let veth = format!("h{CUT_SLOT}");
    f.net.ip(&["link", "set", &veth, "down"]);
    f.fly(CUT_S, &others, "while one drone was cut off");
    let t_restore = f.sim_time();
    f.net.ip(&["link", "set", &veth, "up"]);
    // Back into the formation: by itself if the daemon resumes on the link's return, or on the
    // operator's `stencil swarm start` (a no-op for the drones already flying it).
    let by_itself = f.wait_phase(&[CUT_SLOT], "formation", Duration::from_secs(8));
    if !by_itself {
        f.swarm_cmd("start", Duration::from_secs(10));
        assert!(
            f.wait_phase(&[CUT_SLOT], "formation", Duration::from_secs(30)),
            "slot {CUT_SLOT} did not rejoin after `start`: {}",
            f.stats(CUT_SLOT)
        );
    }
    let t_rejoin = f.sim_time();
    for &i in &others {
        assert_eq!(f.phase(i), "formation", "slot {i} left the formation while slot {CUT_SLOT} rejoined");
    }
    f.fly(8.0, &all, "after the rejoin");
    // A ground command over the mesh after it all: every daemon switches.
    let (ok, out) = f.ground(&["mode", "rigid"]);
    assert!(ok, "stencil mode rigid: {out}");
    let t_end = f.sim_time();
    f.swarm_cmd("land", Duration::from_secs(10));
    assert!(f.wait_phase(&all, "idle", Duration::from_secs(60)), "not all landed");

    // ---- judge
    let truth = f.truth();
    let ring = Pattern::ring(N, rig::RADIUS).unwrap();
    let file = stencil::config::SwarmFile::load(&f.swarm).unwrap();
    let swarm = Swarm::new(&ring, &file.floppy, &file.rigid, Model::Floppy).unwrap();
    let window = |t0: f64, t1: f64| truth.iter().filter(move |(t, _)| *t >= t0 && *t <= t1);
    let tangled: Vec<f64> = window(t_formed, t_end).filter(|(_, p)| rig::tangled(p)).map(|(t, _)| *t).collect();
    assert!(tangled.is_empty(), "the ring tangled at t = {tangled:?}");
    let (x_before, _, _) = rig::judge(&swarm, Model::Floppy, &truth, t_formed, t_cut);
    // The others' shape through the cut and the rejoin: their non-affine residual from their
    // own slots (the held drone is where the wind left it, not part of their ring).
    let slots = swarm.formation(Model::Floppy).reference().to_vec();
    let pick = |p: &[Point<2>]| others.iter().map(|&i| p[i]).collect::<Vec<_>>();
    let ref_others = pick(&slots);
    let shape = |t0: f64, t1: f64| {
        let v: Vec<f64> = window(t0, t1).map(|(_, p)| non_affine(&ref_others, &pick(p))).collect();
        (v.iter().sum::<f64>() / v.len().max(1) as f64, v.iter().fold(0.0f64, |m, x| m.max(*x)))
    };
    let (shape_before, _) = shape(t_formed, t_cut);
    let (shape_cut, shape_cut_max) = shape(t_cut, t_rejoin);
    let (x_after, _, _) = rig::judge(&swarm, Model::Floppy, &truth, t_rejoin + 3.0, t_end - 1.0);
    // The cut drone held: it stayed near where it was when its link went down.
    let at_cut = window(t_cut - 0.2, t_cut + 0.2).next().unwrap().1[CUT_SLOT];
    let drift = window(t_cut, t_restore).map(|(_, p)| (p[CUT_SLOT] - at_cut).norm()).fold(0.0f64, f64::max);
    // Every daemon heard the others, and the cut one noticed the cut.
    let heard: Vec<u64> = all.iter().map(|&i| f.stats(i)["mesh_in"].as_u64().unwrap_or(0)).collect();
    let stale: Vec<u64> = all.iter().map(|&i| f.stats(i)["stale_neighbour_events"].as_u64().unwrap_or(0)).collect();
    eprintln!(
        "{mesh:?} mesh across {N} namespaces: X floppy before the cut {x_before:.2e}, after the rejoin {x_after:.2e} m²; \
         the other {}'s non-affine residual before the cut {shape_before:.2e}, from the cut to the rejoin \
         {shape_cut:.2e} (max {shape_cut_max:.2e}) m²; cut drone drifted {drift:.2} m; rejoined {} \
         {:.1} s after the link came back; mesh frames heard {heard:?}, stale-neighbour events {stale:?}; \
         wall {:.0} s",
        N - 1,
        if by_itself { "by itself" } else { "on `start`" },
        t_rejoin - t_restore,
        wall0.elapsed().as_secs_f64()
    );
    assert!(heard.iter().all(|&h| h > 500), "mesh frames heard per daemon: {heard:?}");
    assert!(stale[CUT_SLOT] > 0, "the cut drone's neighbours went stale: {stale:?}");
    assert!(drift < 2.0, "the cut drone drifted {drift:.2} m from where its link went down");
    // The others kept the ring (the reduced Ω around a holding drone), and the whole ring came
    // back to its shape after the rejoin.
    let bound = |x: f64| (10.0 * x).max(1e-3 * rig::RADIUS * rig::RADIUS);
    assert!(
        shape_cut <= bound(shape_before),
        "the others' shape from the cut to the rejoin {shape_cut:.3e} against {shape_before:.3e} before"
    );
    assert!(x_after <= bound(x_before), "X after the rejoin {x_after:.3e} against {x_before:.3e} before");
    let _ = std::fs::remove_dir_all(&f.dir);
}

#[test]
fn a_broadcast_mesh_across_namespaces_survives_a_cut_link() {
    fly_with_a_cut(Mesh::Broadcast);
}

#[test]
fn a_multicast_mesh_across_namespaces_survives_a_cut_link() {
    fly_with_a_cut(Mesh::Multicast);
}
