//! Judging one demo flight from the simulator's ground truth: both phases (and the settled
//! rigid window), the closest approach, the survivors' re-slotting after `--kill-daemons`, and
//! how fast every daemon switched to rigid after `stencil mode rigid`.

use std::path::Path;

use stencil::config::{AnySwarm, SwarmFile};
use stencil::formation::{Model, Pattern, Point, Swarm};

use super::error::{DemoError, Result};
use super::flown::Flown;
use super::judge::{self, PhaseStats};
use super::options::Options;
use super::sim_config::grid_centre;

/// X(t) of a phase: (simulator time, X).
pub type XSeries = Vec<(f64, f64)>;

/// The numbers a flight is judged by.
pub struct Verdict {
    /// The ring flown and its fixed slot places (swarm frame), of all N vehicles.
    pub swarm: Swarm<2>,
    pub slot_pts: Vec<Point<2>>,
    /// The slots whose daemons were not killed.
    pub survivors: Vec<usize>,
    pub floppy: PhaseStats,
    pub rigid: PhaseStats,
    pub settled: PhaseStats,
    /// Model A over the floppy phase before the kill (`--kill-daemons`).
    pub before_kill: Option<PhaseStats>,
    /// X(t) of the floppy and of the rigid phase.
    pub series: (XSeries, XSeries),
    /// The closest two vehicles came: (m, simulator s), and the swarm file's limit, m.
    pub closest: Option<(f64, f64)>,
    pub min_sep_limit: f64,
    pub reslot_threshold: Option<f64>,
    pub reslot_s: Option<f64>,
    /// Wall seconds from `stencil mode rigid` to the last survivor's switch, as the daemons
    /// dated it: a command is dated when its tick drains the socket, at the middle of the
    /// drain interval, so this is known to one control tick ([`Self::mode_switch_tick_s`]).
    pub mode_switch_s: Option<f64>,
    /// One control tick of the demo's daemons, s: the resolution of `mode_switch_s`.
    pub mode_switch_tick_s: f64,
    /// What `stencil mode` itself measured: from its first send to the last confirmation it
    /// heard (the daemons' status heartbeats, 2 Hz), s.
    pub mode_confirmed_s: Option<f64>,
}

/// The fixed slot places in the swarm frame (ring around the grid centre).
fn slots(swarm: &Swarm<2>, centre: [f64; 2]) -> Vec<Point<2>> {
    let c = Point::<2>::new(centre[0], centre[1]);
    swarm.formation(Model::Floppy).reference().iter().map(|r| r + c).collect()
}

