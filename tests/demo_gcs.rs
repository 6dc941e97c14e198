//! `stencil-sim demo --gcs --gcs-port P` gives every vehicle a GCS link streaming to
//! 127.0.0.1:P (14550 by default, where QGroundControl and MAVProxy listen): a socket on a port
//! this test reserves hears every autopilot's HEARTBEAT, and once it speaks (a GCS heartbeat
//! back, as QGroundControl does), the daemons' heartbeats (component 191) routed by the
//! autopilots. The demo is then ended with SIGTERM. Loopback only, bounded in time.

mod rig;

use std::collections::BTreeSet;
use std::net::{SocketAddr, UdpSocket};
use std::process::Command;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;

const N: u32 = 5;

fn gcs_heartbeat(to: SocketAddr, sock: &UdpSocket, seq: u8) {
    let hb = rig::gcs_heartbeat();
    let mut frame = Vec::new();
    mavlink::write_v2_msg(&mut frame, MavHeader { system_id: 255, component_id: 190, sequence: seq }, &hb).unwrap();
    sock.send_to(&frame, to).unwrap();
}

#[test]
fn demo_gcs_streams_every_vehicles_heartbeat_to_the_chosen_port() {
    let (_, sim) = rig::bins();
    let dir = rig::demo::fresh_dir("gcs");
    std::fs::create_dir_all(&dir).unwrap();
    // The port the test listens on: reserved by holding it.
    let gcs = UdpSocket::bind("127.0.0.1:0").unwrap();
    gcs.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
    let port = gcs.local_addr().unwrap().port();
    let mut demo = Command::new(&sim)
        .args([
            "demo",
            "--no-probe-flight",
            "--vehicles",
            &N.to_string(),
            "--duration",
            "20",
            "--gcs",
            "--gcs-port",
            &port.to_string(),
        ])
        .arg("--out")
        .arg(&dir)
        .stdout(std::fs::File::create(dir.join("demo.out")).unwrap())
        .stderr(std::fs::File::create(dir.join("demo.err")).unwrap())
        .spawn()
        .unwrap();

    let t0 = Instant::now();
    let (mut autopilots, mut companions) = (BTreeSet::new(), BTreeSet::new());
    let mut vehicle_ports = BTreeSet::new();
    let mut buf = [0u8; 2048];
    let mut seq = 0u8;
    while autopilots.len() < N as usize || companions.len() < N as usize {
        if let Some(s) = demo.try_wait().unwrap() {
            panic!("the demo ended ({s}) before the GCS heard everyone; {}", dir.display());
        }
        if t0.elapsed() > Duration::from_secs(60) {
            let _ = demo.kill();
            panic!("after 60 s on port {port}: autopilots {autopilots:?}, companions {companions:?}");
        }
        let Ok((n, from)) = gcs.recv_from(&mut buf) else { continue };
        if vehicle_ports.insert(from) {
            // Answer like a GCS: the autopilot learns the route and passes its companion on.
            gcs_heartbeat(from, &gcs, seq);
            seq = seq.wrapping_add(1);
        }
        let mut r = mavlink::MavlinkReader::new(&buf[..n]);
        while let Ok((h, apm::MavMessage::HEARTBEAT(hb))) = r.read_any_message::<apm::MavMessage>() {
            match (h.component_id, hb.mavtype) {
                (1, apm::MavType::MAV_TYPE_QUADROTOR) => autopilots.insert(h.system_id),
                (191, apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER) => companions.insert(h.system_id),
                _ => false,
            };
        }
    }
    let want: BTreeSet<u32> = (1..=N).collect();
    assert_eq!((&autopilots, &companions), (&want, &want));
    assert_eq!(vehicle_ports.len(), N as usize, "one GCS link per vehicle: {vehicle_ports:?}");
    let out = std::fs::read_to_string(dir.join("demo.out")).unwrap_or_default();
    assert!(out.contains("GCS links (vehicle 1"), "the demo names its GCS links: {out}");
    eprintln!("heard {N} autopilots and {N} daemons on port {port} after {:.1} s", t0.elapsed().as_secs_f64());

    let ok = Command::new("kill").args(["-TERM", &demo.id().to_string()]).status().unwrap().success();
    assert!(ok, "kill -TERM the demo");
    let t1 = Instant::now();
    while demo.try_wait().unwrap().is_none() {
        assert!(t1.elapsed() < Duration::from_secs(20), "the demo did not end on SIGTERM");
        std::thread::sleep(Duration::from_millis(100));
    }
}
