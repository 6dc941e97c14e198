//! End to end on the autopilot's clock (`fcu.clock = "autopilot"`, docs/deploy.md): the rig's
//! 8 daemons over `stencil-sim run --clock-rate 3`, whose world stands still for a window of
//! wall time at a fixed simulated time (`--pause`). On the autopilot's clock the daemons'
//! setpoint rate follows the world's (the control rate per simulated second, 3× that per wall
//! second; none at all while the world stands still), no neighbour goes stale during the
//! pause and the formation holds its shape; on the host's clock (the default) the same world
//! gets the control rate per wall second and stale neighbours in the pause. Loopback only,
//! bounded waits, the simulator's fixed seed.

mod rig;

use std::time::{Duration, Instant, SystemTime};

use rig::*;
use stencil::config::{AnySwarm, SwarmFile};
use stencil::formation::Model;

/// The world's clock rate, simulated seconds per wall second.
const RATE: &str = "3";
/// When the world stops (simulated s, well after the formation has formed at 3×) and for how
/// long (wall s).
const PAUSE_AT: f64 = 110.0;
const PAUSE_WALL_S: f64 = 8.0;
/// `control.rate_hz` of the rig's swarm file (the default).
const CONTROL_HZ: f64 = 50.0;

/// Every daemon's stats file, read at one wall instant, with the simulator's time.
struct Look {
    wall: Instant,
    sim: f64,
    stats: Vec<serde_json::Value>,
}

impl Look {
    fn sum(&self, key: &str) -> u64 {
        self.stats.iter().map(|s| s[key].as_u64().unwrap_or(0)).sum()
    }
}

fn look(rig: &Rig) -> Look {
    Look { wall: Instant::now(), sim: rig.sim_time(), stats: (0..N).map(|i| rig.stats(i)).collect() }
}

/// Setpoints per daemon per simulated second and per wall second between two looks.
fn rates(a: &Look, b: &Look) -> (f64, f64) {
    let sent = (b.sum("setpoints_sent") - a.sum("setpoints_sent")) as f64 / N as f64;
    (sent / (b.sim - a.sim), sent / (b.wall - a.wall).as_secs_f64())
}

/// Every daemon's stats once each file was rewritten after `after` (they are rewritten once a
/// second of host time), bounded.
fn written_after(rig: &Rig, after: SystemTime) -> Look {
    let fresh = |i: usize| {
        std::fs::metadata(rig.dir.join(format!("stats-{i}.json"))).and_then(|m| m.modified()).is_ok_and(|t| t > after)
    };
    let all = wait::until(Duration::from_secs(10), Duration::from_millis(50), || (0..N).all(fresh), |&b| b);
    assert!(all, "the daemons' stats files were not rewritten within 10 s");
    look(rig)
}

/// What a flight through the pause saw.
struct Flight {
    /// Setpoints per daemon per simulated and per wall second in formation, and the world's
    /// rate (simulated over wall seconds) meanwhile.
    per_sim_s: f64,
    per_wall_s: f64,
    world_rate: f64,
    /// Setpoints sent while the world stood still (all daemons), over this many wall seconds.
    sent_in_pause: u64,
    pause_window_s: f64,
    /// Stale-neighbour events from 4 s before the pause to 4 s after it (simulated), all daemons.
    stale_across_pause: u64,
    /// Floppy X (mean, max, tangled) over the 16 simulated seconds before the pause.
    x: (f64, f64, bool),
    phases_after: Vec<String>,
    rig: Rig,
}

