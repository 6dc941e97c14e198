//! `kill -TERM` of a running `stencil-sim demo` leaves nothing behind: the demo starts the
//! simulator and its daemons in one process group of their own and ends that group on SIGINT
//! and SIGTERM (firmware-sim/src/cli/demo/processes.rs). Checked from /proc: no process whose
//! process group is the demo's children's group is left (bounded waits throughout).

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// (pid, state, parent pid, process group) of every process in /proc.
fn processes() -> Vec<(u32, char, u32, u32)> {
    let Ok(dir) = std::fs::read_dir("/proc") else { return Vec::new() };
    dir.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter_map(|pid| {
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
            // "pid (comm) state ppid pgrp …": comm may hold spaces and parentheses.
            let rest = &stat[stat.rfind(')')? + 1..];
            let mut f = rest.split_whitespace();
            let state = f.next()?.chars().next()?;
            let ppid = f.next()?.parse().ok()?;
            let pgrp = f.next()?.parse().ok()?;
            Some((pid, state, ppid, pgrp))
        })
        .collect()
}

/// Live (not zombie: a zombie holds no sockets or memory, only its exit status) members of
/// process group `g`.
fn members(g: u32) -> Vec<u32> {
    processes().into_iter().filter(|p| p.3 == g && p.1 != 'Z').map(|p| p.0).collect()
}

#[test]
fn sigterm_to_the_demo_ends_the_simulator_and_every_daemon() {
    let stencil = PathBuf::from(env!("CARGO_BIN_EXE_stencil"));
    let sim = stencil.with_file_name("stencil-sim");
    assert!(sim.exists(), "{} is missing: run `cargo test --workspace --release`", sim.display());
    let dir = std::env::temp_dir().join(format!("stencil-demo-sigterm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut demo = Command::new(&sim)
        .args(["demo", "--vehicles", "8", "--duration", "30", "--out"])
        .arg(&dir)
        .stdout(std::fs::File::create(dir.join("demo.out")).unwrap())
        .stderr(std::fs::File::create(dir.join("demo.err")).unwrap())
        .spawn()
        .unwrap();
    let pid = demo.id();

    // The demo's own group (it runs its ground tools, `stencil swarm …`, there).
    let own_group = processes().into_iter().find(|p| p.0 == pid).map(|p| p.3).expect("the demo in /proc");
    // Wait (bounded) until the simulator and all 8 daemons run and the daemons write stats.
    let t0 = Instant::now();
    let group = loop {
        let kids: Vec<(u32, char, u32, u32)> =
            processes().into_iter().filter(|p| p.2 == pid && p.3 != own_group).collect();
        let stats = (0..8).filter(|i| dir.join(format!("stats-{i}.json")).exists()).count();
        if kids.len() >= 9 && stats == 8 {
            // The flight's group (simulator + daemons) and the flight recorder's own group.
            let groups: Vec<u32> =
                kids.iter().map(|k| k.3).collect::<std::collections::BTreeSet<u32>>().into_iter().collect();
            assert!(groups.len() <= 2, "the demo's children are in its flight's and its recorder's groups: {kids:?}");
            break groups;
        }
        if let Some(s) = demo.try_wait().unwrap() {
            panic!("the demo ended before its daemons ran: {s}; {}", dir.display());
        }
        if t0.elapsed() > Duration::from_secs(60) {
            let _ = demo.kill();
            panic!("the demo's daemons were not running after 60 s: {kids:?}, {stats} stats files");
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let members = |g: &Vec<u32>| g.iter().flat_map(|&x| members(x)).collect::<Vec<_>>();
    assert!(members(&group).len() >= 9, "simulator + 8 daemons in groups {group:?}");

    let ok = Command::new("kill").args(["-TERM", &pid.to_string()]).status().unwrap().success();
    assert!(ok, "kill -TERM {pid}");
    let t1 = Instant::now();
    // When the last live member went (zombies, exited but not yet reaped, do not count).
    let mut live_gone = None;
    let status = loop {
        if live_gone.is_none() && members(&group).is_empty() {
            live_gone = Some(t1.elapsed().as_secs_f64());
        }
        if let Some(s) = demo.try_wait().unwrap() {
            break s;
        }
        if t1.elapsed() > Duration::from_secs(10) {
            let _ = demo.kill();
            panic!("the demo did not exit within 10 s of SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(status.code(), Some(128 + 15), "the demo exits 143 on SIGTERM: {status}");
    let demo_exit = t1.elapsed().as_secs_f64();
    // Its group ends with it: SIGTERM, then SIGKILL after 2 s. Wait a little beyond that.
    let left = loop {
        let left = members(&group);
        if left.is_empty() || t1.elapsed() > Duration::from_secs(5) {
            break left;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    if !left.is_empty() {
        for g in &group {
            let _ = Command::new("kill").args(["-KILL", &format!("-{g}")]).status();
        }
    }
    assert!(left.is_empty(), "processes {left:?} of groups {group:?} left {:?} after the demo's SIGTERM", t1.elapsed());
    let err = std::fs::read_to_string(dir.join("demo.err")).unwrap();
    assert!(err.contains("signal 15; ended ") && err.contains("process group(s)"), "{err}");
    eprintln!(
        "demo ended by SIGTERM: its children's live processes gone {:.2} s after the signal, the demo exited at {demo_exit:.2} s, groups {group:?} empty at {:.2} s",
        live_gone.unwrap_or(f64::NAN),
        t1.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