/// Judges the flight `f` flown with options `a` into `out` (its swarm.toml).
pub fn judge(a: &Options, out: &Path, f: &Flown) -> Result<Verdict> {
    let (file, any) = SwarmFile::open(&out.join("swarm.toml")).map_err(DemoError::lib)?;
    let AnySwarm::D2(swarm) = any else { return Err(DemoError::Flight("the demo flies a 2-D ring".into())) };
    let slot_pts = slots(&swarm, grid_centre(a.vehicles, a.spacing));
    // With killed daemons the survivors are judged as the ring they re-slot into, from the kill.
    let survivors: Vec<usize> = (0..a.vehicles).filter(|s| !f.killed.contains(s)).collect();
    let (jswarm, jsamples, jslots) = match f.t_kill {
        Some(_) => {
            let ring = Pattern::ring(survivors.len(), a.radius).map_err(DemoError::lib)?;
            let s = Swarm::new(&ring, &file.floppy, &file.rigid, Model::Floppy).map_err(DemoError::lib)?;
            let samples: Vec<judge::Sample> = f.samples.iter().map(|x| x.subset(&survivors)).collect();
            (s, samples, survivors.iter().map(|&i| slot_pts[i]).collect())
        }
        None => (swarm.clone(), f.samples.clone(), slot_pts.clone()),
    };
    let floppy_from = f.t_kill.unwrap_or(f.t_floppy);
    let (floppy, sf) = judge::phase(&jswarm, Model::Floppy, &jslots, &jsamples, floppy_from, f.t_switch);
    let before_kill = f.t_kill.map(|t| judge::phase(&swarm, Model::Floppy, &slot_pts, &f.samples, f.t_floppy, t).0);
    // The first second after the command is the switch itself; judge rigid flight after it.
    let (rigid, sr) = judge::phase(&jswarm, Model::Rigid, &jslots, &jsamples, f.t_switch + 1.0, f.t_end);
    // And the rigid flight after the switch transient (the sheared floppy ring made round).
    let (settled, _) = judge::phase(&jswarm, Model::Rigid, &jslots, &jsamples, f.settled_from(), f.t_end);
    let min_sep_limit = file.limits.map_or(0.0, |l| l.min_separation);
    let closest = judge::closest_approach(&f.samples, f.t_floppy, f.t_end);
    // Re-slotted: the survivors' X (ring of N − K) down to 5× the floppy X before the kill (or
    // 1e-4 R_s² if that was smaller) and staying there.
    let reslot_threshold = before_kill.as_ref().map(|b| (5.0 * b.x_mean).max(1e-4 * a.radius * a.radius));
    let reslot_s = f.t_kill.zip(reslot_threshold).and_then(|(t, thr)| judge::settle_time(&sf, t, thr));
    let mode_switch_s = mode_switch_s(f, &survivors);
    Ok(Verdict {
        swarm,
        slot_pts,
        survivors,
        floppy,
        rigid,
        settled,
        before_kill,
        series: (sf, sr),
        closest,
        min_sep_limit,
        reslot_threshold,
        reslot_s,
        mode_switch_s,
        mode_switch_tick_s: 1.0 / stencil::config::ControlConfig::new(1.0).rate_hz,
        mode_confirmed_s: mode_confirmed_s(f),
    })
}

/// The ground tool's own measured switch time (`stencil mode`'s `seconds`), when it saw every
/// daemon confirm.
pub fn mode_confirmed_s(f: &Flown) -> Option<f64> {
    let missing = f.mode_line["missing"].as_array().is_some_and(|m| !m.is_empty());
    f.mode_line["seconds"].as_f64().filter(|_| !missing)
}

/// The mode switch's time: from the moment `stencil mode` first sent the command (it listens
/// 0.7 s before, to learn the current sequence number) to the last surviving daemon's switch,
/// on the wall clock; None unless every survivor reported it.
pub fn mode_switch_s(f: &Flown, survivors: &[usize]) -> Option<f64> {
    let unix_switch = f.mode_line["sent_unix"].as_f64().unwrap_or(f.unix_switch);
    let switch_times: Vec<f64> = f
        .stats
        .iter()
        .filter(|s| s["slot"].as_u64().is_some_and(|slot| survivors.contains(&(slot as usize))))
        .filter_map(|s| {
            s["model_switches_unix"].as_array()?.iter().filter_map(|e| e[1].as_f64()).find(|t| *t >= unix_switch - 0.05)
        })
        .collect();
    (switch_times.len() == survivors.len())
        .then(|| switch_times.iter().fold(0.0f64, |m, t| m.max(t - unix_switch).max(0.0)))
}

impl Verdict {
    /// The switch's target: every survivor rigid within 1 s.
    pub fn switch_ok(&self) -> bool {
        self.mode_switch_s.is_some_and(|s| s <= 1.0)
    }

    /// No two vehicles closer than the swarm file's `limits.min_separation`.
    pub fn clear(&self) -> bool {
        self.closest.is_some_and(|c| c.0 >= self.min_sep_limit)
    }

    /// The flight passed: no tangles, the switch in time, landed, clear, and (after a kill)
    /// the survivors re-slotted.
    pub fn passed(&self, f: &Flown) -> bool {
        let reslotted = f.t_kill.is_none() || self.reslot_s.is_some();
        self.floppy.tangles + self.rigid.tangles == 0 && self.switch_ok() && f.landed && self.clear() && reslotted
    }
}
