//! The campaign's shell: flies the jobs of a shard that its output folder does not hold yet
//! (a folder per job, a sub-folder per flight; a flight with a `flight.json` is finished and
//! skipped), then judges every finished job found in the output folder and in the folders it
//! is merged with, and writes `summary.json`, `summary.md` and the figures.

use std::path::{Path, PathBuf};

use stencil::config::{AnySwarm, SwarmFile};
use stencil::formation::{Model, Point as P2};

use super::backend::{simulator, Firmware};
use super::flight::{fly_one, wind_of, SPACING_M};
use super::plan::{Config, Job};
use super::summary::{self, FlightRecord, Flights, Outcome, Summary};
use super::CampaignError;
use crate::demo::judge;
use crate::demo::sim_config::grid_centre;
use crate::demo::Law;
use crate::experiments::batch::Shard;
use crate::regime::sweep::shares;

/// How to run a campaign.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub out: PathBuf,
    /// Fly only this shard's jobs.
    pub shard: Option<Shard>,
    /// Fly at most this many jobs, then summarise (one locked job at a time on a shared machine).
    pub max_jobs: Option<usize>,
    pub firmware: Firmware,
    /// Fly nothing; summarise the output folder with these (other shards' output folders).
    pub merge: Vec<PathBuf>,
}

const CONFIG_FILE: &str = "campaign.json";

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> CampaignError {
    let what = what.into();
    move |source| CampaignError::Io { what, source }
}

/// Writes the campaign's configuration into `out`, or checks that the one there is the same.
fn claim(c: &Config, out: &Path) -> Result<(), CampaignError> {
    std::fs::create_dir_all(out).map_err(io(format!("creating {}", out.display())))?;
    let path = out.join(CONFIG_FILE);
    if path.exists() {
        check_same(c, out)
    } else {
        std::fs::write(&path, serde_json::to_string_pretty(c)?).map_err(io(format!("writing {}", path.display())))
    }
}

fn check_same(c: &Config, dir: &Path) -> Result<(), CampaignError> {
    let path = dir.join(CONFIG_FILE);
    let text = std::fs::read_to_string(&path).map_err(io(format!("reading {}", path.display())))?;
    let there: Config = serde_json::from_str(&text)?;
    if &there != c {
        return Err(CampaignError::Output(format!(
            "{} holds another campaign's flights (its {CONFIG_FILE} differs): use another --out",
            dir.display()
        )));
    }
    Ok(())
}

fn record(dir: &Path) -> Option<FlightRecord> {
    serde_json::from_str(&std::fs::read_to_string(dir.join("flight.json")).ok()?).ok()
}

/// Flies what is missing of `job` into `dir`: Stencil, then position hold on to Stencil's end.
fn fly_job(c: &Config, job: &Job, dir: &Path, fw: &Firmware) -> Result<(), CampaignError> {
    let sim = simulator(job.backend, fw)?;
    let st = match record(&dir.join("stencil")) {
        Some(r) => r,
        None => {
            let _ = std::fs::remove_dir_all(dir.join("stencil"));
            fly_one(c, job, Law::Stencil, &dir.join("stencil"), None, sim.as_ref())?
        }
    };
    if record(&dir.join("hold")).is_none() {
        let _ = std::fs::remove_dir_all(dir.join("hold"));
        let until = Some(st.milestones.t_end);
        fly_one(c, job, Law::PositionHold, &dir.join("hold"), until, sim.as_ref())?;
    }
    Ok(())
}

