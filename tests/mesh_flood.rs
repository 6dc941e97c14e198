//! Issue 28, items 1 and 3, end to end (the rig in `rig/`: 8 daemons on an **unsigned** mesh,
//! the emulated PX4 autopilots, judged from the simulator's ground truth):
//! 1. hostile position reports under the target's neighbours' roster ids — NaN, ±inf, ±1e30,
//!    3.4e38 and 1e−45 fields, positions a few metres off the pattern, sender clocks of 0,
//!    0xFFFFFFFF and at random — 300 a second for 10 s, move the target's delivered |a| by at
//!    most 2× and the ring's X by at most 1.5× what they were in the 10 s before;
//! 2. floods of 3 000 heartbeats from systems not in the roster, every 2 s for 10 s, never make
//!    the target's neighbours stale nor make it hold.

mod rig;

use std::net::UdpSocket;
use std::time::Duration;

use rig::*;
use stencil::config::{AnySwarm, SwarmFile};
use stencil::formation::Model;
use stencil::mesh::protocol;
use stencil::mesh::wire::Codec;

const TARGET: usize = 0;

fn unix() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64()
}

fn count(rig: &Rig, i: usize, field: &str) -> u64 {
    rig.stats(i)[field].as_u64().unwrap_or_else(|| panic!("slot {i}: no {field}"))
}

/// A deterministic generator for the forgeries (xorshift64*).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[(self.next() % xs.len() as u64) as usize]
    }
}

/// The target's delivered horizontal |a| (mean) over [t0, t1], from the ground truth.
fn mean_accel(rig: &Rig, t0: f64, t1: f64) -> f64 {
    let text = std::fs::read_to_string(rig.dir.join("truth.jsonl")).unwrap();
    let a: Vec<f64> = text
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v["kind"] == "state" && v["t"].as_f64().is_some_and(|t| t >= t0 && t <= t1))
        .filter_map(|v| {
            let veh = v["vehicles"].as_array()?.iter().find(|x| x["id"] == TARGET as u64 + 1)?.clone();
            Some(veh["acc"][0].as_f64()?.hypot(veh["acc"][1].as_f64()?))
        })
        .collect();
    assert!(a.len() >= 20, "too few truth samples in [{t0}, {t1}]");
    a.iter().sum::<f64>() / a.len() as f64
}

/// One forged LOCAL_POSITION_NED under neighbour `sysid` (slot sysid − 1 of the ring).
fn forgery(rng: &mut Rng, sysid: u8) -> Vec<u8> {
    const HOSTILE: [f64; 8] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e30, -1e30, 3.4e38, 1e-45, 0.0];
    let slot = (sysid - 1) as f64;
    let angle = std::f64::consts::TAU * slot / N as f64;
    let plausible = [
        RADIUS * angle.cos() + 3.0 * (rng.uniform() - 0.5),
        RADIUS * angle.sin() + 3.0 * (rng.uniform() - 0.5),
        0.3,
        -0.3,
    ];
    let [x, y, vx, vy] = plausible.map(|p| if rng.uniform() < 0.5 { rng.pick(&HOSTILE) } else { p });
    let clock = match rng.next() % 3 {
        0 => 0,
        1 => u32::MAX,
        _ => rng.next() as u32,
    };
    let msg = protocol::state(clock, [x, y, -6.0], [vx, vy, 0.0]);
    Codec::new(sysid, protocol::COMPONENT, None).encode(unix(), &msg)
}

#[test]
fn hostile_reports_and_heartbeat_floods_barely_move_a_drone_on_an_open_mesh() {
    let _one = one_at_a_time();
    let rig = Rig::start("flood", false);
    let (_, any) = SwarmFile::open(&rig.swarm).unwrap();
    let AnySwarm::D2(swarm) = any else { unreachable!() };
    rig.to_formation();
    rig.fly_for(5.0);

    // Baseline.
    let b0 = rig.sim_time();
    let b1 = rig.fly_for(10.0);
    let (a_base, (x_base, _, _)) = (mean_accel(&rig, b0, b1), judge(&swarm, Model::Floppy, &rig.truth(), b0, b1));

    // 1. Hostile reports under the target's four neighbours' ids, 300/s for 10 s.
    let neighbours: [u8; 4] = [2, 3, N as u8 - 1, N as u8];
    let attacker = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut rng = Rng(0x5eed_f00d);
    let rejected0 = count(&rig, TARGET, "mesh_rejected_reports");
    let f0 = rig.sim_time();
    let start = std::time::Instant::now();
    let mut sent = 0u32;
    while start.elapsed() < Duration::from_secs(10) {
        for _ in 0..3 {
            let id = rng.pick(&neighbours);
            let f = forgery(&mut rng, id);
            attacker.send_to(&f, ("127.0.0.1", rig.mesh[TARGET])).unwrap();
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let f1 = rig.sim_time();
    let (a_flood, (x_flood, _, tangled)) =
        (mean_accel(&rig, f0, f1), judge(&swarm, Model::Floppy, &rig.truth(), f0, f1));
    let s = rig.stats(TARGET);
    eprintln!(
        "hostile reports: {sent} sent, {} rejected, {} quarantines, {} outlier member-ticks; target |a| {a_base:.3} → \
         {a_flood:.3} m/s², X {x_base:.5} → {x_flood:.5} m²",
        count(&rig, TARGET, "mesh_rejected_reports") - rejected0,
        s["mesh_quarantines"],
        s["outliers_left_out"],
    );
    assert!(!tangled, "the ring tangled under the hostile reports");
    assert!(a_flood <= 2.0 * a_base, "the target's |a| went {a_base:.3} → {a_flood:.3} m/s² (> 2×)");
    assert!(x_flood <= 1.5 * x_base, "X went {x_base:.5} → {x_flood:.5} m² (> 1.5×)");

    // 2. Heartbeat floods from systems outside the roster: 3 000 every 2 s, from 30 sources.
    rig.fly_for(3.0);
    let (stale0, hold0) = (count(&rig, TARGET, "stale_neighbour_events"), count(&rig, TARGET, "hold_ticks"));
    let sources: Vec<UdpSocket> = (0..30).map(|_| UdpSocket::bind("127.0.0.1:0").unwrap()).collect();
    let h0 = rig.sim_time();
    for burst in 0..5u8 {
        let t = std::time::Instant::now();
        for k in 0..3000usize {
            let sysid = 200 + ((k + burst as usize) % 50) as u8;
            let hb = Codec::new(sysid, 190, None).encode(unix(), &protocol::ground_heartbeat());
            sources[k % sources.len()].send_to(&hb, ("127.0.0.1", rig.mesh[TARGET])).unwrap();
        }
        std::thread::sleep(Duration::from_secs(2).saturating_sub(t.elapsed()));
    }
    let h1 = rig.sim_time();
    let s = rig.stats(TARGET);
    let (stale, hold) =
        (count(&rig, TARGET, "stale_neighbour_events") - stale0, count(&rig, TARGET, "hold_ticks") - hold0);
    eprintln!(
        "heartbeat flood over {:.1} s of sim time: {stale} stale-neighbour events, {hold} hold ticks, {} datagrams \
         dropped by the flood budget",
        h1 - h0,
        s["mesh_flood_dropped"]
    );
    assert_eq!((stale, hold), (0, 0), "the heartbeat flood starved the formation");
    assert_eq!(s["phase"], "formation");
}
