//! Bounded waits: an end-to-end test polls the state it asserts until it holds or a deadline
//! passes, never a fixed sleep or listening window before an assertion (a loaded machine —
//! the whole suite on two cores — stretches every delay). Shared with firmware-sim's tests
//! (`#[path]`): no dependency beyond std.
#![allow(dead_code)]

use std::time::{Duration, Instant};

/// How often a wait looks again.
pub const POLL: Duration = Duration::from_millis(200);

/// Looks with `look` every `every` until `done` holds for what it saw or `deadline` has passed;
/// returns the last look either way (the caller's assertions then say what was missing).
pub fn until<T>(
    deadline: Duration,
    every: Duration,
    mut look: impl FnMut() -> T,
    mut done: impl FnMut(&T) -> bool,
) -> T {
    let t0 = Instant::now();
    loop {
        let v = look();
        if done(&v) || t0.elapsed() >= deadline {
            return v;
        }
        std::thread::sleep(every);
    }
}

/// Waits until the clock `now` (a simulator's time, s) has reached `t`, for at most `deadline`
/// of wall time; returns the time it read last. A flight "for 4 s" is 4 s of the simulator's
/// time, however slowly the machine runs it.
pub fn clock_reaches(t: f64, deadline: Duration, mut now: impl FnMut() -> f64) -> f64 {
    let reached = until(deadline, Duration::from_millis(100), &mut now, |&s| s >= t);
    assert!(reached >= t, "the simulator's clock reached {reached:.2} s of {t:.2} s in {deadline:?}");
    reached
}
