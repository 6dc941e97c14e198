//! The demo's child processes: one process group per demo, ended on SIGINT, SIGTERM, a panic
//! or any return — the demo never leaves a simulator or a daemon behind. Also the binaries'
//! paths, free loopback ports, and the children's CPU and memory.

use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::{Child, Command};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use nix::sys::signal::{killpg, Signal};
use nix::unistd::Pid;

use super::error::{DemoError, Result};

/// Process groups of the demo's live flights and tools, for the signal handler.
static GROUPS: Mutex<Vec<i32>> = Mutex::new(Vec::new());
/// Set by the signal handler: the demo is ending with the signal's exit status.
static ENDING: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Installs the SIGINT/SIGTERM handler once: it ends every live group, then exits 130/143.
pub fn end_children_on_signals() -> Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals =
        signal_hook::iterator::Signals::new([SIGINT, SIGTERM]).map_err(|e| DemoError::at("signal handler", e))?;
    std::thread::spawn(move || {
        if let Some(sig) = signals.forever().next() {
            ENDING.store(true, std::sync::atomic::Ordering::SeqCst);
            let groups = GROUPS.lock().map(|g| g.clone()).unwrap_or_default();
            for g in &groups {
                end_group(*g, || reap(*g));
            }
            eprintln!("stencil-sim demo: signal {sig}; ended {} process group(s)", groups.len());
            std::process::exit(128 + sig);
        }
    });
    Ok(())
}

/// Collects the exit status of every child of this process in group `pgid` that has ended
/// (only where nothing will touch their `Child` handles again: the signal handler, which exits).
fn reap(pgid: i32) {
    use nix::sys::wait::{waitpid, WaitPidFlag, WaitStatus};
    while let Ok(s) = waitpid(Pid::from_raw(-pgid), Some(WaitPidFlag::WNOHANG)) {
        if s == WaitStatus::StillAlive {
            break;
        }
    }
}

/// SIGTERM to the group, then SIGKILL to what is left after 2 s. `collect` reaps the members
/// that ended: an ended child not yet waited for still counts as a member (a zombie), and
/// without it every end would wait the full 2 s.
fn end_group(pgid: i32, mut collect: impl FnMut()) {
    let pg = Pid::from_raw(pgid);
    if killpg(pg, Signal::SIGTERM).is_err() {
        return;
    }
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(2) {
        collect();
        // Signal 0 tests whether any member is left.
        if killpg(pg, None).is_err() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = killpg(pg, Signal::SIGKILL);
}

/// Runs a short-lived tool (`stencil swarm …`, `status`, `mode`, `keygen`, `analyze`) to its
/// end and collects its output, as [`Command::output`] — but in a process group of its own,
/// registered for the signal handler while it runs: a tool in the demo's own group would
/// outlive a `kill -TERM` of the demo (the signal reaches the demo alone, and the handler ends
/// only registered groups). The lock is held from spawn to registration, so a signal arriving
/// in between waits for the group to be listed.
pub fn output(mut cmd: Command) -> std::io::Result<std::process::Output> {
    use std::os::unix::process::CommandExt;
    use std::process::Stdio;
    cmd.process_group(0).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    let child = {
        let mut groups = GROUPS.lock().unwrap_or_else(|p| p.into_inner());
        let child = cmd.spawn()?;
        groups.push(child.id() as i32);
        child
    };
    let g = child.id() as i32;
    let out = child.wait_with_output();
    GROUPS.lock().unwrap_or_else(|p| p.into_inner()).retain(|x| *x != g);
    // A tool the signal handler ended has failed: do not act on that (the demo would report
    // the failure and exit 1 before the handler exits 128 + signal, ending the other groups).
    while ENDING.load(std::sync::atomic::Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(100));
    }
    out
}

/// The children of one flight, in one process group (the first child's id); all ended when
/// this is dropped (also while a panic unwinds).
#[derive(Default)]
pub struct Children {
    pub list: Vec<Child>,
    group: Option<i32>,
}

