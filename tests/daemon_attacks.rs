//! End to end, real processes (the rig in `rig/`): a **signed** swarm of 8 daemons flown with
//! the bundled tools from arm to land, under the attacks of issue 10 — unsigned commands and
//! relay storms, a captured signed command replayed to a daemon restarted seconds later, spoofed
//! autopilot frames (heartbeat, home, an own position of 1e30) on a drone's autopilot link, and
//! a flood of status subscriptions. Judged from the daemons' counters and the ground truth.

mod rig;

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use rig::*;
use stencil::config::{AnySwarm, SwarmFile};
use stencil::formation::Model;
use stencil::mesh::protocol::{self, Command, CommandKey, Request, SEQ_NEXT};
use stencil::mesh::wire::Codec;

fn unix() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64()
}

fn count(rig: &Rig, i: usize, field: &str) -> u64 {
    rig.stats(i)[field].as_u64().unwrap_or_else(|| panic!("slot {i}: no {field}"))
}

fn fcu_frame(msg: &apm::MavMessage, sysid: u8) -> Vec<u8> {
    let mut f = Vec::new();
    mavlink::write_v2_msg(&mut f, MavHeader { system_id: sysid as u32, component_id: 1, sequence: 0 }, msg).unwrap();
    f
}

#[test]
fn a_signed_swarm_flies_arm_to_land_and_shrugs_off_storms_replays_and_spoofs() {
    let mut rig = Rig::start("attacks", true);
    let (file, any) = SwarmFile::open(&rig.swarm).unwrap();
    let AnySwarm::D2(swarm) = any else { unreachable!() };
    let key = file.mesh_key().unwrap().expect("the rig's swarm is signed");
    let all: Vec<usize> = (0..N).collect();

    // The operator's tools sign: the whole sequence goes through.
    rig.to_formation();
    std::thread::sleep(Duration::from_secs(3));

    // 1. Unsigned commands (what used to land the swarm from any host) and an unsigned storm.
    let mut stranger = Codec::new(255, 190, None);
    let land = |id| Command::flight(CommandKey { origin: 255, id }, Request::Land).encode();
    let refused0: Vec<u64> = all.iter().map(|&i| count(&rig, i, "mesh_signature_refused")).collect();
    for id in [601, 602] {
        for &p in &rig.mesh {
            send_raw(p, &stranger.encode(unix(), &land(id)));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    // 2. A signed storm: two commands with different ids 50 ms apart (no-ops in formation).
    let mut ground = Codec::new(255, 190, Some(key)).with_signing_state(42, 5.0, &Default::default());
    let start = |id| Command::flight(CommandKey { origin: 255, id }, Request::Start).encode();
    send_raw(rig.mesh[0], &ground.encode(unix(), &start(611)));
    std::thread::sleep(Duration::from_millis(50));
    send_raw(rig.mesh[1], &ground.encode(unix(), &start(612)));
    std::thread::sleep(Duration::from_secs(2));
    let relayed = |rig: &Rig| -> Vec<u64> { (0..N).map(|i| count(rig, i, "relayed")).collect() };
    let r1 = relayed(&rig);
    std::thread::sleep(Duration::from_secs(3));
    assert_eq!(relayed(&rig), r1, "commands still circulating");
    for (i, r0) in refused0.iter().enumerate() {
        assert_eq!(rig.stats(i)["phase"], "formation", "slot {i}: an unsigned land was obeyed");
        assert!(count(&rig, i, "mesh_signature_refused") >= r0 + 2, "slot {i}: unsigned frames not refused");
    }

    // 3. Spoofed autopilot frames on drone 2's link (heartbeat disarmed, a far HOME_POSITION,
    // an own position of 1e30), 20 Hz for 4 s, from another address with the right ids.
    let target = 2;
    let link = rig.fcu_local(target);
    let spoofer = UdpSocket::bind("127.0.0.1:0").unwrap();
    let sysid = target as u8 + 1;
    let hb = apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_PX4,
        mavtype: apm::MavType::MAV_TYPE_QUADROTOR,
        ..Default::default()
    });
    let home = apm::MavMessage::HOME_POSITION(apm::HOME_POSITION_DATA {
        latitude: 473_978_000,
        x: 11.4,
        ..Default::default()
    });
    let foreign = |rig: &Rig| count(rig, target, "fcu_foreign_frames") + count(rig, target, "fcu_foreign_datagrams");
    let foreign0 = foreign(&rig);
    let t0 = rig.sim_time();
    let spoof_start = Instant::now();
    let mut ms = 10_000_000u32;
    while spoof_start.elapsed() < Duration::from_secs(4) {
        ms += 50;
        let own = apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
            time_boot_ms: ms,
            x: 1e30,
            ..Default::default()
        });
        for m in [&hb, &home, &own] {
            spoofer.send_to(&fcu_frame(m, sysid), link).unwrap();
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let counted = wait::until(Duration::from_secs(5), wait::POLL, || foreign(&rig), |&f| f >= foreign0 + 200);
    let t1 = rig.sim_time();
    assert!(counted >= foreign0 + 200, "spoofed frames not counted: {counted} against {foreign0} before");
    assert_eq!(rig.stats(target)["phase"], "formation", "the spoofed heartbeat knocked drone {target} out");
    let (x, x_max, tangled) = judge(&swarm, Model::Floppy, &rig.truth(), t0, t1);
    let floor = 5.0 * 4.0 * SIGMA_POS * SIGMA_POS;
    eprintln!("during the autopilot-link spoof: X mean {x:.5} max {x_max:.5} m² (sensing floor {floor:.5})");
    assert!(!tangled && x < floor, "the spoof moved the ring: X {x}");

    // 4. A subscription flood: 300 sources × 50 unsigned GCS heartbeats get nothing back; the
    // signed ground tool still reads every daemon.
    let sources: Vec<UdpSocket> = (0..300).map(|_| UdpSocket::bind("127.0.0.1:0").unwrap()).collect();
    let sub = stranger.encode(unix(), &protocol::ground_heartbeat());
    let mut sent = 0usize;
    for _ in 0..50 {
        for s in &sources {
            s.send_to(&sub, SocketAddr::from(([127, 0, 0, 1], rig.mesh[0]))).unwrap();
            sent += sub.len();
        }
    }
    // "Nothing comes back" is a claim about a span of time: the window is the check.
    std::thread::sleep(Duration::from_secs(2));
    let mut got = 0usize;
    let mut buf = [0u8; 2048];
    for s in &sources {
        s.set_nonblocking(true).unwrap();
        while let Ok(n) = s.recv(&mut buf) {
            got += n;
        }
    }
    eprintln!("subscription flood: {sent} bytes in, {got} bytes out");
    assert_eq!(got, 0, "unsigned subscriptions were answered on a signed mesh");
    let (ok, out) = rig.cli(&["status", "--once", "--json"]);
    let rows: Vec<serde_json::Value> = serde_json::from_str(out.trim()).unwrap_or_default();
    assert!(ok && rows.len() == N, "the signed status tool heard {} of {N}: {out}", rows.len());

    // 5. A captured signed command, replayed to a daemon restarted seconds later. The capture:
    // a signed `mode rigid` the operator sent (it switches the swarm); then the operator goes
    // back to floppy with the bundled tool.
    let captured =
        ground.encode(unix(), &Command::model(CommandKey { origin: 255, id: 620 }, SEQ_NEXT, Model::Rigid).encode());
    for &p in &rig.mesh {
        send_raw(p, &captured);
    }
    let models = rig.stats_when(Duration::from_secs(10), |_, s| s["model"] == "rigid");
    let models: Vec<&serde_json::Value> = models.iter().map(|s| &s["model"]).collect();
    assert!(models.iter().all(|m| *m == "rigid"), "the signed command switched everyone: {models:?}");
    let (ok, out) = rig.cli(&["mode", "floppy"]);
    assert!(ok, "stencil mode floppy (signed): {out}");
    let victim = 5;
    let _ = rig.procs.0[1 + victim].kill();
    let _ = rig.procs.0[1 + victim].wait();
    let restarted = rig.spawn_daemon(victim, 1);
    rig.procs.0[1 + victim] = restarted;
    // The restarted daemon's own stats: it has taken no command yet (its predecessor took two).
    let taken = || rig.stats(victim)["commands_taken"].as_u64();
    let fresh = wait::until(Duration::from_secs(10), wait::POLL, taken, |&c| c == Some(0));
    assert_eq!(fresh, Some(0), "the restarted daemon never wrote its stats");
    let before = count(&rig, victim, "mesh_signature_refused");
    send_raw(rig.mesh[victim], &captured);
    wait::until(Duration::from_secs(5), wait::POLL, || count(&rig, victim, "mesh_signature_refused"), |&r| r > before);
    let s = rig.stats(victim);
    assert_eq!(s["model"], "floppy", "the restarted daemon obeyed a replayed command: {s}");
    assert!(count(&rig, victim, "mesh_signature_refused") > before, "the replay was not refused: {s}");
    assert_eq!(count(&rig, victim, "commands_taken"), 0, "the restarted daemon took a command: {s}");
    // What made the restart safe: the accepted timestamp of the capture's stream was on disk.
    let state = std::fs::read_to_string(rig.dir.join("state").join(format!("signing-{}.json", victim + 1))).unwrap();
    let state: stencil::mesh::signing::GuardState = serde_json::from_str(&state).unwrap();
    assert!(
        state.streams.iter().any(|s| (s.0, s.1, s.2) == (42, 255, 190)),
        "capture's stream not persisted: {state:?}"
    );
    // The restarted daemon picks its airborne vehicle up; fly it again. Its autopilot may still
    // be leaving OFFBOARD for its offboard-loss hold (the killed daemon's stream stopped): a
    // `start` taken in that second is undone by the failsafe and the daemon waits for the next
    // one, as an operator would send it.
    rig.wait_phase(&[victim], "hovering", Duration::from_secs(10));
    for _ in 0..3 {
        rig.swarm_cmd("start", Duration::from_secs(10));
        if phase_reached(&rig.dir, &[victim], "formation", Duration::from_secs(10)) {
            break;
        }
    }
    rig.wait_phase(&all, "formation", Duration::from_secs(45));

    // Land with the tool; every daemon stops within 1 s of SIGTERM.
    rig.swarm_cmd("land", Duration::from_secs(10));
    rig.wait_phase(&all, "idle", Duration::from_secs(40));
    for (k, c) in rig.procs.0.iter_mut().enumerate().skip(1) {
        let t0 = Instant::now();
        assert!(std::process::Command::new("kill").args(["-TERM", &c.id().to_string()]).status().unwrap().success());
        while c.try_wait().unwrap().is_none() {
            assert!(t0.elapsed() < Duration::from_secs(1), "daemon {} still running 1 s after SIGTERM", k - 1);
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}