/// Runs the campaign `c` as `o` says; its summary.
pub fn run(c: &Config, o: &RunOptions) -> Result<Summary, CampaignError> {
    c.validate()?;
    claim(c, &o.out)?;
    // Absolute: the firmware runs in the flights' own folders.
    let out = o.out.canonicalize().map_err(io(format!("{}", o.out.display())))?;
    let o = &RunOptions { out, ..o.clone() };
    if o.merge.is_empty() {
        crate::demo::processes::end_children_on_signals()?;
        let mut flown = 0;
        for job in c.shard_jobs(o.shard) {
            let dir = o.out.join(job.dir_name());
            if record(&dir.join("stencil")).is_some() && record(&dir.join("hold")).is_some() {
                println!("campaign job {}: already flown", job.dir_name());
                continue;
            }
            if o.max_jobs.is_some_and(|m| flown >= m) {
                break;
            }
            println!("campaign job {} ({}/{} of the campaign)", job.dir_name(), job.index + 1, c.jobs());
            flown += 1;
            if let Err(e) = fly_job(c, &job, &dir, &o.firmware) {
                // A job that failed is flown again on the next run; the others go on.
                tracing::warn!(job = %job.dir_name(), error = %format!("{e:#}"), "campaign job not flown");
                println!("  job {} failed: {e}", job.dir_name());
            }
        }
    }
    for d in &o.merge {
        check_same(c, d)?;
    }
    let dirs: Vec<&Path> = std::iter::once(o.out.as_path()).chain(o.merge.iter().map(PathBuf::as_path)).collect();
    let outcomes = judge_all(c, &dirs)?;
    let s = summary::summarise(c, &outcomes);
    write(&s, &o.out)?;
    Ok(s)
}

/// Every finished job found in `dirs` (the first folder holding it), judged.
fn judge_all(c: &Config, dirs: &[&Path]) -> Result<Vec<Outcome>, CampaignError> {
    let mut out = Vec::new();
    for j in 0..c.jobs() {
        let job = c.job(j);
        let found = dirs
            .iter()
            .map(|d| d.join(job.dir_name()))
            .find(|d| record(&d.join("stencil")).is_some() && record(&d.join("hold")).is_some());
        if let Some(dir) = found {
            out.push(judge_job(c, &job, &dir)?);
        }
    }
    Ok(out)
}

/// One finished job judged from its flights' records and ground truth.
fn judge_job(c: &Config, job: &Job, dir: &Path) -> Result<Outcome, CampaignError> {
    let (st_dir, hold_dir) = (dir.join("stencil"), dir.join("hold"));
    let (_, any) = SwarmFile::open(&st_dir.join("swarm.toml"))?;
    let AnySwarm::D2(swarm) = any else { return Err(CampaignError::Flight("a campaign flies a 2-D ring".into())) };
    let centre = grid_centre(c.vehicles, SPACING_M);
    let centre = P2::<2>::new(centre[0], centre[1]);
    let slots: Vec<P2<2>> = swarm.formation(Model::Floppy).reference().iter().map(|r| r + centre).collect();
    let read = |d: &Path| -> Result<(FlightRecord, Vec<judge::Sample>), CampaignError> {
        let r = record(d).ok_or_else(|| CampaignError::Output(format!("{}: no flight.json", d.display())))?;
        let path = d.join("truth.jsonl");
        let text = std::fs::read_to_string(&path).map_err(io(format!("reading {}", path.display())))?;
        Ok((r, judge::samples(&text, c.vehicles)))
    };
    let (st, ss) = read(&st_dir)?;
    let (ho, hs) = read(&hold_dir)?;
    let w = super::plan::Windows::of(&st.milestones, &ho.milestones);
    if !w.covered_by(&ho.milestones) {
        tracing::warn!(job = %job.dir_name(), "the hold flight ended before Stencil's windows did");
    }
    let wind = wind_of(c, job);
    let sh = (shares(&wind, &slots, w.floppy.0, w.floppy.1)?, shares(&wind, &slots, w.settled.0, w.settled.1)?);
    let f = Flights { stencil: (&st, &ss), hold: (&ho, &hs), swarm: &swarm, slots: &slots };
    Ok(summary::judge_job(job.index, &f, sh))
}

/// summary.json, summary.md (the tables) and the figures, into `out`.
fn write(s: &Summary, out: &Path) -> Result<(), CampaignError> {
    let figures = super::plot::write(s, out)?;
    let report = serde_json::json!({
        "experiment": "campaign",
        "command": std::env::args().collect::<Vec<_>>().join(" "),
        "figures": figures,
        "result": s,
    });
    let path = out.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?).map_err(io(format!("writing {}", path.display())))?;
    let md = out.join("summary.md");
    std::fs::write(&md, summary::table(s)).map_err(io(format!("writing {}", md.display())))?;
    Ok(())
}