impl Children {
    /// Starts `cmd` in this flight's process group.
    pub fn spawn(&mut self, mut cmd: Command, what: &str) -> Result<&mut Child> {
        use std::os::unix::process::CommandExt;
        cmd.process_group(self.group.unwrap_or(0));
        let c = cmd.spawn().map_err(|e| DemoError::at(format!("starting {what}"), e))?;
        if self.group.is_none() {
            let g = c.id() as i32;
            self.group = Some(g);
            if let Ok(mut gs) = GROUPS.lock() {
                gs.push(g);
            }
        }
        self.list.push(c);
        Ok(self.list.last_mut().expect("just pushed"))
    }

    /// Ends one child (a daemon killed on purpose, `--kill-daemons`).
    pub fn kill(&mut self, i: usize) {
        if let Some(c) = self.list.get_mut(i) {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        if let Some(g) = self.group {
            let list = &mut self.list;
            end_group(g, || {
                for c in list.iter_mut() {
                    let _ = c.try_wait();
                }
            });
            if let Ok(mut gs) = GROUPS.lock() {
                gs.retain(|x| *x != g);
            }
        }
        for c in &mut self.list {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// `stencil` and `stencil-sim`, side by side.
pub fn binaries() -> Result<(PathBuf, PathBuf)> {
    let me = std::env::current_exe().map_err(|e| DemoError::at("where is this executable?", e))?;
    let dir = me.parent().ok_or_else(|| DemoError::Process("executable has no directory".into()))?;
    let stencil = dir.join("stencil");
    if !stencil.exists() {
        let why =
            format!("{} not found: build both binaries with `cargo build --release --workspace`", stencil.display());
        return Err(DemoError::Process(why));
    }
    Ok((stencil, me))
}

/// `n` free loopback UDP ports *below* the kernel's ephemeral range: a port taken from that
/// range and released could be handed to another socket (a daemon's autopilot link binds an
/// ephemeral port) before its daemon binds it. Each is tested by binding it.
pub fn reserve_ports(n: usize) -> Result<Vec<u16>> {
    let range = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range").unwrap_or_default();
    let low: u16 = range.split_whitespace().next().and_then(|v| v.parse().ok()).unwrap_or(32768);
    let span = low.saturating_sub(20_000).max(1);
    // A different start per process, so that demos running side by side rarely meet.
    let mut p = 20_000 + (std::process::id() % span as u32) as u16;
    let mut out = Vec::with_capacity(n);
    for _ in 0..span {
        if out.len() == n {
            break;
        }
        if UdpSocket::bind(("127.0.0.1", p)).is_ok() {
            out.push(p);
        }
        p = if p + 1 >= low { 20_000 } else { p + 1 };
    }
    if out.len() < n {
        return Err(DemoError::Process(format!("only {} free UDP ports between 20000 and {low}", out.len())));
    }
    Ok(out)
}

/// CPU seconds and resident memory of each child process, sampled at two moments.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ProcReport {
    /// Wall seconds between the two samples.
    pub wall_s: f64,
    /// Percent of one core per daemon over that time: mean and max.
    pub daemon_cpu_percent_mean: f64,
    pub daemon_cpu_percent_max: f64,
    /// Each daemon's, in slot order.
    pub daemon_cpu_percent: Vec<f64>,
    /// Resident memory per daemon at the end (VmRSS), MiB: mean and max.
    pub daemon_rss_mib_mean: f64,
    pub daemon_rss_mib_max: f64,
    /// The simulator (all vehicles), percent of one core.
    pub sim_cpu_percent: f64,
    /// Simulated seconds per wall second over the same time (1 = real time).
    pub sim_realtime_factor: f64,
    /// Per control tick, mean over the daemons, over the same time: wake-ups (the kernel's
    /// voluntary context switches, /proc/PID/status), the shell's own wake-ups (events its
    /// loop handled) and the system calls it made on its sockets (mesh and autopilot link;
    /// the runtime's `epoll_wait` and empty reads come on top: docs/performance-daemon.md).
    /// NaN without the counters.
    pub daemon_wakeups_per_tick: f64,
    pub daemon_shell_wakeups_per_tick: f64,
    pub daemon_io_calls_per_tick: f64,
}

/// One daemon's cost counters at one moment: the kernel's count of its voluntary context
/// switches, and its stats file's control ticks, shell wake-ups and socket calls.
#[derive(Clone, Copy, Debug, Default)]
pub struct Costs {
    switches: Option<u64>,
    ticks: u64,
    wakeups: u64,
    io_calls: u64,
}

/// Every daemon's [`Costs`] now, in slot order (their stats files are in `out`).
pub fn costs_of(children: &Children, out: &std::path::Path) -> Vec<Costs> {
    let count = |v: &serde_json::Value, k: &str| v[k].as_u64().unwrap_or(0);
    children.list[1..]
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let text = std::fs::read_to_string(out.join(format!("stats-{i}.json"))).unwrap_or_default();
            let v: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
            Costs {
                switches: crate::procstat::status_count(&c.id().to_string(), "voluntary_ctxt_switches"),
                ticks: count(&v, "control_ticks"),
                wakeups: count(&v, "shell_wakeups"),
                io_calls: count(&v, "mesh_calls") + count(&v, "fcu_calls"),
            }
        })
        .collect()
}

/// Mean over the daemons of (wake-ups, shell wake-ups, socket calls) per control tick between
/// `a` and `b`.
fn per_tick(a: &[Costs], b: &[Costs]) -> (f64, f64, f64) {
    let d: Vec<(Costs, Costs)> = a.iter().zip(b).filter(|(a, b)| b.ticks > a.ticks).map(|(a, b)| (*a, *b)).collect();
    let mean = |f: &dyn Fn(&Costs, &Costs) -> Option<f64>| {
        let v: Vec<f64> = d.iter().filter_map(|(a, b)| f(a, b).map(|x| x / (b.ticks - a.ticks) as f64)).collect();
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    (
        mean(&|a, b| Some(b.switches?.checked_sub(a.switches?)? as f64)),
        mean(&|a, b| Some(b.wakeups.saturating_sub(a.wakeups) as f64)),
        mean(&|a, b| Some(b.io_calls.saturating_sub(a.io_calls) as f64)),
    )
}

/// Every child's CPU seconds now (the simulator first).
pub fn cpu_of(children: &Children) -> Vec<Option<f64>> {
    children.list.iter().map(|c| crate::procstat::cpu_seconds(&c.id().to_string())).collect()
}

/// Resident memory of every daemon now, MiB (killed ones left out).
pub fn rss_of(children: &Children) -> Vec<f64> {
    children.list[1..]
        .iter()
        .filter_map(|c| crate::procstat::memory_bytes(&c.id().to_string(), "VmRSS"))
        .map(|b| b as f64 / (1024.0 * 1024.0))
        .collect()
}

/// The children's CPU and memory since `cpu0` (and the daemons' costs since `costs0`, their
/// stats files in `out`), over `wall_s` in which the simulator flew `sim_s`.
pub fn proc_report(
    children: &Children,
    (cpu0, costs0): (&[Option<f64>], &[Costs]),
    out: &std::path::Path,
    wall_s: f64,
    sim_s: f64,
) -> ProcReport {
    let cpu1 = cpu_of(children);
    let (wakeups, shell, calls) = per_tick(costs0, &costs_of(children, out));
    let pct: Vec<f64> =
        cpu0.iter().zip(&cpu1).map(|(a, b)| b.zip(*a).map_or(f64::NAN, |(b, a)| 100.0 * (b - a) / wall_s)).collect();
    let rss = rss_of(children);
    let daemons: Vec<f64> = pct[1..].iter().copied().filter(|p| p.is_finite()).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let max = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(*x));
    ProcReport {
        wall_s,
        daemon_cpu_percent_mean: mean(&daemons),
        daemon_cpu_percent_max: max(&daemons),
        daemon_cpu_percent: pct[1..].to_vec(),
        daemon_rss_mib_mean: mean(&rss),
        daemon_rss_mib_max: max(&rss),
        sim_cpu_percent: pct[0],
        sim_realtime_factor: sim_s / wall_s,
        daemon_wakeups_per_tick: wakeups,
        daemon_shell_wakeups_per_tick: shell,
        daemon_io_calls_per_tick: calls,
    }
}
