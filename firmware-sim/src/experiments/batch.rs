//! An experiment as a batch of independent jobs, so that a sweep can be cut across machines:
//! each job's outcome depends only on the experiment's configuration and the job's index, and
//! the summary is a deterministic function of all outcomes taken in job order. A run of the
//! whole batch and the merge of its shards (`--shard I/N`, `stencil-sim merge`) therefore give
//! the same summary, bit for bit. Pure: no files; the CLI reads and writes [`ShardFile`]s.

use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::{Context, ExperimentError};

/// One experiment cut into jobs.
pub trait Batch: Sync {
    /// What one job leaves behind (stored in shard files).
    type Outcome: Serialize + DeserializeOwned + Send;
    type Summary;
    /// How many jobs the whole experiment has.
    fn jobs(&self) -> usize;
    /// Flies job `index` (0 ≤ index < jobs).
    fn job(&self, index: usize, ctx: &Context<'_>) -> Result<Self::Outcome, ExperimentError>;
    /// The summary from every job's outcome, in job order.
    fn summarise(&self, outcomes: Vec<Self::Outcome>) -> Result<Self::Summary, ExperimentError>;
}

/// Shard `index` of `count` (0-based): the jobs j with j mod count = index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The jobs of this shard among `jobs`.
    pub fn jobs(self, jobs: usize) -> impl Iterator<Item = usize> {
        (self.index..jobs).step_by(self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = ShardError;

    /// `I/N` with 0 ≤ I < N.
    fn from_str(s: &str) -> Result<Self, ShardError> {
        let err = |why| ShardError { spec: s.to_string(), why };
        let (i, n) = s.split_once('/').ok_or_else(|| err(ShardWhy::Form))?;
        let parse = |v: &str| v.trim().parse::<usize>().map_err(|e| err(ShardWhy::Number(e)));
        let (index, count) = (parse(i)?, parse(n)?);
        if count == 0 || index >= count {
            return Err(err(ShardWhy::Range));
        }
        Ok(Self { index, count })
    }
}

/// A `--shard` that is not `I/N` with 0 ≤ I < N.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("shard {spec:?}: {why}")]
pub struct ShardError {
    pub spec: String,
    pub why: ShardWhy,
}

#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ShardWhy {
    #[error("expected I/N, e.g. 0/4")]
    Form,
    #[error("{0}")]
    Number(std::num::ParseIntError),
    #[error("need 0 ≤ I < N (shards are numbered from 0)")]
    Range,
}

/// Runs every job (in parallel) and summarises.
pub fn run_all<B: Batch>(batch: &B, ctx: &Context<'_>) -> Result<B::Summary, ExperimentError> {
    let outcomes = (0..batch.jobs()).into_par_iter().map(|j| batch.job(j, ctx)).collect::<Result<Vec<_>, _>>()?;
    batch.summarise(outcomes)
}

/// Runs one shard's jobs (in parallel): their indices and outcomes.
pub fn run_shard<B: Batch>(
    batch: &B,
    shard: Shard,
    ctx: &Context<'_>,
) -> Result<Vec<(usize, B::Outcome)>, ExperimentError> {
    let mine: Vec<usize> = shard.jobs(batch.jobs()).collect();
    mine.into_par_iter().map(|j| Ok((j, batch.job(j, ctx)?))).collect()
}

/// What a shard run writes: enough to check that shards belong together and to summarise.
#[derive(Debug, Serialize, Deserialize)]
pub struct ShardFile<O> {
    /// [`FORMAT`].
    pub format: String,
    pub experiment: String,
    /// The experiment's full configuration (every shard of one sweep carries the same).
    pub config: serde_json::Value,
    pub shard: Shard,
    /// Jobs of the whole experiment.
    pub jobs: usize,
    pub wall_seconds: f64,
    pub mode_evals: u64,
    pub outcomes: Vec<(usize, O)>,
}

/// The shard files' format tag.
pub const FORMAT: &str = "stencil-sim shard 1";

/// Why shards do not merge.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MergeError {
    #[error("no shard files")]
    Empty,
    #[error("{0}: not a stencil-sim shard file of format {FORMAT:?}")]
    Format(String),
    #[error("{file}: {what} differs from the first shard's ({first})")]
    Mismatch { file: String, first: String, what: &'static str },
    #[error("shard {index}/{count} appears twice ({file})")]
    Duplicate { index: usize, count: usize, file: String },
    #[error("{file}: job {job} does not belong to shard {index}/{count} of {jobs} jobs")]
    Foreign { file: String, job: usize, index: usize, count: usize, jobs: usize },
    #[error("shards missing: {missing:?} of 0..{count} (jobs without an outcome: {jobs_missing})")]
    Missing { missing: Vec<usize>, count: usize, jobs_missing: usize },
}

/// The outcomes of a complete set of shards, in job order, after checking that they are one
/// sweep (same format, experiment, configuration, shard count and job count), that no shard
/// is there twice, that every job sits in its own shard, and that none is missing.
pub fn assemble<O>(files: Vec<(String, ShardFile<O>)>) -> Result<Vec<O>, MergeError> {
    let Some((first_name, first)) = files.first() else { return Err(MergeError::Empty) };
    let (experiment, config, count, jobs) =
        (first.experiment.clone(), first.config.clone(), first.shard.count, first.jobs);
    let first_name = first_name.clone();
    let mut seen = vec![false; count];
    let mut slots: Vec<Option<O>> = (0..jobs).map(|_| None).collect();
    for (name, f) in files {
        let mismatch = |what| MergeError::Mismatch { file: name.clone(), first: first_name.clone(), what };
        if f.format != FORMAT {
            return Err(MergeError::Format(name));
        }
        if f.experiment != experiment {
            return Err(mismatch("the experiment"));
        }
        if f.config != config {
            return Err(mismatch("the configuration"));
        }
        if f.shard.count != count || f.jobs != jobs {
            return Err(mismatch("the shard count or job count"));
        }
        let Shard { index, .. } = f.shard;
        if std::mem::replace(&mut seen[index], true) {
            return Err(MergeError::Duplicate { index, count, file: name });
        }
        for (job, o) in f.outcomes {
            if job >= jobs || job % count != index || slots[job].is_some() {
                return Err(MergeError::Foreign { file: name, job, index, count, jobs });
            }
            slots[job] = Some(o);
        }
    }
    let missing: Vec<usize> = (0..count).filter(|&i| !seen[i]).collect();
    let jobs_missing = slots.iter().filter(|s| s.is_none()).count();
    if !missing.is_empty() || jobs_missing > 0 {
        return Err(MergeError::Missing { missing, count, jobs_missing });
    }
    Ok(slots.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::Meter;

    /// A toy batch: job j's outcome is j², the summary the sum (order-sensitive in floating
    /// point, so a wrong order would show).
    struct Squares(usize);

    impl Batch for Squares {
        type Outcome = f64;
        type Summary = Vec<f64>;
        fn jobs(&self) -> usize {
            self.0
        }
        fn job(&self, j: usize, _: &Context<'_>) -> Result<f64, ExperimentError> {
            Ok(1.0 / (j as f64 + 0.3))
        }
        fn summarise(&self, o: Vec<f64>) -> Result<Vec<f64>, ExperimentError> {
            Ok(o)
        }
    }

    fn file(b: &Squares, shard: Shard, ctx: &Context<'_>) -> (String, ShardFile<f64>) {
        let outcomes = run_shard(b, shard, ctx).unwrap();
        let f = ShardFile {
            format: FORMAT.into(),
            experiment: "squares".into(),
            config: serde_json::json!({"n": b.0}),
            shard,
            jobs: b.0,
            wall_seconds: 0.0,
            mode_evals: 0,
            outcomes,
        };
        (format!("shard-{}", shard.index), f)
    }

    #[test]
    fn shards_cover_every_job_once() {
        for (jobs, count) in [(0, 1), (1, 3), (7, 3), (12, 4), (5, 8)] {
            let mut all: Vec<usize> = (0..count).flat_map(|index| Shard { index, count }.jobs(jobs)).collect();
            all.sort_unstable();
            assert_eq!(all, (0..jobs).collect::<Vec<_>>(), "{jobs} jobs in {count} shards");
        }
    }

    #[test]
    fn shard_parses_and_refuses_bad_forms() {
        assert_eq!("2/3".parse::<Shard>(), Ok(Shard { index: 2, count: 3 }));
        for bad in ["3/3", "1/0", "1", "a/2", "-1/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn merged_shards_equal_the_whole_run_and_bad_sets_are_refused() {
        let meter = Meter::default();
        let ctx = Context::silent(&meter);
        let b = Squares(10);
        let whole = run_all(&b, &ctx).unwrap();
        let count = 3;
        let shards = |skip: Option<usize>| -> Vec<(String, ShardFile<f64>)> {
            (0..count).rev().filter(|&i| Some(i) != skip).map(|index| file(&b, Shard { index, count }, &ctx)).collect()
        };
        let merged = assemble(shards(None)).unwrap();
        assert_eq!(
            merged.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            whole.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        assert!(matches!(assemble(shards(Some(1))), Err(MergeError::Missing { missing, .. }) if missing == vec![1]));
        let mut twice = shards(None);
        twice.push(file(&b, Shard { index: 0, count }, &ctx));
        assert!(matches!(assemble(twice), Err(MergeError::Duplicate { index: 0, .. })));
        let mut other = shards(None);
        other[1].1.config = serde_json::json!({"n": 11});
        assert!(matches!(assemble(other), Err(MergeError::Mismatch { what: "the configuration", .. })));
        let mut moved = shards(None);
        moved[0].1.outcomes[0].0 += 1;
        assert!(matches!(assemble(moved), Err(MergeError::Foreign { .. })));
        assert_eq!(assemble::<f64>(vec![]), Err(MergeError::Empty));
    }
}