fn fly(name: &str, fcu: &str) -> Flight {
    let pause = format!("{PAUSE_AT},{PAUSE_WALL_S}");
    let sim_args = ["--clock-rate", RATE, "--pause", &pause];
    let rig = Rig::start_extra(name, false, PX4_AUTOPILOT, false, Extra { fcu, sim_args: &sim_args, sim_s: Some(400) });
    rig.to_formation();
    let t_formed = rig.fly_for(6.0);
    assert!(t_formed < PAUSE_AT - 30.0, "formation reached late ({t_formed:.1} s): no room before the pause");
    let a = written_after(&rig, SystemTime::now());
    let t0 = rig.fly_for(PAUSE_AT - 20.0 - a.sim);
    let b = written_after(&rig, SystemTime::now());
    let (per_sim_s, per_wall_s) = rates(&a, &b);
    let world_rate = (b.sim - a.sim) / (b.wall - a.wall).as_secs_f64();
    wait::clock_reaches(PAUSE_AT - 4.0, Duration::from_secs(30), || rig.sim_time());
    let before = written_after(&rig, SystemTime::now());
    // Standing still: the ground truth's last sample is the pause's.
    wait::clock_reaches(PAUSE_AT - 0.05, Duration::from_secs(30), || rig.sim_time());
    let p0 = written_after(&rig, SystemTime::now());
    let p1 = written_after(&rig, SystemTime::now() + Duration::from_millis(2500));
    assert!(rig.sim_time() < PAUSE_AT + 0.05, "the pause ended before it was looked at (machine too slow)");
    let sent_in_pause = p1.sum("setpoints_sent") - p0.sum("setpoints_sent");
    let pause_window_s = (p1.wall - p0.wall).as_secs_f64();
    rig.fly_for(4.0);
    let after = written_after(&rig, SystemTime::now());
    let (_, any) = SwarmFile::open(&rig.swarm).unwrap();
    let AnySwarm::D2(swarm) = any else { unreachable!() };
    let x = judge(&swarm, Model::Floppy, &rig.truth(), t0, before.sim.min(PAUSE_AT));
    Flight {
        per_sim_s,
        per_wall_s,
        world_rate,
        sent_in_pause,
        pause_window_s,
        stale_across_pause: after.sum("stale_neighbour_events") - before.sum("stale_neighbour_events"),
        x,
        phases_after: after.stats.iter().map(|s| s["phase"].as_str().unwrap_or("").to_string()).collect(),
        rig,
    }
}

fn report(what: &str, f: &Flight) {
    eprintln!(
        "{what}: world {:.2}× wall; setpoints per daemon {:.1}/simulated s, {:.1}/wall s; {} sent in {:.1} wall s of \
         pause; {} stale-neighbour events across it; floppy X mean {:.5} max {:.5} m² tangled {}",
        f.world_rate,
        f.per_sim_s,
        f.per_wall_s,
        f.sent_in_pause,
        f.pause_window_s,
        f.stale_across_pause,
        f.x.0,
        f.x.1,
        f.x.2
    );
}

#[test]
fn on_the_autopilots_clock_the_daemons_follow_a_fast_and_a_paused_world() {
    let _one = one_at_a_time();
    let f = fly("clock-autopilot", "clock = \"autopilot\"\n");
    report("fcu.clock = autopilot", &f);
    assert!(f.world_rate > 2.0, "the world did not run fast ({:.2}×): nothing to follow", f.world_rate);
    let share = f.per_sim_s / CONTROL_HZ;
    assert!(
        (0.85..=1.05).contains(&share),
        "setpoints per simulated second {:.1}, control rate {CONTROL_HZ}",
        f.per_sim_s
    );
    assert!(f.per_wall_s > 2.0 * CONTROL_HZ, "setpoints per wall second {:.1} at {:.2}×", f.per_wall_s, f.world_rate);
    assert_eq!(f.sent_in_pause, 0, "setpoints sent while the autopilots' time stood still");
    assert_eq!(f.stale_across_pause, 0, "neighbours declared stale during a world pause");
    assert!(f.phases_after.iter().all(|p| p == "formation"), "after the pause: {:?}", f.phases_after);
    // The bound of daemon_e2e's floppy flight: the sensing floor with a factor 5 for latency.
    let bound = 5.0 * 4.0 * SIGMA_POS * SIGMA_POS;
    assert!(
        !f.x.2 && f.x.0 < bound,
        "the formation did not hold: X {:.5} m² (bound {bound:.5}), tangled {}",
        f.x.0,
        f.x.2
    );
    let stats = f.rig.stats(0);
    assert_eq!(stats["clock"], "autopilot");
    assert_eq!(stats["autopilot_restarts"], 0);
    assert!(stats["autopilot_time_stops"].as_u64() >= Some(1), "the pause was not seen as a stop: {stats}");
}

#[test]
fn on_the_hosts_clock_the_daemons_keep_wall_time_in_the_same_world() {
    let _one = one_at_a_time();
    let f = fly("clock-host", "");
    report("fcu.clock = host", &f);
    assert!(f.world_rate > 2.0, "the world did not run fast ({:.2}×)", f.world_rate);
    assert!(
        f.per_sim_s < 0.8 * CONTROL_HZ,
        "setpoints per simulated second {:.1}: the host's clock paces by wall time",
        f.per_sim_s
    );
    assert!(f.stale_across_pause > 0, "on the host's clock the pause makes neighbours stale");
    assert_eq!(f.rig.stats(0)["clock"], "host");
}
