//! One flight of the demo, whichever way it is flown: child processes over sockets
//! ([`super::flight`]) or `--in-process` ([`super::in_process`]).

use std::path::Path;

use super::error::Result;
use super::flown::Flown;
use super::options::{Law, Options};

/// One flight of `law` into `out`; with `until`, flown on until the simulator's clock reaches it.
pub fn fly(a: &Options, law: Law, out: &Path, until: Option<f64>) -> Result<Flown> {
    if a.in_process {
        super::in_process::fly_in_process(a, law, out, until)
    } else {
        super::flight::fly_swarm(a, law, out, until)
    }
}
