//! End to end through a real MAVLink router (issue 28, item 5): the companion computer shares the
//! autopilot's serial link — in the emulation, the vehicle's onboard link of `stencil-sim run` —
//! through a router with a ground station behind it: autopilot → router → {daemon, GCS}, as a
//! companion runs it. The daemon flies through the router (arm, take off, start: phase
//! "formation", above 3 m of the 4 m asked in the ground truth) while pymavlink
//! (tests/python/pymavlink_gcs.py) shares the link; then a swarm command ("rigid",
//! MAV_CMD_USER_1 to component 191) must reach the daemon and its COMMAND_ACK come back.
//!
//! - **MAVProxy** (PyPI, pinned in `.ci/setup`; in CI): it is a splitter, not a router. What an
//!   `--out` sends goes to the master (the autopilot) only, what the master sends goes to every
//!   `--out` (MAVProxy's `process_mavlink` / `master_callback`); and the autopilot never sends a
//!   frame back on the link it came from (ArduPilot's MAVLink_routing, PX4's `forward_message`;
//!   the emulation's `autopilot::routing` does the same). So the GCS behind MAVProxy hears the
//!   autopilot but never the companion: its command is lost, which this test pins. The command
//!   reaches the daemon through MAVProxy from a GCS on the autopilot's other link (the telemetry
//!   radio, the sim's GCS link): the autopilot routes it to its serial link, MAVProxy hands it to
//!   the daemon, the ack goes back the same way.
//! - **mavlink-router** routes between its endpoints by the (system, component) each one has
//!   sent from, so the GCS behind it reaches the daemon directly. It is C++ and on no registry:
//!   the test for it is a local check, built only with the `local-firmware` feature and run with
//!   `MAVLINK_ROUTERD` naming a `mavlink-routerd` built from its source outside the repository
//!   (docs/deploy.md, "Behind a MAVLink router").
//!
//! One vehicle and one daemon (the solo rig): each companion has its own router, so the path is
//! the same for every drone, and 8 MAVProxy processes (Python, one per drone) next to 8 daemons
//! and the simulator starve two shared cores. Loopback only, ports reserved by binding port 0,
//! every wait bounded.

mod rig;

use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::Duration;

use rig::pymavlink;
use rig::solo::Solo;
use rig::wait::{until, POLL};

/// The router between the autopilot and its clients.
enum Router {
    MavProxy,
    /// `mavlink-routerd` at this path.
    #[cfg_attr(not(feature = "local-firmware"), allow(dead_code))]
    MavlinkRouter(PathBuf),
}

/// The router's ports for its two clients (it listens on both; they speak first).
#[derive(Clone, Copy)]
struct Ports {
    companion: u16,
    gcs: u16,
}

fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Starts `router` on the vehicle's onboard link (`onboard`: the simulator's port, which
/// answers whoever spoke last), its log in `dir`.
fn spawn_router(router: &Router, onboard: u16, dir: &Path) -> (Child, Ports) {
    let ports = Ports { companion: free_port(), gcs: free_port() };
    let mut cmd = match router {
        // MAVProxy's own GCS heartbeat opens the autopilot's link; `--streamrate=-1` leaves the
        // autopilot's stream rates to the daemon (MAVProxy would ask for every stream at 4 Hz).
        Router::MavProxy => {
            let mut c = Command::new(pymavlink::venv_bin("mavproxy.py"));
            c.arg(format!("--master=udpout:127.0.0.1:{onboard}"))
                .arg(format!("--out=udpin:127.0.0.1:{}", ports.companion))
                .arg(format!("--out=udpin:127.0.0.1:{}", ports.gcs))
                .args(["--daemon", "--non-interactive", "--streamrate=-1"])
                .arg(format!("--state-basedir={}", dir.display()))
                .env("HOME", dir);
            c
        }
        // Normal mode towards the autopilot: the router sends there what its clients send
        // (the daemon's HEARTBEAT first), which opens the link.
        Router::MavlinkRouter(bin) => {
            let conf = dir.join("mavlink-router.conf");
            std::fs::write(
                &conf,
                format!(
                    "[General]\nTcpServerPort = 0\n\
                     [UdpEndpoint autopilot]\nMode = Normal\nAddress = 127.0.0.1\nPort = {onboard}\n\
                     [UdpEndpoint companion]\nMode = Server\nAddress = 127.0.0.1\nPort = {}\n\
                     [UdpEndpoint gcs]\nMode = Server\nAddress = 127.0.0.1\nPort = {}\n",
                    ports.companion, ports.gcs
                ),
            )
            .unwrap();
            let mut c = Command::new(bin);
            c.arg("-c").arg(&conf);
            c
        }
    };
    let log = std::fs::File::create(dir.join("router.log")).unwrap();
    let child = cmd.stdout(log.try_clone().unwrap()).stderr(log).spawn().unwrap();
    (child, ports)
}

