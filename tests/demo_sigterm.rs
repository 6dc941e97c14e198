//! `kill -TERM` of a running `stencil-sim demo` leaves nothing behind: the demo starts the
//! simulator and its daemons in one process group of their own, and every ground tool it runs
//! (`stencil swarm …`, `status`, `mode`) in a group of its own, and ends them all on SIGINT and
//! SIGTERM (firmware-sim/src/demo/processes.rs). Checked from /proc process by process, not
//! by group: every descendant of the demo seen before the signal, and any process naming the
//! demo's output folder, is gone after it (bounded waits throughout).

mod rig;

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

/// A process's start time (clock ticks since boot): with the pid, it names one process even
/// if the pid is reused.
fn start_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Field 22; after "(comm)" it is the 20th.
    stat[stat.rfind(')')? + 1..].split_whitespace().nth(19)?.parse().ok()
}

fn cmdline(pid: u32) -> String {
    std::fs::read(format!("/proc/{pid}/cmdline"))
        .map(|b| String::from_utf8_lossy(&b).replace('\0', " "))
        .unwrap_or_default()
}

/// Every live descendant of `root` (children, their children, …) with its start time.
fn descendants(root: u32) -> Vec<(u32, u64)> {
    let all = processes();
    let mut out: Vec<u32> = vec![root];
    let mut i = 0;
    while i < out.len() {
        let parent = out[i];
        out.extend(all.iter().filter(|p| p.2 == parent && p.1 != 'Z').map(|p| p.0));
        i += 1;
    }
    out[1..].iter().filter_map(|&p| Some((p, start_time(p)?))).collect()
}

/// Whether this very process (pid and start time) still lives (a zombie does not count).
fn alive(pid: u32, start: u64) -> bool {
    start_time(pid) == Some(start) && processes().iter().any(|p| p.0 == pid && p.1 != 'Z')
}

/// Live (not zombie: a zombie holds no sockets or memory, only its exit status) members of
/// process group `g`.
fn members(g: u32) -> Vec<u32> {
    processes().into_iter().filter(|p| p.3 == g && p.1 != 'Z').map(|p| p.0).collect()
}

#[test]
fn sigterm_to_the_demo_ends_the_simulator_and_every_daemon() {
    let (_, sim) = rig::bins();
    let dir = rig::demo::fresh_dir("sigterm");
    std::fs::create_dir_all(&dir).unwrap();
    let mut demo = Command::new(&sim)
        .args(["demo", "--no-probe-flight", "--vehicles", "8", "--duration", "30", "--out"])
        .arg(&dir)
        .stdout(std::fs::File::create(dir.join("demo.out")).unwrap())
        .stderr(std::fs::File::create(dir.join("demo.err")).unwrap())
        .spawn()
        .unwrap();
    let pid = demo.id();

    // The demo's own group.
    let own_group = processes().into_iter().find(|p| p.0 == pid).map(|p| p.3).expect("the demo in /proc");
    // Wait (bounded) until the simulator and all 8 daemons run and the daemons write stats.
    let t0 = Instant::now();
    let group = loop {
        // The long-lived children (the ground tools come and go, each in a group of its own).
        let kids: Vec<(u32, char, u32, u32)> = processes()
            .into_iter()
            .filter(|p| p.2 == pid && p.3 != own_group && p.1 != 'Z')
            .filter(|p| !["swarm", "status", "mode", "keygen"].iter().any(|t| cmdline(p.0).contains(&format!(" {t} "))))
            .collect();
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
    // Signal while a ground tool runs (`stencil swarm arm|takeoff|start` or a `status` poll):
    // the child a group-by-group check missed (issue 28).
    let t_tool = Instant::now();
    let tools = loop {
        let tools: Vec<(u32, u64)> =
            descendants(pid).into_iter().filter(|(p, _)| cmdline(*p).contains(" swarm ")).collect();
        if !tools.is_empty() {
            break tools;
        }
        if t_tool.elapsed() > Duration::from_secs(60) || demo.try_wait().unwrap().is_some() {
            let _ = demo.kill();
            panic!("no `stencil swarm` tool of the demo ran within 60 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let before = descendants(pid);
    assert!(before.len() >= 10, "simulator, 8 daemons and a ground tool: {before:?}");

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
    // Process by process: every descendant seen before the signal (the ground tool among them),
    // and anything naming the demo's folder, is gone.
    let dir_s = dir.display().to_string();
    let leftover = |before: &[(u32, u64)]| -> Vec<(u32, String)> {
        let mut l: Vec<(u32, String)> =
            before.iter().filter(|(p, t)| alive(*p, *t)).map(|(p, _)| (*p, cmdline(*p))).collect();
        l.extend(
            processes()
                .into_iter()
                .filter(|p| p.1 != 'Z' && p.0 != std::process::id() && cmdline(p.0).contains(&dir_s))
                .map(|p| (p.0, cmdline(p.0))),
        );
        l
    };
    let left = loop {
        let left = leftover(&before);
        if left.is_empty() || t1.elapsed() > Duration::from_secs(8) {
            break left;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    for (p, _) in &left {
        let _ = Command::new("kill").args(["-KILL", &p.to_string()]).status();
    }
    assert!(left.is_empty(), "left {:?} after the demo's SIGTERM: {left:?} (ground tool {tools:?})", t1.elapsed());
    let err = std::fs::read_to_string(dir.join("demo.err")).unwrap();
    assert!(err.contains("signal 15; ended ") && err.contains("process group(s)"), "{err}");
    eprintln!(
        "demo ended by SIGTERM {:.1} s after its start, while {:?} ran: its children's live processes gone {:.2} s after the signal, the demo exited at {demo_exit:.2} s, groups {group:?} empty at {:.2} s; {} descendants checked one by one",
        (t1 - t0).as_secs_f64(),
        tools.iter().map(|(p, _)| cmdline(*p)).collect::<Vec<_>>(),
        live_gone.unwrap_or(f64::NAN),
        t1.elapsed().as_secs_f64(),
        before.len()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
