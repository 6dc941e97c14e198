//! The localhost demo as the end-to-end tests fly it: `stencil-sim demo` into a fresh folder,
//! its printed report into a log beside it, waited for with an outer deadline (the demo has
//! deadlines on every wait of its own), judged from its summary.json.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// A fresh (emptied) output folder for the demo called `name` in this test process.
pub fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stencil-demo-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Waits for `child` at most `deadline`; past it the child is killed and the test fails.
pub fn wait_bounded(child: &mut Child, deadline: Duration, what: &str) -> ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if t0.elapsed() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} did not finish in {deadline:?}");
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// One demo that ran to its end.
pub struct Flown {
    pub status: ExitStatus,
    /// summary.json.
    pub summary: serde_json::Value,
    /// What it printed.
    pub out: String,
}

/// Runs `cmd` (a demo command line whose `--out` is `dir`) with its output in `dir`.log, for
/// at most `deadline`; fails the test if it wrote no summary.
pub fn fly(mut cmd: Command, dir: &Path, deadline: Duration) -> Flown {
    let log = PathBuf::from(format!("{}.log", dir.display()));
    let what = format!("the demo {cmd:?}");
    let mut child = cmd.stdout(std::fs::File::create(&log).unwrap()).stderr(Stdio::inherit()).spawn().unwrap();
    let status = wait_bounded(&mut child, deadline, &what);
    let out = std::fs::read_to_string(&log).unwrap_or_default();
    let text = std::fs::read_to_string(dir.join("summary.json"))
        .unwrap_or_else(|e| panic!("{what} wrote no summary.json ({e}); it printed:\n{out}"));
    Flown { status, summary: serde_json::from_str(&text).unwrap(), out }
}
