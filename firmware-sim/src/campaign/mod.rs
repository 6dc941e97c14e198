//! `stencil-sim campaign`: N vehicles of real firmware (or the emulated autopilots) flown with
//! Stencil and then with the autopilot's own position hold (`control.law = "position_hold"`)
//! in the same wind realisation over the same simulated-time windows, k realisations per point
//! (L/R_s, U_rms) and backend; summary.json with the paired Stencil/hold ratios and their 95 %
//! intervals, like the regime map's. Resumable (finished flights in the output folder are
//! skipped) and shardable (`--shard I/N`, then `--merge`).
//!
//! The modules, from the bottom up: [`plan`] which jobs and windows (pure), [`summary`] the
//! judged numbers (pure), [`plot`] the figure; the shell: [`backend`] each backend's physics
//! and firmware processes, [`flight`] one flight through the real ground tools, [`run`] the
//! campaign's jobs and its output folder.

pub mod backend;
pub mod flight;
pub mod plan;
pub mod plot;
pub mod run;
pub mod summary;

use crate::demo::DemoError;

/// Why a campaign, or one of its flights, could not be flown or judged.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    #[error(transparent)]
    Plan(#[from] plan::PlanError),
    #[error(transparent)]
    Demo(#[from] DemoError),
    #[error("{what}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    #[error(transparent)]
    Toml(#[from] toml::ser::Error),
    #[error(transparent)]
    Sim(#[from] crate::sim::config::ConfigError),
    #[error(transparent)]
    Swarm(#[from] stencil::config::ConfigError),
    #[error(transparent)]
    Wind(#[from] crate::sim::world::WindError),
    #[error(transparent)]
    Plot(#[from] crate::experiments::ExperimentError),
    /// A firmware binary missing, or a backend not flown yet.
    #[error("{0}")]
    Firmware(String),
    /// A flight that did not go as scripted.
    #[error("{0}")]
    Flight(String),
    /// The output folder holds something else.
    #[error("{0}")]
    Output(String),
}
