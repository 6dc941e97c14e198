//! `stencil record`: the flight log without the view — the ground hears the mesh and writes a
//! `status` line every [`SAMPLE_EVERY`].

use std::path::Path;
use std::time::{Duration, Instant};

use super::log::{Line, LogError, Writer};
use crate::config::SwarmFile;
use crate::ground::Ground;

/// The recording's sample period (the daemons' status rate is 2 Hz).
pub const SAMPLE_EVERY: Duration = Duration::from_millis(500);

fn unix_now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// Records until `duration` (or `stop` returns true), returning the status lines written.
pub fn record(
    g: &mut Ground,
    file: &SwarmFile,
    roster: &[u8],
    out: &Path,
    duration: Option<Duration>,
    stop: impl Fn() -> bool,
) -> Result<u64, LogError> {
    let mut w = Writer::create(out, file, roster, g.signed(), unix_now())?;
    let t0 = Instant::now();
    let mut next = t0;
    let mut lines = 0;
    while duration.is_none_or(|d| t0.elapsed() < d) && !stop() {
        let wait = next.saturating_duration_since(Instant::now());
        g.listen(wait.max(Duration::from_millis(5)));
        if Instant::now() >= next {
            next += SAMPLE_EVERY;
            w.line(&Line::Status { unix: unix_now(), rows: g.table() })?;
            lines += 1;
        }
    }
    Ok(lines)
}