/// One PX4-flavour vehicle whose onboard link is its serial port and whose GCS link is its
/// telemetry radio (answering whoever spoke last).
fn sim_toml(dir: &Path) -> String {
    format!(
        "vehicles = 1\nspacing = 0.0\n{}[endpoints]\nonboard_bind = \"127.0.0.1\"\nonboard_port = 0\n\
         onboard_remote_port = 0\ngcs = true\ngcs_bind = \"127.0.0.1\"\ngcs_port = 0\ngcs_remote_port = 0\n\
         [truth]\npath = {:?}\nrate_hz = 10.0\n",
        rig::PX4_AUTOPILOT,
        dir.join("truth.jsonl")
    )
}

/// The simulator, `router` on its onboard link and the daemon behind the router, formed up.
fn form_up_behind(name: &str, router: &Router) -> (Solo, Ports) {
    let mut routed = None;
    let mut solo = Solo::start(name, sim_toml, (120, 110), |dir, onboard| {
        let (child, ports) = spawn_router(router, onboard, dir);
        routed = Some((child, ports));
        format!("udpout:127.0.0.1:{}", ports.companion)
    });
    let (child, ports) = routed.expect("the router started");
    solo.procs.0.push(child);
    solo.form_up();
    let alt = until(Duration::from_secs(10), POLL, || altitude(&solo), |a| a.is_some_and(|a| a > 3.0));
    assert!(alt.is_some_and(|a| a > 3.0), "in formation at 4 m, the ground truth says {alt:?} m");
    (solo, ports)
}

/// The vehicle's altitude in the last ground-truth sample (m, up; the truth is NED).
fn altitude(solo: &Solo) -> Option<f64> {
    let text = std::fs::read_to_string(solo.dir.join("truth.jsonl")).ok()?;
    let v: serde_json::Value = text.lines().rev().find_map(|l| serde_json::from_str(l).ok())?;
    v["vehicles"][0]["pos"][2].as_f64().map(|down| -down)
}

/// The GCS's "rigid" from `port`, asserted taken: the script saw the companion, got its
/// ACCEPTED ack and its rigid HEARTBEAT; the daemon counts one GCS command and one command
/// taken more than before (after 1.5 s: "once" is a claim about what does not come later), and
/// still flies the formation over a link it never lost.
fn rigid_taken_from(solo: &Solo, port: u16) {
    let before = solo.stats();
    let (v, stderr) = pymavlink::gcs(port, 1, 20.0);
    pymavlink::assert_switched_rigid(&v, &stderr, 1);
    until(Duration::from_secs(15), POLL, || solo.stats(), |s| s["model"] == "rigid");
    std::thread::sleep(Duration::from_millis(1500));
    let s = solo.stats();
    let more = |k: &str| s[k].as_u64().unwrap_or(0).saturating_sub(before[k].as_u64().unwrap_or(0));
    assert_eq!((more("gcs_commands"), more("commands_taken")), (1, 1), "before {before}\nafter {s}");
    assert_eq!((s["model"].as_str(), s["phase"].as_str()), (Some("rigid"), Some("formation")), "{s}");
    assert_eq!(s["fcu_link_losses"], 0, "the autopilot link through the router never dropped: {s}");
}

#[test]
fn a_daemon_flies_behind_mavproxy_and_a_command_from_the_radio_reaches_it_through_mavproxy() {
    let _one = rig::one_at_a_time();
    let (solo, ports) = form_up_behind("router-mavproxy", &Router::MavProxy);

    // The GCS behind MAVProxy shares the link: it hears the autopilot, never the companion,
    // and its command, sent blind, is taken by no one.
    let (v, stderr) = pymavlink::gcs(ports.gcs, 1, 5.0);
    assert_eq!(v["error"], "no HEARTBEAT from the companion", "behind MAVProxy: {v}\nstderr: {stderr}");
    assert_eq!(v["autopilot_type"], 2, "the autopilot's HEARTBEAT (MAV_TYPE_QUADROTOR) through MAVProxy: {v}");
    assert!(v["ack_result"].is_null(), "an ack came back to the GCS behind MAVProxy: {v}");
    let s = solo.stats();
    assert_eq!((s["gcs_commands"].as_u64(), s["model"].as_str()), (Some(0), Some("floppy")), "{s}");

    // The telemetry radio's GCS: autopilot → MAVProxy → daemon, and the ack back.
    rigid_taken_from(&solo, solo.gcs.expect("the vehicle has a GCS link").port());
}

/// A local check: `MAVLINK_ROUTERD=path/to/mavlink-routerd cargo test --release --features
/// local-firmware --test mavlink_router`.
#[cfg(feature = "local-firmware")]
#[test]
fn a_daemon_flies_behind_mavlink_router_and_the_gcs_behind_it_commands_the_swarm() {
    let _one = rig::one_at_a_time();
    let bin = PathBuf::from(std::env::var("MAVLINK_ROUTERD").expect("MAVLINK_ROUTERD names mavlink-routerd"));
    assert!(bin.exists(), "{} is missing", bin.display());
    let (solo, ports) = form_up_behind("router-mavlink-router", &Router::MavlinkRouter(bin));
    rigid_taken_from(&solo, ports.gcs);
}
